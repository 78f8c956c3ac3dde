"""Tests of the NURBS / IGA core (gelkernels.nurbs)."""
import math

import numpy as np
import pytest

from gelkernels.nurbs import geometry as geo
from gelkernels.nurbs.basis import bernstein_basis, bspline_basis_ders, surface_basis
from gelkernels.nurbs.element_data import (
    corner_index,
    edge_basis,
    element_basis,
    midsurface_geometry,
    side_dofs,
)
from gelkernels.nurbs.extraction import bezier_extraction_1d, surface_extraction
from gelkernels.nurbs.knots import (
    continuity,
    find_span,
    open_uniform,
    unique_spans,
    validate_knots,
)
from gelkernels.nurbs.quadrature import gauss_legendre_01, tensor_rule
from gelkernels.nurbs.surface import NurbsSurface, knot_insertion_matrix


def _builders():
    return {
        "rectangle": lambda: geo.rectangle(2.0, 1.0, nx=2, ny=3),
        "arched_strip": lambda: geo.arched_strip(10.0, 3.0, 2.0, n_u=3, n_v=2),
        "semicircle_arch": lambda: geo.arched_strip(4.0, 2.0, 1.0, n_u=4, n_v=1),
        "cylindrical_panel": lambda: geo.cylindrical_panel(25.0, 50.0, 40.0, n_u=2, n_v=2),
        "sphere_octant": lambda: geo.sphere_octant(3.0, n_u=2, n_v=2),
        "hemisphere_p3": lambda: geo.hemisphere(2.0, p=3, q=3, n_u=4, n_v=2),
        "annulus": lambda: geo.annulus(1.0, 2.0, n_u=4, n_v=2),
        "annulus_p3": lambda: geo.annulus(1.0, 2.0, p=3, q=3, n_u=4, n_v=1),
        "quarter_annulus": lambda: geo.annulus(1.0, 2.0, n_u=2, n_v=1, angle_deg=90.0),
        "disk": lambda: geo.disk_collapsed_centre(2.0, n_u=4, n_v=2),
        "disk_square": lambda: geo.disk_square(1.5, n_u=2, n_v=2),
    }


BUILDERS = _builders()


def _size(s):
    P = s.P.reshape(-1, 3)
    return float(np.linalg.norm(P.max(0) - P.min(0)))


def _interior_points(s, n, rng, margin=0.1):
    """Random points strictly inside elements (local coordinate in [margin, 1-margin])."""
    ij = s.elements()
    e = rng.integers(0, ij.shape[0], n)
    su, sv = ij[e, 0], ij[e, 1]
    tu = margin + (1 - 2 * margin) * rng.random(n)
    tv = margin + (1 - 2 * margin) * rng.random(n)
    u = s.U[su] + (s.U[su + 1] - s.U[su]) * tu
    v = s.V[sv] + (s.V[sv + 1] - s.V[sv]) * tv
    return u, v


# --------------------------------------------------------------------------- knots
def test_validate_knots_messages():
    validate_knots(open_uniform(3, 2), 2)
    with pytest.raises(ValueError, match="non-decreasing"):
        validate_knots([0, 0, 0, 0.6, 0.4, 1, 1, 1], 2)
    with pytest.raises(ValueError, match="first knot multiplicity"):
        validate_knots([0, 0, 0.5, 1, 1, 1], 2)
    with pytest.raises(ValueError, match="last knot multiplicity"):
        validate_knots([0, 0, 0, 0.5, 1, 1], 2)
    with pytest.raises(ValueError, match="interior knot .* multiplicity 3"):
        validate_knots([0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1], 2)
    with pytest.raises(ValueError, match="too short"):
        validate_knots([0, 0, 1, 1], 2)
    with pytest.raises(ValueError, match="non-finite"):
        validate_knots([0, 0, 0, np.nan, 1, 1, 1], 2)
    with pytest.raises(ValueError, match="empty parameter range"):
        validate_knots([0, 0, 0, 0, 0, 0], 2)


def test_surface_validate_names_field():
    s = geo.rectangle(1, 1)
    bad = s.copy()
    bad.W[1, 1] = -1.0
    with pytest.raises(ValueError, match="^W:"):
        bad.validate()
    bad = s.copy()
    bad.P[0, 0, 0] = np.inf
    with pytest.raises(ValueError, match="^P:"):
        bad.validate()
    with pytest.raises(ValueError, match="^V:"):
        NurbsSurface(2, 2, s.U, [0, 0, 1, 1, 1], s.P, s.W)
    with pytest.raises(ValueError, match="^P: shape"):
        NurbsSurface(2, 2, s.U, s.V, s.P[:-1], s.W[:-1])


def test_find_span_and_spans():
    U = np.array([0, 0, 0, 0.25, 0.5, 0.5, 1, 1, 1.0])
    sp = find_span(U, 2, [0.0, 0.1, 0.25, 0.49, 0.5, 0.7, 1.0])
    assert sp.tolist() == [2, 2, 3, 3, 5, 5, 5]
    assert np.allclose(unique_spans(U), [0, 0.25, 0.5, 1])
    assert continuity(U, 2).tolist() == [1, 0]
    with pytest.raises(ValueError, match="outside"):
        find_span(U, 2, [1.5])


def test_knot_insertion_errors():
    U = open_uniform(2, 2)
    with pytest.raises(ValueError, match="multiplicity 3"):
        knot_insertion_matrix(U, 2, [0.5, 0.5])
    with pytest.raises(ValueError, match="strictly inside"):
        knot_insertion_matrix(U, 2, [1.0])


# --------------------------------------------------------------------------- basis
@pytest.mark.parametrize("name", list(BUILDERS))
def test_partition_of_unity(name):
    s = BUILDERS[name]()
    s.insert_knots("u", [0.3137]).insert_knots("v", [0.7071])
    rng = np.random.default_rng(1)
    u, v = rng.random(300), rng.random(300)
    b = s.basis(u, v, 2)
    assert np.allclose(b.R.sum(1), 1.0, atol=1e-14)
    assert np.all(b.R > -1e-15)
    scale = 1.0 + np.abs(b.dR).max()
    assert np.abs(b.dR.sum(1)).max() < 1e-12 * scale
    scale2 = 1.0 + np.abs(b.ddR).max()
    assert np.abs(b.ddR.sum(1)).max() < 1e-12 * scale2


def test_bspline_derivatives_against_fd():
    U = np.array([0, 0, 0, 0, 0.2, 0.5, 0.5, 0.8, 1, 1, 1, 1.0])
    p = 3
    rng = np.random.default_rng(2)
    u = rng.uniform(0.01, 0.99, 200)
    sp, d = bspline_basis_ders(U, p, u, 3)
    assert d.shape == (200, 4, p + 1)
    assert np.allclose(d[:, 0].sum(1), 1)
    h = 1e-6
    for k in range(3):
        _, dp = bspline_basis_ders(U, p, u + h, k + 1, sp)
        _, dm = bspline_basis_ders(U, p, u - h, k + 1, sp)
        fd = (dp[:, k] - dm[:, k]) / (2 * h)
        assert np.abs(fd - d[:, k + 1]).max() < 1e-6 * np.abs(d[:, k + 1]).max()


@pytest.mark.parametrize(
    "name", ["arched_strip", "sphere_octant", "annulus_p3", "disk", "hemisphere_p3"]
)
def test_rational_derivatives_against_fd(name):
    s = BUILDERS[name]()
    rng = np.random.default_rng(3)
    u, v = _interior_points(s, 200, rng)
    b = s.basis(u, v, 2)
    h = 1e-6
    kw = dict(span_u=b.span_u, span_v=b.span_v)
    bpu = s.basis(u + h, v, 2, **kw)
    bmu = s.basis(u - h, v, 2, **kw)
    bpv = s.basis(u, v + h, 2, **kw)
    bmv = s.basis(u, v - h, 2, **kw)

    def rel(fd, ex, floor=0.0):
        return np.abs(fd - ex).max() / max(np.abs(ex).max(), floor)

    assert rel((bpu.R - bmu.R) / (2 * h), b.dR[..., 0]) < 1e-6
    assert rel((bpv.R - bmv.R) / (2 * h), b.dR[..., 1]) < 1e-6
    assert rel((bpu.dR[..., 0] - bmu.dR[..., 0]) / (2 * h), b.ddR[..., 0]) < 1e-6
    assert rel((bpv.dR[..., 1] - bmv.dR[..., 1]) / (2 * h), b.ddR[..., 1]) < 1e-6
    assert rel((bpv.dR[..., 0] - bmv.dR[..., 0]) / (2 * h), b.ddR[..., 2]) < 1e-6
    assert rel((bpu.dR[..., 1] - bmu.dR[..., 1]) / (2 * h), b.ddR[..., 2]) < 1e-6

    # evaluate(): derivatives of the point against FD of evaluate itself
    L = _size(s)  # floor for exactly vanishing derivatives (straight directions)
    S, Su, Sv, Suu, Svv, Suv = s.evaluate(u, v, 2)
    Sp_u, Su_pu, Sv_pu = s.evaluate(u + h, v, 1)
    Sm_u, Su_mu, Sv_mu = s.evaluate(u - h, v, 1)
    Sp_v, Su_pv, Sv_pv = s.evaluate(u, v + h, 1)
    Sm_v, Su_mv, Sv_mv = s.evaluate(u, v - h, 1)
    assert rel((Sp_u - Sm_u) / (2 * h), Su, L) < 1e-6
    assert rel((Sp_v - Sm_v) / (2 * h), Sv, L) < 1e-6
    assert rel((Su_pu - Su_mu) / (2 * h), Suu, L) < 1e-6
    assert rel((Sv_pv - Sv_mv) / (2 * h), Svv, L) < 1e-6
    assert rel((Su_pv - Su_mv) / (2 * h), Suv, L) < 1e-6
    assert rel((Sv_pu - Sv_mu) / (2 * h), Suv, L) < 1e-6


def test_bernstein():
    t = np.linspace(0, 1, 7)
    B = bernstein_basis(3, t, 2)
    assert np.allclose(B[:, 0].sum(1), 1)
    assert np.allclose(B[:, 1].sum(1), 0)
    # B_0,3 = (1-t)^3 -> second derivative 6 (1-t)
    assert np.allclose(B[:, 2, 0], 6 * (1 - t))


# --------------------------------------------------------------------------- refinement
def _compare_geometry(s0, s1, n=200, seed=4, tol=1e-12):
    rng = np.random.default_rng(seed)
    u, v = rng.random(n), rng.random(n)
    A = s0.evaluate(u, v, 2)
    B = s1.evaluate(u, v, 2)
    L = _size(s0)
    for k, (a, b) in enumerate(zip(A, B)):
        scale = max(L, np.abs(a).max())
        err = np.abs(a - b).max() / scale
        assert err < tol, f"quantity {k}: relative error {err:.2e}"


@pytest.mark.parametrize("name", list(BUILDERS))
def test_refinement_and_elevation_exact(name):
    s0 = BUILDERS[name]()
    ne = s0.n_elements
    s1 = s0.copy().refine(2 * ne[0], 3 * ne[1])
    assert s1.n_elements == (2 * ne[0], 3 * ne[1])
    _compare_geometry(s0, s1)
    s2 = s0.copy().elevate_degree("u", 1).elevate_degree("v", 2)
    assert (s2.p, s2.q) == (s0.p + 1, s0.q + 2)
    assert s2.n_elements == ne
    # continuity preserved at existing knots
    assert np.array_equal(continuity(s2.U, s2.p), continuity(s0.U, s0.p))
    _compare_geometry(s0, s2)
    s3 = s0.copy().insert_knots("u", [0.123, 0.777, 0.777]).elevate_degree("v").refine(
        s0.n_elements[0] + 3 + 5, 2 * s0.n_elements[1] + 1
    )
    _compare_geometry(s0, s3)


def test_refine_rule():
    s = geo.rectangle(1, 1, nx=2, ny=1)
    s.refine(6, 4)
    assert s.n_elements == (6, 4)
    assert np.allclose(unique_spans(s.U), np.linspace(0, 1, 7))
    assert np.all(continuity(s.U, s.p) == 1)
    # non-multiple: parts proportional to span length
    s = NurbsSurface(2, 2, [0, 0, 0, 0.25, 1, 1, 1], open_uniform(1, 2),
                     np.zeros((4, 3, 3)) + np.arange(4)[:, None, None], validate=True)
    s.refine(5, 1)
    assert np.allclose(unique_spans(s.U), [0, 0.125, 0.25, 0.5, 0.75, 1.0])


# --------------------------------------------------------------------------- exact geometry
def test_exact_circles():
    rng = np.random.default_rng(5)
    u, v = rng.random(500), rng.random(500)
    # arched strips (arc < 180, = 180 and > 180 deg): centre (span/2, y, rise - R)
    for span, rise, kw in ((10.0, 3.0, dict(n_u=5)), (4.0, 2.0, dict(p=3)),
                           (10.0, 8.0, dict(n_u=3)), (10.0, 8.0, dict(p=3, n_u=6))):
        s = geo.arched_strip(span, rise, 2.0, **kw)
        R = (span**2 / 4 + rise**2) / (2 * rise)
        S = s.evaluate(u, v)
        r = np.hypot(S[:, 0] - span / 2, S[:, 2] - (rise - R))
        assert np.abs(r / R - 1).max() < 1e-13
    span, rise = 10.0, 3.0
    R = (span**2 / 4 + rise**2) / (2 * rise)
    s = geo.arched_strip(span, rise, 2.0, n_u=4)
    S = s.evaluate(u, v)
    assert np.abs(np.hypot(S[:, 0] - span / 2, S[:, 2] - (rise - R)) / R - 1).max() < 1e-13
    assert np.allclose(s.evaluate([0, 0.5, 1], [0, 0, 0]),
                       [[0, 0, 0], [span / 2, 0, rise], [span, 0, 0]], atol=1e-13)
    # cylinder
    Rc = 25.0
    s = geo.cylindrical_panel(Rc, 50.0, 40.0, p=3, q=2, n_u=6, n_v=3)
    S = s.evaluate(u, v)
    assert np.abs(np.hypot(S[:, 0], S[:, 2]) / Rc - 1).max() < 1e-13
    assert np.abs(S[:, 1]).max() <= 25.0 + 1e-12
    th = np.degrees(np.arctan2(S[:, 0], S[:, 2]))
    assert th.min() >= -40 - 1e-9 and th.max() <= 40 + 1e-9
    # annulus and disks: radius = r_in + (r_out - r_in) v exactly
    for s, r_in, r_out in ((geo.annulus(1.0, 2.0, n_u=8, n_v=3), 1.0, 2.0),
                           (geo.annulus(1.0, 2.0, p=3, q=3, n_u=12, n_v=2), 1.0, 2.0),
                           (geo.disk_collapsed_centre(2.0, n_u=8, n_v=4), 0.0, 2.0),
                           (geo.disk_collapsed_centre(2.0, p=4, q=3, n_u=8, n_v=4), 0.0, 2.0)):
        S = s.evaluate(u, v)
        r = r_in + (r_out - r_in) * v
        assert np.abs(np.linalg.norm(S, axis=1) - r).max() < 1e-13 * r_out
        assert np.abs(S[:, 2]).max() == 0.0
    # disk centre row collapsed
    s = geo.disk_collapsed_centre(1.0, n_u=8, n_v=2)
    assert np.abs(s.P[:, 0]).max() == 0.0
    # square disk: rim exact, interior inside
    s = geo.disk_square(1.5, n_u=3, n_v=3)
    for side in ("u0", "u1", "v0", "v1"):
        t = rng.random(100)
        z, o = 0 * t, 0 * t + 1
        uu, vv = {"u0": (z, t), "u1": (o, t), "v0": (t, z), "v1": (t, o)}[side]
        assert np.abs(np.linalg.norm(s.evaluate(uu, vv), axis=1) / 1.5 - 1).max() < 1e-13
    assert np.linalg.norm(s.evaluate(u, v), axis=1).max() <= 1.5 * (1 + 1e-13)


def test_exact_spheres():
    rng = np.random.default_rng(6)
    u, v = rng.random(500), rng.random(500)
    R = 3.0
    for s in (geo.sphere_octant(R, n_u=4, n_v=4), geo.sphere_octant(R, p=3, q=4, n_u=3, n_v=2),
              geo.hemisphere(R, n_u=8, n_v=3), geo.spherical_cap(R, 40.0, p=3, q=3, n_u=8)):
        S = s.evaluate(u, v)
        assert np.abs(np.linalg.norm(S, axis=1) / R - 1).max() < 1e-13
        assert np.allclose(s.P[:, -1], [0, 0, R], atol=1e-13 * R)  # pole row collapsed
    s = geo.sphere_octant(R, n_u=2, n_v=2)
    S = s.evaluate(u, v)
    assert S.min() >= -1e-13
    # u = longitude, v = latitude
    assert np.allclose(s.evaluate([0, 1, 0.3], [0, 0, 1]), [[R, 0, 0], [0, R, 0], [0, 0, R]],
                       atol=1e-13)


def test_c1_full_circle_for_p3():
    s2 = geo.annulus(1.0, 2.0, p=2, n_u=8)
    s3 = geo.annulus(1.0, 2.0, p=3, n_u=8)
    assert continuity(s2.U, 2).min() == 0  # inherent C0 joins of quadratic circles
    assert continuity(s3.U, 3).min() == 1  # C1 cubic construction
    # parametrisation identical (same exact geometry at the same (u, v))
    rng = np.random.default_rng(7)
    u, v = rng.random(200), rng.random(200)
    for a, b in zip(s2.evaluate(u, v, 1), s3.evaluate(u, v, 1)):
        assert np.abs(a - b).max() < 1e-13 * 2.0


# --------------------------------------------------------------------------- element data
def _area(s, ng):
    eb = element_basis(s, ng)
    X = s.P.reshape(-1, 3)[eb.conn]  # (E, nen, 3)
    a1 = np.einsum("ega,eai->egi", eb.dR[..., 0], X)
    a2 = np.einsum("ega,eai->egi", eb.dR[..., 1], X)
    jac = np.linalg.norm(np.cross(a1, a2), axis=-1)
    return float((eb.wq * jac).sum()), eb


def test_element_basis_shapes_and_area():
    s = geo.rectangle(2.0, 3.0, p=2, q=3, nx=3, ny=2)
    eb = element_basis(s)
    E, G, nen = 6, 3 * 4, 3 * 4
    assert eb.conn.shape == (E, nen) and eb.conn.dtype == np.int32
    assert eb.R.shape == (E, G, nen) and eb.dR.shape == (E, G, nen, 2)
    assert eb.ddR.shape == (E, G, nen, 3) and eb.wq.shape == (E, G) and eb.uv.shape == (E, G, 2)
    assert eb.elem_ij.shape == (E, 2) and eb.elem_ij.dtype == np.int32
    assert eb.conn.max() == s.n_ctrl - 1
    assert abs(eb.wq.sum() - 1.0) < 1e-14
    # conn / local ordering: R at uv equals direct evaluation scattered by conn
    b = s.basis(eb.uv[..., 0].ravel(), eb.uv[..., 1].ravel(), 2)
    assert np.array_equal(b.conn.reshape(E, G, nen)[:, 0], eb.conn)
    assert np.allclose(b.R.reshape(E, G, nen), eb.R)
    assert np.allclose(b.ddR.reshape(E, G, nen, 3), eb.ddR)
    A, _ = _area(s, None)
    assert abs(A - 6.0) < 1e-14 * 6.0
    g = midsurface_geometry(s, eb)
    assert np.allclose(g.n, [0, 0, 1]) and np.abs(g.b_ab).max() < 1e-13


def test_element_basis_curved_areas():
    R, L, th = 25.0, 50.0, math.radians(40.0)
    A, _ = _area(geo.cylindrical_panel(R, L, 40.0, n_u=4, n_v=2), 8)
    assert abs(A / (R * 2 * th * L) - 1) < 1e-10
    A, _ = _area(geo.sphere_octant(2.0, n_u=4, n_v=4), 8)
    assert abs(A / (math.pi * 4.0 / 2) - 1) < 1e-10
    A, eb = _area(geo.hemisphere(1.0, p=3, q=3, n_u=8, n_v=4), 8)
    assert abs(A / (2 * math.pi) - 1) < 1e-10
    A, _ = _area(geo.disk_collapsed_centre(2.0, n_u=8, n_v=4), 10)
    assert abs(A / (4 * math.pi) - 1) < 1e-10
    # curvature of the sphere from the F2 geometry: b_ab = -a_ab / R (outward normal)
    s = geo.sphere_octant(2.0, n_u=3, n_v=3)
    g = midsurface_geometry(s, element_basis(s, 3))
    assert np.allclose(g.b_ab, -g.a_ab / 2.0, atol=1e-12)


def test_edge_basis_and_dofs():
    R, L, th = 25.0, 50.0, math.radians(40.0)
    s = geo.cylindrical_panel(R, L, 40.0, n_u=4, n_v=3)
    for side, length in (("u0", L), ("u1", L), ("v0", 2 * R * th), ("v1", 2 * R * th)):
        eb = edge_basis(s, side, ngauss=8)
        X = s.P.reshape(-1, 3)[eb.conn]
        t = np.einsum("ega,eai->egi", eb.dR[..., eb.tangent_dir], X)
        assert abs((eb.wq * np.linalg.norm(t, axis=-1)).sum() / length - 1) < 1e-12
        assert eb.tangent_dir == (1 if side[0] == "u" else 0)
        # only the functions of the edge row are non-zero on the edge
        dofs = set(side_dofs(s, side).tolist())
        nz = np.abs(eb.R) > 1e-14
        assert set(eb.conn[np.any(nz, axis=1)].tolist()) <= dofs
        assert np.allclose(eb.R.sum(-1), 1)
    assert side_dofs(s, "u0").tolist() == list(range(s.nv))
    assert side_dofs(s, "u1", 1).tolist() == [(s.nu - 2) * s.nv + j for j in range(s.nv)]
    assert side_dofs(s, "v0").tolist() == [i * s.nv for i in range(s.nu)]
    assert side_dofs(s, "v1", 1).tolist() == [i * s.nv + s.nv - 2 for i in range(s.nu)]
    assert corner_index(s, "u0v0") == 0
    assert corner_index(s, "u1v1") == s.n_ctrl - 1
    assert corner_index(s, (1, 0)) == (s.nu - 1) * s.nv
    P = s.P.reshape(-1, 3)
    assert np.allclose(P[corner_index(s, "u0v1")], s.evaluate(0.0, 1.0)[0])
    # annulus seam: u0 and u1 control points coincide
    a = geo.annulus(1.0, 2.0, n_u=8, n_v=2)
    Pa = a.P.reshape(-1, 3)
    assert np.allclose(Pa[side_dofs(a, "u0")], Pa[side_dofs(a, "u1")], atol=1e-15)


# --------------------------------------------------------------------------- extraction, quadrature
@pytest.mark.parametrize(
    "U,p",
    [
        (open_uniform(4, 2), 2),
        (np.array([0, 0, 0, 0, 0.3, 0.3, 0.5, 0.9, 1, 1, 1, 1.0]), 3),
        (np.array([0, 0, 0, 0.25, 0.25, 0.5, 0.5, 0.75, 1, 1, 1.0]), 2),
        (open_uniform(1, 4), 4),
    ],
)
def test_extraction_reproduces_bsplines(U, p):
    C, spans = bezier_extraction_1d(U, p)
    rng = np.random.default_rng(8)
    for e, i in enumerate(spans):
        t = rng.random(20)
        u = U[i] + (U[i + 1] - U[i]) * t
        _, N = bspline_basis_ders(U, p, u, 1, np.full(20, i))
        B = bernstein_basis(p, t, 1)
        assert np.allclose(N[:, 0], B[:, 0] @ C[e].T, atol=1e-14)
        assert np.allclose(N[:, 1] * (U[i + 1] - U[i]), B[:, 1] @ C[e].T, atol=1e-12)


def test_surface_extraction_rational():
    s = geo.sphere_octant(1.0, p=3, q=2, n_u=3, n_v=2)
    C, _, _ = surface_extraction(s)
    eb = element_basis(s)
    gu, gv = eb.ngauss
    xu, _ = gauss_legendre_01(gu)
    xv, _ = gauss_legendre_01(gv)
    Bu = bernstein_basis(s.p, xu)[:, 0]
    Bv = bernstein_basis(s.q, xv)[:, 0]
    B = (Bu[:, None, :, None] * Bv[None, :, None, :]).reshape(gu * gv, -1)  # (G, nen)
    N = np.einsum("eab,gb->ega", C, B)  # B-splines at the Gauss points
    w = s.W.ravel()[eb.conn][:, None, :]
    Rx = w * N / (w * N).sum(-1, keepdims=True)
    assert np.allclose(Rx, eb.R, atol=1e-14)


def test_quadrature():
    x, w = gauss_legendre_01(4)
    assert abs(w.sum() - 1) < 1e-15 and abs((w * x**7).sum() - 1 / 8) < 1e-15
    X, Wt = tensor_rule(3, 2)
    assert X.shape == (6, 2) and abs(Wt.sum() - 4) < 1e-14
    assert abs((Wt * X[:, 0] ** 4 * X[:, 1] ** 2).sum() - (2 / 5) * (2 / 3)) < 1e-14


def test_surface_basis_function_matches_method():
    s = geo.annulus(1.0, 2.0, n_u=4, n_v=2)
    u = np.array([0.1, 0.6])
    v = np.array([0.3, 0.9])
    b1 = s.basis(u, v, 1)
    b2 = surface_basis(s.U, s.V, s.p, s.q, s.W, u, v, 1)
    assert np.array_equal(b1.conn, b2.conn) and np.allclose(b1.dR, b2.dR)
    assert b1.ddR is None
