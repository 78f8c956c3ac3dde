"""Wall time of one inverse run (FORMULATION F10) on this machine, serial vs process pool.

The well-posed mu0 identification on the seed 9.1 sheet (warp:cpu, one thread per solve):
target -200 J/mol, start 10 % off, measurements at 1 h, beta = 0, paper's stopping rule; once
with the forward solves of each gradient batch in this process, once in a 2-worker process pool
(`executor="process"`; the pool is started and the workers' kernels loaded before the clock
starts, with one warm-up batch).  Also a two-variable run (3 solves per batch).  Writes
benchmarks/results/inverse_<hostname>.json.

    python benchmarks/bench_inverse.py           # 10 x 20 mesh (the seed mesh), ~5 min on 2 cores
    python benchmarks/bench_inverse.py --quick   # 5 x 10 mesh
"""
import argparse
import json
import socket
import time

from _common import RESULTS, header

from gelkernels.inverse import (
    DesignVariable,
    ForwardProblem,
    invert,
    run_batch,
    synthetic,
)

MU0 = -2.0e5


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    opts = {"n1": 5, "n2": 10} if a.quick else {"n1": 10, "n2": 20}
    p = ForwardProblem("seed_9_1", output_times=(3600.0,), options=opts)
    cases = {
        "mu0": ({"model.mu0": MU0}, [DesignVariable("model.mu0", 1.1 * MU0, 2 * MU0, 0.5 * MU0)]),
        "mu0+bc.u1.x": ({"model.mu0": MU0, "bc.u1.x": 0.5},
                        [DesignVariable("model.mu0", 1.1 * MU0, 2 * MU0, 0.5 * MU0),
                         DesignVariable("bc.u1.x", 0.45, 0.1, 1.0)]),
    }
    out = header(problem={"builder": "seed_9_1", "mesh": opts, "t_meas_s": 3600.0, "backend": p.backend,
                          "threads_per_solve": p.threads}, runs=[])
    run_batch(p, [{"model.mu0": MU0}, {"model.mu0": 1.01 * MU0}], executor="process", max_workers=2)  # warm pool
    for name, (truth, design) in cases.items():
        meas, _ = synthetic(p, truth, 0.5, seed=3)
        for ex in ("serial", "process"):
            t0 = time.perf_counter()
            r = invert(p, design, meas, components="xy", executor=ex, max_workers=2)
            wall = time.perf_counter() - t0
            row = {"case": name, "executor": ex, "wall_s": wall, "iterations": r.iterations,
                   "n_forward": r.n_forward, "values": r.values, "s_per_iteration": wall / r.iterations}
            out["runs"].append(row)
            print(json.dumps(row), flush=True)
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"inverse{'_quick' if a.quick else ''}_{socket.gethostname()}.json"
    path.write_text(json.dumps(out, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
