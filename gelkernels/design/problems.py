"""Shape-design problems shipped with the package (docs/design.md, "The dome"): builders shared
by the examples, the tests and the benchmarks (one source).

`dome(...)`: a thin flat gel disk (radius R, thickness T of the initial configuration, the gel
swollen to phi0 = 0.999 as F3 says, so T is nearly the dry thickness) in a bath at mu0 = 0,
designed by a radial shear-modulus field G(r) (a quadratic B-spline in r with `n_coeffs`
coefficients on uniform knots) to swell into a spherical cap of radius of curvature rho.  One
collapsed-centre patch (n_u circumferential x n_v radial quadratic elements) with the pole
constraint; the centre is fixed, the first ring's z is held (the tangent plane at the pole is
horizontal) and one ring node's y (no spin).  A follower pressure of 1e-6 MPa during the first
3 t_d of the swelling (gone by 6 t_d) picks the branch; the objective factors out rigid motions
(targets.ShapeObjective, align='rigid'), so the dome and its mirror image score alike.
"""
from dataclasses import dataclass

import numpy as np

from .regularization import smoothness
from .shape import ShapeDesign
from .targets import ShapeObjective, SphereTarget
from ..model.fields import RadialField
from ..model.materials import Gel
from ..model.multipatch import MultiPatchGelModel
from ..nurbs.geometry import disk_collapsed_centre


@dataclass
class DomeProblem:
    """The design problem and what the dome's checks need: radius R [mm], initial thickness T
    [mm], target radius of curvature rho [mm], the gel, the target and the objective."""

    design: ShapeDesign
    R: float
    T: float
    rho: float
    gel: Gel
    objective: ShapeObjective


def dome(R=10.0, T=0.2, rho=25.0, n_u=16, n_v=8, n_coeffs=100, G_start=(0.15, 0.4), bounds=(0.05, 0.6),
         smooth=1e-3, backend=None, device=None, threads=None):
    """The dome design problem (module docstring); G_start: the initial G(r), linear from the
    centre to the rim [MPa]; bounds on every coefficient [MPa]; smooth: weight of the H1
    smoothness of G(r) (regularization.smoothness)."""
    if not (isinstance(n_coeffs, int) and n_coeffs >= 3):
        raise ValueError(f"n_coeffs must be an integer >= 3, got {n_coeffs!r}")
    gel = Gel(0.1, 0.1)
    m = MultiPatchGelModel([disk_collapsed_centre(R, p=2, q=2, n_u=n_u, n_v=n_v)], gel, T, phi0=0.999, mu0=0.0,
                           backend=backend, device=device, threads=threads)
    m.pole_constraint((0, "v0"))
    centre, ring = m.pole_nodes((0, "v0"))
    m.fix_nodes(centre, "xyz")
    m.fix_nodes(ring, "z")
    m.fix_nodes([ring[np.argmax(m.disc.X[ring, 0])]], "y")
    m.add_pressure(1e-6, elements=m.patch_elements([0]), history=([0.0, 3 * m.t_d, 6 * m.t_d], [1.0, 1.0, 0.0]))
    knots = np.r_[0.0, 0.0, np.linspace(0.0, R, n_coeffs - 1), R, R]
    field = RadialField(2, knots, np.linspace(G_start[0], G_start[1], n_coeffs), name="fields.shear_modulus")
    weights = m.disc.wq * m.disc.ref[..., 6]
    objective = ShapeObjective(SphereTarget((0.0, 0.0, -rho), rho), m.disc.R, m.disc.conn, weights,
                               n_cp=m.disc.n_nodes, align="rigid")
    design = ShapeDesign(m, {"shear_modulus": field}, {"shear_modulus": bounds}, objective,
                         {"shear_modulus": smoothness(field, weight=smooth)})
    return DomeProblem(design, R, T, rho, gel, objective)


def dome_metric_check(problem, field, n=200):
    """The dome's independent check (docs/design.md, "The metric reference"): the designed G(r)
    against the G(r) whose free-swelling metric is the cap's, for the conformal scale r_s that
    best fits the design's own free-swelling stretch.  Returns a dict: r_s [mm], the cap angle
    [rad], the area-weighted RMS and the maximum of (G_design - G_ref)/G_ref over r in [0.1 R, R]
    (the centre, where G hardly moves the shape, left out), and the same for the stretch."""
    from .metric_reference import (cap_angle, fit_stereographic_scale, free_swelling_stretch,
                                   shear_modulus_for_cap)

    gel, R, rho = problem.gel, problem.R, problem.rho
    lam0 = problem.design.model.phi0 ** (-1.0 / 3.0)
    r = np.linspace(0.1 * R, R, n)
    G = field.basis_matrix(r) @ field.coefficients
    stretch = np.array([free_swelling_stretch(g, gel.chi, gel.RT, gel.omega) for g in G]) / lam0
    r_s = fit_stereographic_scale(r, stretch, rho, weights=r)
    G_ref = shear_modulus_for_cap(r, R, rho, gel.chi, gel.RT, gel.omega, lambda0=lam0, r_s=r_s)
    from .metric_reference import stereographic_stretch

    s_ref = stereographic_stretch(r, rho, r_s)
    dG, ds = (G - G_ref) / G_ref, (stretch - s_ref) / s_ref
    w = r / r.sum()
    return {"r_s": float(r_s), "cap_angle": float(cap_angle(R, r_s)), "G_rms": float(np.sqrt(w @ dG ** 2)),
            "G_max": float(np.abs(dG).max()), "stretch_rms": float(np.sqrt(w @ ds ** 2)),
            "stretch_max": float(np.abs(ds).max()), "r": r, "G": G, "G_ref": G_ref}


@dataclass
class SaddleProblem:
    """The saddle design problem: half-side a [mm] of the square, initial thickness T [mm],
    target principal radius rho [mm], the gel, the objective."""

    design: ShapeDesign
    a: float
    T: float
    rho: float
    gel: Gel
    objective: ShapeObjective


def saddle(a=10.0, T=0.2, rho=40.0, n=13, n_field=10, G_start=(0.4, 0.15), bounds=(0.05, 0.6), smooth=1e-3,
           backend=None, device=None, threads=None):
    """A flat gel square [-a, a]^2 (one patch, n x n quadratic elements, n odd) designed by a
    tensor-product B-spline G(x, y) with n_field x n_field coefficients to swell into the saddle
    z = (x^2 - y^2)/(2 rho) (rigid motions factored out).  The centre control point is fixed, the
    z of its two neighbours along x and the y of one of them (no rigid motion); G starts
    decreasing with the radius (G_start: centre, corner values [MPa]), which makes the metric
    hyperbolic; opposite follower pressures on the x-edge and y-edge element rows during the first
    3 t_d (gone by 6 t_d) start the saddle branch."""
    from ..model.fields import SplineField
    from ..model.gel import GelModel
    from ..nurbs.geometry import rectangle
    from ..nurbs.knots import open_uniform
    from .targets import saddle as saddle_target

    if not (isinstance(n, int) and n >= 3 and n % 2 == 1):
        raise ValueError(f"n must be an odd integer >= 3 (a control point at the centre), got {n!r}")
    gel = Gel(0.1, 0.1)
    m = GelModel(rectangle(2 * a, 2 * a, nx=n, ny=n, origin=(-a, -a, 0.0)), gel, T, phi0=0.999, mu0=0.0,
                 backend=backend, device=device, threads=threads)
    X = m.disc.X
    c = int(np.argmin(np.linalg.norm(X, axis=1)))
    if np.linalg.norm(X[c]) > 1e-9 * a:
        raise ValueError("saddle: no control point at the centre")
    nb = np.argsort(np.linalg.norm(X - X[c], axis=1))[1:5]
    ax = nb[np.abs(X[nb, 1]) < 1e-9 * a]
    m.fix_nodes([c], "xyz")
    m.fix_nodes(ax, "z")
    m.fix_nodes(ax[:1], "y")
    centres = np.einsum("ega,eai->ei", m.disc.R, X[m.disc.conn]) / m.disc.R.shape[1]
    xe = np.nonzero(np.abs(centres[:, 0]) > a * (1 - 2.0 / n))[0]
    ye = np.nonzero(np.abs(centres[:, 1]) > a * (1 - 2.0 / n))[0]
    hist = ([0.0, 3 * m.t_d, 6 * m.t_d], [1.0, 1.0, 0.0])
    m.add_pressure(1e-6, elements=xe, history=hist)
    m.add_pressure(-1e-6, elements=ye, history=hist)
    knots = open_uniform(n_field - 2, 2)
    g = np.linspace(0.0, 1.0, n_field)
    rr = np.hypot(*np.meshgrid(2 * g - 1, 2 * g - 1, indexing="ij")) / np.sqrt(2.0)
    field = SplineField(2, 2, knots, knots, G_start[0] + (G_start[1] - G_start[0]) * rr ** 2,
                        name="fields.shear_modulus")
    weights = m.disc.wq * m.disc.ref[..., 6]
    objective = ShapeObjective(saddle_target(rho), m.disc.R, m.disc.conn, weights, n_cp=m.disc.n_nodes,
                               align="rigid")
    design = ShapeDesign(m, {"shear_modulus": field}, {"shear_modulus": bounds}, objective,
                         {"shear_modulus": smoothness(field, weight=smooth)})
    return SaddleProblem(design, a, T, rho, gel, objective)


def bilayer_strip(gel0, gel1, fraction0=0.5, sublayers=1, length=4.0, width=0.4, T=0.1, nx=15, backend=None,
                  device=None, threads=None):
    """A flat, free gel strip [-length/2, length/2] x [-width/2, width/2] (initial thickness T, the gel
    swollen to phi0 = 0.999; nx x 1 quadratic elements, nx odd) of two layers through the thickness
    (FORMULATION F4.1): gel0 at the bottom (fraction0 of the dry thickness), gel1 on top, each
    split into `sublayers` identical layers; every mu dof in the bath at mu0 = 0 (steady state:
    design.equilibrium.steady_state).  Rigid motions: the centre control point is fixed, the y
    and z of its neighbour along x and the z of its neighbour along y (the strip curls freely)."""
    from ..model.gel import GelModel
    from ..model.materials import Laminate, Layer
    from ..nurbs.geometry import rectangle
    from .equilibrium import bathe

    if not (isinstance(nx, int) and nx >= 3 and nx % 2 == 1):
        raise ValueError(f"nx must be an odd integer >= 3 (a control point at the centre), got {nx!r}")
    if not (isinstance(sublayers, int) and sublayers >= 1):
        raise ValueError(f"sublayers must be an integer >= 1, got {sublayers!r}")
    f0, f1 = fraction0 / sublayers, (1.0 - fraction0) / sublayers
    lam = Laminate(tuple(Layer(f0, gel0) for _ in range(sublayers)) + tuple(Layer(f1, gel1) for _ in range(sublayers)))
    m = GelModel(rectangle(length, width, nx=nx, ny=1, origin=(-length / 2, -width / 2, 0.0)), lam, T, phi0=0.999,
                 mu0=0.0, backend=backend, device=device, threads=threads)
    X = m.disc.X
    c = int(np.argmin(np.linalg.norm(X, axis=1)))
    nb = np.argsort(np.linalg.norm(X - X[c], axis=1))[1:5]
    ax = nb[np.abs(X[nb, 1]) < 1e-9 * length]
    ay = nb[np.abs(X[nb, 0]) < 1e-9 * length]
    m.fix_nodes([c], "xyz")
    m.fix_nodes(ax[:1], "yz")
    m.fix_nodes(ay[:1], "z")
    return bathe(m)


@dataclass
class BilayerCurlProblem:
    """The bilayer curl design problem: target radius rho [mm], the strip's initial length [mm]
    and thickness T [mm], the bottom layer's gel, the objective."""

    design: ShapeDesign
    rho: float
    length: float
    T: float
    gel0: Gel
    objective: ShapeObjective


def bilayer_curl(rho=8.0, length=4.0, width=0.4, T=0.1, nx=21, G0=0.1, chi=0.1, G_start=0.105, bounds=(0.05, 0.3),
                 smooth=1e-3, backend=None, device=None, threads=None):
    """A free flat bilayer strip (`bilayer_strip`: halves of the dry thickness, bottom G0, top
    G_start, both chi; nx x 1 elements) whose top layer's shear modulus, one value per element
    along the strip (an ElementField named layers.1.shear_modulus, FORMULATION F4.1), is designed
    so that its steady state in the bath (mu0 = 0) curls onto a circular arc of radius rho
    (docs/design.md, "The bilayer curl").  An isotropic mismatch curls a narrow strip
    spherically (b_22/a_22 = b_11/a_11), so the target is the sphere of radius rho; the BCs fix the
    rigid motions of the solve and the objective factors them out (align='rigid': the BCs hold a
    control-polygon leg, not the strip's centre, level).  G_start > G0 starts the strip curled
    towards the top (at G_start = G0 it is flat and, rigid motions factored out, the objective is
    even in the curvature: no gradient).  bounds on every coefficient [MPa]; smooth: weight of
    the element graph Laplacian of the field (regularization.smoothness)."""
    from ..model.fields import ElementField

    m = bilayer_strip(Gel(G0, chi), Gel(G_start, chi), length=length, width=width, T=T, nx=nx, backend=backend,
                      device=device, threads=threads)
    name = "layers.1.shear_modulus"
    field = ElementField(np.full(nx, float(G_start)), name=f"fields.{name}")
    weights = m.disc.wq * m.disc.ref[..., 6]
    objective = ShapeObjective(SphereTarget((0.0, 0.0, rho), rho), m.disc.R, m.disc.conn, weights,
                               n_cp=m.disc.n_nodes, align="rigid")
    design = ShapeDesign(m, {name: field}, {name: bounds}, objective,
                         {name: smoothness(field, weight=smooth, grid=(nx, 1))})
    return BilayerCurlProblem(design, rho, length, T, Gel(G0, chi), objective)


def bilayer_curl_check(problem, field):
    """The bilayer curl's closed-form check (docs/verification.md, "Bilayer curl"): the top
    layer's G that curls the strip to 1/rho by the two-layer balance (drained stretching,
    bending at each layer's phi: the model's moduli, design/bilayer.py) and by Timoshenko's
    formula with the drained moduli (classical), against the designed field's median coefficient
    (the ends compensate the free edges).  Returns a dict of the three G [MPa] and the contrasts
    delta = G_top/G_bottom - 1."""
    from scipy.optimize import brentq

    from .bilayer import bilayer_reference

    g0 = problem.gel0
    t = 0.5 * problem.design.model.section.dry_thickness

    def top_for(key):
        return brentq(lambda G: bilayer_reference(g0, Gel(G, g0.chi), t, t)[key] - 1.0 / problem.rho,
                      g0.shear_modulus * (1.0 + 1e-9), 10.0 * g0.shear_modulus, xtol=1e-14)

    out = {"design": float(np.median(field.coefficients)), "balance": top_for("model"),
           "timoshenko": top_for("timoshenko")}
    out.update({f"delta_{k}": v / g0.shear_modulus - 1.0 for k, v in list(out.items())})
    return out


def strip_curvature(model, z):
    """The strip's curvature along its length [1/mm]: the median over the quadrature points of
    b_11 / a_11 of the mid-surface of state z (F2), and its spread (max - min)."""
    d, x = model.disc, np.asarray(z, dtype=float)[:, :3]
    a1 = np.einsum("ega,eai->egi", d.dR[..., 0], x[d.conn])
    a2 = np.einsum("ega,eai->egi", d.dR[..., 1], x[d.conn])
    x11 = np.einsum("ega,eai->egi", d.ddR[..., 0], x[d.conn])
    n = np.cross(a1, a2)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    k = np.abs(np.einsum("egi,egi->eg", x11, n) / np.einsum("egi,egi->eg", a1, a1))
    return float(np.median(k)), float(np.ptp(k))
