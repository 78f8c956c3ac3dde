"""Geometry and loads for benchmarks (issue 15 item 4): rigid motions of NURBS surfaces, panels at
any angular position, sphere zones, point forces at any surface point (reciprocity, resultants),
boundary selections."""
import math

import numpy as np
import pytest

from gelkernels.model.materials import SaintVenantKirchhoff, Section
from gelkernels.model.shell import ShellModel
from gelkernels.nurbs.geometry import cylindrical_panel, rectangle, sphere_zone
from gelkernels.nurbs.quadrature import gauss_legendre_01
from solvers.static import solve_static

UV = np.random.default_rng(7).uniform(0.0, 1.0, (2, 40))


def area(s, n=12):
    """Surface area by Gauss quadrature per element."""
    g, w = gauss_legendre_01(n)
    tot = 0.0
    for (u0, u1), (v0, v1) in s.element_bounds():
        uu, vv = np.meshgrid(u0 + (u1 - u0) * g, v0 + (v1 - v0) * g, indexing="ij")
        _, su, sv = s.evaluate(uu.ravel(), vv.ravel(), 1)
        tot += (u1 - u0) * (v1 - v0) * np.sum(np.outer(w, w).ravel() * np.linalg.norm(np.cross(su, sv), axis=1))
    return tot


def test_rigid_motions_are_exact():
    """Rotation about an axis through a centre, translation and reflection of a rational
    cylindrical panel: every surface point moves by the same rigid map (to 1e-13 of R), the
    normal turns with the rotation and flips with the reflection; reverse() keeps the surface
    and swaps u0/u1."""
    s = cylindrical_panel(25.0, 50.0, 40.0, p=3, q=3, n_u=4, n_v=3)
    X = s.evaluate(*UV)
    _, su, sv = s.evaluate(*UV, 1)
    n0 = np.cross(su, sv)
    axis, ang, c = np.array([1.0, 2.0, -0.5]), 33.0, np.array([1.0, -2.0, 3.0])
    k = axis / np.linalg.norm(axis)
    a = math.radians(ang)
    rot = lambda v: v * math.cos(a) + np.cross(k, v) * math.sin(a) + np.outer(v @ k, k) * (1 - math.cos(a))  # noqa: E731
    r = s.copy().rotate(axis, ang, c)
    assert np.abs(r.evaluate(*UV) - (rot(X - c) + c)).max() < 1e-13 * 25
    _, ru, rv = r.evaluate(*UV, 1)
    assert np.abs(np.cross(ru, rv) - rot(n0)).max() < 1e-10 * np.abs(n0).max()
    t = s.copy().translate((0.0, 25.0, -1.0))
    assert np.abs(t.evaluate(*UV) - (X + [0.0, 25.0, -1.0])).max() < 1e-13 * 25
    m = s.copy().mirror("x", (2.0, 0.0, 0.0))
    Xm = X.copy()
    Xm[:, 0] = 4.0 - Xm[:, 0]
    assert np.abs(m.evaluate(*UV) - Xm).max() < 1e-13 * 25
    _, mu, mv = m.evaluate(*UV, 1)
    nm = np.cross(mu, mv)
    assert np.all(np.einsum("ij,ij->i", nm, n0 * [-1, 1, 1]) < 0)     # orientation reversed
    back = m.copy().reverse("u")
    _, bu, bv = back.evaluate(1.0 - UV[0], UV[1], 1)
    assert np.abs(back.evaluate(1.0 - UV[0], UV[1]) - Xm).max() < 1e-13 * 25
    assert np.all(np.einsum("ij,ij->i", np.cross(bu, bv), n0 * [-1, 1, 1]) > 0)
    with pytest.raises(ValueError, match="axis"):
        s.copy().rotate("w", 10.0)
    with pytest.raises(ValueError, match="offset"):
        s.copy().translate((1.0, np.nan, 0.0))


def test_panel_at_any_angular_position():
    """centre_angle_deg shifts the panel around the axis: theta in [c - a, c + a] on the cylinder
    of radius R (to 1e-13 R), the octant panel (a = c = 45 deg) spans theta 0..90 deg."""
    s = cylindrical_panel(100.0, 200.0, 45.0, p=3, q=3, n_u=3, n_v=2, centre_angle_deg=45.0)
    X = s.evaluate(*UV)
    assert np.abs(np.hypot(X[:, 0], X[:, 2]) - 100.0).max() < 1e-11
    th = np.degrees(np.arctan2(X[:, 0], X[:, 2]))
    assert th.min() >= -1e-9 and th.max() <= 90 + 1e-9
    ends = s.evaluate(np.array([0.0, 1.0]), np.array([0.5, 0.5]))
    assert np.allclose(ends, [[0.0, 0.0, 100.0], [100.0, 0.0, 0.0]], atol=1e-11)


@pytest.mark.parametrize("lon,lat", [((0.0, 90.0), (0.0, 72.0)), ((30.0, 200.0), (-40.0, 50.0)),
                                     ((0.0, 360.0), (10.0, 90.0))])
def test_sphere_zone(lon, lat):
    """Points on the sphere inside the longitude/latitude ranges; area
    R^2 (lon1 - lon0)(sin lat1 - sin lat0) to 1e-9 (the 18 deg hole of the pinched hemisphere:
    lat 0..72)."""
    R = 10.0
    s = sphere_zone(R, lon, lat, p=3, q=3, n_u=4, n_v=3)
    X = s.evaluate(*UV)
    assert np.abs(np.linalg.norm(X, axis=1) - R).max() < 1e-12 * R
    la = np.degrees(np.arcsin(X[:, 2] / R))
    assert la.min() >= lat[0] - 1e-9 and la.max() <= lat[1] + 1e-9
    exact = R ** 2 * math.radians(lon[1] - lon[0]) * (math.sin(math.radians(lat[1])) - math.sin(math.radians(lat[0])))
    assert abs(area(s) / exact - 1) < 1e-9
    with pytest.raises(ValueError, match="lat_deg"):
        sphere_zone(R, lon, (50.0, 40.0))


def plate(backend):
    """Clamped-free square plate 10 x 10, t = 0.1, E = 1e4, nu = 0.3 (6 x 6 cubic), clamped on u0
    and v0: a linear bending problem for reciprocity."""
    m = ShellModel(rectangle(10.0, 10.0, p=3, q=3, nx=6, ny=6), SaintVenantKirchhoff(1e4, 0.3),
                   Section(0.1, 3), backend=backend)
    m.clamp("u0")
    m.clamp("v0")
    return m


def test_point_force_anywhere_is_reciprocal(backend):
    """Maxwell-Betti on the linear plate (load 1e-6, response scaled back): the deflection at b
    under a unit force at a equals the deflection at a under a unit force at b, for points
    inside elements (to 1e-6); the consistent nodal forces of a point force sum to it and
    give its moment about the origin; at a corner they are the corner control point's force."""
    a, b = (0.37, 0.81), (0.9, 0.43)
    w = []
    for src, dst in ((a, b), (b, a)):
        m = plate(backend)
        m.add_point_force_at(*src, (0.0, 0.0, 1.0))
        x = solve_static(m, [1e-6]).x
        w.append(m.displacement_at(x, np.array([dst[0]]), np.array([dst[1]]))[0, 2] / 1e-6)
    assert abs(w[0] - w[1]) <= 1e-6 * abs(w[0]) and abs(w[0]) > 0
    m = plate(backend)
    f = np.array([0.3, -1.2, 2.0])
    m.add_point_force_at(*a, f)
    F = m.point_forces.reshape(-1, 3)
    assert np.abs(F.sum(axis=0) - f).max() < 1e-13
    P = m.surface.evaluate(np.array([a[0]]), np.array([a[1]]))[0]
    assert np.abs(np.cross(m.disc.X, F).sum(axis=0) - np.cross(P, f)).max() < 1e-12
    c = plate(backend)
    c.add_point_force_at(1.0, 1.0, f)
    d = plate(backend)
    d.add_point_force(d.surface.n_ctrl - 1, f)
    assert np.abs(c.point_forces - d.point_forces).max() < 1e-14
    with pytest.raises(ValueError, match="parameter domain"):
        c.add_point_force_at(1.2, 0.5, f)


def test_boundary_nodes():
    """The four sides' control points, each once: 4 (n - 1) of an n x n net."""
    m = ShellModel(rectangle(1.0, 1.0, p=2, q=2, nx=3, ny=3), SaintVenantKirchhoff(1.0, 0.0), Section(0.1, 3))
    b = m.boundary_nodes()
    n = m.surface.nu
    assert b.size == 4 * (n - 1) and np.unique(b).size == b.size
    iu, iv = np.divmod(b, m.surface.nv)
    assert np.all((iu == 0) | (iu == n - 1) | (iv == 0) | (iv == m.surface.nv - 1))
