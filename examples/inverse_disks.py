"""The seed paper's inverse problems on the disks (sections 9.4, 9.5; FORMULATION F10): identify
the dry-state chemical potential mu_i (target -14392.9 J/mol) together with the prescribed
centre displacement u of 9.4 (target 1.8 mm) or the lateral pressure q of 9.5 (target
5e-3 N/mm^2, the forward example's load) from u and mu at every control point at 1 h.

Data u_meas = u_forw (1 + 0.01 eta), eta ~ U[-0.5, 0.5] (seeded), the same for mu; starts
10 % off the targets, prior = start, beta = 0 (the data alone; the paper's beta = 1e3 and 5e9
weigh its own scaling of gamma and are not transferable); MMA, forward differences with
Delta s = 0.01 s as batches in a process pool; stopping rule |L_i - L_{i-1}| / L_0 <= 1e-5
(the paper's 1e-3 stops after the load is fitted, tests/test_inverse_disks.py), cap 25
iterations.  The paper gives the identified u and q but not their targets: 1.8 mm is our
reading of u_inv = 1.796 mm; its q_inv = 1.0007e-6 N/mm^2 implies a load 5000 times smaller
than the forward example's, which would hardly move the disk, so q is compared by its relative
error only.  Meshes: the tests' coarse ones by default (9.4: 6 x 6; 9.5: 3 sectors x 3, 2+2+2),
--full for the examples' (16 x 16; 3 sectors x 6, 4+3+3).

Prints each value with its noise-implied sigma (identifiability report); writes
out/inverse_disks.json.

    python examples/inverse_disks.py            # coarse meshes, a few minutes on 2 cores
    python examples/inverse_disks.py --full
"""
import argparse
import os
import time

from inverse_common import write_json

from gelkernels.inverse import DesignVariable, ForwardProblem, invert, synthetic
from gelkernels.inverse.problems import seed_gel
from gelkernels.units import J_PER_MOL

MU_TAR = seed_gel().mu_free(0.999)        # -14392.9 J/mol in N mm/mol
PAPER = {"seed_9_4": {"mu_inv_J_per_mol": -14388, "load_inv": 1.796, "beta": 1e3, "iterations": 25},
         "seed_9_5": {"mu_inv_J_per_mol": -14408, "load_inv": 1.0007e-6, "beta": 5e9, "iterations": 20}}
CASES = {  # builder: (coarse options, full options, load path, target, bounds)
    "seed_9_4": ({"n": 6}, {"n": 16}, "load.u", 1.8, (0.5, 5.0)),
    "seed_9_5": ({"n_u": 3, "n_v": (2, 2, 2)}, {"n_u": 6, "n_v": (4, 3, 3)}, "load.q", 5.0e-3, (1.0e-3, 2.0e-2)),
}


def run_case(name, full, executor, seed=2026):
    coarse_opts, full_opts, load, target, (lo, up) = CASES[name]
    p = ForwardProblem(name, output_times=(3600.0,), options=full_opts if full else coarse_opts,
                       dt0=5.0, dt_max=300.0)
    truth = {"model.mu_i": MU_TAR, load: target}
    t0 = time.perf_counter()
    meas, _ = synthetic(p, truth, 0.5, seed=seed)
    design = [DesignVariable("model.mu_i", 1.1 * MU_TAR, 1.3 * MU_TAR, 0.7 * MU_TAR),
              DesignVariable(load, 1.1 * target, lo, up)]
    r = invert(p, design, meas, tol=1e-5, max_iter=25, executor=executor, target=truth, log=print)
    wall = time.perf_counter() - t0
    out = {"mesh": dict(p.options), "iterations": r.iterations, "stop_reason": r.stop_reason,
           "n_forward": r.n_forward, "wall_s": wall, "paper": PAPER[name], "correlation": r.correlation.tolist()}
    for k, t in truth.items():
        rep = r.identifiability[k]
        scale = J_PER_MOL if k == "model.mu_i" else 1.0
        out[k] = {"target": t / scale, "value": r.values[k] / scale, "sigma": rep["sigma"] / scale,
                  "sigma_fisher": rep["sigma_fisher"] / scale, "sensitivity": rep["sensitivity"],
                  "error_percent": 100 * abs(r.values[k] / t - 1),
                  "target_within_3_sigma": bool(abs(r.values[k] - t) <= 3 * rep["sigma"])}
        print(f"{name} {k}: {r.values[k] / scale:.6g} +- {rep['sigma'] / scale:.3g} (1 sigma), target "
              f"{t / scale:.6g}, error {out[k]['error_percent']:.3f} %, within 3 sigma: "
              f"{out[k]['target_within_3_sigma']}")
    print(f"{name}: {r.iterations} iterations ({r.stop_reason}), {r.n_forward} forward solves, {wall:.0f} s")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the examples' meshes")
    ap.add_argument("--case", default="all", choices=["all", *CASES])
    ap.add_argument("--executor", default="process", choices=["serial", "process"])
    ap.add_argument("--out", default="out")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    names = list(CASES) if a.case == "all" else [a.case]
    res = {n: run_case(n, a.full, a.executor) for n in names}
    write_json(os.path.join(a.out, "inverse_disks.json"), res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
