"""Parameter sweeps: a batch of scenario variants run through a concurrent.futures executor
(docs/architecture.md, "Batches and scale-out").

A sweep is a base scenario and a list of (dotted path, values) axes; the variants are their
Cartesian product (or, with mode='zip', the values taken together).  Every variant is
validated before any runs; each writes its own results file <out>/<name>_<k>.h5, and
<out>/sweep.json lists the variants, their overrides and outcomes.  The executor is any
concurrent.futures.Executor (default: a process pool with `workers` processes, spawn start);
a variant's result does not depend on which worker ran it.  The sweep's own pool shares the
cores out: a variant that does not set [backend] threads runs on cores // workers CPU threads
(`worker_threads`), instead of every worker starting threads for all cores.

Dead workers (issue 14): a variant lost with a dead worker (BrokenProcessPool) is re-run on a
fresh pool (at most workers.RETRIES times; only for the sweep's own pool); every loss is
recorded in sweep.json (`failures` of the variant, with the reason).  Existing variant files
are refused before anything runs unless overwrite=True.
"""
import itertools
import json
import os

from .schema import ScenarioError, load_scenario, with_overrides


def expand_sweep(scenario, axes, mode="product"):
    """Validated variants of `scenario` for `axes` ({dotted path: [values]} or a list of
    (path, values) pairs): a list of (overrides dict, scenario)."""
    base = load_scenario(scenario).to_dict()
    items = list(axes.items()) if isinstance(axes, dict) else [tuple(a) for a in axes]
    if not items:
        raise ScenarioError([("sweep", "no axes given (allowed: one or more path = [values])")])
    for path, vals in items:
        if not isinstance(vals, (list, tuple)) or not vals:
            raise ScenarioError([(path, "sweep values must be a non-empty list")])
    paths = [p for p, _ in items]
    if mode == "product":
        combos = itertools.product(*[v for _, v in items])
    elif mode == "zip":
        lens = {len(v) for _, v in items}
        if len(lens) != 1:
            raise ScenarioError([("sweep", f"mode 'zip' needs equally long value lists, got lengths {sorted(lens)}")])
        combos = zip(*[v for _, v in items])
    else:
        raise ValueError(f"mode must be 'product' or 'zip', got {mode!r}")
    out = []
    for combo in combos:
        ov = dict(zip(paths, combo))
        out.append((ov, with_overrides(base, ov)))
    return out


def worker_threads(workers, threads=None):
    """CPU threads of one variant in a pool of `workers` processes: the variant's own [backend]
    threads when set, else the process's cores (its CPU affinity) shared out, at least 1; None
    (all cores) for one worker."""
    if threads is not None or workers <= 1:
        return threads
    from gelkernels.backends import cpu_cores

    return max(1, cpu_cores() // workers)


def _run_variant(args):
    """Worker entry point (top level so process pools can pickle it).  Existing files were
    checked before the sweep started, so a variant replaces what a lost attempt left."""
    scn_dict, path, backend, device, threads = args
    from .run import run

    o = run(scn_dict, backend=backend, device=device, results=path, quiet=True, figures=False, overwrite=True,
            threads=threads)
    return {"results": o.results, "completed": o.completed, "message": o.message, "n_steps": o.n_steps,
            "wall_s": o.wall_s}


def run_sweep(scenario, axes, out_dir, mode="product", workers=None, executor=None, backend=None, device=None,
              quiet=False, overwrite=False):
    """Run all variants; return the list of per-variant records (also written to
    <out_dir>/sweep.json).  `executor`: an Executor to use (not shut down here); default a
    spawn-based ProcessPoolExecutor with `workers` processes (default: min(variants, CPUs)),
    rebuilt when a worker dies (module docstring).  overwrite: replace existing variant files
    (else they are refused, OutputExistsError, before anything runs)."""
    from gelkernels.io.progress import progress
    from gelkernels.io.safe_write import OutputExistsError, check_target
    from gelkernels.workers import map_recovering, spawn_pool

    if workers is not None and not (isinstance(workers, int) and workers >= 1):
        raise ValueError(f"--workers: {workers!r} (allowed: workers >= 1)")
    variants = expand_sweep(scenario, axes, mode)
    own = executor is None
    n_pool = workers or min(len(variants), os.cpu_count() or 1)
    records, jobs = [], []
    for k, (ov, scn) in enumerate(variants):
        path = os.path.join(out_dir, f"{scn.name}_{k:03d}.h5")
        records.append({"index": k, "overrides": ov, "results": path})
        threads = worker_threads(n_pool, scn.backend.threads) if own else scn.backend.threads
        jobs.append((scn.to_dict(), path, backend, device, threads))
    existing = [j[1] for j in jobs if os.path.lexists(j[1])]
    if existing and not overwrite:
        raise OutputExistsError(f"{len(existing)} variant results files exist (first: {existing[0]}); pass "
                                "--overwrite to replace them (nothing was written)")
    check_target(jobs[0][1], overwrite=True, field="--out")
    os.makedirs(out_dir, exist_ok=True)
    pools = []

    def get_pool():
        """A fresh pool of the sweep's own (the old one shut down), or the caller's executor once."""
        if own:
            if pools:
                pools[-1].shutdown(wait=False, cancel_futures=True)
            pools.append(spawn_pool(n_pool))
            return pools[-1]
        if pools:
            return None               # a caller's executor cannot be rebuilt here
        pools.append(executor)
        return executor

    bar = progress(total=len(jobs), desc="sweep", unit="run", quiet=quiet)
    try:
        outcomes, losses = map_recovering(get_pool, _run_variant, jobs, on_done=lambda k, o: bar.update(1))
    finally:
        bar.close()
        if own and pools:
            pools[-1].shutdown()
    for k, (tag, value) in enumerate(outcomes):
        if tag == "ok":
            records[k].update(value)
        elif tag == "error":          # a failed variant is reported, the others go on
            records[k].update(completed=False, message=f"{type(value).__name__}: {value}")
        else:
            records[k].update(completed=False, message=value)
        records[k]["failures"] = [f"attempt {a}: {why}" + (" (re-run)" if tag == "ok" else "")
                                  for i, a, why in losses if i == k]
    with open(os.path.join(out_dir, "sweep.json"), "w") as f:
        json.dump({"axes": [[p, list(v)] for p, v in (axes.items() if isinstance(axes, dict) else axes)],
                   "mode": mode, "variants": records}, f, indent=1)
    return records
