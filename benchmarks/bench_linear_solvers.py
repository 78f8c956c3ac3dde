"""Direct vs AMG-Krylov linear solvers inside Newton on the Scordelis-Lo roof.

The model is examples/scordelis_lo.py::build (cubic, n x n elements, Saint
Venant-Kirchhoff, gravity); one nonlinear solve to load factor 1e-2 runs with
linear_solver="direct" and with an AMGKrylovSolver instance.  Per mesh it reports the dofs,
Newton iterations, wall time of solve_static, the time inside the linear solver's `solve`
(and, for AMG, inside pyamg's hierarchy setup), the time inside model.residual, the Krylov
iterations per solve and the largest difference of the two solutions relative to the largest
displacement.  Timings are medians over --repeats solves after one warm-up solve; the kernel
compilation (the first assembly in the process, from an empty kernel cache) and the warm-up
solves are reported separately.

    python benchmarks/bench_linear_solvers.py            # meshes 8, 16, 32; 3 repeats
    python benchmarks/bench_linear_solvers.py --quick    # meshes 8, 16; 1 repeat

Writes benchmarks/results/linear_solvers_<hostname>.json (linear_solvers_quick_<hostname>.json
with --quick).
"""
import argparse
import contextlib
import os
import statistics
import sys
import time

import numpy as np

from _common import REPO, cpu_monitor, fresh_kernel_caches, header, write_results

sys.path.insert(0, str(REPO))
os.environ.setdefault("GELSHELL_TAICHI_LOG", "error")

import pyamg  # noqa: E402

from solvers.linear import AMGKrylovSolver, DirectSolver  # noqa: E402
from solvers.static import solve_static  # noqa: E402
from examples.scordelis_lo import build as scordelis_lo  # noqa: E402

LOAD_FACTOR = 1e-2
DEGREE = 3
SOLVERS = {"direct": DirectSolver, "amg": AMGKrylovSolver}


class TimedSolver:
    """Delegates to a linear solver and records the wall time of each `solve` call."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.times = []

    def solve(self, K, b, near_nullspace=None):
        t0 = time.perf_counter()
        x = self.inner.solve(K, b, near_nullspace=near_nullspace)
        self.times.append(time.perf_counter() - t0)
        return x


@contextlib.contextmanager
def timed_calls(owner, attr, times):
    """Replace owner.attr by a wrapper appending the wall time of every call to `times`."""
    orig, own = getattr(owner, attr), attr in vars(owner)

    def wrapper(*args, **kw):
        t0 = time.perf_counter()
        try:
            return orig(*args, **kw)
        finally:
            times.append(time.perf_counter() - t0)

    setattr(owner, attr, wrapper)
    try:
        yield times
    finally:
        if own:
            setattr(owner, attr, orig)
        else:
            delattr(owner, attr)  # a method shadowed on an instance: the class's shows again


def solve_once(model, solver_name):
    """One solve_static to LOAD_FACTOR with a fresh, instrumented linear solver."""
    solver = TimedSolver(SOLVERS[solver_name]())
    res_times, setup_times = [], []
    with timed_calls(model, "residual", res_times), \
            timed_calls(pyamg, "smoothed_aggregation_solver", setup_times):
        t0 = time.perf_counter()
        res = solve_static(model, [LOAD_FACTOR], linear_solver=solver)
        wall = time.perf_counter() - t0
    stats = solver.inner.stats
    return {"wall_s": wall, "linear_s": sum(solver.times), "amg_setup_s": sum(setup_times),
            "residual_s": sum(res_times), "residual_calls": len(res_times),
            "linear_solves": len(solver.times), "load_steps": len(res.logs),
            "newton_iterations": sum(log.iterations for log in res.logs),
            "krylov_iterations": list(stats.get("krylov_iterations", [])), "x": res.x}


def summarise(runs):
    """Medians of the timings over the repeats; counts from the last repeat (deterministic)."""
    keys = ("wall_s", "linear_s", "amg_setup_s", "residual_s")
    out = {f"median_{k}": statistics.median(r[k] for r in runs) for k in keys}
    out["all_wall_s"] = [r["wall_s"] for r in runs]
    last = runs[-1]
    for k in ("newton_iterations", "load_steps", "linear_solves", "residual_calls", "krylov_iterations"):
        out[k] = last[k]
    out["median_linear_s_per_solve"] = out["median_linear_s"] / max(last["linear_solves"], 1)
    return out


def bench_mesh(backend, n, repeats):
    """Build the roof on n x n cubic elements and time both linear solvers on it."""
    t0 = time.perf_counter()
    model = scordelis_lo(backend, None, n, DEGREE)
    t1 = time.perf_counter()
    model.residual(model.disc.X.copy(), LOAD_FACTOR, True)
    t2 = time.perf_counter()
    model.residual(model.disc.X.copy(), LOAD_FACTOR, True)
    t3 = time.perf_counter()
    row = {"n": n, "elements": int(model.disc.n_elements), "dofs": int(model.disc.ndof),
           "free_dofs": int(model.reduced.n), "nnz": int(model.disc.pattern.nnz),
           "build_s": t1 - t0, "first_assembly_s": t2 - t1, "steady_assembly_s": t3 - t2,
           "solvers": {}}
    x = {}
    for name in SOLVERS:
        warm = solve_once(model, name)
        runs = [solve_once(model, name) for _ in range(repeats)]
        row["solvers"][name] = {"warmup_wall_s": warm["wall_s"], **summarise(runs)}
        x[name] = runs[-1]["x"]
    u = np.abs(x["direct"] - model.disc.X).max()
    row["max_rel_diff"] = float(np.abs(x["direct"] - x["amg"]).max() / u)
    row["max_displacement"] = float(u)
    return row


def print_row(row):
    d, a = row["solvers"]["direct"], row["solvers"]["amg"]
    kry = a["krylov_iterations"]
    print(f"{row['n']:3d}x{row['n']:<3d} dofs {row['dofs']:6d}  newton {d['newton_iterations']}/"
          f"{a['newton_iterations']}  direct {d['median_wall_s']:.3f} s (linear {d['median_linear_s']:.3f})"
          f"  amg {a['median_wall_s']:.3f} s (linear {a['median_linear_s']:.3f}, setup "
          f"{a['median_amg_setup_s']:.3f})  krylov {kry}  rel diff {row['max_rel_diff']:.1e}  "
          f"other processes {row['cpu_monitor']['other_cpu_s']:.1f} cpu-s", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="meshes 8 and 16, one repeat")
    ap.add_argument("--backend", default="taichi:cpu", help="backend spec (default taichi:cpu)")
    ap.add_argument("--meshes", type=int, nargs="+", default=[8, 16, 32])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    meshes, repeats = ([8, 16], 1) if args.quick else (args.meshes, args.repeats)
    meta = header(benchmark="linear_solvers", backend=args.backend,
                  threads="all cores (backend default)")
    t_start = time.perf_counter()
    with fresh_kernel_caches():
        rows = []
        for n in meshes:
            monitor = {}
            with cpu_monitor(monitor):
                rows.append(bench_mesh(args.backend, n, repeats))
            rows[-1]["cpu_monitor"] = monitor
            print_row(rows[-1])
    first = rows[0]
    payload = dict(
        meta, problem={"name": "Scordelis-Lo roof", "degree": DEGREE, "load_factor": LOAD_FACTOR,
                       "mesh": [f"{n}x{n}" for n in meshes],
                       "source": "examples/scordelis_lo.py::build"},
        direct_method=DirectSolver().method,
        amg_options={k: getattr(AMGKrylovSolver(), k) for k in ("rtol", "maxiter", "restart", "cycle")},
        repeats=repeats, timing="median over repeats after one warm-up solve per mesh and solver",
        compile_s=first["first_assembly_s"] - first["steady_assembly_s"],
        compile_note="first tangent assembly in the process minus a second one, mesh "
                     f"{first['n']}x{first['n']}, from an empty kernel cache",
        script_wall_s=time.perf_counter() - t_start, results=rows)
    path = write_results("linear_solvers_quick" if args.quick else "linear_solvers", payload)
    print(f"kernel compile {payload['compile_s']:.2f} s; written {path}")


if __name__ == "__main__":
    main()
