"""The model protocol (solvers/protocol.py; docs/architecture.md, "Model protocol"): every model
class implements it, behaves as it says, and the solvers use nothing else of a model or of a
linear solver."""
import ast
import pathlib

import numpy as np
import pytest

from gelkernels.model.gel import GelModel
from gelkernels.model.materials import Gel, SaintVenantKirchhoff, Section
from gelkernels.model.multipatch import MultiPatchGelModel, MultiPatchModel
from gelkernels.model.shell import ShellModel
from gelkernels.model.stacked import StackedGelModel
from gelkernels.nurbs.geometry import rectangle
from gelkernels.nurbs.split import split_patch
from solvers.linear import SOLVERS
from solvers.protocol import LinearSolver, SolverModel, TransientModel

ROOT = pathlib.Path(__file__).resolve().parents[1]
SVK, GEL = SaintVenantKirchhoff(1.0e4, 0.3), Gel(0.1, 0.1)


def _surface():
    return rectangle(2.0, 1.0, nx=4, ny=2)


def _gel(backend, mu0=0.0):
    m = GelModel(_surface(), GEL, 0.2, mu0=mu0, backend=backend)
    m.fix("u0", "xyz")
    m.solvent_contact("u1")
    return m


def _models(backend):
    shell = ShellModel(_surface(), SVK, Section(0.05, 3), backend=backend)
    shell.clamp("u0")
    shell.add_pressure(1e-3)
    mp = MultiPatchModel(split_patch(_surface(), "u", 0.5), SVK, Section(0.05, 3), backend=backend)
    mp.clamp((0, "u0"))
    mp.add_pressure(1e-3, elements=mp.patch_elements([1]))
    mpg = MultiPatchGelModel(split_patch(_surface(), "u", 0.5), GEL, 0.2, backend=backend)
    mpg.fix((0, "u0"), "xyz")
    mpg.solvent_contact((1, "u1"))
    gel = _gel(backend)
    gel.add_pressure(1e-4, history=([0.0, 100.0], [0.0, 1.0]))
    stack = StackedGelModel([_gel(backend, mu0) for mu0 in (0.0, -1.0e5)])
    return {"shell": (shell, False), "multipatch": (mp, False), "multipatch_gel": (mpg, True),
            "gel": (gel, True), "stacked": (stack, True)}


@pytest.mark.parametrize("name", ["shell", "multipatch", "multipatch_gel", "gel", "stacked"])
def test_every_model_implements_the_protocol(backend, name):
    m, transient = _models(backend)[name]
    assert isinstance(m, SolverModel)
    assert isinstance(m, TransientModel) == transient
    lay, red = m.state_layout, m.reduced
    x0, hist = m.initial_state()
    assert x0.shape == lay.shape and lay.block == m.block
    assert (hist is None) == (lay.history_shape is None) and (hist is None or hist.shape == lay.history_shape)
    t = 50.0 if transient else 0.5
    if transient:
        m.begin_step(10.0, hist)
    x = m.apply_prescribed(x0.copy(), t)
    assert x.shape == lay.shape
    R, K = m.residual(x, t)
    assert R.shape == (lay.n_nodes * lay.block,) and np.all(np.isfinite(R)) and K is not None
    R2, K2 = m.residual(x, t, want_K=False)
    assert K2 is None and np.allclose(R, R2, rtol=1e-9, atol=1e-12)   # warm-started local solves
    assert red.vector(R).shape == (red.n,) and red.matrix(K).shape == (red.n, red.n)
    assert red.expand(np.zeros(red.n)).shape == (lay.n_nodes * lay.block,)
    assert m.external_force(t).shape == R.shape
    reac = m.reactions(R)
    assert np.all(reac[red.free_full] == 0.0)
    masks = m.field_masks()
    assert all(mask.shape == (red.n,) for _, mask, _ in masks)
    assert np.logical_or.reduce([mask for _, mask, _ in masks]).all()
    assert m.path_mask().shape == (red.n,) and m.path_mask().dtype == bool
    N = m.near_nullspace(x)
    assert N.shape[0] == red.n and N.shape[1] >= 6
    for order in m.band_orderings():
        assert np.array_equal(np.sort(order), np.arange(red.n))
    assert isinstance(m.info(), dict)
    if transient:
        assert m.history().shape == lay.history_shape
        h2 = 0.9 * hist           # the storage of the combined history is the combined storage (F8.1)
        mix = m.combine_histories([hist, h2], [1.5, -0.5])
        assert mix.shape == lay.history_shape and np.allclose(1 / mix - 1, 1.5 * (1 / hist - 1) - 0.5 * (1 / h2 - 1))
        assert isinstance(m.influx(R), float)


def test_pressure_follows_the_program():
    """One add_pressure convention: p x history(t), without a history proportional to the load
    factor in a static program; restricted to elements through `elements`."""
    m = ShellModel(_surface(), SVK, Section(0.05, 3), backend="warp:cpu")
    ref = ShellModel(_surface(), SVK, Section(0.05, 3), backend="warp:cpu")
    ref.add_pressure(1e-3)
    m.add_pressure(1e-3, elements=np.arange(m.disc.n_elements), history=lambda t: 2.0 * t)
    x = m.disc.X + 1e-3 * np.random.default_rng(0).standard_normal(m.disc.X.shape)
    Ra, _ = ref.residual(x, 0.8)
    Rb, _ = m.residual(x, 0.4)
    assert np.abs(Ra - Rb).max() <= 1e-12 * np.abs(Ra).max()


def test_linear_solvers_declare_their_capabilities():
    from solvers.cudss import CuDSSSolver, CuDSSUnavailable

    for name, cls in SOLVERS.items():
        try:
            s = cls()
        except CuDSSUnavailable:                 # no GPU here: the same class, SuperLU inside
            s = CuDSSSolver(factoriser="scipy")
        assert isinstance(s, LinearSolver), name
        assert isinstance(s.needs_near_nullspace, bool) and isinstance(s.supports_multiple_rhs, bool)
        assert isinstance(s.accepts_full_data, bool) and isinstance(s.reuses_factorisation, bool)


def _members(protocol):
    out = set()
    for klass in protocol.__mro__:
        names = set(vars(klass)) | set(vars(klass).get("__annotations__", {}))
        out |= {k for k in names if not k.startswith("_")}
    return out


def test_solvers_use_only_the_protocol():
    """Every `model.<name>` and `linear.<name>` in solvers/*.py is a protocol member."""
    allowed = {"model": _members(TransientModel) | _members(SolverModel),
               "linear": _members(LinearSolver)}
    bad = []
    for path in sorted((ROOT / "solvers").glob("*.py")):
        if path.name == "protocol.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                    and node.value.id in allowed and node.attr not in allowed[node.value.id]:
                bad.append(f"{path.name}:{node.lineno}: {node.value.id}.{node.attr}")
    assert not bad, "solvers reach past the protocol:\n" + "\n".join(bad)
