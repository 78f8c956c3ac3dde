"""How long a `gelshell run` process takes to end after its work is done: the interpreter's normal
teardown against the console script's fast exit (gelkernels.cli._fast_exit; docs/performance.md,
"The end of a process").

Each run is `gelkernels.cli.main(["run", seed_9_1.toml, ...])` in a fresh process that prints the
time at which main() returned and then ends as `sys.exit` does ("normal") or through _fast_exit
("fast"); the end is the time at which the parent sees the process gone.  Both modes in turns,
--repeats rounds, warm kernel caches, bytecode caches on.

    python benchmarks/bench_process_end.py --backends warp:cpu taichi:cpu --repeats 5

Writes benchmarks/results/process_end<tag>_<hostname>.json.
"""
import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from _common import REPO, header, write_results

CHILD = """
import sys, time
from gelkernels import cli
code = cli.main(sys.argv[2:])
sys.stderr.write("RETURNED %.6f\\n" % time.time())
if sys.argv[1] == "fast":
    cli._fast_exit(code)
sys.exit(code)
"""


def end_time(mode, backend, tmp):
    """Seconds from main()'s return to the end of the process, for one run in `mode`."""
    env = dict(os.environ, PYTHONPATH=str(REPO), GELSHELL_TAICHI_LOG="error")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    proc = subprocess.run([sys.executable, "-c", CHILD, mode, "run", str(REPO / "examples" / "scenarios" / "seed_9_1.toml"),
                           "--backend", backend, "--results", os.path.join(tmp, "r.h5"), "--overwrite", "-q"],
                          capture_output=True, text=True, env=env, cwd=tmp, check=True)
    end = time.time()
    returned = [line for line in proc.stderr.splitlines() if line.startswith("RETURNED")]
    return end - float(returned[0].split()[1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--backends", nargs="+", default=["warp:cpu", "taichi:cpu"])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--tag", default="")
    a = ap.parse_args()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for backend in a.backends:
            end_time("normal", backend, tmp)                        # warm the kernel caches
            runs = {"normal": [], "fast": []}
            for _ in range(a.repeats):
                for mode in runs:
                    runs[mode].append(end_time(mode, backend, tmp))
            results[backend] = {m: {"median_s": statistics.median(v), "runs_s": v} for m, v in runs.items()}
            print(backend, {m: round(r["median_s"], 3) for m, r in results[backend].items()})
    write_results(f"process_end{a.tag}", {**header(), "benchmark": "bench_process_end", "repeats": a.repeats,
                                         "results": results})


if __name__ == "__main__":
    main()
