"""Gel point law and local phi solve (FORMULATION F3-F5) against analytic references."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gelkernels.backends import get_backend
from gelkernels.model.materials import Gel, Section
from gelkernels.model.point_eval import local_phi, point_derivatives
from gelkernels.units import J_PER_MOL

GEL = Gel(shear_modulus=0.1, chi=0.1, temperature=298.0, omega=1.0e5)
SEC = Section(1.0, n_thickness=5)


def _states(a, b, A, B, phi, mu):
    n = len(a)
    return np.column_stack([a, b, np.broadcast_to(A, (n, 3)), np.broadcast_to(B, (n, 3)),
                            np.broadcast_to(phi, n), np.broadcast_to(mu, n)])


def test_thickness_integrated_derivatives_match_fd(backend):
    """Gradient and Hessian in (a, b, phi) of the thickness integral on random bent swollen
    states against central differences of the gradient (relative 1e-6)."""
    bk = get_backend(backend)
    rng = np.random.default_rng(7)
    A = np.array([1.0, 1.2, 0.1])
    B = np.array([0.05, -0.03, 0.02])
    n = 6
    a = A * (1.5 + 0.3 * rng.random((n, 1))) + 0.05 * rng.standard_normal((n, 3))
    b = 0.1 * rng.standard_normal((n, 3))
    phi = 0.1 + 0.5 * rng.random(n)
    q = np.column_stack([a, b, phi])
    P = point_derivatives(bk, GEL, SEC, _states(a, b, A, B, phi, 0.0))
    h = 1e-6
    for k in range(7):
        qp, qm = q.copy(), q.copy()
        qp[:, k] += h * np.maximum(1.0, np.abs(q[:, k]))
        qm[:, k] -= h * np.maximum(1.0, np.abs(q[:, k]))
        dq = qp[:, k] - qm[:, k]
        Pp = point_derivatives(bk, GEL, SEC, _states(qp[:, :3], qp[:, 3:6], A, B, qp[:, 6], 0.0))
        Pm = point_derivatives(bk, GEL, SEC, _states(qm[:, :3], qm[:, 3:6], A, B, qm[:, 6], 0.0))
        fd = (Pp[:, 0, :] - Pm[:, 0, :]) / dq[:, None]
        scale = np.abs(P[:, 1:, :]).max(axis=(1, 2))[:, None]
        assert np.all(np.abs(P[:, 1 + k, :] - fd) <= 1e-6 * scale), f"column {k}"
    assert np.allclose(P[:, 1:, :], np.transpose(P[:, 1:, :], (0, 2, 1)), rtol=0, atol=1e-10 * scale.max())


def _flat(stretch, mu, phi_guess=0.5):
    a = np.array([[stretch ** 2, stretch ** 2, 0.0]])
    return _states(a, np.zeros((1, 3)), np.array([1.0, 1.0, 0.0]), np.zeros(3), phi_guess, mu)


def test_layer_with_inplane_stretch_one(backend):
    """Only the thickness swells, mu = 0: R theta [ln(1-phi) + phi + chi phi^2] + Omega G (1/phi - phi) = 0,
    phi = 0.20073 (REFERENCES.md)."""
    bk = get_backend(backend)
    f = lambda p: GEL.RT * (math.log(1 - p) + p + GEL.chi * p * p) + GEL.omega * 0.1 * (1 / p - p)  # noqa: E731
    exact = brentq(f, 1e-6, 1 - 1e-12, xtol=1e-15)
    assert abs(exact - 0.20073) < 5e-6
    for guess in (0.9, 0.05, 0.5):
        phi, its, ok = local_phi(bk, GEL, SEC, _flat(1.0, 0.0, guess))
        assert ok[0] and abs(phi[0] - exact) <= 1e-12 and its[0] < 60


def test_free_swelling_is_stress_free(backend):
    """Free isotropic swelling, mu = 0: phi = 0.05606, lambda = 2.6129; at that in-plane stretch
    the local solve returns phi = lambda^-3 and the membrane resultant vanishes."""
    bk = get_backend(backend)
    phi_eq = brentq(GEL.mu_free, 1e-6, 1 - 1e-9, xtol=1e-15)
    lam = phi_eq ** (-1.0 / 3.0)
    assert abs(phi_eq - 0.05606) / 0.05606 < 2e-3 and abs(lam - 2.6129) / 2.6129 < 2e-3
    phi, _, ok = local_phi(bk, GEL, SEC, _flat(lam, 0.0))
    assert ok[0] and abs(phi[0] - phi_eq) <= 1e-10 * phi_eq
    P = point_derivatives(bk, GEL, SEC, _flat(lam, 0.0, phi[0])[:, :14])
    stiffness = np.abs(P[0, 1:4, :3]).max() * lam ** 2
    assert np.abs(P[0, 0, :3]).max() <= 1e-9 * stiffness


def test_dry_initial_state_chemical_potential(backend):
    """phi0 = 0.999 gives mu_i = -14392.9 J/mol (F9.2), and the local solve inverts it."""
    bk = get_backend(backend)
    mu_i = GEL.mu_free(0.999)
    assert abs(mu_i / J_PER_MOL - (-14392.9)) < 0.1
    phi, _, ok = local_phi(bk, GEL, SEC, _flat(0.999 ** (-1 / 3), mu_i, 0.5))
    assert ok[0] and abs(phi[0] - 0.999) <= 1e-12


@pytest.mark.parametrize("bad", [{"chi": 0.7}, {"shear_modulus": -1.0}, {"omega": 0.0}, {"temperature": math.nan}])
def test_gel_parameters_validated(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        Gel(**{"shear_modulus": 0.1, **bad})


def test_no_admissible_phi_is_reported(backend):
    """Curvature so strong that g(s) is indefinite at a thickness point for every phi: the local
    solve reports failure (F5) instead of returning a number."""
    bk = get_backend(backend)
    state = _states(np.array([[1.0, 1.0, 0.0]]), np.array([[10.0, 10.0, 0.0]]),
                    np.array([1.0, 1.0, 0.0]), np.zeros(3), 0.5, 0.0)
    phi, _, ok = local_phi(bk, GEL, SEC, state)
    assert not ok[0]


def test_assembler_names_the_failing_point(backend):
    from gelkernels.model.assembly import GelAssembler
    from gelkernels.model.state import LocalSolveError
    from gelkernels.model.discretization import discretize
    from gelkernels.nurbs.geometry import rectangle
    from gelkernels.model.sparsity import build_block_pattern

    d = discretize(rectangle(1.0, 1.0))
    asm = GelAssembler(d, GEL, Section(1.0, 5, lambda0=0.999 ** (-1 / 3), phi=0.999), get_backend(backend),
                       build_block_pattern(d.conn, d.n_nodes, block=4))
    x = d.X.copy()
    x[4, 2] = 5.0                     # a spike: curvature radius far below the thickness
    with pytest.raises(LocalSolveError, match="element 0, quadrature point"):
        asm.assemble(x, np.zeros(d.n_nodes), 1.0, False)


def test_local_solve_warm_started_at_its_root_stops_at_once(backend):
    """Warm-started at its own solution, the local solve stops within a few Newton iterations
    (most after one: the step it computes there is at round-off; a strongly swollen point whose
    residual's round-off (~1e-13) makes the step 5e-15..1e-14 of phi, above PHI_RTOL, takes a
    few steps of that size until one is below it), from the dry state to strongly swollen
    stretches and bent sheets, and returns that solution to round-off.  Before the fix a step
    that rounded onto the bracket end phi had just become was rejected, and the point was
    bisected from [phi, 1]: up to 43 iterations on these states, 3.6 on average."""
    bk = get_backend(backend)
    rng = np.random.default_rng(1)
    n = 400
    lam = 0.999 ** (-1 / 3) * (1 + 1.5 * rng.random(n))
    a = np.column_stack([lam ** 2, lam ** 2 * (1 + 0.1 * rng.random(n)), 0.05 * rng.standard_normal(n)])
    b = 0.02 * rng.standard_normal((n, 3))
    A = np.array([1.0, 1.0, 0.0]) * 0.999 ** (-2 / 3)
    st = _states(a, b, A, np.zeros(3), 0.5, rng.uniform(-3e4, 0.0, n))
    phi, _, ok = local_phi(bk, GEL, SEC, st)
    assert ok.all()
    st[:, 12] = phi
    phi2, its, ok2 = local_phi(bk, GEL, SEC, st)
    assert ok2.all() and its.max() <= 8 and its.mean() <= 2.0, np.bincount(its)
    assert np.abs(phi2 - phi).max() <= 1e-14
