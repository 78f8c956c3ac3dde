"""Run a scenario: validate, build, solve, write the HDF5 results step by step, then figures and
exports (docs/architecture.md, "Scenario layer").  `run` is the Python API behind `gelshell run`.

Restart (gel_transient): with restart=True an existing results file is read (also one left by a
killed run), checked against this scenario (all tables but [output] and [backend]) and the
backend, device and Taichi thread count in effect; its finished steps and last checkpoint are
copied into a fresh file which replaces it, and the integration continues from the checkpoint's
TransientState.  On the same backend, device and thread count the final state is then bitwise
the one of an uninterrupted run (the assembly is deterministic, docs/architecture.md).

Safety (issue 14): everything is validated before any file is touched (the scenario, the paths,
the device); an existing results file is continued only with restart=True, replaced only with
overwrite=True, else refused; the run holds an exclusive lock on the results file
(io/lock.py); a restart first verifies the file's checksums and digests; results are written to
a temporary file moved into place once the run's first step is written, so a run that fails
before that leaves the earlier file as it was; a write error (full disk) stops the run with
ResultsWriteError and the finished steps kept.
"""
import os
import time
from dataclasses import dataclass, field

from .build import build_model, monitor_function, newton_options, transient_arguments
from .schema import GelScenario, load_scenario
from .surface import is_multi_patch


#: RunOutcome.message of a restart on a results file that is already complete (nothing is run)
ALREADY_COMPLETE = "already complete"


class RestartError(ValueError):
    """A results file cannot be continued by this scenario/backend."""


class DeviceError(ValueError):
    """The backend or device asked for is not available on this machine."""


@dataclass
class RunOutcome:
    """What a run did: results path, completion, steps (in total, and those done before a
    restart), wall time of this call, and the figure and export files written."""

    results: str
    completed: bool
    message: str = ""
    n_steps: int = 0
    restarted_from: int = 0
    wall_s: float = 0.0
    figures: list = field(default_factory=list)
    exports: list = field(default_factory=list)
    restartable: bool = True


def results_path(scn, results=None):
    """Where a scenario's results go: `results`, else <output.directory>/<output.results>."""
    return os.fspath(results) if results else os.path.join(scn.output.directory, scn.results_name)


def _stored_scenario(old):
    """The scenario a results file stores, as this version writes it: validated again, so that
    settings added since with their defaults (e.g. [solver] predictor) read as what the old run
    did; the stored dict itself where it no longer validates."""
    from .schema import parse_scenario

    try:
        return parse_scenario(old.scenario).to_dict()
    except (ValueError, TypeError):     # ScenarioError: a file of another version, compared as stored
        return old.scenario


def _check_same_scenario(old, scn):
    new, stored = scn.to_dict(), _stored_scenario(old)
    diff = sorted(k for k in set(stored) | set(new)
                  if k not in ("output", "backend", "inverse") and stored.get(k) != new.get(k))
    if diff:
        raise RestartError(f"restart: {old.path} was written by a different scenario (differs in: "
                           f"{', '.join(diff)}); run without --restart to start over")


def _check_same_backend(old, model, threads):
    """The restart must run where the file was computed (bitwise continuation): same backend,
    device and, for Taichi, the same CPU thread count."""
    info = model.info()
    here = (info["backend"], info["device"], int(threads or 0) if info["backend"] == "taichi" else 0)
    there = (old.info["backend"], old.info["device"], old.info["threads"])
    if here != there:
        raise RestartError(f"restart: {old.path} was computed on {there[0]}:{there[1]} (threads {there[2] or 'all'}), "
                           f"this run asks for {here[0]}:{here[1]} (threads {here[2] or 'all'}); a restart continues "
                           "where the file was computed: leave out --backend/--device/--threads (they are read from "
                           "the file), or start over with --overwrite")


def _where_it_ran(old, scn, backend, device, threads):
    """backend, device and threads of a restart: what the command line gives, the rest from the
    results file (a restart continues bitwise only where the file was computed), so
    `--restart` needs no repeated --backend; a real conflict is refused later by
    _check_same_backend.  The file's device must exist here (DeviceError otherwise)."""
    from gelkernels.backends import parse_spec

    there = old.info
    if backend is None:
        backend, device = there["backend"], device or there["device"]
    elif device is None and ":" not in backend and parse_spec(backend)[0] == there["backend"]:
        device = there["device"]
    if threads is None and there["backend"] == "taichi" and there["threads"]:
        threads = there["threads"]
    check_device(scn, backend, device)
    return backend, device, threads


def check_device(scn, backend=None, device=None):
    """Refuse a backend/device this machine does not have (DeviceError naming backend.device)
    before anything is initialised."""
    from gelkernels.backends import available_backends, parse_spec

    try:                    # as build_model resolves them
        name, dev = parse_spec(backend or scn.backend.name, device or scn.backend.device)
    except ValueError as exc:
        raise DeviceError(f"backend.device: {exc}") from None
    found = available_backends()
    if f"{name}:{dev.split(':')[0]}" not in found:
        raise DeviceError(f"backend.device: {name}:{dev} is not available on this machine (allowed here: "
                          f"{', '.join(found) or 'none'})")


def run(scenario, backend=None, device=None, results=None, restart=False, quiet=False, figures=True,
        export=None, threads=None, overwrite=False):
    """Run a scenario (path, TOML text, dict or validated scenario) and return a RunOutcome.

    backend/device/threads override the scenario's [backend]; results overrides the results
    path; restart continues an interrupted gel run from its last finished step; overwrite
    replaces an existing results file (without restart or overwrite an existing file is
    refused, OutputExistsError); quiet turns the progress bar and messages off; figures=False
    skips the figures of [output].figures; export (default [output].export) writes VTU/XDMF
    next to the results.  Validation errors (ScenarioError, OutputExistsError, DeviceError,
    ValueError) are raised before any backend is initialised or any file written; a second run
    on the same results file raises LockHeldError; a write error ResultsWriteError."""
    from gelkernels.io.lock import ResultsLock
    from gelkernels.io.safe_write import check_target, clean_stale_temps

    scn = load_scenario(scenario)
    if scn.kind == "gel_design":
        raise ValueError("kind: a 'gel_design' scenario runs with gelshell design (gelkernels.design.run_design)")
    path = results_path(scn, results)
    check_device(scn, backend, device)
    check_target(path, restart, overwrite)
    if threads is not None and not (isinstance(threads, int) and 1 <= threads <= 1024):
        raise ValueError(f"--threads: {threads!r} (allowed: 1 <= threads <= 1024)")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with ResultsLock(path):
        clean_stale_temps(path)
        return _run_locked(scn, path, backend, device, restart, quiet, figures, export, threads)


def _run_locked(scn, path, backend, device, restart, quiet, figures, export, threads):
    """run() once the results file is locked."""
    from solvers.linear import make_linear_solver

    from gelkernels.io.results import Results, ResultsWriter

    old = None
    if restart and os.path.exists(path):
        old = Results(path)
        try:
            _check_same_scenario(old, scn)
            old.verify()
            if not old.completed and not isinstance(scn, GelScenario):
                raise RestartError("restart: only gel_transient runs are checkpointed; rerun this shell_static "
                                   "scenario with --overwrite instead of --restart")
        except ValueError:
            old.close()
            raise
        if old.completed:
            out = RunOutcome(path, True, ALREADY_COMPLETE, old.n_steps, old.n_steps)
            old.close()
            return out
        try:
            backend, device, threads = _where_it_ran(old, scn, backend, device, threads)
        except ValueError:
            old.close()
            raise
    elif restart and not quiet:
        print(f"restart: {path} does not exist; starting from t = 0")
    t_wall = time.perf_counter()
    try:
        threads = threads or scn.backend.threads
        model = build_model(scn, backend, device, threads)
        if old is not None:
            _check_same_backend(old, model, threads)
    except Exception:
        if old is not None:
            old.close()
        raise
    linear = make_linear_solver(scn.solver.linear)
    try:
        start = old.checkpoint() if old is not None else None
        done_before = old.n_steps if old is not None else 0
        writer = ResultsWriter(path, scn.to_dict(), model, linear.name, threads, resume=old, atomic=True,
                               monitor=monitor_function(scn, model))
    finally:
        if old is not None:
            old.close()
    finished = False
    want_fig = scn.output.figures if scn.output.figures is not None else default_figures(scn)
    if figures and want_fig:
        from gelkernels.io.figures import preload

        preload()                      # matplotlib imports beside the solve
    try:
        if isinstance(scn, GelScenario):
            res, n_steps = _run_transient(scn, model, linear, writer, start, quiet)
        else:
            res = _run_static(scn, model, linear, writer.static_step)
            n_steps = len(res.load_factors)
        writer.finish(res.completed, res.message)
        finished = True
    finally:
        _close_writer(writer, finished)
    out = RunOutcome(path, res.completed, res.message, n_steps, done_before, time.perf_counter() - t_wall,
                     restartable=isinstance(scn, GelScenario))
    if figures and want_fig:
        from gelkernels.io.figures import make_figures

        out.figures = make_figures(path, os.path.dirname(os.path.abspath(path)), want_fig)
    if export if export is not None else scn.output.export:
        from gelkernels.io.export import export_results

        out.exports = export_results(path, samples=tuple(scn.output.samples))
    if not quiet:
        print(f"{scn.name}: {'completed' if res.completed else 'NOT completed: ' + res.message}; "
              f"{n_steps} steps ({done_before} before restart), {out.wall_s:.1f} s; results {path}")
        if scn.output.monitor.reference is not None:
            print(monitor_report(path))
    return out


def monitor_report(path):
    """One line: the monitored displacement ([output].monitor) at the last output of results
    `path` beside its reference value and their relative difference."""
    from gelkernels.io.figures import force_displacement
    from gelkernels.io.results import Results

    with Results(path) as r:
        mon = r.scenario["output"]["monitor"]
        if not r.n_outputs:
            return f"monitor: no output yet (reference {mon['reference']:.6g} mm)"
        d = force_displacement(r)[0][-1]
    ref = mon["reference"]
    rel = f", {100 * (d / ref - 1):+.3f}%" if ref else ""
    return (f"monitor: u_{mon['component']} at (u, v) = ({mon['point'][0]:g}, {mon['point'][1]:g}) = {d:.6g} mm "
            f"(reference {ref:.6g} mm{rel})")


def _close_writer(writer, finished):
    """Close the results after the run: an unfinished run is marked interrupted (unless writing
    failed: then nothing more is written); a file never moved into place is discarded, which
    leaves an earlier results file untouched."""
    from gelkernels.io.results import ResultsWriteError

    if not finished and writer.broken is None and writer.placed:
        try:
            writer.finish(False, "interrupted (exception in the run)")
        except ResultsWriteError:
            pass
    if writer.placed:
        writer.close()
    else:
        writer.discard()


def _run_static(scn, model, linear, on_step):
    """Load steps (solve_static), with [continuation] arc-length steps to lf_max, or with
    analysis = "linear" one solve of the tangent at the reference at the last load factor (F6);
    each converged step goes to on_step(res) as it is found."""
    if scn.analysis == "linear":
        from solvers.static import solve_linear

        res = solve_linear(model, scn.load_steps.load_factors[-1], linear, raise_on_failure=False)
        if res.completed:
            on_step(res)
        return res
    if scn.continuation is None:
        from solvers.static import solve_static

        lsp = scn.load_steps
        return solve_static(model, lsp.load_factors, linear, newton_options(scn), lsp.max_cuts,
                            raise_on_failure=False, on_step=on_step)
    from solvers.continuation import solve_arclength

    c = scn.continuation
    return solve_arclength(model, c.options(), lf_max=c.lf_max, linear_solver=linear, on_step=on_step)


def default_figures(scn):
    """Figures drawn after a run when [output].figures is not given (io.figures.DEFAULT_KINDS;
    on a multi-patch sheet or a disk the shape, the force-displacement curve and the fields: a
    profile there is drawn when asked for, along the line of [output].profile on its patch)."""
    from gelkernels.io.figures import DEFAULT_KINDS

    if is_multi_patch(scn):
        return ["shape", "force_displacement", "fields"]
    return list(DEFAULT_KINDS["gel" if isinstance(scn, GelScenario) else "shell"])


def _run_transient(scn, model, linear, writer, start, quiet):
    from solvers.transient import solve_transient

    from gelkernels.io.progress import StepBar

    kw = transient_arguments(scn)
    kw["linear_solver"] = linear
    count = [start.n_steps if start else 0]
    with StepBar(kw["t_end"], scn.name, start.t if start else 0.0, quiet) as bar:
        def on_step(rec):
            writer.step(rec)
            count[0] = rec.state.n_steps
            bar(rec)

        res = solve_transient(model, on_step=on_step, start=start, **kw)
    return res, count[0]
