"""Scenario files are the one source of the examples' cases (issues 5, 12, 16): the model a shipped
scenario builds equals the reference built through the model API (mesh, constraints, material,
loads, initial state, residual and tangent), the inverse builders apply their design values to
the files, and the time/load programs are the examples'; the Scordelis-Lo scenario runs to the reference."""
import sys

import numpy as np
import pytest

from gelkernels.model.gel import GelModel
from gelkernels.scenario import build_model, load_scenario, run, transient_arguments
from gelkernels.io.results import Results

from .scenario_util import EXAMPLES, ROOT

sys.path.insert(0, str(ROOT / "examples"))

import scordelis_lo  # noqa: E402

from . import seed_reference  # noqa: E402

# the shipped scenarios against the model API directly (tests/seed_reference.py): the seed
# cases' numbers live in the scenario files only, the reference restates them independently
REFERENCE = {"seed_9_1": seed_reference.seed_9_1, "seed_9_2": seed_reference.seed_9_2,
             "seed_9_3": seed_reference.seed_9_3, "seed_9_4": seed_reference.seed_9_4,
             "seed_9_5": seed_reference.seed_9_5, "scordelis_lo": lambda b: scordelis_lo.build(b, None, 8, 3)}
# geometry tolerance: 9.5's patches are rotated before (scenario) or after (reference) refinement
GEOMETRY_RTOL = {"seed_9_5": 1e-15}   # (and weights cos 60 deg = 0.5 against 0.5000000000000001)


def _same_model(a, b, rtol=0.0):
    assert type(a) is type(b)
    for sa, sb in zip(getattr(a, "surfaces", None) or [a.surface], getattr(b, "surfaces", None) or [b.surface]):
        assert (sa.p, sa.q) == (sb.p, sb.q)
        assert np.array_equal(sa.U, sb.U) and np.array_equal(sa.V, sb.V)
        for k in ("P", "W"):
            assert np.abs(getattr(sa, k) - getattr(sb, k)).max() <= rtol * np.abs(getattr(sb, k)).max(), k
    assert np.abs(a.disc.X - b.disc.X).max() <= rtol * np.abs(b.disc.X).max()
    assert np.array_equal(a.disc.wq, b.disc.wq) and np.array_equal(a.disc.conn, b.disc.conn)
    assert a.material == b.material and a.section == b.section
    assert a.constraints.fixed == b.constraints.fixed and a.constraints.ties == b.constraints.ties
    assert np.array_equal(a.point_forces, b.point_forces)
    assert a.pressure == b.pressure and np.array_equal(a.body_force, b.body_force)
    assert len(a.edge_loads) == len(b.edge_loads) and len(a.surface_loads) == len(b.surface_loads)
    assert [d.tolist() for d, _ in getattr(a, "histories", [])] == [d.tolist() for d, _ in getattr(b, "histories", [])]


def _residuals(m):
    """R and K at the initial state and at a fixed perturbed state (gel: at 60 s, after the
    ramps of the seed cases' prescribed displacement and pressure have started)."""
    rng = np.random.default_rng(1)
    out = []
    if isinstance(m, GelModel):
        z0, phi0 = m.initial_state()
        n = getattr(m, "n_cp", len(z0))
        for scale in (0.0, 1e-3):
            z = z0.copy()
            z[:n, :3] += scale * rng.standard_normal((n, 3))
            z[:n, 3] *= 1.0 + 0.1 * scale * rng.standard_normal(n)
            m.begin_step(10.0, phi0)
            out.append(m.residual(m.apply_prescribed(z, 60.0), 60.0))
    else:
        for scale in (0.0, 1e-3):
            out.append(m.residual(m.disc.X + scale * rng.standard_normal(m.disc.X.shape), 1.0))
    return out


@pytest.mark.parametrize("name", sorted(REFERENCE))
def test_scenario_builds_the_reference_model(backend, name):
    """Each shipped scenario builds the model of the API reference: mesh, constraints,
    material, loads, initial state, residual and tangent (equal up to the summation order of
    multi-threaded atomics; 9.5 up to its geometry's round-off); the seed examples and inverse
    builders load these files (examples/seed_*.py, gelkernels/inverse/problems.py)."""
    scn = load_scenario(str(EXAMPLES / f"{name}.toml"))
    a, b = build_model(scn, backend=backend), REFERENCE[name](backend)
    rtol = GEOMETRY_RTOL.get(name, 0.0)
    _same_model(a, b, rtol)
    if isinstance(a, GelModel):
        assert (a.phi0, a.mu0, a.t_d, a.mu_i) == (b.phi0, b.mu0, b.t_d, b.mu_i)
        (za, pa), (zb, pb) = a.initial_state(), b.initial_state()
        assert np.abs(za - zb).max() <= rtol * np.abs(zb).max() and np.array_equal(pa, pb)
    _same_residuals(a, b, rtol)


def _same_residuals(a, b, rtol):
    """R and K of a and b agree to 1e-12 of each evaluation's size; with a geometry round-off
    rtol, to 100 rtol of the larger (perturbed) evaluation's size."""
    ra, rb = _residuals(a), _residuals(b)
    scale = max(np.abs(R).max() for R, _ in rb)
    for (Ra, Ka), (Rb, Kb) in zip(ra, rb):
        ref = scale if rtol else max(np.abs(Rb).max(), 1e-300)
        assert np.abs(Ra - Rb).max() <= max(1e-12, 100 * rtol) * ref
        assert np.abs(Ka - Kb).max() <= max(1e-12, 100 * rtol) * np.abs(Kb).max()


@pytest.mark.parametrize("name", ["seed_9_1", "seed_9_2", "seed_9_3"])
def test_seed_time_program_is_the_papers(name):
    """The time program of the seed files: 6 h, outputs at 1, 2, 4, 5, 6 h, dt from 5 s to at
    most 600 s, the solver's other defaults (what the examples ran before, seed_common.run_seed)."""
    kw = transient_arguments(load_scenario(str(EXAMPLES / f"{name}.toml")))
    assert kw["t_end"] == 6 * 3600.0 and kw["output_times"] == [h * 3600.0 for h in (1, 2, 4, 5, 6)]
    assert (kw["dt0"], kw["dt_max"], kw["dt_min"], kw["grow"], kw["easy_iterations"]) == (5.0, 600.0, 1e-3, 1.5, 5)
    assert kw["linear_solver"] == "direct" and kw["newton"] is None


@pytest.mark.parametrize("builder, options, values, reference", [
    ("seed_9_1", {"n1": 3, "n2": 4}, {"model.mu_i": -1.4e7}, lambda b: seed_reference.seed_9_1(b, 3, 4, mu_i=-1.4e7)),
    ("seed_9_3", {"n_u": 4, "n_v": 2}, {"model.mu_i": -1.4e7}, lambda b: seed_reference.seed_9_3(b, 4, 2, mu_i=-1.4e7)),
    ("seed_9_4", {"n": 4, "t_ramp": 1200.0}, {"load.u": 2.0}, lambda b: seed_reference.seed_9_4(b, 4, 2.0, 1200.0)),
    ("seed_9_5", {"n_u": 2, "n_v": (1, 2, 1), "ramp": 300.0}, {"load.q": 1e-3},
     lambda b: seed_reference.seed_9_5(b, 2, (1, 2, 1), 1e-3, 300.0)),
])
def test_inverse_builders_apply_design_values_to_the_scenario(backend, builder, options, values, reference):
    """The inverse builders (the shipped scenario with the design values and mesh options as
    overrides) build the reference model with those values; a bc.<side>.<c> path appends a
    prescribed edge displacement to the file's [[bc]] (F10)."""
    from gelkernels.inverse.problems import get_builder

    a, b = get_builder(builder).fn(values, backend=backend, threads=None, **options), reference(backend)
    rtol = GEOMETRY_RTOL.get(builder, 0.0)
    _same_model(a, b, rtol)
    assert (a.phi0, a.mu0, a.t_d, a.mu_i) == (b.phi0, b.mu0, b.t_d, b.mu_i)
    _same_residuals(a, b, rtol)
    m = get_builder("seed_9_1").fn({"bc.u1.x": 0.1}, backend=backend, threads=None, n1=2, n2=2)
    ref = seed_reference.seed_9_1(backend, 2, 2)
    ref.fix("u1", "x", value=0.1)
    assert m.constraints.fixed == ref.constraints.fixed


def test_scordelis_lo_scenario_matches_the_reference(tmp_path):
    out = run(str(EXAMPLES / "scordelis_lo.toml"), backend="warp:cpu", results=tmp_path / "roof.h5", quiet=True)
    assert out.completed and len(out.figures) == 1          # the shape (one load step: no force-displacement curve)
    with Results(out.results) as r:
        x = r.x(-1)
        s0, s1 = r.surface(), r.surface(-1)
        w = -(s1.evaluate(np.array([0.0]), np.array([0.5])) - s0.evaluate(np.array([0.0]), np.array([0.5])))[0, 2] / 1e-4
        reac = r.reactions(-1).reshape(-1, 3)
        assert r.load_factors.tolist() == [1e-4]
    assert abs(w / 0.3006 - 1) < 0.003          # 0.30008 at 8 x 8, p = 3 (docs/verification.md)
    m = scordelis_lo.build("warp:cpu", None, 8, 3)
    area = float(np.sum(m.disc.wq * m.disc.ref[..., 6]))
    assert abs(reac[:, 2].sum() / (90.0 * 1e-4 * area) - 1) < 1e-7   # supports carry the weight (Newton tol.)
    assert x.shape == (m.disc.n_nodes, 3)


def test_mu_i_fixes_the_initial_state_like_phi0(backend):
    """gel.mu_i = mu_loc(0.999) builds the same initial state as gel.phi0 = 0.999 (F8, F10)."""
    from gelkernels.scenario import with_overrides

    from .scenario_util import SMALL

    a = build_model(SMALL, backend=backend)
    b = build_model(with_overrides(SMALL, {"gel.mu_i": a.material.mu_free(0.999)}), backend=backend)
    assert abs(b.phi0 / 0.999 - 1) < 1e-12
    (za, pa), (zb, pb) = a.initial_state(), b.initial_state()
    assert np.abs(za - zb).max() <= 1e-9 * np.abs(za).max() and np.abs(pa - pb).max() < 1e-12


def test_shell_scenario_by_arc_length_continuation(backend, tmp_path):
    """[continuation] runs arc-length steps (solvers/continuation.py) instead of the load steps;
    every stored state is the equilibrium at its load factor (solve_static there, 1e-6)."""
    from gelkernels.scenario import with_overrides
    from solvers.static import solve_static

    scn = with_overrides(EXAMPLES / "scordelis_lo.toml",
                         {"continuation": {"arc_length": 0.005, "lf_max": 1e-2},
                          "output.figures": [], "output.directory": str(tmp_path)})
    out = run(scn, backend=backend, results=str(tmp_path / "c.h5"), quiet=True, figures=False)
    assert out.completed and out.n_steps >= 3
    r = Results(out.results)
    lfs = np.asarray(r.f["outputs/load_factor"])
    assert lfs[-1] >= 1e-2 and np.all(np.diff(lfs) > 0)
    m = build_model(scn, backend=backend)
    for k in (0, len(lfs) - 1):
        x = solve_static(m, list(np.linspace(lfs[k] / 4, lfs[k], 4))).x
        xk = np.asarray(r.f["outputs/x"][k]).reshape(x.shape)
        assert np.abs(xk - x).max() <= 1e-6 * np.abs(x - m.disc.X).max()
