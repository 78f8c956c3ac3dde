"""Seed example 9.1: transient swelling of a gel sheet pinned at one edge, solvent at the other.

Sheet H x W = 10 mm (X1, from the pinned edge to the solvent edge) x 20 mm, thickness T = 1 mm
(the paper gives none; FORMULATION F9.7), 10 x 20 quadratic elements (the paper's 20 x 10),
G = 0.1 MPa, chi = 0.1, Omega = 1e-4 m^3/mol, D = 5e-9 m^2/s, 298 K, phi0 = 0.999 (F9.2),
mu_bar(t) = mu0 + (mu_i - mu0) exp(-t/t_d) with mu0 = 0, t_d = 300 s (F9.1).  The pinned edge
X1 = 0 has all displacement components fixed; the other edges are traction-free and, except
the solvent edge X1 = H, flux-free.

Writes out/seed_9_1.json (profiles, step statistics) and out/seed_9_1_profiles.png (phi and
volume swelling ratio along the centre line at 1, 2, 4, 5, 6 h).

    python examples/seed_9_1_sheet.py --backend taichi
"""
import argparse
import json
import os
import time

import numpy as np
from scipy.optimize import brentq

from gelkernels.gel_model import GelModel
from gelkernels.materials import Gel
from gelkernels.nurbs.element_data import element_basis
from gelkernels.nurbs.geometry import rectangle
from gelkernels.units import J_PER_MOL
from solvers.transient import solve_transient

HOURS = (1, 2, 4, 5, 6)
PAPER = {"phi_eq": 0.3217, "lambda_eq": 3.1080}


def build(backend, device, n1=10, n2=20):
    gel = Gel(shear_modulus=0.1, chi=0.1, temperature=298.0, omega=1.0e5, diffusivity=5.0e-3)
    m = GelModel(rectangle(10.0, 20.0, nx=n1, ny=n2), gel, 1.0, phi0=0.999, mu0=0.0, t_d=300.0,
                 backend=backend, device=device)
    m.fix("u0", "xyz")            # pinned edge X1 = 0
    m.solvent_contact("u1")       # solvent at X1 = H
    return m


def centre_line(m, phi):
    """phi at the quadrature points nearest the centre line v = 1/2, ordered along X1/H."""
    pts = element_basis(m.surface).uv.reshape(-1, 2)
    near = np.abs(pts[:, 1] - 0.5) <= np.abs(pts[:, 1] - 0.5).min() + 1e-12
    order = np.argsort(pts[near, 0])
    return pts[near, 0][order], phi.reshape(-1)[near][order]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default=None)
    ap.add_argument("--device", default=None)
    ap.add_argument("--out", default="out")
    a = ap.parse_args(argv)
    m = build(a.backend, a.device)
    t0 = time.perf_counter()
    res = solve_transient(m, 6 * 3600.0, output_times=[h * 3600.0 for h in HOURS], dt0=5.0, dt_max=600.0)
    wall = time.perf_counter() - t0
    os.makedirs(a.out, exist_ok=True)
    gel = m.material
    # equilibria of this model (F9.6): free swelling and thickness-only swelling at mu0 = 0
    phi_free = brentq(gel.mu_free, 1e-6, 1 - 1e-9, xtol=1e-15)
    out = {**res.info, "completed": res.completed, "message": res.message, "wall_s": wall,
           "steps": len(res.step_log), "newton_total": int(sum(s[2] for s in res.step_log)),
           "mu_i_J_per_mol": m.mu_i / J_PER_MOL, "equilibrium_free": {"phi": phi_free, "lambda": phi_free ** (-1 / 3)},
           "paper": PAPER, "profiles": {}}
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for h, phi in zip(HOURS, res.phi):
        up, php = centre_line(m, phi)
        out["profiles"][f"{h}h"] = {"X1_over_H": up.tolist(), "phi": php.tolist()}
        ax[0].plot(up, php, label=f"{h} h")
        ax[1].plot(up, 1 / php, label=f"{h} h")
    ax[0].axhline(phi_free, ls="--", c="k", lw=0.8, label="free-swelling equilibrium")
    ax[0].set(xlabel="X1/H", ylabel="polymer fraction phi")
    ax[1].set(xlabel="X1/H", ylabel="volume swelling ratio J = 1/phi")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "seed_9_1_profiles.png"), dpi=110)
    plt.close(fig)
    with open(os.path.join(a.out, "seed_9_1.json"), "w") as f:
        json.dump(out, f, indent=1)
    print(f"9.1 on {res.info['backend']}:{res.info['device']}: {len(res.step_log)} steps, "
          f"{out['newton_total']} Newton iterations, {wall:.1f} s; completed={res.completed}")
    if res.phi:
        print(f"phi at 6 h: min {res.phi[-1].min():.4f} max {res.phi[-1].max():.4f}; "
              f"free-swelling equilibrium of this model {phi_free:.5f} (paper's 9.1 value {PAPER['phi_eq']})")
    return 0 if res.completed else 1


if __name__ == "__main__":
    raise SystemExit(main())
