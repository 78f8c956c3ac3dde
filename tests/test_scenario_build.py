"""Scenario files reproduce the example scripts (issue 5): the model a scenario builds equals the
script-built one (mesh, constraints, material, loads, initial state, residual and tangent), and
the time/load program is the script's; the Scordelis-Lo scenario runs to the reference."""
import sys

import numpy as np
import pytest

from gelkernels.model.gel import GelModel
from gelkernels.scenario import build_model, load_scenario, run, transient_arguments
from gelkernels.io.results import Results

from .scenario_util import EXAMPLES, ROOT

sys.path.insert(0, str(ROOT / "examples"))

import scordelis_lo  # noqa: E402
import seed_9_1_sheet  # noqa: E402
import seed_9_2_quarter  # noqa: E402
import seed_9_3_arch  # noqa: E402

SCRIPTS = {"seed_9_1": lambda b: seed_9_1_sheet.build(b, None), "seed_9_2": lambda b: seed_9_2_quarter.build(b, None),
           "seed_9_3": lambda b: seed_9_3_arch.build(b, None), "scordelis_lo": lambda b: scordelis_lo.build(b, None, 8, 3)}


def _same_model(a, b):
    assert type(a) is type(b)
    sa, sb = a.surface, b.surface
    assert (sa.p, sa.q) == (sb.p, sb.q)
    for k in ("U", "V", "P", "W"):
        assert np.array_equal(getattr(sa, k), getattr(sb, k)), k
    assert np.array_equal(a.disc.wq, b.disc.wq) and np.array_equal(a.disc.conn, b.disc.conn)
    assert a.material == b.material and a.section == b.section
    assert a.constraints.fixed == b.constraints.fixed and a.constraints.ties == b.constraints.ties
    assert np.array_equal(a.point_forces, b.point_forces)
    assert a.pressure == b.pressure and np.array_equal(a.body_force, b.body_force)
    assert len(a.edge_loads) == len(b.edge_loads)


def _residuals(m):
    """R and K at the initial state and at a fixed perturbed state."""
    rng = np.random.default_rng(1)
    out = []
    if isinstance(m, GelModel):
        z0, phi0 = m.initial_state()
        for scale in (0.0, 1e-3):
            z = z0.copy()
            z[:, :3] += scale * rng.standard_normal((len(z), 3))
            z[:, 3] *= 1.0 + 0.1 * scale * rng.standard_normal(len(z))
            m.begin_step(10.0, phi0)
            out.append(m.residual(z, 10.0))
    else:
        for scale in (0.0, 1e-3):
            out.append(m.residual(m.disc.X + scale * rng.standard_normal(m.disc.X.shape), 1.0))
    return out


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_scenario_builds_the_script_model(backend, name):
    scn = load_scenario(str(EXAMPLES / f"{name}.toml"))
    a, b = build_model(scn, backend=backend), SCRIPTS[name](backend)
    _same_model(a, b)
    if isinstance(a, GelModel):
        assert (a.phi0, a.mu0, a.t_d, a.mu_i) == (b.phi0, b.mu0, b.t_d, b.mu_i)
        za, pa = a.initial_state()
        zb, pb = b.initial_state()
        assert np.array_equal(za, zb) and np.array_equal(pa, pb)
        # the time program of examples/seed_common.run_seed
        kw = transient_arguments(scn)
        assert kw["t_end"] == 6 * 3600.0 and kw["output_times"] == [h * 3600.0 for h in (1, 2, 4, 5, 6)]
        assert (kw["dt0"], kw["dt_max"], kw["dt_min"], kw["grow"], kw["easy_iterations"]) == (5.0, 600.0, 1e-3, 1.5, 5)
        assert kw["linear_solver"] == "direct" and kw["newton"] is None
    for (Ra, Ka), (Rb, Kb) in zip(_residuals(a), _residuals(b)):
        # equal up to the summation order of multi-threaded atomics
        assert np.abs(Ra - Rb).max() <= 1e-12 * max(np.abs(Rb).max(), 1e-300)
        assert np.abs(Ka - Kb).max() <= 1e-12 * np.abs(Kb).max()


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
