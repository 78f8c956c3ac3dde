"""Seed example 9.1 end to end (6 h, 10 x 20 quadratic elements) per backend configuration.

Runs examples/seed_9_1_sheet.py in a subprocess per configuration (--repeats times, the first
from an empty kernel cache, so the first run includes compilation) and records its wall time,
time steps and Newton iterations from the example's JSON.

    python benchmarks/bench_seed_forward.py --configs taichi:cpu warp:cpu taichi:cuda warp:cuda
    python benchmarks/bench_seed_forward.py --configs warp:cuda --linear cudss

Writes benchmarks/results/seed_forward<tag>_<hostname>.json.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from _common import REPO, cpu_monitor, fresh_kernel_caches, header, write_results


def run_once(spec, out, linear=None):
    name, _, device = spec.partition(":")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, str(REPO / "examples" / "seed_9_1_sheet.py"), "--backend", name,
                           "--device", device or "cpu", "--out", out] + (["--linear", linear] if linear else []),
                          capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"{spec} failed:\n{proc.stderr[-3000:]}")
    with open(os.path.join(out, "seed_9_1.json")) as f:
        res = json.load(f)
    return {"process_wall_s": wall, "solve_wall_s": res["wall_s"], "steps": res["steps"],
            "newton_total": res["newton_total"], "failed_steps": res["failed_steps"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--configs", nargs="+", default=["taichi:cpu", "warp:cpu"])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--linear", nargs="+", default=["direct"],
                    help="the example's --linear, one or several: per configuration the first runs "
                         "cold, then each takes its turn in every warm round (default: direct)")
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    os.environ.setdefault("GELSHELL_TAICHI_LOG", "error")
    configs = []
    for spec in args.configs:
        runs, monitor = {lin: [] for lin in args.linear}, {}
        with cpu_monitor(monitor), fresh_kernel_caches(), tempfile.TemporaryDirectory() as out:
            runs[args.linear[0]].append(run_once(spec, out, args.linear[0]))
            for _ in range(max(args.repeats - 1, 1 if len(args.linear) > 1 else 0)):
                for lin in args.linear:
                    runs[lin].append(run_once(spec, out, lin))
        for k, lin in enumerate(args.linear):
            cold = runs[lin][0] if k == 0 else None
            warm = runs[lin][1:] if k == 0 else runs[lin]
            warm = warm or runs[lin]
            row = {"config": spec, "linear": lin, "runs": runs[lin],
                   "cold_process_wall_s": cold["process_wall_s"] if cold else None,
                   "median_solve_wall_s": statistics.median(r["solve_wall_s"] for r in warm),
                   "cpu_monitor": monitor}
            configs.append(row)
            coldtxt = f" (cold process {cold['process_wall_s']:.1f} s)" if cold else ""
            print(f"{spec} {lin}: solve {row['median_solve_wall_s']:.2f} s{coldtxt}, "
                  f"{runs[lin][-1]['steps']} steps, {runs[lin][-1]['newton_total']} Newton iterations", flush=True)
    payload = dict(header(benchmark="seed_forward"), problem="examples/seed_9_1_sheet.py (6 h)",
                   timing="solve wall from the example's JSON; first run of each config from an empty "
                          "kernel cache, median over the others", configs=configs)
    print("written", write_results("seed_forward" + args.tag, payload))


if __name__ == "__main__":
    main()
