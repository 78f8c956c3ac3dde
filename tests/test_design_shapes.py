"""Shape design (gelkernels/design, issue 13): the dome from a flat disk — a coarse run that must
reduce the objective and resume exactly from its record (default), and the full problems of
examples/design_shape.py (slow): the dome within 1% of the cap with the metric-reference check,
the saddle within 1% of the sheet's size."""
import numpy as np
import pytest

from gelkernels.design.optimize import optimize
from gelkernels.design.problems import bilayer_curl, bilayer_curl_check, dome, dome_metric_check, saddle

COARSE = dict(n_u=8, n_v=4, n_coeffs=12)


def test_coarse_dome_improves_and_resumes(backend, tmp_path):
    """Six MMA iterations cut the mean-square distance to the sphere at least fivefold; three
    iterations, then a resumed run to six, give the uninterrupted run's design (1e-8)."""
    ref = optimize(dome(backend=backend, **COARSE).design, max_iter=6, rtol=0.0)
    h = ref.history
    assert h[-1]["iteration"] == 6 and h[-1]["shape_value"] <= 0.2 * h[0]["shape_value"]
    rec = tmp_path / "dome.h5"
    part = optimize(dome(backend=backend, **COARSE).design, max_iter=3, rtol=0.0, record=rec)
    assert part.history[-1]["iteration"] == 3
    done = optimize(dome(backend=backend, **COARSE).design, max_iter=6, rtol=0.0, record=rec, resume=True)
    assert [k["iteration"] for k in done.history] == list(range(7))
    assert np.abs(done.c - ref.c).max() <= 1e-8 * np.abs(ref.c).max()
    assert abs(done.value - ref.value) <= 1e-8 * ref.value


@pytest.mark.slow
def test_dome_within_one_percent(backend):
    """t/R = 0.02, 100 coefficients: the steady state lies within 1% of rho of the sphere (RMS,
    rigid motions factored out), and the designed free-swelling stretch is within 5% RMS of
    the conformal map's (metric reference, best-fitting scale)."""
    prob = dome(backend=backend)
    res = optimize(prob.design, max_iter=60)
    m = prob.design.model
    shape = prob.objective.evaluate(res.state.z[:m.disc.n_nodes, :3])
    assert shape.rms <= 0.01 * prob.rho
    check = dome_metric_check(prob, res.fields["shear_modulus"])
    assert check["stretch_rms"] <= 0.05


@pytest.mark.slow
def test_saddle_within_one_percent(backend):
    """A 20 mm square, t = 0.2 mm, G(x, y) with 10 x 10 coefficients: the steady state lies within
    1% of the sheet's swollen size of z = (x^2 - y^2)/(2 rho), rho = 25 mm (RMS, rigid motions
    factored out), and at least four times closer than the starting design."""
    prob = saddle(rho=25.0, backend=backend)
    res = optimize(prob.design, max_iter=60)
    m = prob.design.model
    x = res.state.z[:m.disc.n_nodes, :3]
    shape = prob.objective.evaluate(x)
    assert shape.rms <= 0.01 * np.ptp(x[:, 0])
    assert shape.value <= res.history[0]["shape_value"] / 16


def _curl(backend, nx):
    prob = bilayer_curl(nx=nx, backend=backend)
    res = optimize(prob.design, max_iter=60)
    m = prob.design.model
    shape = prob.objective.evaluate(res.state.z[:m.disc.n_nodes, :3])
    return prob, res, shape, bilayer_curl_check(prob, res.fields["layers.1.shear_modulus"])


def test_coarse_bilayer_curls_to_the_radius(laminate_backend):
    """Through-thickness design on 7 elements: the top layer's G per element curls the free
    bilayer strip onto an arc of radius 8 mm within 0.2% of its length (RMS, rigid motions
    factored out; the start, top G 5% higher, is 8% off); the designed contrast is the two-layer balance's
    within 6%, and Timoshenko's classical contrast (drained bending) is 15% lower."""
    prob, res, shape, check = _curl(laminate_backend, 7)
    assert res.history[0]["shape_value"] >= 100 * res.history[-1]["shape_value"]
    assert shape.rms <= 2e-3 * prob.length
    assert abs(check["delta_design"] / check["delta_balance"] - 1.0) <= 0.06
    assert check["delta_timoshenko"] <= 0.85 * check["delta_design"]


@pytest.mark.slow
def test_bilayer_curls_to_the_radius(laminate_backend):
    """21 elements (21 coefficients): within 0.2% of the strip's length of the arc, the designed
    contrast within 3% of the two-layer balance's (docs/verification.md, "Bilayer curl")."""
    prob, res, shape, check = _curl(laminate_backend, 21)
    assert shape.rms <= 2e-3 * prob.length
    assert abs(check["delta_design"] / check["delta_balance"] - 1.0) <= 0.03
