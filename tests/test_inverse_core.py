"""Inverse-analysis core (FORMULATION F10) on cheap analytic problems: MMA against known optima,
input validation before any solve, batches and failure reports, resumable runs, the
identifiability report against Monte Carlo, and the L-curve against a poor beta."""

import numpy as np
import pytest

from gelkernels.inverse import (
    MMA,
    DesignVariable,
    ForwardProblem,
    InverseError,
    Measurements,
    MMAState,
    invert,
    lcurve,
    mma_minimize,
    run_batch,
)
from gelkernels.inverse.lcurve import choose_knee, curvature
from tests.inverse_helpers import AnalyticProblem, analytic_measurements


# --- MMA ------------------------------------------------------------------------------
def test_mma_cantilever_optimum():
    """Svanberg's (1987, section 5) cantilever: min 0.0624 sum x s.t. sum c_j/x_j^3 <= 1,
    1 <= x <= 10; optimum f = 1.33996 at x = (6.016, 5.309, 4.494, 3.502, 2.153)."""
    c = np.array([61.0, 37.0, 19.0, 7.0, 1.0])
    x, f, it = mma_minimize(lambda x: (0.0624 * x.sum(), np.full(5, 0.0624)), np.full(5, 5.0),
                            np.ones(5), np.full(5, 10.0),
                            lambda x: (np.array([np.sum(c / x ** 3) - 1.0]), (-3 * c / x ** 4)[None]),
                            max_iter=100, xtol=1e-10)
    assert np.allclose(x, [6.016, 5.309, 4.494, 3.502, 2.153], atol=2e-3)
    assert abs(f - 1.33996) < 1e-4 and it < 40


def test_mma_bounded_quadratic():
    """min (x0 - 0.3)^2 + 10 (x1 - 1.2)^2 + x0 x1 on [0, 2]^2: x0 hits its bound, x* = (0, 1.2)."""
    def f(x):
        return ((x[0] - .3) ** 2 + 10 * (x[1] - 1.2) ** 2 + x[0] * x[1],
                np.array([2 * (x[0] - .3) + x[1], 20 * (x[1] - 1.2) + x[0]]))
    x, fv, _ = mma_minimize(f, [1.0, 1.0], [0, 0], [2, 2], max_iter=200)
    assert np.allclose(x, [0.0, 1.2], atol=1e-7) and abs(fv - 0.09) < 1e-10


def test_mma_state_roundtrip_and_bad_bounds():
    """The state written to a results file continues the iteration exactly; inverted bounds fail."""
    m = MMA([0.0, 0.0], [2.0, 2.0])
    g = lambda x: 2 * (x - np.array([0.3, 1.7]))
    x, st = np.array([1.0, 1.0]), None
    for _ in range(3):
        x, st = m.step(x, 0.0, g(x), st)
    a, _ = m.step(x, 0.0, g(x), st)
    b, _ = m.step(x, 0.0, g(x), MMAState.from_dict(st.as_dict()))
    assert np.array_equal(a, b)
    with pytest.raises(ValueError, match="xmin < xmax"):
        MMA([1.0], [0.0])


# --- input validation -------------------------------------------------------------------
class _NoSolve(AnalyticProblem):
    def evaluate(self, values):
        raise AssertionError("a solve ran before the input was checked")


@pytest.mark.parametrize("kw, msg", [
    (dict(path="a", start=1.0, lower=2.0, upper=0.5), "bounds inverted"),
    (dict(path="a", start=3.0, lower=0.0, upper=2.0), "outside the bounds"),
    (dict(path="a", start=1.0, lower=0.0, upper=2.0, scale=-1.0), "scale must be > 0"),
    (dict(path="zz", start=1.0, lower=0.0, upper=2.0), "unknown design-variable path 'zz'"),
])
def test_bad_design_input_fails_before_any_solve(kw, msg):
    meas = analytic_measurements(AnalyticProblem(), {"a": 1.0, "b": 1.0})
    with pytest.raises(ValueError, match=msg):
        invert(_NoSolve(), [DesignVariable(**kw)], meas)


def test_gel_paths_checked_against_admissible_range():
    """mu_i must stay negative (phi0 < 1): bounds reaching 0 are refused naming the range."""
    p = ForwardProblem("seed_9_1", options={"n1": 2, "n2": 2})
    meas = Measurements([3600.0], np.ones((1, 3, 3)))
    with pytest.raises(ValueError, match=r"model.mu_i: bounds .* admissible range \(-inf, 0.0\)"):
        invert(p, [DesignVariable("model.mu_i", -1e7, -2e7, 0.0)], meas)
    with pytest.raises(ValueError, match="unknown design-variable path 'load.pressure'"):
        invert(p, [DesignVariable("load.pressure", 1e-6, 0.0, 1e-5)], meas)


# --- batches and failures -----------------------------------------------------------------
def test_batch_reports_failed_members_with_their_values():
    p = AnalyticProblem(fail_above=1.5)
    res = run_batch(p, [{"a": 1.0}, {"a": 2.0}, {"a": 1.2}])
    assert res.observations[0] is not None and res.observations[2] is not None
    assert res.observations[1] is None and len(res.failures) == 1
    f = res.failures[0]
    assert f.index == 1 and f.values == {"a": 2.0} and f.kind == "solve" and "did not finish" in f.message


def test_dead_worker_is_reported_not_a_number():
    """A worker process that dies (os._exit) surfaces as a 'worker' failure of its member."""
    p = AnalyticProblem(die_at=7.0)
    res = run_batch(p, [{"a": 1.0}, {"a": 7.0}], executor="process", max_workers=2)
    fails = {f.index: f for f in res.failures}
    assert 1 in fails and fails[1].kind == "worker" and fails[1].values == {"a": 7.0}
    assert all(o is None for i, o in enumerate(res.observations) if i in fails)
    # the module's pool recovers for the next batch
    again = run_batch(p, [{"a": 1.0}, {"a": 2.0}], executor="process", max_workers=2)
    assert again.ok


def test_inverse_shrinks_a_failing_step_and_stops_clearly():
    """A trial point whose solve fails is pulled back toward the last good iterate; a start that
    cannot be solved stops with a message naming the values."""
    design = [DesignVariable("a", 1.0, 0.5, 3.0), DesignVariable("b", 1.0, 0.5, 3.0)]
    meas = analytic_measurements(AnalyticProblem(), {"a": 1.45, "b": 1.3}, noise=0.0)
    r = invert(AnalyticProblem(fail_above=1.5), design, meas, max_iter=60, tol=1e-12,
               mma={"asyinit": 0.5, "move": 1.0}, gn_curvature=False)
    assert r.failures, "the test must actually hit failing members"
    assert abs(r.values["a"] - 1.45) < 1e-3 and abs(r.values["b"] - 1.3) < 1e-3
    with pytest.raises(InverseError, match=r"forward solve failed at \{'a': 2.0.*\(the start\)"):
        invert(AnalyticProblem(fail_above=1.5), [DesignVariable("a", 2.0, 0.5, 3.0)], meas)


# --- identification, identifiability, resume ---------------------------------------------------
def test_prior_is_the_start_and_identification_converges():
    """The paper's rule (tol 1e-3, the default) stops once L changes little relative to L_0;
    a tighter tol reaches the least-squares optimum, within 3 sigma of the truth."""
    p = AnalyticProblem()
    meas = analytic_measurements(p, {"a": 1.0, "b": 2.0}, noise=0.5, seed=3)
    design = [DesignVariable("a", 1.1, 0.5, 2.0), DesignVariable("b", 1.8, 1.0, 3.0)]
    assert [v.prior for v in design] == [1.1, 1.8]
    paper = invert(p, design, meas, beta=0.0)
    Ls = [h["L"] for h in paper.history]
    assert paper.converged and abs(Ls[-1] - Ls[-2]) / Ls[0] <= 1e-3 < abs(Ls[-2] - Ls[-3]) / Ls[0]
    r = invert(p, design, meas, beta=0.0, tol=1e-8, max_iter=200)
    assert r.converged and r.stop_reason == "converged"
    for k, t in {"a": 1.0, "b": 2.0}.items():
        assert abs(r.values[k] - t) < 3 * r.identifiability[k]["sigma"] + 1e-12
        assert r.identifiability[k]["sigma"] > 0 and r.identifiability[k]["sensitivity"] > 0
        assert r.identifiability[k]["sigma_fisher"] <= r.identifiability[k]["sigma"] * (1 + 1e-9)


def test_sigma_matches_monte_carlo_spread():
    """The Gauss-Newton sigma of the report agrees with the spread of the estimates over noise
    draws (60 seeds; the sample std of 60 draws is within about 20 % of the true one)."""
    p = AnalyticProblem(eps=0.2)
    design = [DesignVariable("a", 1.1, 0.5, 2.0), DesignVariable("b", 1.8, 1.0, 3.0)]
    est, sig = [], None
    for seed in range(60):
        meas = analytic_measurements(p, {"a": 1.0, "b": 2.0}, noise=1.0, seed=seed)
        r = invert(p, design, meas, beta=0.0, tol=1e-9, max_iter=60)
        est.append([r.values["a"], r.values["b"]])
        sig = [r.identifiability[k]["sigma"] for k in ("a", "b")]
    spread = np.std(np.array(est), axis=0, ddof=1)
    assert np.all(np.abs(spread / np.array(sig) - 1.0) < 0.35), (spread, sig)


def test_resumed_run_equals_uninterrupted(tmp_path):
    p = AnalyticProblem(c=0.5)
    meas = analytic_measurements(p, {"a": 1.0, "b": 2.0}, noise=0.5, seed=5)
    design = [DesignVariable("a", 1.5, 0.5, 2.0), DesignVariable("b", 1.2, 1.0, 3.0)]
    kw = dict(beta=1e-4, tol=1e-8, gn_curvature=False)
    full = invert(p, design, meas, max_iter=40, results=str(tmp_path / "full.h5"), **kw)
    assert full.iterations > 6
    f = str(tmp_path / "cut.h5")
    cut = invert(p, design, meas, max_iter=4, results=f, **kw)
    assert cut.stop_reason == "iteration cap" and cut.iterations == 4
    resumed = invert(p, design, meas, max_iter=40, results=f, resume=True, **kw)
    assert resumed.iterations == full.iterations
    assert [h["values"] for h in resumed.history] == [h["values"] for h in full.history]
    assert resumed.n_forward == full.n_forward
    again = invert(p, design, meas, max_iter=40, results=f, resume=True, **kw)   # finished: no solves
    assert again.values == full.values and again.n_forward == full.n_forward
    with pytest.raises(InverseError, match="another inverse run"):
        invert(p, design, meas, max_iter=40, results=f, resume=True, beta=1.0, tol=1e-8)


# --- L-curve --------------------------------------------------------------------------------
def test_curvature_of_a_circle():
    t = np.linspace(-0.5, 0.5, 41)
    k = curvature(np.sin(t), 1 - np.cos(t))
    assert np.allclose(k[1:-1], 1.0, atol=2e-3)


def test_lcurve_picks_a_better_beta_than_a_poor_one(tmp_path):
    """b is weakly determined (eps = 0.05 in mu, and u carries b only through x^2); a start 40 %
    off with a heavy beta = 10 keeps b near the prior.  The L-curve's knee gives a smaller
    parameter error and misfit, and both knee criteria agree."""
    p = AnalyticProblem(eps=0.05)
    truth = {"a": 1.0, "b": 2.0}
    meas = analytic_measurements(p, truth, noise=1.0, seed=11)
    design = [DesignVariable("a", 1.1, 0.5, 2.0), DesignVariable("b", 1.2, 0.5, 3.0)]
    poor = invert(p, design, meas, beta=10.0)
    lc = lcurve(p, design, meas, np.logspace(-6, 2, 17), figure=str(tmp_path / "lc.png"))
    err = lambda r: max(abs(r.values[k] - truth[k]) / truth[k] for k in truth)
    assert lc.beta < 10.0 and err(lc.result) < 0.2 * err(poor)
    assert lc.result.misfit_norm < 0.5 * poor.misfit_norm
    assert lc.agree and (tmp_path / "lc.png").stat().st_size > 1000
    kn = choose_knee(lc.betas, lc.residuals)
    assert kn[0] == lc.chosen
