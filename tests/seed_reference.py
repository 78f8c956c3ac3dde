"""The seed cases 9.1-9.5 built directly through the model API (the Python builders the
package had before the scenario files became the one source, issue 12): the independent
reference that examples/scenarios/seed_9_*.toml must reproduce (tests/test_scenario_build.py)."""
import math

import numpy as np

from gelkernels.model.gel import GelModel, phi0_from_mu_i
from gelkernels.model.materials import Gel
from gelkernels.model.multipatch import MultiPatchGelModel
from gelkernels.nurbs.geometry import annulus, arched_strip, disk_collapsed_centre, rectangle


def _gel(mu_i=None):
    gel = Gel(shear_modulus=0.1, chi=0.1, temperature=298.0, omega=1.0e5, diffusivity=5.0e-3)
    phi0 = 0.999 if mu_i is None else phi0_from_mu_i(gel, mu_i)
    return gel, phi0


def seed_9_1(backend, n1=10, n2=20, mu_i=None):
    gel, phi0 = _gel(mu_i)
    m = GelModel(rectangle(10.0, 20.0, nx=n1, ny=n2), gel, 1.0, phi0=phi0, mu0=0.0, t_d=300.0, backend=backend,
                 mu_i=mu_i)
    m.fix("u0", "xyz")
    m.solvent_contact("u1")
    return m


def seed_9_2(backend, n=10):
    gel, phi0 = _gel()
    m = GelModel(rectangle(10.0, 10.0, nx=n, ny=n), gel, 1.0, phi0=phi0, backend=backend)
    m.symmetry("u0", "x")
    m.symmetry("v0", "y")
    m.fix_nodes([0], "z")
    m.solvent_contact("u1")
    m.solvent_contact("v1")
    return m


def seed_9_3(backend, n_u=20, n_v=10, mu_i=None):
    gel, phi0 = _gel(mu_i)
    lam0 = phi0 ** (-1.0 / 3.0)
    m = GelModel(arched_strip(20.0 * lam0, 0.25 * lam0, 10.0 * lam0, n_u=n_u, n_v=n_v), gel, lam0, phi0=phi0,
                 backend=backend, mu_i=mu_i)
    for side in ("u0", "u1"):
        m.fix(side, "xyz")
        m.solvent_contact(side)
    return m


def seed_9_4(backend, n=16, u=4.0, t_ramp=3600.0):
    gel, phi0 = _gel()
    lam0 = phi0 ** (-1.0 / 3.0)
    m = MultiPatchGelModel([disk_collapsed_centre(10.0 * lam0, p=2, q=2, n_u=n, n_v=n)], gel, lam0, phi0=phi0,
                           backend=backend)
    m.clamp((0, "v1"))
    m.solvent_contact((0, "v1"))
    centre, ring = m.pole_nodes((0, "v0"))
    m.fix_nodes(np.append(ring, centre), "xy")
    m.prescribe(np.append(ring, centre), "z", ([0.0, t_ramp], [0.0, u]))
    return m


def composite_disk_patches(radii=(0.0, 5.0, 8.5, 12.0), n_sectors=3, n_u=6, n_v=(4, 3, 3), scale=1.0):
    """Sectors x rings of exact rational quadratic annulus patches (u circumferential CCW,
    v radial outward); patch index = ring * n_sectors + sector (seed 9.5)."""
    pats = []
    for ring in range(len(radii) - 1):
        for k in range(n_sectors):
            s = annulus(scale * radii[ring], scale * radii[ring + 1], 2, 2, n_u, n_v[ring],
                        angle_deg=360.0 / n_sectors)
            a = 2 * math.pi * k / n_sectors
            c, si = math.cos(a), math.sin(a)
            P = s.P.copy()
            s.P[..., 0] = c * P[..., 0] - si * P[..., 1]
            s.P[..., 1] = si * P[..., 0] + c * P[..., 1]
            s.P[np.abs(s.P) < 1e-14 * scale * radii[-1]] = 0.0
            pats.append(s)
    return pats


def seed_9_5(backend, n_u=6, n_v=(4, 3, 3), q=5.0e-3, ramp=600.0):
    gel, phi0 = _gel()
    lam0 = phi0 ** (-1.0 / 3.0)
    m = MultiPatchGelModel(composite_disk_patches(n_u=n_u, n_v=n_v, scale=lam0), gel, lam0, phi0=phi0,
                           backend=backend)
    for k in range(3):
        m.clamp((6 + k, "v1"))
        m.solvent_contact((6 + k, "v1"))
    for k in range(3):
        m.pole_constraint((k, "v0"))
    m.add_pressure(-q, elements=m.patch_elements([0, 1, 2]), history=([0.0, ramp], [0.0, 1.0]))
    return m
