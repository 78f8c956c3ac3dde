"""Seed example 9.4: a clamped gel disk swelling from its edge while its centre is lifted.

The case is examples/scenarios/seed_9_4.toml (loaded here, with the centre's end displacement
u set per run; `gelshell run` runs the file with u = 4 mm).  Disk R = 10 mm, T = 1 mm (dry; the initial state is swollen to phi0 = 0.999), seed gel
parameters, one collapsed-centre patch of 16 x 16 quadratic elements (the exact circle's C0
joins and the seam are coupled C1 by Lagrange multipliers; C1 is lost only at the centre).  The
outer edge is clamped and touches the solvent (mu_bar(t), F8).  The vertical displacement of
the centre control point and of its first ring is prescribed, u_A(t) = u t / 1 h, their
in-plane displacements held at zero (the paper
gives the end values u = 3.2, 3.6, 4 mm, not the time program; a linear ramp is our reading),
which also keeps the tangent plane at the centre horizontal.  Outputs: the vertical reaction at
the clamped edge B vs u_A (paper Fig. 15b) and the shapes at 20, 40, 50, 60 min coloured by phi.

Writes out/seed_9_4_u<u>.json, out/seed_9_4_u<u>_shapes.png, out/seed_9_4_force_displacement.png.

    python examples/seed_9_4_disk.py --backend taichi
"""
import numpy as np
from seed_common import example_parser
from seed_disks import force_displacement_figure, run_disk

from gelkernels.inverse.disk_problems import seed_9_4_scenario
from gelkernels.scenario import build_model

U_VALUES = (3.2, 3.6, 4.0)
SHAPE_MIN = (20, 40, 50, 60)


def build(backend, device, u_max, t_ramp=None, n=None, radius=None):
    """The 9.4 model of examples/scenarios/seed_9_4.toml with the centre lifted to u_max [mm]
    (gelkernels.inverse.disk_problems.seed_9_4_scenario, also the inverse problem; None keeps
    the file's value); returns (scenario, model)."""
    scn = seed_9_4_scenario({"load.u": u_max}, n=n, t_ramp=t_ramp, radius=radius)
    return scn, build_model(scn, backend=backend, device=device)


def main(argv=None):
    ap = example_parser(__doc__)
    ap.add_argument("--n", type=int, default=None, help="elements per direction (default the scenario's 16)")
    a = ap.parse_args(argv)
    curves, rc = {}, 0
    for u in U_VALUES:
        scn, m = build(a.backend, a.device, u, n=a.n)
        out, res = run_disk(m, scn, f"seed_9_4_u{u:g}", [60.0 * t for t in SHAPE_MIN], a.out)
        curves[f"u = {u:g} mm"] = out["force_displacement"]
        F = np.array(out["force_displacement"]["F_B_N"])
        print(f"u = {u:g} mm: {out['steps']} steps, {out['failed_steps']} failed, {out['wall_s']:.1f} s; "
              f"F_B from {F[0]:.4g} N, max {F.max():.4g} N at u_A = "
              f"{out['force_displacement']['u_A_mm'][int(F.argmax())]:.3g} mm, end {F[-1]:.4g} N")
        rc |= 0 if res.completed else 1
    force_displacement_figure(curves, f"{a.out}/seed_9_4_force_displacement.png")
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
