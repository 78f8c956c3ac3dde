"""`gelshell`: the command line over scenario files (docs/scenarios.md).

    gelshell run SCENARIO [--backend B] [--device D] [--results PATH] [--restart | --overwrite] [--quiet]
    gelshell design SCENARIO [--results PATH] [--resume | --overwrite] [--max-iter N] [--quiet]
    gelshell sweep SCENARIO --set PATH=V1,V2,... [--set ...] [--zip] [--workers N] [--out DIR] [--overwrite]
    gelshell export RESULTS [--out DIR] [--samples NU NV] [--format vtu,xdmf] [--quiet]
    gelshell figures RESULTS [--out DIR] [--kinds profiles,shape,force_displacement] [--quiet]
    gelshell check SCENARIO            (validate only)
    gelshell info [RESULTS] [--backend B]  (backends, devices, versions; a run's state, backend, commit)
    gelshell probe RESULTS --at U,V [--at ...] [--patch K] [--time T | --output K] [--json]  (phi, J, mu at surface points)
    gelshell inverse|lcurve SCENARIO --var ... (the inverse driver, gelkernels.inverse)
    gelshell --version

Exit codes: 0 success; 1 a run (or a sweep variant) ended without completing, a design run did not
converge; 2 bad input
(invalid scenario, bad arguments, an existing results file without --restart/--overwrite, a
results file locked by another run, a missing, mismatched, damaged or corrupted results file,
feature not in this build); 3 the results could not be written (full disk, I/O error: the
finished steps are kept, continue with --restart once fixed); 4 an inverse run finished but a
gradient was computed from fewer batch members than asked (see its failures); 130 interrupted.
"""
import argparse
import json
import logging
import os
import sys

from gelkernels.scenario.limits import bounded_int

EXIT_OK, EXIT_INCOMPLETE, EXIT_INPUT, EXIT_WRITE, EXIT_DEGRADED, EXIT_INTERRUPTED = 0, 1, 2, 3, 4, 130


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors ('gelshell run: error: argument --threads: ...')."""

    def error(self, message):
        """Print the usage error on one line and exit 2."""
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


_BACKEND_HELP = {
    "scenario": "taichi or warp, or a spec such as warp:cpu (default: the scenario's [backend], $GELSHELL_BACKEND, "
                "taichi)",
    "restart": "taichi or warp, or a spec such as warp:cpu (default: the scenario's [backend], $GELSHELL_BACKEND, "
               "taichi; with --restart the results file's)",
    "info": "also initialise this backend (taichi, warp or a spec such as warp:cpu) and report its version",
    "inverse": "taichi or warp, or a spec such as taichi:cpu, of every forward solve (default: warp)",
    "probe": "taichi or warp, or a spec such as warp:cpu, of the local phi solves (default: the results file's "
             "backend, on the cpu)",
}


def _common(p, backend=None):
    """--quiet, and --backend/--device with the help of `backend` (a key of _BACKEND_HELP;
    None: the command uses no backend and takes neither)."""
    if backend:
        p.add_argument("--backend", default=None, help=_BACKEND_HELP[backend])
        p.add_argument("--device", default=None, help="cpu, cuda or cuda:N (default: the backend spec's, else cpu)")
    p.add_argument("--quiet", "-q", action="store_true", help="no progress bars, messages or framework banners")


class _Version(argparse.Action):
    """--version: the package version and the git commit of the source (computed only when asked)."""

    def __init__(self, option_strings, dest, **kw):
        super().__init__(option_strings, dest, nargs=0, help="print the version and source commit, and exit")

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata

        from gelkernels.io.results import source_commit

        print(f"gelshell {metadata.version('gelkernels')} (commit {source_commit() or 'unknown'})")
        parser.exit(0)


def _run_arguments(p, results_help, cont, cont_help, what, figures_help):
    """The arguments `run` and `design` share: SCENARIO, --results, --restart/--resume (`cont`)
    or --overwrite, --threads, --no-figures."""
    p.add_argument("scenario", help="scenario file (TOML, docs/scenarios.md)")
    p.add_argument("--results", default=None, help=results_help)
    how = p.add_mutually_exclusive_group()
    how.add_argument(cont, action="store_true", help=cont_help)
    how.add_argument("--overwrite", action="store_true", help=f"replace an existing {what} (without it, or {cont}, "
                                                             f"an existing {what} is refused)")
    p.add_argument("--threads", type=bounded_int("threads", 1, 1024), default=None,
                   help="CPU threads (Taichi's, or Warp's host threads), 1..1024")
    p.add_argument("--no-figures", action="store_true", help=f"skip {figures_help}")


def _parser():
    ap = _Parser(prog="gelshell", description="Kirchhoff-Love gel shells from scenario files")
    ap.add_argument("--version", action=_Version)
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("run", help="run a scenario and write its HDF5 results (and figures)")
    _run_arguments(p, "results file (default <output.directory>/<name>.h5)", "--restart",
                   "continue an interrupted run from its results file", "results file",
                   "the figures of [output].figures")
    p.add_argument("--export", action="store_true", help="also write VTU/XDMF (as gelshell export does)")
    _common(p, "restart")
    p = sub.add_parser("sweep", help="run a batch of scenario variants")
    p.add_argument("scenario", help="scenario file (TOML) the variants start from")
    p.add_argument("--set", action="append", default=[], metavar="PATH=V1,V2,...", required=True,
                   help="dotted path and comma-separated TOML values, e.g. material.chi=0.1,0.2")
    p.add_argument("--zip", action="store_true", help="take the value lists together instead of their product")
    p.add_argument("--workers", type=bounded_int("workers", 1, 1024), default=None,
                   help="worker processes, 1..1024 (default: min(variants, CPUs))")
    p.add_argument("--out", default=None, help="output folder (default <output.directory>/<name>_sweep)")
    p.add_argument("--overwrite", action="store_true", help="replace variant results files that exist")
    _common(p, "scenario")
    p = sub.add_parser("design", help="design a sheet's material field from a gel_design scenario (docs/design.md)")
    _run_arguments(p, "the design record (default <output.directory>/<name>.h5; the summary <stem>.json and figure "
                      "<stem>.png go next to it)", "--resume", "continue an interrupted design from its record",
                   "record", "the design figure")
    p.add_argument("--max-iter", type=bounded_int("max-iter", 0, 100000), default=None,
                   help="design iterations at most, 0..100000 (default design.optimizer.max_iter)")
    _common(p, "scenario")
    p = sub.add_parser("export", help="VTU per output and an XDMF series from a results file")
    p.add_argument("results", help="results file (HDF5) of gelshell run")
    p.add_argument("--out", default=None, help="output folder (default <results folder>/<results stem>_export)")
    p.add_argument("--samples", type=bounded_int("samples", 2, 1001), nargs=2, default=None, metavar=("NU", "NV"),
                   help="surface samples along u and v, 2..1001 each (default the scenario's output.samples)")
    p.add_argument("--format", default="vtu,xdmf", help="comma-separated: vtu (one file per output), xdmf (one "
                                                       "time series, heavy data in a .h5 beside it); default both")
    _common(p)
    p = sub.add_parser("figures", help="figures from a results file")
    p.add_argument("results", help="results file (HDF5) of gelshell run")
    p.add_argument("--out", default=None, help="output folder (default the results file's folder)")
    p.add_argument("--kinds", default=None, help="comma-separated: profiles, shape, force_displacement, fields "
                                                 "(the material pattern on the flat sheet, when a field varies); "
                                                 "default the scenario's output.figures")
    _common(p)
    p = sub.add_parser("probe", help="phi, J, mu and the displacement at surface points (u, v) of a gel output",
                       description="phi at each point by the point law's local solve from the stored deformation "
                                   "and mu there (FORMULATION F5; docs/scenarios.md, 'Point values')")
    p.add_argument("results", help="results file (HDF5) of a gel_transient run")
    p.add_argument("--at", type=_uv_pair, action="append", required=True, metavar="U,V",
                   help="a surface parameter point (repeat for several)")
    when = p.add_mutually_exclusive_group()
    when.add_argument("--output", type=int, default=-1, help="index of the stored output (default -1: the last)")
    when.add_argument("--time", type=float, default=None, help="time of a stored output [s]")
    p.add_argument("--patch", type=int, default=None, metavar="K",
                   help="the patch the points lie on (a multi-patch run: 0..patches-1; default the only one)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    _common(p, "probe")
    p = sub.add_parser("check", help="validate a scenario file (nothing is compiled or run)")
    p.add_argument("scenario", help="scenario file (TOML)")
    _common(p)
    p = sub.add_parser("info", help="backends and devices found, versions; with RESULTS its summary")
    p.add_argument("results", nargs="?", default=None, help="a results file to summarise and check: the run's state "
                                                            "(complete, running, stopped or interrupted at step k), "
                                                            "backend, device and source commit")
    _common(p, "info")
    from gelkernels.inverse.cli import add_inverse_arguments, add_lcurve_arguments

    for name, what, add in (("inverse", "identify scenario parameters from measurements (F10)",
                             add_inverse_arguments),
                            ("lcurve", "L-curve of the regularisation weight beta (F10)", add_lcurve_arguments)):
        p = sub.add_parser(name, help=what, description="The inverse problem comes from the scenario's [inverse] "
                           "table; an option given here replaces the table's value. Design variables and "
                           "--synthetic/--fixed paths are dotted scenario paths, e.g. gel.mu0, gel.mu_i, material.chi, "
                           "bc.0.value. The JSON summary goes to --out (default <output.directory>/<name>_<command>.json).")
        p.add_argument("scenario", help="scenario file (TOML) of the forward problem, with its [inverse] table")
        add(p, standalone=False)
        _common(p, "inverse")
    return ap


def _uv_pair(text):
    """--at U,V: two numbers."""
    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected U,V (two numbers), got {text!r}") from None


def _err(msg):
    print(f"gelshell: {msg}", file=sys.stderr)


def _parse_values(text):
    """Comma-separated TOML values (numbers, strings, booleans) parsed by tomllib (no eval).
    The text must be exactly a list of complete values: newlines and control characters are
    refused, and the list is parsed between brackets on lines of their own, so text that closes
    the list early (trailing text, a comment, a second key) is a syntax error, never ignored."""
    from gelkernels.scenario.schema import tomllib

    bad = [c for c in text if ord(c) < 32 or ord(c) == 127]
    if bad:
        raise ValueError(f"--set values {text!r}: contain a newline or control character (allowed: one line of "
                         "comma-separated TOML values)")
    try:
        doc = tomllib.loads(f"v = [\n{text}\n]\n")
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"--set values {text!r} are not comma-separated TOML values ({exc})") from None
    if set(doc) != {"v"} or not doc["v"]:
        raise ValueError(f"--set values {text!r}: trailing text after the values (allowed: comma-separated TOML "
                         "values only)")
    return doc["v"]


def _cmd_run(a):
    from gelkernels.scenario import run
    from gelkernels.scenario.run import ALREADY_COMPLETE
    from gelkernels.scenario.limits import check_cli_path

    if a.results is not None:
        check_cli_path(a.results, "--results")
    out = run(a.scenario, backend=a.backend, device=a.device, results=a.results, restart=a.restart,
              quiet=a.quiet, figures=not a.no_figures, export=True if a.export else None, threads=a.threads,
              overwrite=a.overwrite)
    if out.message == ALREADY_COMPLETE:
        if not a.quiet:
            print(f"{out.results} is already complete ({out.n_steps} steps): nothing to restart (--overwrite runs it "
                  "again)")
        return EXIT_OK
    if not a.quiet:
        for p in out.figures + out.exports:
            print(f"wrote {p}")
    if not out.completed:
        again = ("fix the cause and continue with --restart, or start over with --overwrite" if out.restartable else
                 "fix the cause and rerun with --overwrite; static runs are not restartable")
        _err(f"run did not complete: {out.message} (finished steps kept in {out.results}; {again})")
        return EXIT_INCOMPLETE
    return EXIT_OK


def _cmd_sweep(a):
    from gelkernels.scenario import load_scenario, run_sweep
    from gelkernels.scenario.limits import check_cli_path

    axes = []
    for s in a.set:
        path, eq, vals = s.partition("=")
        if not eq or not path:
            raise ValueError(f"--set {s!r}: expected PATH=V1,V2,...")
        axes.append((path.strip(), _parse_values(vals)))
    scn = load_scenario(a.scenario)
    if a.out is not None:
        check_cli_path(a.out, "--out")
    out = a.out or os.path.join(scn.output.directory, f"{scn.name}_sweep")
    recs = run_sweep(scn, axes, out, mode="zip" if a.zip else "product", workers=a.workers, backend=a.backend,
                     device=a.device, quiet=a.quiet, overwrite=a.overwrite)
    bad = [r for r in recs if not r.get("completed")]
    if not a.quiet:
        for r in recs:
            print(f"{r['index']:3d} {json.dumps(r['overrides'])}: {'ok' if r.get('completed') else r.get('message')}"
                  f" -> {r['results']}")
    if bad:
        _err(f"{len(bad)} of {len(recs)} variants did not complete (see {out}/sweep.json)")
        return EXIT_INCOMPLETE
    return EXIT_OK


def _cmd_design(a):
    """gelshell design SCENARIO: design.runner.run_design; exit 0 when the stopping rule was met,
    1 when the run stopped before it (max_iter, or a steady state that could not be followed)."""
    from gelkernels.design import run_design
    from gelkernels.design.equilibrium import EquilibriumError
    from gelkernels.scenario.limits import check_cli_path

    if a.results is not None:
        check_cli_path(a.results, "--results")
    try:
        out = run_design(a.scenario, backend=a.backend, device=a.device, threads=a.threads, results=a.results,
                         resume=a.resume, overwrite=a.overwrite, quiet=a.quiet, figures=not a.no_figures,
                         max_iter=a.max_iter)
    except EquilibriumError as exc:
        _err(f"design did not complete: {_one_line(exc)}")
        return EXIT_INCOMPLETE
    if not a.quiet and out.result is not None:
        for p in (out.record, out.summary_path, out.figure):
            if p:
                print(f"wrote {p}")
    if not out.converged:
        _err(f"design did not converge: {out.message} (record {out.record}; continue with --resume and a larger "
             "--max-iter)")
        return EXIT_INCOMPLETE
    return EXIT_OK


def _open_verified(path):
    """Results(path) after checking all its checksums and digests (a damaged or corrupted file
    is refused, exit 2, before anything is written); a file that a killed run left flagged open
    for writing then has its flags cleared, so that any HDF5 reader opens it (ParaView, plain
    h5py.File; integrity.clear_open_flags: not while a live run writes it)."""
    from gelkernels.io.integrity import clear_open_flags
    from gelkernels.io.results import Results

    with Results(path) as r:
        r.verify()
    clear_open_flags(path)
    return Results(path)


def _cmd_export(a):
    from gelkernels.io.export import export_results

    with _open_verified(a.results) as r:
        samples = tuple(a.samples or r.scenario["output"]["samples"])
    paths = export_results(a.results, a.out, samples, tuple(f.strip() for f in a.format.split(",") if f.strip()))
    if not a.quiet:
        for p in paths:
            print(f"wrote {p}")
    return EXIT_OK


def _cmd_figures(a):
    from gelkernels.io.figures import DEFAULT_KINDS, make_figures

    with _open_verified(a.results) as r:
        kinds = a.kinds.split(",") if a.kinds else (r.scenario["output"]["figures"]
                                                    or DEFAULT_KINDS["gel" if r.is_gel else "shell"])
    paths = make_figures(a.results, a.out or os.path.dirname(os.path.abspath(a.results)), kinds)
    if not a.quiet:
        for p in paths:
            print(f"wrote {p}")
    return EXIT_OK


def _cmd_probe(a):
    """gelshell probe RESULTS --at U,V ...: phi, J = 1/phi, mu and the displacement at surface
    points of a stored gel output (io/probe.py), after checking the file's checksums."""
    import numpy as np

    from gelkernels.scenario import material_fields

    with _open_verified(a.results) as r:
        if not r.is_gel:
            raise ValueError(f"{a.results}: probe needs a gel_transient run, this is {r.kind}")
        k = a.output
        if a.time is not None:
            times = r.times
            hit = [j for j, t in enumerate(times) if abs(t - a.time) <= 1e-9 * max(1.0, abs(t))]
            if not hit:
                raise ValueError(f"--time: {a.time:g} s is not a stored output (allowed: "
                                 f"{', '.join(f'{t:g}' for t in times)})")
            k = hit[0]
        fields = material_fields(r.scenario) if r.scenario.get("fields") else None
        v = r.point_values([list(p) for p in a.at], k, a.backend, a.device or "cpu", fields, a.patch)
        t = float(r.times[k])
    rows = [{"uv": [float(u) for u in v["uv"][n]], "x": v["x"][n].tolist(), "displacement": v["displacement"][n].tolist(),
             "mu": float(v["mu"][n]), "phi": np.asarray(v["phi"][n]).tolist(), "J": np.asarray(v["J"][n]).tolist()}
            for n in range(len(a.at))]
    if a.json:
        print(json.dumps({"results": a.results, "time_s": t, "points": rows}, indent=1))
        return EXIT_OK
    print(f"{a.results} at t = {t:g} s (phi by the local solve at each point, J = 1/phi)")
    print(f"{'u':>8} {'v':>8} {'ux [mm]':>12} {'uy [mm]':>12} {'uz [mm]':>12} {'mu [N mm/mol]':>14} "
          f"{'phi':>12} {'J':>10}")
    for p in rows:
        print(f"{p['uv'][0]:8.4g} {p['uv'][1]:8.4g} " + " ".join(f"{c:12.5e}" for c in p["displacement"])
              + f" {p['mu']:14.6e} {np.ravel(p['phi'])[0]:12.8f} {np.ravel(p['J'])[0]:10.6f}")
    return EXIT_OK


def _cmd_check(a):
    from gelkernels.scenario import load_scenario

    scn = load_scenario(a.scenario)
    if not a.quiet:
        print(f"{a.scenario}: valid {scn.kind} scenario {scn.name!r}")
    return EXIT_OK


def _cmd_info(a):
    from gelkernels.backends import available_backends
    from gelkernels.io.results import versions

    if a.results:
        print(json.dumps(_results_summary(a.results), indent=1))
        return EXIT_OK
    info = {"backends": available_backends(), "versions": versions()}
    if a.backend:
        from gelkernels.backends import get_backend

        b = get_backend(a.backend, a.device)
        info["initialised"] = {"backend": b.name, "device": b.device, "version": str(b.version)}
    print(json.dumps(info, indent=1))
    return EXIT_OK


def _results_summary(path):
    """`gelshell info RESULTS`: what a results file holds and what became of its run (complete,
    running, stopped or interrupted at step k), where it ran (backend, device, threads) and
    from which source commit, after checking all its checksums."""
    with _open_verified(path) as r:
        times = r.times if r.is_gel else r.load_factors
        return {"results": path, "name": r.name, "kind": r.kind, "format_version": r.format_version,
                **r.run_state(), "completed": r.completed, "n_outputs": r.n_outputs,
                ("output_times_s" if r.is_gel else "output_load_factors"): [float(t) for t in times],
                "backend": r.info["backend"], "device": r.info["device"],
                **({"threads": r.info["threads"] or "all"} if r.info["backend"] == "taichi" else {}),
                "commit": r.info["versions"].get("commit"), "gelkernels": r.info["versions"].get("gelkernels"),
                "created": r.info["created"], "checksums": "ok"}


def _cmd_inverse(a):
    """gelshell inverse|lcurve SCENARIO: the inverse driver (gelkernels/inverse/cli.py) on the
    scenario as its forward problem (builder "scenario"), with the inverse problem from the
    scenario's [inverse] table where the command line does not give it; the scenario and every
    design variable's bounds and true value are validated before any solve (F10)."""
    from gelkernels.backends import parse_spec
    from gelkernels.inverse.cli import cli_inverse, cli_lcurve, scenario_arguments
    from gelkernels.scenario import ScenarioError, load_scenario, with_overrides
    from gelkernels.scenario.limits import check_cli_path

    scn = load_scenario(a.scenario)
    from_file = a.var is None and getattr(scn, "inverse", None) is not None
    scenario_arguments(a, getattr(scn, "inverse", None))
    for k, v in enumerate(a.var):
        for which in ("lower", "upper"):
            try:
                with_overrides(scn, {v.path: getattr(v, which)})
            except ScenarioError as exc:
                label = f"inverse.variables.{k}.{which}" if from_file else f"--var {v.path}"
                raise ValueError(f"{label}: {_one_line_error(exc)}") from None
    for path, value in a.synthetic:
        try:
            with_overrides(scn, {path: value})
        except ScenarioError as exc:
            raise ValueError(f"synthetic value {path} = {value!r}: {_one_line_error(exc)}") from None
    if a.out is None:
        a.out = os.path.join(scn.output.directory, f"{scn.name}_{a.command}.json")
    check_cli_path(a.out, "--out")
    name, dev = parse_spec(a.backend or "warp", a.device)
    a.backend = f"{name}:{dev}"
    a.problem = "scenario"
    a.option = [*a.option, ("scenario", os.path.abspath(a.scenario))]
    if a.out is None:
        a.out = os.path.join(scn.output.directory, f"{scn.name}_{a.command}.json")
    else:
        check_cli_path(a.out, "--out")
    rc = (cli_inverse if a.command == "inverse" else cli_lcurve)(a)
    return EXIT_OK if rc is None else int(rc)


def _one_line_error(exc):
    """The first problem of a ScenarioError, as 'field: message'."""
    return "; ".join(f"{f}: {m}" for f, m in exc.errors[:1])


def _one_line(exc):
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


_COMMANDS = {"run": _cmd_run, "design": _cmd_design, "sweep": _cmd_sweep, "export": _cmd_export, "figures": _cmd_figures,
             "check": _cmd_check, "info": _cmd_info, "probe": _cmd_probe, "inverse": _cmd_inverse, "lcurve": _cmd_inverse}


def _log_to_stderr(quiet):
    """The package's log (the kernel frameworks' banners among it, backends/banner.py) on stderr:
    INFO and above, only warnings with --quiet.  Set once per process."""
    log = logging.getLogger("gelkernels")
    if not any(getattr(h, "gelshell", False) for h in log.handlers):
        h = logging.StreamHandler(sys.stderr)
        h.gelshell = True
        h.setFormatter(logging.Formatter("%(name)s: %(message)s"))
        log.addHandler(h)
    log.setLevel(logging.WARNING if quiet else logging.INFO)


def main(argv=None):
    """Entry point of `gelshell`; returns the exit code (see the module docstring)."""
    from gelkernels.io.lock import LockHeldError
    from gelkernels.io.results import ResultsWriteError
    from gelkernels.scenario import RestartError, ScenarioError

    try:
        a = _parser().parse_args(argv)
    except SystemExit as exc:          # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    if a.quiet:
        os.environ["GELSHELL_QUIET"] = "1"
    _log_to_stderr(a.quiet)
    try:
        return _COMMANDS[a.command](a)
    except ScenarioError as exc:
        _err(str(exc))
        return EXIT_INPUT
    except (RestartError, FileNotFoundError, LockHeldError) as exc:
        _err(str(exc))
        return EXIT_INPUT
    except ValueError as exc:
        _err(f"error: {exc}")
        return EXIT_INPUT
    except (MemoryError, RecursionError) as exc:
        _err(f"error: input too large for this machine ({type(exc).__name__}{': ' + str(exc) if str(exc) else ''})")
        return EXIT_INPUT
    except ResultsWriteError as exc:
        _err(f"error: {exc.strerror or exc}")
        return EXIT_WRITE
    except OSError as exc:
        _err(f"error: cannot write or read a file: {_one_line(exc)}")
        return EXIT_WRITE
    except KeyboardInterrupt:
        _err("interrupted; finished steps are kept in the results file (gel runs continue with --restart)")
        return EXIT_INTERRUPTED


def console():
    """The `gelshell` console script: main(), then the process's end without the interpreter's
    teardown where nothing is left to write (_fast_exit)."""
    code = main()
    _fast_exit(code)
    sys.exit(code)


def _fast_exit(code):
    """End the process with `code` by os._exit after the atexit handlers, the backends' release
    (Taichi's offline cache written) and flushed output, skipping the teardown of the interpreter's
    modules and of the frameworks' native runtimes, 0.3-0.5 s of a seed 9.1 run (docs/performance.md,
    "The end of a process").  Only where no HDF5 file is open, no child process is left and no
    thread but this one runs; otherwise it returns and the process ends as usual."""
    import atexit
    import threading

    if "h5py" in sys.modules:
        import h5py

        if h5py.h5f.get_obj_count(h5py.h5f.OBJ_ALL, h5py.h5f.OBJ_FILE):
            return
    if "multiprocessing" in sys.modules:
        import multiprocessing

        if multiprocessing.active_children():
            return
    from gelkernels.backends import release_backends

    release_backends()
    if any(t is not threading.current_thread() and not t.daemon for t in threading.enumerate()):
        return
    atexit._run_exitfuncs()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(code)


if __name__ == "__main__":
    console()
