"""Seed example 9.1 on the CPU backends: the gel assembly and the whole `gelshell run` (issue 17 item 4).

Two measurements per source tree (--trees label=path ...; default: this checkout), so that a
before/after comparison runs side by side in one invocation on the same machine and load:

* assembly: the coupled gel assembly (GelAssembler.assemble) of the seed 9.1 model
  (examples/scenarios/seed_9_1.toml: 10 x 20 quadratic elements, 9 Gauss points, 5 thickness
  points) replayed on the inputs of assembly calls FIRST_CALL .. FIRST_CALL + N_CALLS - 1 of a
  seed 9.1 run (the states, dt, phi history and phi warm start recorded in process), so the
  local solves start where they do in the run.  Per backend (taichi:cpu on all cores, warp:cpu)
  in its own subprocess with warm kernel caches: the process CPU time (all threads) and the wall
  time per call, medians of --repeats passes after one warm-up pass, with the tangent (want_K)
  and without, for the deterministic schedule (one launch per colour) and the atomic one.
* seed: `gelshell run examples/scenarios/seed_9_1.toml --quiet --overwrite` as a user types it
  (with --predictors, once per [solver] predictor, on a copy of the scenario that sets it)
  (figures included) in a subprocess, after one warm-up run that fills the kernel caches: the
  child's wall time and CPU time (user + system, all threads), median of --seed-repeats runs.

Per backend the trees' assembly workers run one after the other and their seed runs in turns
(tree A, tree B, tree A, ...), so that a change of the load hits both.  The load average and the CPU time the rest of the machine used meanwhile
(`cpu_monitor.other_cpu_s`) are recorded: on the shared 2-core VM, compare CPU times.

    python benchmarks/bench_seed_speed.py --trees before=/tmp/base after=.
    python benchmarks/bench_seed_speed.py --skip-assembly --predictors constant quadratic

Writes benchmarks/results/seed_speed<tag>_<hostname>.json.
"""
import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import REPO, cpu_monitor, header, write_results

SCENARIO = REPO / "examples" / "scenarios" / "seed_9_1.toml"
BACKENDS = ("taichi", "warp")
FIRST_CALL, N_CALLS = 100, 20   # the assembly calls of a seed 9.1 run replayed (steps 20-25)


class _Captured(Exception):
    """Raised by the capturing assembler once it has recorded its calls."""


def capture(backend, first, count):
    """The inputs of GelAssembler.assemble calls first .. first + count - 1 of a seed 9.1 run
    (x, mu, dt, phi history, phi warm start), recorded in process; the run stops there."""
    from gelkernels.model.assembly import GelAssembler
    from gelkernels.scenario.run import run

    calls, original = [], GelAssembler.assemble

    def recording(self, x, mu, dt, want_K=True):
        n = recording.n
        recording.n += 1
        if n >= first:
            calls.append((np.array(x), np.array(mu), float(dt), self.backend.numpy(self._phi_n).copy(),
                          self.backend.numpy(self._phi).copy()))
            if len(calls) == count:
                raise _Captured
        return original(self, x, mu, dt, want_K)

    recording.n = 0
    GelAssembler.assemble = recording
    try:
        with tempfile.TemporaryDirectory() as tmp:
            run(str(SCENARIO), backend=backend, device="cpu", results=os.path.join(tmp, "r.h5"), quiet=True,
                figures=False, export=False)
    except _Captured:
        pass
    finally:
        GelAssembler.assemble = original
    return calls


def worker(backend, repeats, out):
    """Time GelAssembler.assemble on recorded seed 9.1 states (this process's gelkernels) into `out`."""
    from gelkernels.model.assembly import schedule
    from gelkernels.scenario.build import build_model

    calls = capture(backend, FIRST_CALL, N_CALLS)
    m = build_model(str(SCENARIO), backend=backend, device="cpu")
    asm = m.assembler
    res = {"gelkernels": str(Path(sys.modules["gelkernels"].__file__).parents[1])}
    for mode in ("deterministic", "atomic"):
        asm.launches = schedule(m.backend, m.disc.conn, m.disc.n_nodes, mode)
        for want_K in (True, False):
            cpu, wall = [], []
            for rep in range(repeats + 1):
                c, w = 0.0, 0.0
                for x, mu, dt, phi_n, phi in calls:
                    asm.set_history(phi_n.reshape(asm.phi_shape), phi.reshape(asm.phi_shape))
                    c0, w0 = time.process_time(), time.perf_counter()
                    asm.assemble(x, mu, dt, want_K)
                    c += time.process_time() - c0
                    w += time.perf_counter() - w0
                if rep > 0:                               # the first pass warms up
                    cpu.append(c / len(calls))
                    wall.append(w / len(calls))
            res[f"{mode}_{'tangent' if want_K else 'residual'}"] = {
                "cpu_ms": 1e3 * statistics.median(cpu), "wall_ms": 1e3 * statistics.median(wall),
                "cpu_ms_all": [round(1e3 * c, 3) for c in cpu]}
    Path(out).write_text(json.dumps(res))


def _env(tree):
    """The environment of a subprocess that imports gelkernels from `tree` (deterministic assembly),
    with Python's bytecode caches on (PYTHONDONTWRITEBYTECODE dropped, as a user's install has
    them: without them every run compiles gelkernels' sources anew, about 0.3 s)."""
    env = dict(os.environ, PYTHONPATH=str(tree), GELSHELL_TAICHI_LOG="error")
    env.pop("GELSHELL_ASSEMBLY", None)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def assembly(tree, backend, repeats):
    """One worker subprocess of `tree` for `backend`; its JSON record."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "r.json")
        subprocess.run([sys.executable, __file__, "--worker", backend, "--repeats", str(repeats), "--out", out],
                       env=_env(tree), check=True, cwd=REPO / "benchmarks")
        return json.loads(Path(out).read_text())


def children_cpu():
    """CPU seconds (user + system) of the finished child processes so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def scenario_file(tmp, predictor):
    """The seed 9.1 scenario, or a copy of it in tmp with [solver] predictor set (Newton's start,
    solvers/transient.py)."""
    if predictor is None:
        return SCENARIO
    text = SCENARIO.read_text()
    if "[solver]" in text:
        raise SystemExit(f"{SCENARIO} has a [solver] table: --predictors cannot add one")
    path = Path(tmp) / f"seed_9_1_{predictor}.toml"
    path.write_text(text + f'\n[solver]\npredictor = "{predictor}"\n')
    return path


def seed_run(tree, backend, tmp, scenario=SCENARIO):
    """`gelshell run` of a seed 9.1 scenario from `tree`: (wall s, CPU s of the child)."""
    c0, w0 = children_cpu(), time.perf_counter()
    subprocess.run([sys.executable, "-m", "gelkernels.cli", "run", str(scenario), "--quiet", "--overwrite",
                    "--backend", backend, "--results", os.path.join(tmp, "r.h5")],
                   env=_env(tree), check=True, cwd=tmp, stdout=subprocess.DEVNULL)
    return time.perf_counter() - w0, children_cpu() - c0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trees", nargs="+", default=[f"this={REPO}"], help="label=path of a source tree")
    ap.add_argument("--backends", nargs="+", default=list(BACKENDS))
    ap.add_argument("--repeats", type=int, default=5, help="timed passes over the recorded calls")
    ap.add_argument("--seed-repeats", type=int, default=3, help="timed gelshell runs per tree and backend")
    ap.add_argument("--skip-seed", action="store_true")
    ap.add_argument("--skip-assembly", action="store_true", help="only the gelshell runs (a change outside the kernels)")
    ap.add_argument("--predictors", nargs="+", help=("seed runs of every tree with each [solver] predictor "
                                                     "(labels tree:predictor; the scenario's schema checks the names)"))
    ap.add_argument("--tag", default="")
    ap.add_argument("--worker")
    ap.add_argument("--out")
    a = ap.parse_args()
    if a.worker:
        return worker(a.worker, a.repeats, a.out)
    trees = dict(t.split("=", 1) for t in a.trees)
    trees = {k: str(Path(v).resolve()) for k, v in trees.items()}
    monitor, results = {}, {k: {b: {} for b in a.backends} for k in trees}
    with cpu_monitor(monitor):
        for b in a.backends:
            for label, tree in trees.items():
                if a.skip_assembly:
                    break
                results[label][b]["assembly"] = r = assembly(tree, b, a.repeats)
                print(f"{label} {b}: assembly with tangent {r['deterministic_tangent']['cpu_ms']:.2f} ms CPU "
                      f"(atomic {r['atomic_tangent']['cpu_ms']:.2f}), residual only "
                      f"{r['deterministic_residual']['cpu_ms']:.2f} ms", flush=True)
            if a.skip_seed:
                continue
            with tempfile.TemporaryDirectory() as tmp:
                variants = {(label if p is None else f"{label}:{p}"): (tree, scenario_file(tmp, p))
                            for label, tree in trees.items() for p in (a.predictors or [None])}
                for label, (tree, scn) in variants.items():
                    seed_run(tree, b, tmp, scn)                  # warm the kernel caches
                runs = {label: [] for label in variants}
                for _ in range(a.seed_repeats):
                    for label, (tree, scn) in variants.items():
                        runs[label].append(seed_run(tree, b, tmp, scn))
            for label in runs:
                results.setdefault(label, {name: {} for name in a.backends})
                w = [r[0] for r in runs[label]]
                c = [r[1] for r in runs[label]]
                results[label][b]["seed"] = {"wall_s": statistics.median(w), "cpu_s": statistics.median(c),
                                             "wall_s_all": w, "cpu_s_all": c}
                print(f"{label} {b}: gelshell run seed 9.1 wall {statistics.median(w):.2f} s, "
                      f"CPU {statistics.median(c):.2f} s", flush=True)
    payload = header(benchmark="seed_speed", trees=trees, predictors=a.predictors, problem=str(SCENARIO.relative_to(REPO)),
                     repeats=a.repeats, seed_repeats=a.seed_repeats, results=results, cpu_monitor=monitor)
    print("written", write_results("seed_speed" + a.tag, payload))


if __name__ == "__main__":
    main()
