"""The numpy-only parts of a scenario (FORMULATION F2-F5): its NURBS patch refined to the mesh,
its material law and the length scale of dry-state dimensions.  Nothing here touches a
backend: validation (schema.py) builds the surface to check node and row indices, and
build.py starts from the same functions.  The scenario's parts are told apart by their
`kind`/`type`/`model` tags, so this module needs no import of the schema.
"""
import numpy as np

from gelkernels.model.gel import phi0_from_mu_i
from gelkernels.model.materials import Gel, NeoHookean, SaintVenantKirchhoff
from gelkernels.nurbs.geometry import (annulus, arched_strip, cylindrical_panel, disk_collapsed_centre, hemisphere,
                                      rectangle, sphere_octant, sphere_zone, spherical_cap)
from gelkernels.nurbs.surface import NurbsSurface


def length_scale(scn):
    """Factor applied to every given length: lambda0 = phi0^(-1/3) when a gel's sizes are dry
    sizes (F3: the initial state is the dry network swollen isotropically to phi0), else 1."""
    if scn.kind in ("gel_transient", "gel_design") and scn.gel.dimensions == "dry":
        return initial_phi0(scn) ** (-1.0 / 3.0)
    return 1.0


def initial_phi0(scn):
    """phi0 of a gel scenario: given, or the root of mu_loc(phi0) = gel.mu_i when that is set (F8)."""
    return scn.gel.phi0 if scn.gel.mu_i is None else phi0_from_mu_i(build_material(scn), scn.gel.mu_i)


def _base_surface(scn):
    """The scenario's geometry as built, refined to its mesh (F2), before its transforms."""
    g, m, lam = scn.geometry, scn.mesh, length_scale(scn)
    p, q = m.degree
    nx, ny = m.elements
    s = _benchmark_surface(g, p, q, nx, ny, lam)
    if s is not None:
        return s
    if g.type == "rectangle":
        return rectangle(g.Lx * lam, g.Ly * lam, p=p, q=q, nx=nx, ny=ny, origin=[c * lam for c in g.origin])
    if g.type == "arched_strip":
        return arched_strip(g.span * lam, g.rise * lam, g.width * lam, p=p, q=q, n_u=nx, n_v=ny)
    if g.type == "cylindrical_panel":
        return cylindrical_panel(g.radius * lam, g.length * lam, g.half_angle_deg, p=p, q=q, n_u=nx, n_v=ny,
                                 centre_angle_deg=g.centre_angle_deg)
    if g.type == "disk":
        return disk_collapsed_centre(g.radius * lam, p=p, q=q, n_u=nx, n_v=ny)
    if g.type == "nurbs":
        return _nurbs_patch(g, m.degree, m.elements, lam)
    if g.type == "patches":
        raise ValueError("geometry.type = 'patches' has several surfaces (allowed here: build_surfaces)")
    raise TypeError(f"unknown geometry {type(g).__name__}")


def build_surface(scn):
    """The scenario's NurbsSurface (initial configuration), refined to its mesh (F2) and moved
    by its [[transform]] rigid motions in file order (lengths scaled like the geometry's)."""
    return _moved(_base_surface(scn), scn)


def _moved(s, scn):
    """Surface s moved by the scenario's [[transform]] rigid motions, in file order."""
    lam = length_scale(scn)
    for t in getattr(scn, "transform", []):
        if t.kind == "translate":
            s.translate([c * lam for c in t.offset])
        elif t.kind == "rotate":
            s.rotate(t.axis, t.angle_deg, [c * lam for c in t.centre])
        elif t.kind == "mirror":
            s.mirror(t.normal, [c * lam for c in t.point])
        else:
            s.reverse(t.direction)
    return s


def _benchmark_surface(g, p, q, nx, ny, lam):
    """The issue-15 builders reachable from a scenario: sphere zone, octant, cap, hemisphere,
    annulus (nurbs/geometry.py); None for the other types."""
    if g.type == "sphere_zone":
        return sphere_zone(g.radius * lam, g.lon_deg, g.lat_deg, p=p, q=q, n_u=nx, n_v=ny)
    if g.type == "sphere_octant":
        return sphere_octant(g.radius * lam, p=p, q=q, n_u=nx, n_v=ny)
    if g.type == "spherical_cap":
        return spherical_cap(g.radius * lam, g.cap_angle_deg, p=p, q=q, n_u=nx, n_v=ny)
    if g.type == "hemisphere":
        return hemisphere(g.radius * lam, p=p, q=q, n_u=nx, n_v=ny)
    if g.type == "annulus":
        return annulus(g.r_in * lam, g.r_out * lam, p=p, q=q, n_u=nx, n_v=ny, angle_deg=g.angle_deg)
    return None


def _nurbs_patch(g, degree, elements, lam):
    """A [geometry] / [[geometry.patches]] NURBS patch scaled by lam, elevated to `degree` and
    refined to `elements` (F2)."""
    p, q = degree
    P = np.asarray(g.control_points, dtype=float) * lam
    s = NurbsSurface(g.degree[0], g.degree[1], g.knots_u, g.knots_v, P, g.weights)
    if p > s.p:
        s.elevate_degree("u", p - s.p)
    if q > s.q:
        s.elevate_degree("v", q - s.q)
    return s.refine(*elements)


# --------------------------------------------------------------------------- multi-patch sheets (issue 16)
def is_multi_patch(scn):
    """Whether the scenario's sheet is built as a multi-patch model (a disk or 'patches': C1
    inside each patch, F2, and C1 rows coupled across patches; docs/multipatch.md)."""
    return scn.geometry.type in ("disk", "patches")


def build_surfaces(scn):
    """The refined patches of the scenario's sheet, patch k at index k: the patches of
    geometry.type = 'patches' (each with its own elements, default mesh.elements), else the
    one surface of build_surface (F2); every patch moved by the [[transform]] rigid motions."""
    g = scn.geometry
    if g.type != "patches":
        return [build_surface(scn)]
    lam = length_scale(scn)
    return [_moved(_nurbs_patch(pt, scn.mesh.degree, pt.elements or scn.mesh.elements, lam), scn)
            for pt in g.patches]


def sheet_quadrature_points(surfaces, ngauss=None):
    """Where material fields are evaluated (the quadrature points of F4) on a sheet of one or
    several patches: the patch's
    quadrature points, or the patches' points concatenated in patch order (parameters NaN, as
    ShellModel.quadrature_points gives them on a multi-patch model)."""
    from gelkernels.model.fields import QuadraturePoints, quadrature_points

    if len(surfaces) == 1:
        return quadrature_points(surfaces[0], ngauss)
    X = np.concatenate([quadrature_points(s, ngauss).X for s in surfaces])
    return QuadraturePoints(uv=np.full(X.shape[:2] + (2,), np.nan), X=X, n_elements=X.shape[0])


def build_material(scn):
    """The scenario's material law (F4, F5): Gel (a Laminate of [[material.layers]], F4.1),
    SaintVenantKirchhoff or NeoHookean."""
    mt = scn.material
    if mt.model == "gel" and mt.layers:
        from gelkernels.model.materials import Laminate, Layer

        return Laminate(tuple(Layer(ly.fraction, layer_gel(mt, ly)) for ly in mt.layers))
    if mt.model == "gel":
        return Gel(mt.shear_modulus, mt.chi, mt.temperature, mt.omega, mt.diffusivity, mt.allow_chi_above_half)
    if mt.model == "svk":
        return SaintVenantKirchhoff(mt.youngs_modulus, mt.poisson_ratio)
    return NeoHookean(mt.shear_modulus)


def layer_gel(mt, ly):
    """The Gel of one [[material.layers]] table: its own parameters, the [material] ones where it
    gives none."""
    def pick(key):
        v = getattr(ly, key)
        return getattr(mt, key) if v is None else v

    return Gel(pick("shear_modulus"), pick("chi"), mt.temperature, pick("omega"), pick("diffusivity"),
               mt.allow_chi_above_half)


def build_field(spec, name):
    """The material field (gelkernels/model/fields.py) of a [fields.<parameter>] table or a file
    spec; `name` labels its messages (docs/scenarios.md, "Material fields")."""
    from gelkernels.model import fields as F

    k = spec.kind
    if k == "constant":
        return F.ConstantField(spec.value, name=name)
    if k == "element":
        return F.ElementField(spec.values, name=name)
    if k == "spline":
        return F.SplineField(spec.degree_u, spec.degree_v, spec.knots_u, spec.knots_v, spec.coefficients, name=name)
    if k == "radial":
        return F.RadialField(spec.degree, spec.knots, spec.coefficients, spec.centre, name=name)
    return F.field_from_file(spec.path, name, degree_u=spec.degree_u, degree_v=spec.degree_v, knots_u=spec.knots_u,
                             knots_v=spec.knots_v, degree=spec.degree, knots=spec.knots, centre=spec.centre,
                             group=spec.group)


def design_field(scn, surface):
    """The initial design field of a gel_design scenario ([design.field]; docs/design.md): its
    knots as given or uniform and open (radial: over [0, r_max], r_max the disk's radius by
    default; spline: over the patch's parameter domain), its coefficients as given or all equal
    to `initial`.  Raises a one-line ValueError naming the key."""
    from gelkernels.model.fields import ElementField, RadialField, SplineField
    from gelkernels.nurbs.knots import n_basis, open_uniform

    d = scn.design.field
    label = "design.field"
    n = d.n_coefficients
    if d.kind == "radial":
        if (d.knots is None) == (n is None) or isinstance(n, list):
            raise ValueError(f"{label}.knots: a radial field needs knots or n_coefficients (one integer), not both")
        if d.knots is not None:
            knots = np.asarray(d.knots, dtype=float)
        else:
            r = d.r_max if d.r_max is not None else (scn.geometry.radius * length_scale(scn)
                                                     if scn.geometry.type == "disk" else None)
            if r is None:
                raise ValueError(f"{label}.r_max: uniform radial knots need r_max [mm] on a {scn.geometry.type}")
            p = d.degree
            if n <= p:
                raise ValueError(f"{label}.n_coefficients: {n} (allowed: > degree = {p})")
            knots = np.r_[np.zeros(p), np.linspace(0.0, r, n - p + 1), np.full(p, r)]
        size = max(n_basis(knots, d.degree), 0)
        make = lambda c: RadialField(d.degree, knots, c, d.centre, name=label)   # noqa: E731
    elif d.kind == "spline":
        if (d.knots_u is None or d.knots_v is None) == (n is None) or (n is not None and not isinstance(n, list)):
            raise ValueError(f"{label}.knots_u: a spline field needs knots_u and knots_v or n_coefficients "
                             "[n_u, n_v], not both")
        if n is not None:
            (u0, u1), (v0, v1) = surface.domain
            for k, (m, p) in enumerate(zip(n, (d.degree_u, d.degree_v))):
                if m <= p:
                    raise ValueError(f"{label}.n_coefficients.{k}: {m} (allowed: > degree = {p})")
            ku = open_uniform(n[0] - d.degree_u, d.degree_u, u0, u1)
            kv = open_uniform(n[1] - d.degree_v, d.degree_v, v0, v1)
        else:
            ku, kv = np.asarray(d.knots_u, dtype=float), np.asarray(d.knots_v, dtype=float)
        size = max(n_basis(ku, d.degree_u), 0) * max(n_basis(kv, d.degree_v), 0)
        make = lambda c: SplineField(d.degree_u, d.degree_v, ku, kv, c, name=label)   # noqa: E731
    else:
        if n is not None or d.knots is not None:
            raise ValueError(f"{label}.n_coefficients: an element field has one coefficient per element (give neither "
                             "knots nor n_coefficients)")
        size = int(np.prod(surface.n_elements))
        make = lambda c: ElementField(c, name=label)   # noqa: E731
    if (d.coefficients is None) == (d.initial is None):
        raise ValueError(f"{label}.coefficients: give the initial coefficients or one initial value, not both")
    c = np.full(size, d.initial) if d.coefficients is None else np.asarray(d.coefficients, dtype=float)
    try:
        return make(c)
    except ValueError as exc:
        raise ValueError(f"{label}.{'coefficients' if 'coefficients' in str(exc) else 'knots'}: "
                         f"{str(exc).split(': ', 1)[-1]}") from None
