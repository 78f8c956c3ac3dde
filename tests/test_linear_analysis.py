"""Linear analysis mode (solvers.static.solve_linear, scenario analysis = "linear"; issue 15
item 4): one solve of the tangent at the reference against the published Scordelis-Lo value,
the nonlinear solver's small-load limit, linearity in a prescribed displacement, and global
equilibrium of the linearised reactions (F6)."""
import numpy as np
import pytest

from gelkernels.model.materials import SaintVenantKirchhoff, Section
from gelkernels.model.shell import ShellModel
from gelkernels.nurbs.geometry import rectangle
from gelkernels.scenario import load_scenario
from gelkernels.scenario.build import build_model
from gelkernels.scenario.run import _run_static
from solvers.linear import make_linear_solver
from solvers.static import solve_linear, solve_static

from .test_shell_benchmarks import scordelis_lo

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]


def _midside_w(m, x):
    return m.displacement_at(x, np.array([0.0]), np.array([0.5]))[0, 2]


def test_scordelis_lo_linear_matches_reference_and_small_load_limit(backend):
    """0.3006 (Kiendl; docs/verification.md) within 1% on 8 x 8 cubic elements, and the
    nonlinear solution at load factor 1e-6 scaled back agrees to 1e-5."""
    m = scordelis_lo(backend)
    lin = solve_linear(m)
    w = _midside_w(m, lin.x)
    assert abs(-w - 0.3006) / 0.3006 < 0.01
    eps = 1e-6
    w_nl = _midside_w(m, solve_static(m, [eps]).x) / eps
    assert abs(w_nl - w) <= 1e-5 * abs(w)
    # global equilibrium: the reactions carry the whole gravity load (90 per unit area)
    area = float(np.sum(m.disc.wq * m.disc.ref[..., 6]))
    fz = lin.reactions[-1].reshape(-1, 3)[:, 2].sum()
    assert fz == pytest.approx(90.0 * area, rel=1e-10)


def test_linear_in_a_prescribed_displacement(backend):
    """A plate clamped at one side with the opposite side's row lifted: the linear solution
    doubles exactly when the prescribed lift doubles, and the reactions balance (sum zero,
    no external load)."""
    surf = rectangle(10.0, 4.0, p=2, q=2, nx=6, ny=2)
    m = ShellModel(surf, SaintVenantKirchhoff(1000.0, 0.3), Section(0.2, 3), backend=backend)
    m.clamp("u0")
    m.fix("u1", "z", value=0.1)
    a = solve_linear(m, 1.0)
    b = solve_linear(m, 2.0)
    X = m.initial_state()[0]
    ua, ub = a.x - X, b.x - X
    assert np.abs(ub - 2.0 * ua).max() <= 1e-12 * np.abs(ua).max()
    reac = a.reactions[-1].reshape(-1, 3)
    assert np.abs(reac.sum(axis=0)).max() <= 1e-9 * np.abs(reac).max()
    assert np.abs(ua[:, 2]).max() == pytest.approx(0.1, rel=1e-12)


def test_scenario_linear_analysis(backend):
    """scordelis_lo.toml with analysis = "linear" at load factor 1: the reference displacement
    within 1%; a linear analysis with a [continuation] table is refused naming the key."""
    text = (ROOT / "examples" / "scenarios" / "scordelis_lo.toml").read_text()
    text = text.replace("load_factors = [1.0e-4]", "load_factors = [1.0]")
    text = text.replace('kind = "shell_static"', 'kind = "shell_static"\nanalysis = "linear"')
    scn = load_scenario(text)
    m = build_model(scn, backend=backend)
    res = _run_static(scn, m, make_linear_solver("direct"), lambda r: None)
    assert res.completed and res.info["analysis"] == "linear"
    assert abs(-_midside_w(m, res.x) - 0.3006) / 0.3006 < 0.01
    bad = text + "\n[continuation]\narc_length = 1.0\nlf_max = 1.0\n"
    with pytest.raises(ValueError, match="analysis"):
        load_scenario(bad)
