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
    ap.add_argument("--linear", default=None, help="the example's --linear (default: the scenario's, direct)")
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    os.environ.setdefault("GELSHELL_TAICHI_LOG", "error")
    configs = []
    for spec in args.configs:
        runs, monitor = [], {}
        with cpu_monitor(monitor), fresh_kernel_caches(), tempfile.TemporaryDirectory() as out:
            for _ in range(args.repeats):
                runs.append(run_once(spec, out, args.linear))
        warm = runs[1:] or runs
        row = {"config": spec, "linear": args.linear or "direct", "runs": runs, "cold_process_wall_s": runs[0]["process_wall_s"],
               "median_solve_wall_s": statistics.median(r["solve_wall_s"] for r in warm),
               "cpu_monitor": monitor}
        configs.append(row)
        print(f"{spec}: solve {row['median_solve_wall_s']:.2f} s (cold process {row['cold_process_wall_s']:.1f} s), "
              f"{runs[-1]['steps']} steps, {runs[-1]['newton_total']} Newton iterations", flush=True)
    payload = dict(header(benchmark="seed_forward"), problem="examples/seed_9_1_sheet.py (6 h)",
                   timing="solve wall from the example's JSON; first run of each config from an empty "
                          "kernel cache, median over the others", configs=configs)
    print("written", write_results("seed_forward" + args.tag, payload))


if __name__ == "__main__":
    main()
