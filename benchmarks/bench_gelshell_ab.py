"""`gelshell run` of seed 9.1 as a user types it, from two or more source trees in turns (A/B on
one machine; issue 17 items 2 and 4, docs/performance.md).

Each tree runs `python -m gelkernels.cli run <tree>/examples/scenarios/seed_9_1.toml --backend B
--no-figures --quiet --overwrite` in a fresh process with PYTHONPATH = the tree (then --site, the
folder where a GPU machine has its packages), Python's bytecode caches on: one warm-up run per
tree (kernel caches), then --repeats rounds taking the trees in turn; the wall time of each run
and the median per tree.  The GPU stages ran it as

    python3 benchmarks/bench_gelshell_ab.py --backend taichi:cuda --repeats 3 --site /tmp/site-cuda:/tmp/site \
        base=/tmp/b/base head=$PWD

Writes $OUT/gelshell_ab_<backend>.json (or benchmarks/results/ without $OUT).
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path


def once(label, tree, backend, site):
    """Wall seconds of one `gelshell run` from `tree`; a failed run is reported, its time kept."""
    env = dict(os.environ, PYTHONPATH=":".join(p for p in (tree, site) if p), GELSHELL_TAICHI_LOG="error")
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "gelkernels.cli", "run", f"{tree}/examples/scenarios/seed_9_1.toml",
                           "--backend", backend, "--no-figures", "-q", "--overwrite",
                           "--results", f"/tmp/ab_{label}.h5"], env=env, cwd="/tmp", capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode:
        print(label, "failed", proc.stderr[-2000:], flush=True)
    return wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("trees", nargs="+", help="label=path of a source tree")
    ap.add_argument("--backend", default="warp:cpu")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--site", default="", help="more PYTHONPATH entries after the tree's")
    a = ap.parse_args()
    trees = dict(t.split("=", 1) for t in a.trees)
    out = {"backend": a.backend, "trees": trees, "runs": {k: [] for k in trees}}
    for label, path in trees.items():
        print("warm-up", label, round(once(label, path, a.backend, a.site), 2), flush=True)
    for _ in range(a.repeats):
        for label, path in trees.items():
            w = once(label, path, a.backend, a.site)
            out["runs"][label].append(w)
            print(label, round(w, 2), flush=True)
    out["median"] = {k: statistics.median(v) for k, v in out["runs"].items()}
    print(out["median"])
    folder = Path(os.environ.get("OUT") or Path(__file__).resolve().parent / "results")
    (folder / f"gelshell_ab_{a.backend.replace(':', '_')}.json").write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
