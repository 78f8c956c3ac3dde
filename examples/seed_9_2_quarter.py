"""Seed example 9.2: two-dimensional transient swelling of a square gel sheet (one quarter).

The case is examples/scenarios/seed_9_2.toml (loaded here; `gelshell run` runs the same file):
quarter ABCD of a 20 mm x 20 mm sheet (10 mm x 10 mm; the paper gives no size, FORMULATION
F9.7), thickness T = 1 mm, 10 x 10 quadratic elements, seed gel parameters, phi0 = 0.999.
Symmetry: the edge AB (x = 0) is fixed in X1 and AD (y = 0) in X2, with the first interior
control-point rows tied for zero slope; one corner holds z.  The outer edges BD and CD touch
the solvent (mu_bar(t) of F8) and are traction-free.

Writes out/seed_9_2.json and out/seed_9_2_profiles.png (phi and J = 1/phi along the symmetry
line y = 0 at 1, 2, 4, 5, 6 h).

    python examples/seed_9_2_quarter.py --backend taichi
"""
from seed_common import example_parser, run_seed

from gelkernels.inverse.problems import build_seed_9_2, seed_scenario

PAPER = {"phi_eq": 0.2870, "lambda_eq": 3.4848}


def build(backend, device, n=None):
    """The model of examples/scenarios/seed_9_2.toml (gelkernels.inverse.problems.build_seed_9_2, also
    the inverse problem; None keeps the file's element counts)."""
    return build_seed_9_2(None, backend=backend, device=device, n=n)


def main(argv=None):
    ap = example_parser(__doc__)
    a = ap.parse_args(argv)
    return run_seed(build(a.backend, a.device), seed_scenario("seed_9_2"), PAPER, a.out, v_line=0.0, xlabel="x / (L/2)",
                    build=build, linear=a.linear)[0]


if __name__ == "__main__":
    raise SystemExit(main())
