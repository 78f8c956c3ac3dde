"""Seed example 9.3: a simply supported curved strip in contact with the solvent at its ends.

The case is examples/scenarios/seed_9_3.toml (loaded here; `gelshell run` runs the same file):
strip L x W x T = 20 mm x 10 mm x 1 mm with a circular rise delta = 0.25 mm (dry state; the
initial state is that geometry swollen to phi0 = 0.999), 20 x 10 quadratic elements, seed gel
parameters.  Both ends (u = 0, 1) are pinned (all displacement components of the end rows fixed,
rotation free) and touch the solvent (mu_bar(t) of F8); the long edges are traction- and flux-free.
Swelling near the ends compresses the strip between its supports and it buckles out of plane.

Writes out/seed_9_3.json (with the midspan rise at each output time) and
out/seed_9_3_profiles.png.

    python examples/seed_9_3_arch.py --backend taichi
"""
import numpy as np
from seed_common import example_parser, run_seed

from gelkernels.inverse.problems import build_seed_9_3, seed_scenario

PAPER = {"phi_eq": 0.3666, "lambda_eq": 2.7277}
RISE = seed_scenario("seed_9_3").geometry.rise  # dry rise delta [mm]


def build(backend, device, n_u=None, n_v=None):
    """The model of examples/scenarios/seed_9_3.toml (gelkernels.inverse.problems.build_seed_9_3, also
    the inverse problem; None keeps the file's element counts)."""
    return build_seed_9_3(None, backend=backend, device=device, n_u=n_u, n_v=n_v)


def main(argv=None):
    ap = example_parser(__doc__)
    a = ap.parse_args(argv)
    m = build(a.backend, a.device)
    rc, res = run_seed(m, seed_scenario("seed_9_3"), PAPER, a.out, extra=midspan_rise, build=build, linear=a.linear)
    for t, w in zip(res.times, midspan_rise(m, res)["midspan_rise_mm"]):
        print(f"t = {t / 3600:.0f} h: midspan rise {w:.3f} mm ({w / RISE:.1f} x delta)")
    return rc


def midspan_rise(m, res):
    """Height of the strip's centre point above the supports at each output time."""
    rises = [float(m.deformed_surface(z[:, :3]).evaluate(np.array([0.5]), np.array([0.5]))[0, 2])
             for z in res.states]
    return {"midspan_rise_mm": rises, "initial_rise_mm": RISE}


if __name__ == "__main__":
    raise SystemExit(main())
