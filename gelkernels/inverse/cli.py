"""Command-line front of the inverse analysis (FORMULATION F10).

`gelshell inverse` / `gelshell lcurve` (the scenario CLI) call `cli_inverse(args)` /
`cli_lcurve(args)` with an argparse namespace built by `add_inverse_arguments(parser)` /
`add_lcurve_arguments(parser)`; `python -m gelkernels.inverse {inverse,lcurve} ...` runs them
stand-alone.  Values are in the internal units (F1: mm, N, s, mol; chemical potential in
N mm/mol, 1 J/mol = 1e3).

    python -m gelkernels.inverse inverse --problem seed_9_1 --option n1=5 --option n2=10 \\
        --times 1 --var model.mu0=-2.2e5:-4e5:-1e5 --synthetic model.mu0=-2e5 --noise 0.5 \\
        --results out/inv.h5 --out out/inv.json
"""
import argparse
import json
import os
import sys

import numpy as np

from gelkernels.scenario.limits import bounded_int
from solvers.transient import StepGrid


def _kv(text):
    k, sep, v = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return k, json.loads(v)
    except json.JSONDecodeError:
        return k, v


def _var(text):
    from .design import DesignVariable

    path, sep, rest = text.partition("=")
    parts = rest.split(":")
    if not sep or len(parts) not in (3, 4, 5):
        raise argparse.ArgumentTypeError(f"--var expects PATH=START:LOWER:UPPER[:SCALE[:PRIOR]], got {text!r}")
    nums = [float(x) for x in parts]
    kw = dict(zip(("start", "lower", "upper", "scale", "prior"), nums))
    return DesignVariable(path, **kw)


#: the options' defaults (one place: the stand-alone parser's defaults, and what `gelshell
#: inverse SCENARIO` uses for an option that neither the command line nor [inverse] gives)
DEFAULTS = dict(option=[], fixed=[], times=[1.0], var=None, measurements=None, synthetic=[], noise=0.5, seed=0,
                fields="u,mu", components="xyz", gradient="fd", fd="forward", fd_step=0.01, tol=1e-3, max_iter=30,
                executor="serial", workers=None, dt0=StepGrid.dt0, grow=StepGrid.grow, dt_max=StepGrid.dt_max,
                results=None, resume=False, out=None, beta=0.0, betas=list(np.logspace(-5, 1, 7)), figure=None)


def _common(p, standalone=True):
    """The inverse arguments; `standalone=False` leaves out --problem and --backend, which
    `gelshell inverse SCENARIO --backend ...` provides, and leaves every option unset (None)
    so that the scenario's [inverse] table, then DEFAULTS, fill what the command line does
    not give (scenario_arguments)."""
    d = DEFAULTS if standalone else dict.fromkeys(DEFAULTS)
    if standalone:
        p.add_argument("--problem", required=True,
                       help="registered builder (seed_9_1 .. seed_9_5, scenario) or module:function")
        p.add_argument("--backend", default="warp:cpu", help="backend spec of every forward solve (default warp:cpu)")
    p.add_argument("--option", type=_kv, action="append", default=d["option"], help="builder option KEY=VALUE")
    p.add_argument("--fixed", type=_kv, action="append", default=d["fixed"], help="fixed design-path value PATH=VALUE")
    p.add_argument("--times", type=float, nargs="+", default=d["times"],
                   help="measurement times [h] (scenario: [inverse] times, in s)")
    p.add_argument("--var", type=_var, action="append", required=standalone,
                   help="design variable PATH=START:LOWER:UPPER[:SCALE[:PRIOR]] (scenario: [[inverse.variables]])")
    p.add_argument("--measurements", help="CSV or HDF5 file of measured data (Measurements.from_csv/from_hdf5)")
    p.add_argument("--synthetic", type=_kv, action="append", default=d["synthetic"],
                   help="true value PATH=VALUE for experiment-like data (instead of --measurements)")
    p.add_argument("--noise", type=float, default=d["noise"],
                   help="noise half-width a of eta ~ U[-a, a] [percent] (default 0.5)")
    p.add_argument("--seed", type=int, default=d["seed"], help="seed of the synthetic noise (default 0)")
    p.add_argument("--fields", default=d["fields"], help="measured fields, comma-separated: u (displacement), mu "
                                                          "(chemical potential); default u,mu")
    p.add_argument("--components", default=d["components"], help="measured displacement components (default xyz)")
    p.add_argument("--gradient", choices=["fd", "adjoint"], default=d["gradient"],
                   help="fd: finite differences (n + 1 forward solves per iteration, one batch); adjoint: one "
                        "forward solve and one adjoint sweep per iteration (model.mu0, prescribed displacements, "
                        "material scalars; docs/inverse.md)")
    p.add_argument("--fd", choices=["forward", "central"], default=d["fd"],
                   help="finite-difference scheme of --gradient fd (default forward)")
    p.add_argument("--fd-step", type=float, default=d["fd_step"], help="finite-difference step relative to each variable's value, Delta s = fd_step * |s| (its "
                        "scale where s = 0; default 0.01, F10)")
    p.add_argument("--tol", type=float, default=d["tol"], help="stop when the objective changes by at most tol of its "
                        "first value, |L_i - L_(i-1)| / L_0 (default 1e-3)")
    p.add_argument("--max-iter", type=bounded_int("max-iter", 1, 100000), default=d["max_iter"],
                   help="MMA iterations at most, 1..100000 (default 30)")
    p.add_argument("--executor", default=d["executor"], help="serial | process | a registered runner")
    p.add_argument("--workers", type=bounded_int("workers", 1, 1024), default=d["workers"],
                   help="worker processes, 1..1024")
    p.add_argument("--dt0", type=float, default=d["dt0"], help="first step of the planned grid [s]")
    p.add_argument("--grow", type=float, default=d["grow"], help="growth of the step after every step")
    p.add_argument("--dt-max", type=float, default=d["dt_max"], help="largest step [s]")
    p.add_argument("--results", help="HDF5 file of the per-iteration records")
    p.add_argument("--resume", action="store_true", help="continue the run recorded in --results")
    p.add_argument("--out", help="JSON summary (gelshell: default <output.directory>/<name>_<command>.json)")
    p.set_defaults(output_times=None)


def scenario_arguments(args, inv):
    """Complete the arguments of `gelshell inverse/lcurve SCENARIO` (docs/scenarios.md,
    "Inverse problems"): an option not given on the command line takes the value of the
    scenario's [inverse] table `inv` (InverseSettings or None), else DEFAULTS.  The data come
    from the command line when it gives --measurements or --synthetic, else from the table;
    the table's times [s] are the measurement times unless --times [h] is given.  ValueError
    when no design variable is given anywhere (F10)."""
    from .design import DesignVariable

    file = {}
    if inv is not None:
        me = inv.measurements
        file = dict(var=[DesignVariable(v.path, v.start, v.lower, v.upper, v.scale, v.prior) for v in inv.variables],
                    noise=me.noise, seed=me.seed, fields=",".join(inv.fields) if inv.fields else None,
                    components=inv.components, gradient=inv.gradient, fd=inv.fd, fd_step=inv.fd_step, tol=inv.tol,
                    max_iter=inv.max_iter, executor=inv.executor, workers=inv.workers, dt0=inv.dt0, grow=inv.grow,
                    dt_max=inv.dt_max, beta=inv.beta)
        lc = inv.lcurve
        if lc is not None:
            file["betas"] = lc.betas or list(np.logspace(np.log10(lc.range.lo), np.log10(lc.range.hi), lc.range.n))
        if not args.measurements and not args.synthetic:
            args.measurements, args.synthetic = me.file, sorted((me.synthetic or {}).items())
        if args.times is None:
            args.output_times = tuple(inv.times)
    for key, default in DEFAULTS.items():
        if hasattr(args, key) and getattr(args, key) in (None, []):
            setattr(args, key, file[key] if file.get(key) is not None else default)
    if not args.var:
        raise ValueError("--var: no design variable (allowed: --var PATH=START:LOWER:UPPER or [[inverse.variables]] "
                         "in the scenario)")
    return args


def add_inverse_arguments(parser, standalone=True):
    """Arguments of `inverse` (one inverse run at a given beta)."""
    _common(parser, standalone)
    parser.add_argument("--beta", type=float, default=DEFAULTS["beta"] if standalone else None,
                        help="Tikhonov weight beta of Eq. 104 (default 0; scenario: [inverse] beta)")
    return parser


def add_lcurve_arguments(parser, standalone=True):
    """Arguments of `lcurve` (the residual L-curve over --betas, knee chosen automatically)."""
    _common(parser, standalone)
    parser.add_argument("--betas", type=float, nargs="+", default=DEFAULTS["betas"] if standalone else None,
                        help="regularisation weights of the L-curve points (default 1e-5 .. 10, 7 values; scenario: [inverse.lcurve])")
    parser.add_argument("--figure", help="PNG of the L-curve (default: none)")
    return parser


def _setup(args):
    from .measurements import Measurements, synthetic
    from .problems import ForwardProblem

    if bool(args.measurements) == bool(args.synthetic):
        raise SystemExit("give either --measurements FILE or --synthetic PATH=VALUE (not both)")
    times = args.output_times or tuple(3600.0 * t for t in args.times)
    problem = ForwardProblem(args.problem, output_times=times,
                             options=dict(args.option), fixed=dict(args.fixed), backend=args.backend,
                             dt0=args.dt0, grow=args.grow, dt_max=args.dt_max)
    for v in args.var:
        problem.path_range(v.path)     # an unknown path is refused before any solve
    fields = tuple(f for f in args.fields.split(",") if f)
    if args.measurements:
        path = args.measurements
        meas = (Measurements.from_hdf5(path, args.noise) if path.endswith((".h5", ".hdf5"))
                else Measurements.from_csv(path, args.noise))
        problem = problem.with_sample(meas.sample)
    else:
        meas = synthetic(problem, dict(args.synthetic), args.noise, args.seed, fields)[0]
    kw = dict(fields=fields, components=args.components, gradient=args.gradient, fd=args.fd, fd_step=args.fd_step,
              tol=args.tol,
              max_iter=args.max_iter, executor=args.executor, max_workers=args.workers, resume=args.resume,
              target=dict(args.synthetic) or None,
              log=None if getattr(args, "quiet", False) else print)
    return problem, meas, kw


def _write(path, data):
    if path:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump(data, f, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))


def cli_inverse(args):
    """Run one inverse analysis from parsed arguments; print and write the summary; exit code:
    0 converged, 1 not converged, 4 converged but a gradient used fewer batch members than
    asked (InverseResult.degraded; the failures are in the summary)."""
    from .identify import invert

    problem, meas, kw = _setup(args)
    r = invert(problem, args.var, meas, beta=args.beta, results=args.results, **kw)
    for p, rep in r.identifiability.items():
        print(f"{p} = {rep['value']:.8g} +- {rep['sigma']:.3g} (1 sigma, noise-implied); sensitivity "
              f"{rep['sensitivity']:.3g}")
    print(f"{r.iterations} iterations, {r.stop_reason}, {r.n_forward} forward solves"
          + (f", {r.n_adjoint} adjoint sweeps" if r.gradient == "adjoint" else "") + f", {r.wall_s:.1f} s")
    _write(args.out, r.summary())
    if r.degraded:
        print(f"warning: the gradients of iterations {r.degraded} used fewer batch members than asked "
              f"({len(r.failures)} member failures, listed in the summary)", file=sys.stderr)
    return (4 if r.degraded else 0) if r.converged else 1


def cli_lcurve(args):
    """Run the residual L-curve from parsed arguments; report the chosen beta; exit code."""
    from .lcurve import lcurve

    problem, meas, kw = _setup(args)
    lc = lcurve(problem, args.var, meas, args.betas, figure=args.figure, results=args.results, **kw)
    kn = "none" if lc.kneedle is None else f"{lc.betas[lc.kneedle]:.4g}"
    print(f"chosen beta = {lc.beta:.4g} (maximum curvature); Kneedle: {kn}; "
          + ("agree" if lc.agree else "; ".join(lc.notes)))
    print(f"identified at the chosen beta: {lc.result.values}")
    _write(args.out, {"betas": lc.betas, "residuals": lc.residuals, "reg_norms": lc.reg_norms,
                      "chosen_beta": lc.beta, "kneedle_index": lc.kneedle, "agree": lc.agree,
                      "result": lc.result.summary()})
    return 0


def main(argv=None):
    """python -m gelkernels.inverse {inverse,lcurve} ..."""
    ap = argparse.ArgumentParser(prog="python -m gelkernels.inverse", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    add_inverse_arguments(sub.add_parser("inverse", help="one inverse run"))
    add_lcurve_arguments(sub.add_parser("lcurve", help="residual L-curve"))
    args = ap.parse_args(argv)
    return cli_inverse(args) if args.cmd == "inverse" else cli_lcurve(args)


if __name__ == "__main__":
    sys.exit(main())
