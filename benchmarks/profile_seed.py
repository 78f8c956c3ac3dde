"""Where seed example 9.1's time goes, per backend configuration (issue 17 items 2 and 4).

Runs examples/scenarios/seed_9_1.toml in process under cProfile, once to compile and warm the
kernel caches and once measured, and records the wall time, the time steps and Newton
iterations, and the functions with the largest own and cumulative times (the kernel launches,
the host-device copies, the linear solves, the Python around them).

    python benchmarks/profile_seed.py --config taichi:cuda
    python benchmarks/profile_seed.py --config warp:cpu --top 40

With --phases a third, unprofiled run records the wall time inside the gel assembly, the linear
solves and the results writer (wrapped with timers; on CUDA a phase's device work may finish in
the next one).  With --kernel-profiler (Taichi only) Taichi's kernel profiler times every kernel
on the device (TI_KERNEL_PROFILER; it synchronises after each launch) and its table is kept.

Writes benchmarks/results/profile_seed<tag>_<hostname>.json (one configuration per process,
since a process initialises one Taichi architecture).
"""
import argparse
import cProfile
import io
import os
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


PHASES = {"assembly": ("gelkernels.model.assembly", "GelAssembler", ("assemble",)),
          "linear direct": ("solvers.linear", "DirectSolver", ("solve", "resolve")),
          "linear cudss": ("solvers.cudss", "CuDSSSolver", ("solve", "resolve")),
          "results file": ("gelkernels.io.results", "ResultsWriter", ("step",))}


def timed_phases(backend, device, threads):
    """One run with timers around the methods of PHASES: {phase: [wall s, calls]}, and the run's wall."""
    import importlib

    spent, saved = {}, []
    for phase, (module, cls, methods) in PHASES.items():
        owner = getattr(importlib.import_module(module), cls)
        spent[phase] = [0.0, 0]
        for name in methods:
            original = getattr(owner, name)
            saved.append((owner, name, original))

            def wrapper(*args, _f=original, _acc=spent[phase], **kw):
                t0 = time.perf_counter()
                try:
                    return _f(*args, **kw)
                finally:
                    _acc[0] += time.perf_counter() - t0
                    _acc[1] += 1

            setattr(owner, name, wrapper)
    try:
        wall, _ = one_run(backend, device, threads)
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)
    return {k: {"wall_s": round(v[0], 4), "calls": v[1]} for k, v in spent.items() if v[1]}, wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="taichi:cpu", help="backend:device[:threads], e.g. taichi:cuda")
    ap.add_argument("--top", type=int, default=30, help="functions listed per ranking")
    ap.add_argument("--tag", default="", help="suffix of the results file name")
    ap.add_argument("--phases", action="store_true", help="also time the assembly, linear solves and results file")
    ap.add_argument("--kernel-profiler", action="store_true", help="Taichi: time every kernel on the device")
    a = ap.parse_args()
    if a.kernel_profiler:
        os.environ["TI_KERNEL_PROFILER"] = "1"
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
    if a.phases:
        record["phases"], record["phases_wall_s"] = timed_phases(backend, device, threads)
        print(f"phases of a {record['phases_wall_s']:.2f} s run: {record['phases']}")
    if a.kernel_profiler and backend == "taichi":
        import contextlib

        import taichi as ti

        table = io.StringIO()
        with contextlib.redirect_stdout(table):
            ti.profiler.print_kernel_profiler_info("count")
        record["kernel_profiler"] = table.getvalue()
        record["kernel_profiler_total_s"] = ti.profiler.get_kernel_profiler_total_time()
        print(record["kernel_profiler"])
    name = f"profile_seed{a.tag}_{a.config.replace(':', '_')}"
    path = write_results(name, header(**record))
    print(f"{a.config}: cold {cold_s:.2f} s, profiled {wall:.2f} s -> {path}")
    for r in record["by_own_time"][:15]:
        print(f"  {r['own_s']:8.3f} s own {r['cumulative_s']:8.3f} s cum {r['calls']:7d}  {r['function']}")


if __name__ == "__main__":
    main()
