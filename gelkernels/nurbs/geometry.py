"""Geometry builders: exact NURBS patches for the benchmark shells (FORMULATION F2 mid-surfaces).

Every builder makes the coarsest exact representation (bilinear for flat/straight directions,
rational quadratic circular arcs), degree-elevates it to ``(p, q)`` and h-refines it to the
requested element counts (:meth:`NurbsSurface.refine`), so new interior knots are simple
(C^{p-1}). An element count of ``None`` keeps the coarsest exact count in that direction (the
number of arc segments: 1 for arcs < 180 deg, 4 for a full circle); a count below it raises.

Circular arcs: an arc of total angle < 180 deg is ONE rational segment (weights 1, cos(D/2), 1
with D the arc angle), hence C^{p-1} everywhere after refinement. Larger arcs (and full circles)
use ``ceil(angle / 90 deg)`` equal segments joined at knots of multiplicity p: with quadratic
basis such a join is only C0 (inherent to exact quadratic circles: the homogeneous curve has a
kink in its weight there). For ``p >= 3`` the builders instead use a C1 cubic construction:
each segment's homogeneous quadratic is multiplied by a positive linear factor chosen so that
the homogeneous curve is C1 at the joins (end weights ``cosh((k - n/2) lambda)``,
``cosh(lambda) = 1 + 2 (1 - cos(D/2))``); the joins then have multiplicity p - 1 (C1) and the
geometry and parametrisation are unchanged. Kirchhoff-Love shells (F2) need C1 inside a patch,
so use p >= 3 for full-circle patches, or treat the C0 lines as patch interfaces.

Closed directions (full circles) are open patches with a seam: ``side_dofs(s, "u0")`` and
``side_dofs(s, "u1")`` are coincident control points and must be tied by the caller
(C0 across the seam). Collapsed rows (sphere pole, disk centre) give a zero Jacobian on that
edge; quadrature points never lie on it.
"""
from __future__ import annotations

import math

import numpy as np

from .knots import open_uniform
from .surface import NurbsSurface, degree_elevation_matrix, knot_insertion_matrix

__all__ = [
    "circular_arc",
    "rectangle",
    "arched_strip",
    "cylindrical_panel",
    "sphere_octant",
    "sphere_zone",
    "spherical_cap",
    "hemisphere",
    "annulus",
    "disk_collapsed_centre",
    "disk_square",
]


# --------------------------------------------------------------------------- 1D arcs
def _default_segments(total: float) -> int:
    if total < math.pi * (1.0 - 1e-12):
        return 1
    return int(math.ceil(total / (0.5 * math.pi) - 1e-9))


def circular_arc(theta0: float, theta1: float, p: int = 2, n_segments: int | None = None,
                 smooth: bool = True):
    """Exact unit circular arc ``(cos t, sin t)``, ``t`` from ``theta0`` to ``theta1`` (rad).

    Returns ``(U, H)``: open knot vector on [0, 1] of degree ``p >= 2`` and homogeneous control
    coefficients ``H`` ``(n, 3)`` = ``(w cx, w cy, w)``, so the point is ``(cx, cy)``
    (scale by the radius, add the centre; weights are ``H[:, 2]``).

    ``n_segments`` default: 1 if the angle is < 180 deg, else ``ceil(angle / 90 deg)``.
    Segments are equal in angle and in parameter length. Joins: multiplicity p (C0) for p = 2
    or ``smooth=False``; multiplicity p - 1 (C1) for p >= 3 with ``smooth=True``.
    """
    p = int(p)
    total = float(theta1) - float(theta0)
    if p < 2:
        raise ValueError(f"p: an exact circular arc needs degree >= 2, got {p}")
    if not (total > 0 and total <= 2 * math.pi * (1 + 1e-12)):
        raise ValueError(f"arc angle must be in (0, 360] deg, got {math.degrees(total)}")
    nseg = _default_segments(total) if n_segments is None else int(n_segments)
    D = total / nseg
    if nseg < 1 or D >= math.pi:
        raise ValueError(f"n_segments: each segment must span < 180 deg (got {math.degrees(D)})")
    c = math.cos(0.5 * D)
    br = np.linspace(0.0, 1.0, nseg + 1)
    Q = np.empty((nseg, 3, 3))  # homogeneous quadratic Bezier points per segment
    for k in range(nseg):
        ta, tb = theta0 + k * D, theta0 + (k + 1) * D
        tm = 0.5 * (ta + tb)
        Q[k, 0] = (math.cos(ta), math.sin(ta), 1.0)
        Q[k, 1] = (math.cos(tm), math.sin(tm), c)  # = c * (point / c, 1)
        Q[k, 2] = (math.cos(tb), math.sin(tb), 1.0)
    inner = br[1:-1]
    if nseg == 1 or p == 2 or not smooth:
        deg = 2
        U = np.concatenate([[0.0] * 3, np.repeat(inner, 2), [1.0] * 3])
        H = np.concatenate([Q[0]] + [Q[k, 1:] for k in range(1, nseg)], axis=0)
    else:
        deg = 3
        lam = math.acosh(1.0 + 2.0 * (1.0 - c))
        e = np.cosh((np.arange(nseg + 1) - 0.5 * nseg) * lam)
        Cb = np.empty((3 * nseg + 1, 3))
        for k in range(nseg):
            a, b = e[k], e[k + 1]
            q0, q1, q2 = Q[k]
            Cb[3 * k] = a * q0
            Cb[3 * k + 1] = (2.0 * a * q1 + b * q0) / 3.0
            Cb[3 * k + 2] = (a * q2 + 2.0 * b * q1) / 3.0
            Cb[3 * k + 3] = b * q2
        U = np.concatenate([[0.0] * 4, np.repeat(inner, 2), [1.0] * 4])
        _, T = knot_insertion_matrix(U, 3, inner)
        H, *_ = np.linalg.lstsq(T, Cb, rcond=None)
        res = np.abs(T @ H - Cb).max()
        if res > 1e-12 * np.abs(Cb).max():
            raise RuntimeError(f"C1 cubic arc: knot removal not exact (residual {res:.2e})")
    if p > deg:
        U, M = degree_elevation_matrix(U, deg, p - deg)
        H = M @ H
    return U, H


def _finish(P, W, U, V, p0, q0, p, q, n_u, n_v):
    if p < p0:
        raise ValueError(f"p: this geometry needs degree >= {p0} in u, got {p}")
    if q < q0:
        raise ValueError(f"q: this geometry needs degree >= {q0} in v, got {q}")
    s = NurbsSurface(p0, q0, U, V, P, W)
    if p > p0:
        s.elevate_degree("u", p - p0)
    if q > q0:
        s.elevate_degree("v", q - q0)
    s.refine(n_u, n_v)
    return s


def _line():
    return open_uniform(1, 1), np.array([0.0, 1.0])


# --------------------------------------------------------------------------- builders
def rectangle(Lx: float, Ly: float, p: int = 2, q: int = 2, nx: int = 1, ny: int = 1,
              origin=(0.0, 0.0, 0.0)) -> NurbsSurface:
    """Flat rectangle ``[0, Lx] x [0, Ly]`` in the x-y plane shifted by ``origin``; u along x,
    v along y; ``nx x ny`` uniform elements of degree ``(p, q)`` (simple knots)."""
    if not (Lx > 0 and Ly > 0):
        raise ValueError(f"rectangle: Lx, Ly must be > 0, got {Lx}, {Ly}")
    o = np.asarray(origin, dtype=float)
    U, s = _line()
    P = np.zeros((2, 2, 3))
    P[:, :, 0] = Lx * s[:, None]
    P[:, :, 1] = Ly * s[None, :]
    P += o
    return _finish(P, np.ones((2, 2)), U, U, 1, 1, p, q, nx, ny)


def _arc_net(Hu, axis_cos, axis_sin, centre, radius, v_pts):
    """Control net for an arc (u) swept along a straight segment (v)."""
    w = Hu[:, 2]
    cx, cy = Hu[:, 0] / w, Hu[:, 1] / w
    base = centre + radius * (cx[:, None] * axis_cos + cy[:, None] * axis_sin)  # (nu, 3)
    P = base[:, None, :] + v_pts[None, :, :]
    W = np.repeat(w[:, None], v_pts.shape[0], axis=1)
    return P, W


def arched_strip(span: float, rise: float, width: float, p: int = 2, q: int = 2,
                 n_u: int | None = None, n_v: int = 1, n_segments: int | None = None
                 ) -> NurbsSurface:
    """Circular-arc strip: the arc lies in the x-z plane from (0, ., 0) to (span, ., 0) with
    midspan height ``rise`` (radius ``(span^2/4 + rise^2) / (2 rise)``); width along y in
    ``[0, width]``; u along the arc (x increasing), v along y."""
    if not (span > 0 and rise > 0 and width > 0):
        raise ValueError(
            f"arched_strip: span, rise, width must be > 0, got {span}, {rise}, {width}"
        )
    c = 0.5 * span
    R = (c * c + rise * rise) / (2.0 * rise)
    phi = math.atan2(c, R - rise)  # half-angle, may exceed 90 deg
    U, Hu = circular_arc(-phi, phi, max(p, 2), n_segments)
    centre = np.array([c, 0.0, rise - R])
    V, s = _line()
    v_pts = np.zeros((2, 3))
    v_pts[:, 1] = width * s
    P, W = _arc_net(Hu, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), centre, R, v_pts)
    return _finish(P, W, U, V, max(p, 2), 1, p, q, n_u, n_v)


def cylindrical_panel(R: float, L: float, half_angle_deg: float, p: int = 2, q: int = 2,
                      n_u: int | None = None, n_v: int = 1, n_segments: int | None = None,
                      centre_angle_deg: float = 0.0) -> NurbsSurface:
    """Cylindrical panel (Scordelis-Lo roof: R = 25, L = 50, 40 deg): axis along y, z up,
    circumferential angle ``theta`` from the vertical in ``[c - half_angle, c + half_angle]``
    (``c = centre_angle_deg``, default 0: symmetric about the apex), point
    ``(R sin theta, y, R cos theta)``; u along the arc (theta increasing), v along the axis
    from ``-L/2`` to ``L/2``. E.g. ``half_angle_deg=45, centre_angle_deg=45`` is the quarter
    from the top (theta = 0) to the side (theta = 90 deg) of a pinched-cylinder octant."""
    if not (R > 0 and L > 0 and 0 < half_angle_deg <= 180):
        raise ValueError(
            f"cylindrical_panel: need R > 0, L > 0, 0 < half_angle_deg <= 180; got {R}, {L}, "
            f"{half_angle_deg}"
        )
    if not math.isfinite(centre_angle_deg):
        raise ValueError(f"cylindrical_panel: centre_angle_deg must be finite, got {centre_angle_deg}")
    a, c = math.radians(half_angle_deg), math.radians(centre_angle_deg)
    U, Hu = circular_arc(c - a, c + a, max(p, 2), n_segments)
    V, s = _line()
    v_pts = np.zeros((2, 3))
    v_pts[:, 1] = -0.5 * L + L * s
    P, W = _arc_net(Hu, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.zeros(3), R,
                    v_pts)
    return _finish(P, W, U, V, max(p, 2), 1, p, q, n_u, n_v)


def _sphere_patch(R, lon0, lon1, lat0, lat1, p, q, n_u, n_v, n_seg_u=None, n_seg_v=None):
    pu, qv = max(p, 2), max(q, 2)
    U, Hu = circular_arc(lon0, lon1, pu, n_seg_u)
    V, Hv = circular_arc(lat0, lat1, qv, n_seg_v)
    wu, wv = Hu[:, 2], Hv[:, 2]
    cu, su = Hu[:, 0] / wu, Hu[:, 1] / wu  # longitude: (cos, sin)
    cv, sv = Hv[:, 0] / wv, Hv[:, 1] / wv  # latitude: (cos = radial, sin = z)
    P = np.empty((U.size - pu - 1, V.size - qv - 1, 3))
    P[:, :, 0] = R * cu[:, None] * cv[None, :]
    P[:, :, 1] = R * su[:, None] * cv[None, :]
    P[:, :, 2] = R * np.broadcast_to(sv[None, :], P.shape[:2])
    # Make collapsed rows exactly coincident (cos(90 deg) is 6e-17, not 0).
    P[np.abs(P) < 1e-15 * R] = 0.0
    W = wu[:, None] * wv[None, :]
    return _finish(P, W, U, V, pu, qv, p, q, n_u, n_v)


def sphere_octant(R: float, p: int = 2, q: int = 2, n_u: int | None = None,
                  n_v: int | None = None) -> NurbsSurface:
    """Sphere octant x, y, z >= 0 of radius ``R``: u = longitude 0..90 deg from the x axis
    toward the y axis, v = latitude 0..90 deg from the equator (z = 0) to the pole; the pole
    row (v = 1) of control points is collapsed to (0, 0, R). Area pi R^2 / 2."""
    if not R > 0:
        raise ValueError(f"sphere_octant: R must be > 0, got {R}")
    h = 0.5 * math.pi
    return _sphere_patch(R, 0.0, h, 0.0, h, p, q, n_u, n_v)


def sphere_zone(R: float, lon_deg=(0.0, 90.0), lat_deg=(0.0, 90.0), p: int = 2, q: int = 2,
                n_u: int | None = None, n_v: int | None = None, n_segments_u: int | None = None,
                n_segments_v: int | None = None) -> NurbsSurface:
    """Zone of the sphere of radius ``R`` centred at the origin: longitude (from the +x axis
    toward +y) in ``lon_deg``, latitude (from the equator z = 0 toward the +z pole) in
    ``lat_deg``, both increasing pairs in degrees; u = longitude, v = latitude, point
    ``R (cos lat cos lon, cos lat sin lon, sin lat)``. A latitude range ending below 90 deg leaves
    a hole at the pole (the pinched hemisphere with an 18 deg hole: ``lat_deg=(0, 72)``); one
    reaching 90 deg collapses the v = 1 row to the pole. Area
    ``R^2 (lon1 - lon0) (sin lat1 - sin lat0)`` (angles in rad)."""
    lo0, lo1 = (float(a) for a in lon_deg)
    la0, la1 = (float(a) for a in lat_deg)
    if not R > 0:
        raise ValueError(f"sphere_zone: R must be > 0, got {R}")
    if not (math.isfinite(lo0) and math.isfinite(lo1) and 0 < lo1 - lo0 <= 360):
        raise ValueError(f"sphere_zone: lon_deg must increase by (0, 360] deg, got {lon_deg!r}")
    if not (-90 <= la0 < la1 <= 90):
        raise ValueError(f"sphere_zone: lat_deg must satisfy -90 <= lat0 < lat1 <= 90, got {lat_deg!r}")
    r = math.radians
    return _sphere_patch(R, r(lo0), r(lo1), r(la0), r(la1), p, q, n_u, n_v, n_segments_u, n_segments_v)


def spherical_cap(R: float, cap_angle_deg: float = 90.0, p: int = 2, q: int = 2,
                  n_u: int | None = None, n_v: int | None = None,
                  n_segments: int | None = None) -> NurbsSurface:
    """Spherical cap of radius ``R`` around the +z pole with polar half-angle
    ``cap_angle_deg`` (90 = hemisphere): u = longitude 0..360 deg from the x axis (full
    circle, ``n_segments`` segments, default 4; seam at u = 0 / 1), v = latitude from the rim
    (v = 0) to the pole (v = 1, collapsed row). Area ``2 pi R^2 (1 - cos(cap))``."""
    if not (R > 0 and 0 < cap_angle_deg <= 180):
        raise ValueError(f"spherical_cap: need R > 0 and 0 < cap_angle_deg <= 180; got {R}, "
                         f"{cap_angle_deg}")
    lat0 = 0.5 * math.pi - math.radians(cap_angle_deg)
    return _sphere_patch(R, 0.0, 2 * math.pi, lat0, 0.5 * math.pi, p, q, n_u, n_v, n_segments)


def hemisphere(R: float, p: int = 2, q: int = 2, n_u: int | None = None, n_v: int | None = None,
               n_segments: int | None = None) -> NurbsSurface:
    """Upper hemisphere z >= 0: ``spherical_cap(R, 90, ...)`` (rim on the equator z = 0)."""
    return spherical_cap(R, 90.0, p, q, n_u, n_v, n_segments)


def annulus(r_in: float, r_out: float, p: int = 2, q: int = 2, n_u: int | None = None,
            n_v: int = 1,
            angle_deg: float = 360.0, n_segments: int | None = None) -> NurbsSurface:
    """Flat annulus (or annular sector) in the x-y plane centred at the origin: u
    circumferential from the +x axis counter-clockwise over ``angle_deg`` (360: full ring with
    4 segments and a seam at u = 0 / 1), v radial from ``r_in`` (v = 0) to ``r_out`` (v = 1);
    radius is exactly ``r_in + (r_out - r_in) v``."""
    if not (0 <= r_in < r_out):
        raise ValueError(f"annulus: need 0 <= r_in < r_out, got {r_in}, {r_out}")
    U, Hu = circular_arc(0.0, math.radians(angle_deg), max(p, 2), n_segments)
    w = Hu[:, 2]
    cx, cy = Hu[:, 0] / w, Hu[:, 1] / w
    cx[np.abs(cx) < 1e-15] = 0.0
    cy[np.abs(cy) < 1e-15] = 0.0
    V, s = _line()
    r = r_in + (r_out - r_in) * s
    P = np.zeros((cx.size, 2, 3))
    P[:, :, 0] = cx[:, None] * r[None, :]
    P[:, :, 1] = cy[:, None] * r[None, :]
    W = np.repeat(w[:, None], 2, axis=1)
    return _finish(P, W, U, V, max(p, 2), 1, p, q, n_u, n_v)


def disk_collapsed_centre(R: float, p: int = 2, q: int = 2, n_u: int | None = None,
                          n_v: int = 1,
                          n_segments: int | None = None) -> NurbsSurface:
    """Full disk of radius ``R`` as one patch with a degenerate centre: ``annulus(0, R)``.
    u circumferential (seam at u = 0 / 1), v radial from the centre (v = 0, all control points
    of that row at the origin) to the rim (v = 1); radius is exactly ``R v``."""
    if not R > 0:
        raise ValueError(f"disk_collapsed_centre: R must be > 0, got {R}")
    return annulus(0.0, R, p, q, n_u, n_v, 360.0, n_segments)


def disk_square(R: float, p: int = 2, q: int = 2, n_u: int = 1, n_v: int = 1) -> NurbsSurface:
    """Full disk of radius ``R`` as one non-degenerate-inside 3x3 patch (each side is an exact
    90 deg arc, weights cos 45 deg at side midpoints, 1 elsewhere). C^{p-1} everywhere inside,
    no seam; the Jacobian vanishes only at the four patch corners (on the rim)."""
    if not R > 0:
        raise ValueError(f"disk_square: R must be > 0, got {R}")
    s2 = math.sqrt(0.5)
    r2 = math.sqrt(2.0)
    P = np.zeros((3, 3, 3))
    P[:, :, :2] = np.array([
        [[-s2, -s2], [-r2, 0.0], [-s2, s2]],
        [[0.0, -r2], [0.0, 0.0], [0.0, r2]],
        [[s2, -s2], [r2, 0.0], [s2, s2]],
    ]) * R
    W = np.array([[1.0, s2, 1.0], [s2, 1.0, s2], [1.0, s2, 1.0]])
    U = open_uniform(1, 2)
    return _finish(P, W, U, U, 2, 2, p, q, n_u, n_v)
