"""Seed example 9.1: transient swelling of a gel sheet pinned at one edge, solvent at the other.

The case is examples/scenarios/seed_9_1.toml (loaded here; `gelshell run` runs the same file):
sheet H x W = 10 mm (X1, from the pinned edge to the solvent edge) x 20 mm, thickness T = 1 mm
(the paper gives none; FORMULATION F9.7), 10 x 20 quadratic elements (the paper's 20 x 10),
seed gel parameters, phi0 = 0.999 (F9.2), mu_bar(t) = mu0 + (mu_i - mu0) exp(-t/t_d) with
mu0 = 0, t_d = 300 s (F9.1).  The pinned edge X1 = 0 has all displacement components fixed;
the other edges are traction-free and, except the solvent edge X1 = H, flux-free.

Writes out/seed_9_1.json (profiles, step statistics) and out/seed_9_1_profiles.png (phi and
volume swelling ratio along the centre line at 1, 2, 4, 5, 6 h).

    python examples/seed_9_1_sheet.py --backend taichi
"""
from seed_common import example_parser, run_seed

from gelkernels.inverse.problems import build_seed_9_1, seed_scenario

PAPER = {"phi_eq": 0.3217, "lambda_eq": 3.1080}


def build(backend, device, n1=None, n2=None):
    """The model of examples/scenarios/seed_9_1.toml (gelkernels.inverse.problems.build_seed_9_1, also
    the inverse problem; None keeps the file's element counts)."""
    return build_seed_9_1(None, backend=backend, device=device, n1=n1, n2=n2)


def main(argv=None):
    ap = example_parser(__doc__)
    a = ap.parse_args(argv)
    return run_seed(build(a.backend, a.device), seed_scenario("seed_9_1"), PAPER, a.out, build=build,
                    linear=a.linear)[0]


if __name__ == "__main__":
    raise SystemExit(main())
