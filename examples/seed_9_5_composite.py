"""Seed example 9.5: a composite gel disk (inner disk r = 5 mm, annulus 5-12 mm, dry sizes)
of nine NURBS patches, swelling from its clamped outer edge under a lateral pressure on the
inner disk.

The case is examples/scenarios/seed_9_5.toml (loaded here; `gelshell run` runs the same file).
Layout: three 120-degree sectors x (inner disk 0-5 mm with a collapsed centre, rings 5-8.5 mm
and 8.5-12 mm): nine rational quadratic patches, each an exact Bezier patch refined into
elements; interfaces merged (C0) and coupled C1 by Lagrange multipliers (docs/multipatch.md);
the centre is shared by the three inner patches and carries the pole constraint.  Thickness
1 mm, seed gel parameters.  The outer edge is clamped and touches the solvent (mu_bar(t), F8).
A follower pressure q = 5e-3 N/mm^2 acts on the inner disk, ramped linearly over the first
`ramp` seconds (600 s; the paper does not give its time program).  Outputs: the vertical
reaction at the clamped edge B vs the vertical displacement of the centre A (paper Fig. 18b)
and the shapes at 30, 40, 50, 60 min coloured by phi.

Writes out/seed_9_5.json, out/seed_9_5_shapes.png, out/seed_9_5_force_displacement.png.

    python examples/seed_9_5_composite.py --backend taichi
"""
import numpy as np
from seed_common import example_parser
from seed_disks import force_displacement_figure, run_disk

from gelkernels.inverse.disk_problems import seed_9_5_scenario
from gelkernels.scenario import build_model

SHAPE_MIN = (30, 40, 50, 60)


def build(backend, device, q=None, ramp=None, n_u=None, n_v=None):
    """The 9.5 model of examples/scenarios/seed_9_5.toml (gelkernels.inverse.disk_problems.
    seed_9_5_scenario, also the inverse problem; None keeps the file's pressure q, ramp and
    elements); returns (scenario, model)."""
    scn = seed_9_5_scenario(None if q is None else {"load.q": q}, n_u=n_u, n_v=n_v, ramp=ramp)
    return scn, build_model(scn, backend=backend, device=device)


def pressure_resultant(m, z, t):
    """Vertical resultant [N] of the pressure loads at state z, time t."""
    R = np.zeros(m.block * m.disc.n_nodes)
    for load, fn in m.surface_loads:
        load.add(z, fn(t), R, None)
    return float(-R[2::m.block].sum())


def main(argv=None):
    ap = example_parser(__doc__)
    a = ap.parse_args(argv)
    scn, m = build(a.backend, a.device)
    out, res = run_disk(m, scn, "seed_9_5", [60.0 * t for t in SHAPE_MIN], a.out,
                        extra=lambda mm, rr: {"pressure_resultant_N": [pressure_resultant(mm, z, t)
                                                                       for t, z in zip(rr.times, rr.states)]})
    q = abs(scn.loads.pressure[0].value)
    force_displacement_figure({f"q = {q:g} N/mm^2": out["force_displacement"]},
                              f"{a.out}/seed_9_5_force_displacement.png")
    F = np.array(out["force_displacement"]["F_B_N"])
    print(f"9.5: {out['steps']} steps, {out['failed_steps']} failed, {out['wall_s']:.1f} s; u_A at 1 h "
          f"{out['force_displacement']['u_A_mm'][-1]:.3f} mm; F_B from {F[0]:.4g} to {F[-1]:.4g} N "
          f"(extreme {F[np.argmax(np.abs(F))]:.4g} N)")
    return 0 if res.completed else 1


if __name__ == "__main__":
    raise SystemExit(main())
