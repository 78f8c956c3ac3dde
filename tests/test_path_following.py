"""Path following (solvers/continuation.py; docs/continuation.md): the tangent's inertia from the
direct solver, critical points classified against analytic ones (the balloon's limit point,
Euler's bifurcation load of a cantilever strip), the fallback controls against load stepping,
and the work-sign predictor."""
import numpy as np
import pytest
import scipy.sparse as sp

from gelkernels.model.materials import SaintVenantKirchhoff, Section
from gelkernels.model.shell import ShellModel
from gelkernels.nurbs.geometry import rectangle
from solvers.continuation import ContinuationOptions, solve_arclength
from solvers.linear import DirectSolver
from solvers.static import solve_static
from tests.test_continuation import balloon, p_exact, stretch


@pytest.mark.parametrize("inertia", [True, False])
def test_direct_solver_reports_determinant_sign_and_inertia(inertia):
    """Random sparse symmetric matrices with 0, 3 and 8 negative eigenvalues: sign(det) as
    numpy's slogdet, and (with inertia=True: diagonal pivots only) the negative-pivot count equal
    to the number of negative eigenvalues (Sylvester)."""
    rng = np.random.default_rng(3)
    for n_neg in (0, 3, 8):
        n = 80
        B = sp.random(n, n, density=0.05, random_state=n_neg)
        d = rng.uniform(2.0, 5.0, n) * np.where(np.arange(n) < n_neg, -1.0, 1.0)
        A = (B + B.T + sp.diags(d)).tocsr()
        s = DirectSolver(threads=1, inertia=inertia)
        x = s.solve(A, np.ones(n))
        assert np.abs(A @ x - 1.0).max() < 1e-10
        dense = A.toarray()
        assert s.last_pivots.det_sign == np.linalg.slogdet(dense)[0]
        neg = int(np.sum(np.linalg.eigvalsh(dense) < 0))
        if inertia:
            assert s.last_pivots.negative_pivots == neg
        elif s.last_pivots.negative_pivots is not None:
            assert s.last_pivots.negative_pivots == neg


@pytest.mark.parametrize("predictor", ["increment", "work"])
def test_balloon_limit_point_is_found_and_classified(backend, predictor):
    """The balloon's pressure maximum (lambda_c = 7^(1/6)): exactly one critical point, a limit
    point, between the two converged points that bracket lambda_c; no negative pivot before it,
    one after; both predictor rules carry the path past it onto the falling branch."""
    m = balloon(backend)
    res = solve_arclength(m, ContinuationOptions(arc_length=1.0, dl_max=1.5, predictor=predictor),
                          stop=lambda mod, x, lf: stretch(mod, x).mean() >= 1.7)
    assert res.completed and res.failed_steps == 0, res.message
    assert res.initial_pivots == (1, 0)
    lam = np.array([stretch(m, x).mean() for x in res.states])
    lam_c = 7 ** (1 / 6)
    assert [e[1] for e in res.events] == ["limit point"]
    k = res.events[0][0]
    assert lam[k - 1] < lam_c < lam[k] if k > 0 else lam[k] > lam_c
    neg = np.array(res.negative_pivots)
    assert np.all(neg[:k] == 0) and np.all(neg[k:] == 1)
    for p, x in zip(res.load_factors, res.states):
        assert np.all(np.abs(p_exact(stretch(m, x)) / p - 1) < 0.005)
    assert res.load_factors[-1] < 0.9 * max(res.load_factors)


def strip_column(backend, n=16):
    """Cantilever strip L = 10, b = 1, h = 0.1, E = 1.2e6, nu = 0 (16 x 1 cubic), clamped at
    u0, compressed by an end force 4 (along -x) at load factor 1."""
    m = ShellModel(rectangle(10.0, 1.0, p=3, q=3, nx=n, ny=1), SaintVenantKirchhoff(1.2e6, 0.0),
                   Section(0.1, 3), backend=backend)
    m.clamp("u0")
    m.add_edge_force("u1", (-4.0, 0.0, 0.0))
    return m


def test_euler_bifurcation_of_a_compressed_strip(backend):
    """A perfect clamped-free strip in compression: the fundamental path stays straight and the
    first negative pivot appears at Euler's load P_cr = pi^2 E I / (4 L^2) = 2.4674 (lf = 0.6169)
    without the load turning back: one 'bifurcation' whose bracketing load factors contain P_cr,
    and the path stays flat beyond it (no branch switching)."""
    m = strip_column(backend)
    lf_cr = np.pi ** 2 * 1.2e6 * (0.1 ** 3 / 12) / (4 * 10.0 ** 2) / 4.0
    dl = 0.05 * 4.0 * 10.0 / (1.2e6 * 0.1)           # about 0.05 in load factor per step
    res = solve_arclength(m, ContinuationOptions(arc_length=dl, dl_max=dl), lf_max=0.8)
    assert res.completed and res.failed_steps == 0, res.message
    assert res.load_factors[-1] == 0.8
    assert [e[1] for e in res.events] == ["bifurcation"]
    k = res.events[0][0]
    assert res.load_factors[k - 1] < lf_cr <= res.load_factors[k]
    assert res.load_factors[k] - res.load_factors[k - 1] < 0.1
    assert np.all(np.diff(res.load_factors) > 0)
    assert np.abs((res.x - m.disc.X)[:, 2]).max() < 1e-9
    assert res.negative_pivots[k - 1] == 0 and res.negative_pivots[k] == 1


def test_displacement_fallback_reproduces_load_stepping(backend):
    """Sze's cantilever under end shear with a turn limit of 0.25 deg: the curving path makes every
    arc-length step fail (Delta l fixed: dl_min = dl_max), and the displacement-controlled
    fallback carries the run to lf_max = 0.3; each fallback point equals the load-stepping
    solution at its load factor (to 1e-7 of the tip deflection)."""
    m = ShellModel(rectangle(10.0, 1.0, p=3, q=3, nx=8, ny=1), SaintVenantKirchhoff(1.2e6, 0.0),
                   Section(0.1, 3), backend=backend)
    m.clamp("u0")
    m.add_edge_force("u1", (0.0, 0.0, 4.0))
    opt = ContinuationOptions(arc_length=0.4, dl_min=0.4, dl_max=0.4, max_turn_deg=0.25, fallbacks=("displacement",))
    res = solve_arclength(m, opt, lf_max=0.3)
    assert res.completed, res.message
    fb = [k for k, c in enumerate(res.controls) if c == "displacement"]
    assert len(fb) >= 2 and res.load_factors[-1] == 0.3
    ref = solve_static(m, [res.load_factors[k] for k in fb])
    tip = np.abs(res.x - m.disc.X).max()
    for k, x in zip(fb, ref.states):
        assert np.abs(res.states[k] - x).max() <= 1e-7 * tip


def test_path_following_rejects_bad_options():
    with pytest.raises(ValueError, match="predictor"):
        ContinuationOptions(arc_length=1.0, predictor="guess")
    with pytest.raises(ValueError, match="fallbacks"):
        ContinuationOptions(arc_length=1.0, fallbacks=("arc",))
    with pytest.raises(ValueError, match="max_turn_deg"):
        ContinuationOptions(arc_length=1.0, max_turn_deg=0.0)
    with pytest.raises(ValueError, match="grow_max"):
        ContinuationOptions(arc_length=1.0, grow_max=1.0)
    with pytest.raises(ValueError, match="control_dof"):
        ContinuationOptions(arc_length=1.0, control_dof=-1)


def test_a_run_ending_at_max_steps_is_not_completed(backend):
    """`completed` means "reached lf_max": the balloon stopped after 3 steps on its way to a
    pressure it never reaches says so, with where it stopped; the same run given an lf_max it
    passes within those steps is completed and lands on it exactly."""
    m = balloon(backend)
    res = solve_arclength(m, ContinuationOptions(arc_length=1.0, dl_max=1.5, max_steps=3), lf_max=1e6)
    assert not res.completed and len(res.load_factors) == 3
    assert res.message == f"stopped at max_steps = 3 at lf = {res.load_factors[-1]:.6g} before lf_max = 1e+06"
    lf = 0.5 * (res.load_factors[1] + res.load_factors[2])
    done = solve_arclength(m, ContinuationOptions(arc_length=1.0, dl_max=1.5, max_steps=3), lf_max=lf)
    assert done.completed and done.load_factors[-1] == lf and done.message == "", done.message
