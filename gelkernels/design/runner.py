"""Design runs from scenario files: `gelshell design SCENARIO` and `run_design` (docs/design.md,
"Design scenarios"; docs/scenarios.md, "Design runs").

A `gel_design` scenario states the gel sheet (geometry, mesh, material, BCs and loads as a gel
scenario; every mu dof goes into the bath at gel.mu0), the design field, the target, the
alignment, the smoothness weight and the optimiser settings.  `build_design` turns it into a
design.shape.ShapeDesign; `run_design` validates everything before any file is written (the
scenario, the target file, the record path, the device, and that the target covers the flat
sheet), takes the results lock of the record (io/lock.py), runs design.optimize.optimize with
the record written after every iteration, and writes a JSON summary and the design figure
next to the record.  An existing record is replaced only with overwrite=True and continued
only with resume=True (a record that says converged is left as it is).
"""
import json
import os
import time
from dataclasses import dataclass, field

import numpy as np

RECORD_FORMAT = "gelkernels-design-record"


@dataclass
class DesignSetup:
    """A built design run: the ShapeDesign, its ShapeObjective, the design parameter's name and
    unit, and the scenario."""

    design: object
    objective: object
    parameter: str
    unit: str
    scenario: object


@dataclass
class DesignOutcome:
    """What a design run did: the record, summary and figure paths, whether the stopping rule
    was met, why it ended, iterations, this call's wall time, the DesignResult (None when an
    already converged record was found) and the summary dict."""

    record: str
    summary_path: str
    figure: str = ""
    converged: bool = False
    message: str = ""
    iterations: int = 0
    wall_s: float = 0.0
    result: object = None
    summary: dict = field(default_factory=dict)


def build_target(spec):
    """The target surface of [design.target] (design/targets.py): sphere, saddle, a NURBS
    surface from HDF5/.npz, or a point cloud from CSV; a file that cannot be read or holds the
    wrong datasets raises a one-line ValueError naming design.target.path."""
    from .targets import NurbsTarget, PointCloudTarget, SphereTarget, saddle

    if spec.kind == "sphere":
        return SphereTarget(spec.centre, spec.radius)
    if spec.kind == "saddle":
        return saddle(spec.rho, None if spec.domain is None else tuple(tuple(d) for d in spec.domain))
    where = "design.target.path"
    try:
        if spec.kind == "points":
            from ..model.fields import read_csv

            pts = read_csv(spec.path)
            if pts.shape[1] != 3:
                raise ValueError(f"{pts.shape[1]} columns (allowed: x, y, z per row)")
            return PointCloudTarget(pts)
        return NurbsTarget(_read_nurbs(spec.path, spec.group))
    except OSError as exc:
        raise ValueError(f"{where}: cannot read {spec.path}: {exc.strerror or exc}") from None
    except (ValueError, KeyError, IndexError) as exc:
        raise ValueError(f"{where}: {spec.path}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") \
            from None


def _read_nurbs(path, group=None):
    """NurbsSurface from datasets degree [p, q], knots_u, knots_v, control_points (nu, nv, 3) and
    optional weights (nu, nv) of an HDF5 (.h5/.hdf5) or .npz file."""
    from ..nurbs.surface import NurbsSurface

    if str(path).lower().endswith(".npz"):
        with np.load(path, allow_pickle=False) as z:
            d = {k: z[k] for k in z.files}
    else:
        import h5py

        with h5py.File(path, "r") as f:
            g = f[group] if group else f
            d = {k: np.asarray(g[k][()]) for k in g.keys() if isinstance(g[k], h5py.Dataset)}
    missing = [k for k in ("degree", "knots_u", "knots_v", "control_points") if k not in d]
    if missing:
        raise ValueError(f"missing datasets {missing} (allowed: degree, knots_u, knots_v, control_points, weights)")
    p, q = (int(v) for v in np.ravel(d["degree"]))
    return NurbsSurface(p, q, d["knots_u"], d["knots_v"], d["control_points"], d.get("weights"))


def build_design(scenario, backend=None, device=None, threads=None):
    """DesignSetup of a gel_design scenario: the gel model (scenario.build_model), the design
    field (scenario.surface.design_field), the target and the ShapeObjective over the
    quadrature points with area weights, the H1 smoothness penalty when its weight is > 0, and
    the ShapeDesign with the [solver] linear solver (docs/design.md)."""
    from solvers.linear import make_linear_solver

    from ..model.fields import FIELD_PARAMETERS
    from ..scenario.build import build_model
    from ..scenario.surface import build_surface, design_field
    from .regularization import smoothness
    from .shape import ShapeDesign
    from .targets import ShapeObjective

    scn = _design_scenario(scenario)
    d = scn.design
    target = build_target(d.target)
    surf = build_surface(scn)
    fld = design_field(scn, surf)
    m = build_model(scn, backend, device, threads)
    weights = m.disc.wq * m.disc.ref[..., 6]
    objective = ShapeObjective(target, m.disc.R, m.disc.conn, weights, n_cp=m.disc.n_nodes, align=d.align)
    name = d.field.parameter
    reg = {name: smoothness(fld, weight=d.field.smoothness, grid=surf.n_elements)} if d.field.smoothness > 0 else None
    design = ShapeDesign(m, {name: fld}, {name: tuple(d.field.bounds)}, objective, reg,
                         linear=make_linear_solver(scn.solver.linear))
    return DesignSetup(design, objective, name, FIELD_PARAMETERS[name.rsplit(".", 1)[-1]].unit, scn)


def _design_scenario(scenario):
    """The validated scenario, refused unless it is a gel_design one (ValueError naming kind)."""
    from ..scenario.schema import DesignScenario, load_scenario

    scn = load_scenario(scenario)
    if not isinstance(scn, DesignScenario):
        raise ValueError(f"kind: {scn.kind!r} is not a design scenario (allowed: 'gel_design'; run it with "
                         "gelshell run)")
    return scn


def _same_run(record, scn, model):
    """Refuse to continue a record written by another scenario (all but [output], [backend] and
    design.optimizer.max_iter), backend or device (RestartError)."""
    import h5py

    from ..scenario.run import RestartError

    with h5py.File(record, "r") as f:
        a = dict(f.attrs)
    if a.get("format") != RECORD_FORMAT:
        raise RestartError(f"resume: {record} is not a gelshell design record; run without --resume to start over")
    old, new = json.loads(a["scenario"]), scn.to_dict()
    for s in (old, new):
        s.pop("output", None)
        s.pop("backend", None)
        s["design"]["optimizer"].pop("max_iter", None)
    diff = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    if diff:
        raise RestartError(f"resume: {record} was written by a different scenario (differs in: {', '.join(diff)}); "
                           "run with --overwrite to start over")
    info = model.info()
    if (a["backend"], a["device"]) != (info["backend"], info["device"]):
        raise RestartError(f"resume: {record} was computed on {a['backend']}:{a['device']}, this run is on "
                           f"{info['backend']}:{info['device']}; pass the same --backend/--device")
    return bool(a.get("converged", False)), str(a.get("message", ""))


def _write_json(path, data):
    """JSON written to a temporary file and moved into place."""
    tmp = f"{path}.tmp-{os.getpid()}"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1)
    os.replace(tmp, path)


def run_design(scenario, backend=None, device=None, threads=None, results=None, resume=False, overwrite=False,
               quiet=False, figures=True, max_iter=None):
    """Run a gel_design scenario (path, TOML text, dict or validated scenario); returns a
    DesignOutcome (module docstring; docs/scenarios.md, "Design runs").

    backend/device/threads override [backend]; results: the record's path (default
    <output.directory>/<output.results or name.h5>; the summary <stem>.json and the figure
    <stem>.png go next to it); resume continues the record; overwrite replaces it; max_iter
    overrides design.optimizer.max_iter.  Bad input (ScenarioError, ValueError naming the key,
    OutputExistsError, DeviceError) is raised before any file is written; another run on the
    record raises LockHeldError."""
    from ..io.lock import ResultsLock
    from ..io.safe_write import check_target
    from ..scenario.run import check_device, results_path
    from .optimize import optimize

    scn = _design_scenario(scenario)
    record = results_path(scn, results)
    stem = os.path.splitext(record)[0]
    summary_path, figure = stem + ".json", stem + ".png"
    build_target(scn.design.target)
    check_device(scn, backend, device)
    check_target(record, resume, overwrite, restart_option="--resume")
    if max_iter is not None and not (isinstance(max_iter, int) and 0 <= max_iter <= 100000):
        raise ValueError(f"--max-iter: {max_iter!r} (allowed: 0 <= max_iter <= 100000)")
    threads = threads or scn.backend.threads
    setup = build_design(scn, backend, device, threads)
    design, objective, m = setup.design, setup.objective, setup.design.model
    n = m.disc.n_nodes
    if scn.design.check_coverage:
        try:
            objective.check_covers(m.disc.X[:n])
        except ValueError as exc:
            raise ValueError(f"design.target: {exc}") from None
    opts = scn.design.optimizer.given()
    if max_iter is not None:
        opts["max_iter"] = max_iter
    info = m.info()
    attrs = {"format": RECORD_FORMAT, "scenario": json.dumps(scn.to_dict(), sort_keys=True),
             "backend": info["backend"], "device": info["device"], "threads": int(threads or 0)}
    os.makedirs(os.path.dirname(os.path.abspath(record)), exist_ok=True)
    log = None if quiet else print
    with ResultsLock(record):
        cont = resume and os.path.exists(record)
        if cont:
            done, msg = _same_run(record, scn, m)
            if done:
                if not quiet:
                    print(f"{scn.name}: {record} is complete (already converged: {msg}); nothing to do")
                summary = {}
                if os.path.exists(summary_path):
                    with open(summary_path) as f:
                        summary = json.load(f)
                return DesignOutcome(record, summary_path, figure if os.path.exists(figure) else "", True,
                                     f"already converged: {msg}", int(summary.get("iterations", 0)), 0.0, None,
                                     summary)
        elif resume and not quiet:
            print(f"resume: {record} does not exist; starting from the initial design")
        t0 = time.perf_counter()
        res = optimize(design, record=record, resume=cont, log_fn=log, attrs=attrs, **opts)
        wall = time.perf_counter() - t0
        x = res.state.z[:n, :3]
        shape = objective.evaluate(x)
        summary = {"name": scn.name, "kind": scn.kind, "record": record, "parameter": setup.parameter,
                   "field_kind": scn.design.field.kind, "n_coefficients": int(res.c.size),
                   "iterations": res.history[-1]["iteration"], "converged": res.converged, "message": res.message,
                   "value": res.value, "shape_value": res.shape_value,
                   "rms_start": float(np.sqrt(2 * res.history[0]["shape_value"])), "rms": shape.rms,
                   "target": scn.design.target.model_dump(), "align": scn.design.align, "wall_s": wall,
                   "backend": info["backend"], "device": info["device"], "history": res.history}
        _write_json(summary_path, summary)
        drawn = ""
        if figures:
            from .figures import design_figure

            values = res.fields[setup.parameter].evaluate(m.quadrature_points())
            unit = f" [{setup.unit}]" if setup.unit else ""
            design_figure(m, values, f"{setup.parameter}{unit}", x, shape.distance, figure,
                          title=f"{scn.name}: RMS distance {shape.rms:.4g} mm after {summary['iterations']} iterations")
            drawn = figure
    if not quiet:
        print(f"{scn.name}: {res.message}; {summary['iterations']} iterations, {wall:.1f} s; RMS distance "
              f"{summary['rms_start']:.4g} -> {shape.rms:.4g} mm; record {record}")
    return DesignOutcome(record, summary_path, drawn, res.converged, res.message, summary["iterations"], wall, res,
                         summary)
