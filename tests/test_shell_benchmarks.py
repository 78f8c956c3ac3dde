"""Classical Kirchhoff-Love benchmarks against published and analytic values
(docs/references.md; table in docs/verification.md)."""
import numpy as np

from gelkernels.model.materials import NeoHookean, SaintVenantKirchhoff, Section
from gelkernels.model.shell import ShellModel
from gelkernels.nurbs.geometry import cylindrical_panel, rectangle
from solvers.linear import AMGKrylovSolver
from solvers.static import solve_static

SZE_SHEAR = np.array([(0.103, 1.309), (0.381, 2.493), (0.763, 3.488), (1.184, 4.292), (1.604, 4.933),
                      (2.002, 5.444), (2.370, 5.855), (2.705, 6.190), (3.010, 6.467), (3.286, 6.698)])


def scordelis_lo(backend, p=3, n=8):
    """R = 25, L = 50, 2 theta = 80 deg, t = 0.25, E = 4.32e8, nu = 0, gravity 90 per unit area,
    rigid diaphragms (u_x = u_z = 0) at the curved ends, one point held in y."""
    m = ShellModel(cylindrical_panel(25.0, 50.0, 40.0, p=p, q=p, n_u=n, n_v=n),
                   SaintVenantKirchhoff(4.32e8, 0.0), Section(0.25, 3), backend=backend)
    m.rigid_diaphragm("v0", "y")
    m.rigid_diaphragm("v1", "y")
    m.fix_nodes([0], "y")
    m.add_body_force((0.0, 0.0, -90.0))
    return m


def test_scordelis_lo_roof(backend):
    """Linear regime (load scaled by 1e-4, displacement scaled back): midside of the free edge
    within 1% of 0.3006 on 8x8 cubic elements (the table in docs/verification.md)."""
    m = scordelis_lo(backend)
    eps = 1e-4
    res = solve_static(m, [eps])
    w = m.displacement_at(res.x, np.array([0.0]), np.array([0.5]))[0, 2] / eps
    assert abs(-w - 0.3006) / 0.3006 < 0.01


def test_direct_and_amg_agree(backend):
    m = scordelis_lo(backend, n=8)
    a = solve_static(m, [1e-2], linear_solver="direct").x
    amg = AMGKrylovSolver()
    b = solve_static(m, [1e-2], linear_solver=amg).x
    assert np.abs(a - b).max() <= 1e-8 * np.abs(a - m.disc.X).max()
    assert amg.stats["solves"] >= 2


def test_cantilever_end_shear(backend):
    """Sze et al. (2004) 3.1: tip (-U, W) within 1.5% at every tenth of P_max = 4 (16x1 cubic)."""
    m = ShellModel(rectangle(10.0, 1.0, p=3, q=3, nx=16, ny=1), SaintVenantKirchhoff(1.2e6, 0.0),
                   Section(0.1, 3), backend=backend)
    m.clamp("u0")
    m.add_edge_force("u1", (0.0, 0.0, 4.0))
    lfs = np.round(np.linspace(0.1, 1.0, 10), 12)
    res = solve_static(m, lfs)
    got = {round(lf, 12): x for lf, x in zip(res.load_factors, res.states)}
    for k, lf in enumerate(lfs):
        d = m.displacement_at(got[lf], np.array([1.0]), np.array([0.5]))[0]
        assert abs(-d[0] - SZE_SHEAR[k, 0]) / SZE_SHEAR[k, 0] < 0.015
        assert abs(d[2] - SZE_SHEAR[k, 1]) / SZE_SHEAR[k, 1] < 0.015


def test_cantilever_end_moment_rolls_into_circle(backend):
    """Sze 3.2: tip position within 0.5% of L of the exact arc at every tenth of M_max = 2 pi EI/L;
    at M_max the strip closes into a full circle (16x1 cubic)."""
    L, E, h = 12.0, 1.2e6, 0.1
    Mmax = 2 * np.pi * E * h ** 3 / 12 / L
    m = ShellModel(rectangle(L, 1.0, p=3, q=3, nx=16, ny=1), SaintVenantKirchhoff(E, 0.0),
                   Section(h, 3), backend=backend)
    m.clamp("u0")
    m.add_edge_moment("u1", (0.0, -1.0, 0.0), Mmax)
    res = solve_static(m, np.linspace(0.1, 1.0, 10))
    for lf, x in zip(res.load_factors, res.states):
        th = 2 * np.pi * lf
        U, W = L * (1 - np.sin(th) / th), L * (1 - np.cos(th)) / th
        d = m.displacement_at(x, np.array([1.0]), np.array([0.5]))[0]
        assert np.hypot(-d[0] - U, d[2] - W) < 0.005 * L
    tip = m.deformed_surface(res.x).evaluate(np.array([1.0]), np.array([0.5]))[0]
    assert np.linalg.norm(tip - np.array([0.0, 0.5, 0.0])) < 0.005 * L


def test_newton_converges_quadratically(backend):
    """The last Newton iterations of a large-deformation step square the residual."""
    m = ShellModel(rectangle(2.0, 1.0, nx=3, ny=2), NeoHookean(1.0), Section(0.1, 3), backend=backend)
    m.fix("u0", "x")
    m.fix_nodes(np.arange(m.disc.n_nodes), "z")
    m.fix_nodes([0], "y")
    m.fix("u1", "x", value=1.0)
    log = solve_static(m, [1.0]).logs[-1]
    r = np.array(log.residuals) / log.residuals[0]
    # pairs of iterations in the asymptotic range, above the round-off floor; a chord step (the
    # last factorisation reused, solvers/newton.py) converges linearly and must contract 10x
    pairs = [(k, r[k], r[k + 1]) for k in range(len(r) - 1) if r[k] < 1e-2 and r[k + 1] > 1e-14]
    assert any(k not in log.chord_updates for k, _, _ in pairs), f"no asymptotic Newton iterations in {r}"
    for k, a, b in pairs:
        if k in log.chord_updates:
            assert b <= 0.1 * a, f"chord step: {a:.2e} -> {b:.2e}"
        else:
            assert b <= 10.0 * a * a, f"not quadratic: {a:.2e} -> {b:.2e}"


def test_balloon_inflation(backend):
    """Incompressible neo-Hookean sphere (octant with symmetry), follower pressure control up to
    lambda = 1.3: p = 2 (t/R) mu (1/lam - lam^-7) within 0.5% (p is the true pressure on the
    current surface)."""
    from .test_continuation import R0, balloon, p_exact

    m = balloon(backend)
    lams = np.array([1.1, 1.2, 1.3])
    res = solve_static(m, p_exact(lams))
    for p, x in zip(res.load_factors, res.states):
        pts = m.deformed_surface(x).evaluate(np.array([0.3, 0.7, 0.5]), np.array([0.4, 0.2, 0.6]))
        lam = np.linalg.norm(pts, axis=1) / R0
        assert np.all(np.abs(p_exact(lam) / p - 1) < 0.005)
    assert abs(lam.mean() - 1.3) < 0.005


def test_reactions_balance_applied_loads(backend):
    """Global equilibrium of a clamped plate under point forces, an edge traction and gravity:
    the support reactions balance the applied dead loads (1e-8)."""
    m = ShellModel(rectangle(4.0, 1.0, p=2, q=2, nx=6, ny=2), SaintVenantKirchhoff(1.0e4, 0.3),
                   Section(0.1, 3), backend=backend)
    m.clamp("u0")
    tip = m.side_nodes("u1")
    m.add_point_force(tip[0], (0.0, 0.5, 1.0))
    m.add_point_force(tip[-1], (0.2, 0.0, -0.4))
    m.add_edge_force("v1", (0.0, 0.0, 0.3))
    m.add_body_force((0.0, 0.0, -0.2))
    res = solve_static(m, [0.5, 1.0])
    applied = np.array([0.2, 0.5, 0.6]) + np.array([0.0, 0.0, 0.3 * 4.0]) + np.array([0.0, 0.0, -0.2 * 4.0])
    reaction = res.reactions[-1].reshape(-1, 3).sum(axis=0)
    assert np.abs(reaction + applied).max() <= 1e-8 * np.abs(applied).max()  # supports push back
