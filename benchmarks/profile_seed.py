"""Where seed example 9.1's time goes, per backend configuration (issue 17 items 2 and 4).

Runs examples/scenarios/seed_9_1.toml in process under cProfile, once to compile and warm the
kernel caches and once measured, and records the wall time, the time steps and Newton
iterations, and the functions with the largest own and cumulative times (the kernel launches,
the host-device copies, the linear solves, the Python around them).

    python benchmarks/profile_seed.py --config taichi:cuda
    python benchmarks/profile_seed.py --config warp:cpu --top 40

Writes benchmarks/results/profile_seed<tag>_<hostname>.json (one configuration per process,
since a process initialises one Taichi architecture).
"""
import argparse
import cProfile
import io
import pstats
import tempfile
import time
from pathlib import Path

from _common import REPO, header, write_results

from gelkernels.scenario.run import run

SCENARIO = REPO / "examples" / "scenarios" / "seed_9_1.toml"


def one_run(backend, device, threads):
    """Run the scenario once into a fresh temporary folder; returns (wall s, RunOutcome)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        outcome = run(str(SCENARIO), backend=backend, device=device, results=str(Path(tmp) / "r.h5"),
                      quiet=True, figures=False, export=False, threads=threads)
        return time.perf_counter() - t0, outcome


def rows(stats, key, top):
    """The `top` entries of a pstats.Stats sorted by key as dicts."""
    stats.sort_stats(key)
    out = []
    for func in stats.fcn_list[:top]:
        cc, nc, tt, ct, _ = stats.stats[func]
        out.append({"function": f"{Path(func[0]).name}:{func[1]}:{func[2]}", "calls": nc,
                    "own_s": round(tt, 4), "cumulative_s": round(ct, 4)})
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="taichi:cpu", help="backend:device[:threads], e.g. taichi:cuda")
    ap.add_argument("--top", type=int, default=30, help="functions listed per ranking")
    ap.add_argument("--tag", default="", help="suffix of the results file name")
    a = ap.parse_args()
    backend, _, rest = a.config.partition(":")
    device, _, threads = (rest or "cpu").partition(":")
    threads = int(threads) if threads else None
    cold_s, _ = one_run(backend, device, threads)
    prof = cProfile.Profile()
    prof.enable()
    wall, outcome = one_run(backend, device, threads)
    prof.disable()
    text = io.StringIO()
    stats = pstats.Stats(prof, stream=text)
    record = {"config": a.config, "cold_wall_s": cold_s, "profiled_wall_s": wall,
              "outcome": {k: v for k, v in vars(outcome).items() if isinstance(v, (int, float, str, bool))},
              "by_own_time": rows(stats, "tottime", a.top), "by_cumulative": rows(stats, "cumulative", a.top)}
    name = f"profile_seed{a.tag}_{a.config.replace(':', '_')}"
    path = write_results(name, header(**record))
    print(f"{a.config}: cold {cold_s:.2f} s, profiled {wall:.2f} s -> {path}")
    for r in record["by_own_time"][:15]:
        print(f"  {r['own_s']:8.3f} s own {r['cumulative_s']:8.3f} s cum {r['calls']:7d}  {r['function']}")


if __name__ == "__main__":
    main()
