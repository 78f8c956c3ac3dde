"""Seed examples as scripts: 9.3 buckles out of plane and runs to 6 h without a failed step; the
steady state of 9.2 (free apart from symmetry) is the analytic free-swelling equilibrium."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

import seed_9_2_quarter  # noqa: E402
import seed_9_3_arch  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from gelkernels.nurbs.element_data import element_basis  # noqa: E402
from seed_common import quadrature_grid, seed_gel, steady_state  # noqa: E402

from solvers.transient import solve_transient  # noqa: E402


def test_seed_9_3_buckles_without_failed_steps(backend):
    m = seed_9_3_arch.build(backend, None)
    res = solve_transient(m, 6 * 3600.0, output_times=[3600.0 * h for h in (1, 2, 4, 5, 6)],
                          dt0=5.0, dt_max=600.0)
    assert res.completed and res.failed_steps == 0
    rise = np.array(seed_9_3_arch.midspan_rise(m, res)["midspan_rise_mm"])
    assert rise.max() > 10 * seed_9_3_arch.RISE


def test_seed_9_2_steady_state_is_free_swelling(backend):
    """F9.6: phi = 0.05606 (the Flory-Rehner root at mu = 0) everywhere, to 1e-9."""
    ss = steady_state(seed_9_2_quarter.build, *backend.split(":"))
    root = brentq(seed_gel().mu_free, 1e-6, 1 - 1e-9, xtol=1e-15)
    assert abs(root - 0.05606) < 5e-6
    for key in ("phi_min", "phi_max"):
        assert abs(ss[key] / root - 1) < 1e-9


def test_quadrature_grid_is_the_deformed_surface(backend):
    """The figure's grid of quadrature points lies on the NURBS surface of the state."""
    m = seed_9_3_arch.build(backend, None)
    z, phi = m.initial_state()
    z[:, 2] += 0.1 * np.sin(z[:, 0])
    grid, field = quadrature_grid(m, z, phi)
    assert grid.shape[:2] == field.shape == (20 * 3, 10 * 3)
    uv = element_basis(m.surface).uv.reshape(-1, 2)
    u, v = np.unique(np.round(uv[:, 0], 12)), np.unique(np.round(uv[:, 1], 12))
    ref = m.deformed_surface(z[:, :3]).evaluate(u[:, None], v[None, :]).reshape(grid.shape)
    assert np.abs(grid - ref).max() < 1e-12


def test_linear_option_reaches_the_solver(tmp_path):
    """`--linear` replaces the scenario's linear solver: cudss without CuPy ends the example with
    its one-line reason (no traceback) before any output is written."""
    import importlib.util

    import pytest

    import seed_9_1_sheet
    if importlib.util.find_spec("cupy") is not None:
        pytest.skip("CuPy is importable here: the run would not be refused")
    with pytest.raises(SystemExit, match="linear solver 'cudss' is unavailable"):
        seed_9_1_sheet.main(["--backend", "warp", "--linear", "cudss", "--out", str(tmp_path / "o")])
    assert not (tmp_path / "o").exists()
    with pytest.raises(SystemExit):
        seed_9_1_sheet.example_parser("x\n").parse_args(["--linear", "umfpack"])
