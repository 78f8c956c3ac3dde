"""Forward problems of the inverse analysis (FORMULATION F10): s -> {u, mu} at measurement times.

The seed builders (seed_9_1 .. seed_9_3 here, seed_9_4 and seed_9_5 in disk_problems.py) load
the shipped scenario files examples/scenarios/seed_9_*.toml, the one source of the seed cases
(issue 12), and apply the design values to them as scenario overrides (`seed_scenario`).

A `ForwardProblem` is plain, picklable data: the name of a registered model builder, the
builder's options, the measurement times, the time program, the backend spec and where the
observation is sampled (control points or parametric surface points).  `evaluate(values)`
builds the GelModel with the named design variables applied (dotted paths, below) and runs
`solve_transient` to the measurement times; it is what one member of a batch does in a worker.

Design-variable paths understood by every built-in gel builder (internal units, F1):

  model.mu0                   environment chemical potential mu0 of mu_bar(t) [N mm/mol]
  model.mu_i                  initial/dry-state chemical potential (F3, F8): phi0 solves
                              mu_loc(phi0) = mu_i; initial mu and mu_bar(0) equal mu_i
  model.phi0                  initial polymer fraction (alternative to model.mu_i)
  model.t_d                   decay time of mu_bar(t) [s]
  material.chi / material.shear_modulus / material.diffusivity / material.temperature
  bc.<side>.<x|y|z>           prescribed displacement [mm] of the edge row of side u0/u1/v0/v1

The disk builders seed_9_4 and seed_9_5 (disk_problems.py) take the model./material. paths and
load.u (prescribed centre displacement) or load.q (lateral pressure) instead of bc.*.

A scenario-dict-based problem (apply `with_overrides`, then build) is one more builder: a
function `builder(values, backend, threads, **options) -> GelModel` registered with
`register_builder(name, fn, paths)`, or given as "module:function".
"""
import importlib
import math
import re
import time
from dataclasses import dataclass, field, replace

import numpy as np

from gelkernels.model.materials import Gel
from solvers.transient import StepGrid, TransientOptions

# admissible ranges of the generic gel paths (lower, upper, lower closed, upper closed), internal units
PATH_RANGES = {
    "model.mu0": (-math.inf, math.inf, False, False),
    "model.mu_i": (-math.inf, 0.0, False, False),
    "model.phi0": (0.0, 1.0, False, False),
    "model.t_d": (0.0, math.inf, False, False),
    "material.chi": (0.0, 0.5, True, True),
    "material.shear_modulus": (0.0, math.inf, False, False),
    "material.diffusivity": (0.0, math.inf, False, False),
    "material.temperature": (0.0, math.inf, False, False),
}
_BC = re.compile(r"^bc\.(u0|u1|v0|v1)\.([xyz])$")


def gel_path_range(path, **_options):
    """(lower, upper, lower closed, upper closed): admissible range of a design-variable path of
    the built-in gel builders; ValueError naming the path and the known paths when it is not one."""
    if path in PATH_RANGES:
        return PATH_RANGES[path]
    if _BC.match(path):
        return (-math.inf, math.inf, False, False)
    raise ValueError(f"unknown design-variable path {path!r}; known: {sorted(PATH_RANGES)} and "
                     "bc.<u0|u1|v0|v1>.<x|y|z>")


def seed_gel(**overrides):
    """Seed-paper gel (section 9) as the shipped seed scenarios give it ([material] of
    examples/scenarios/seed_9_1.toml: G = 0.1 MPa, chi = 0.1, Omega = 1e-4 m^3/mol,
    D = 5e-9 m^2/s, 298 K, in internal units); `overrides` replace fields by name."""
    from gelkernels.scenario import load_scenario, shipped_scenario

    mt = load_scenario(shipped_scenario("seed_9_1")).material
    kw = dict(shear_modulus=mt.shear_modulus, chi=mt.chi, temperature=mt.temperature, omega=mt.omega,
              diffusivity=mt.diffusivity)
    kw.update(overrides)
    return Gel(**kw)


# design paths of the seed builders -> scenario paths (the gel's [gel] table); material.* map to themselves
_SCENARIO_PATHS = {"model.mu0": "gel.mu0", "model.mu_i": "gel.mu_i", "model.phi0": "gel.phi0", "model.t_d": "gel.t_d"}


def _split(values):
    """Design values by target: scenario overrides (model.* -> gel.*, material.*) and
    prescribed edge displacements (side, component, value)."""
    overrides, bc = {}, []
    for path, v in values.items():
        gel_path_range(path)
        v = float(v)
        if path.startswith(("model.", "material.")):
            overrides[_SCENARIO_PATHS.get(path, path)] = v
        else:
            _, side, comp = path.split(".")
            bc.append((side, comp, v))
    if "gel.mu_i" in overrides and "gel.phi0" in overrides:
        raise ValueError("model.mu_i and model.phi0 both fix the initial state; give one of them")
    return overrides, bc


def seed_scenario(name, values=None, overrides=None):
    """The shipped scenario `name` (examples/scenarios/<name>.toml, the one source of the seed
    case) with scenario `overrides` (dotted paths, e.g. the mesh) and the design `values` of the
    seed paths applied (module docstring: model.* and material.* as scenario overrides,
    bc.<side>.<c> as a prescribed edge displacement appended to the file's [[bc]]), re-validated
    in full (F10)."""
    from gelkernels.scenario import load_scenario, shipped_scenario, with_overrides

    model, bc = _split(dict(values or {}))
    d = load_scenario(shipped_scenario(name)).to_dict()
    d["bc"] += [{"type": "fix", "side": side, "components": comp, "value": v} for side, comp, v in bc]
    return with_overrides(d, {**dict(overrides or {}), **model})


def _seed_model(name, values, backend, device, threads, overrides):
    """The GelModel of the shipped seed scenario `name` (seed_scenario) on the backend."""
    from gelkernels.scenario import build_model

    return build_model(seed_scenario(name, values, overrides), backend=_spec(backend, device), threads=threads)


def _elements(name, n_u, n_v):
    """mesh.elements override [n_u, n_v] (a None keeps the file's count), or none."""
    if n_u is None and n_v is None:
        return {}
    from gelkernels.scenario import load_scenario, shipped_scenario

    fu, fv = load_scenario(shipped_scenario(name)).mesh.elements
    return {"mesh.elements": [fu if n_u is None else int(n_u), fv if n_v is None else int(n_v)]}


def build_seed_9_1(values=None, backend=None, threads=None, n1=None, n2=None, device=None):
    """Seed 9.1 (examples/scenarios/seed_9_1.toml): the sheet pinned at X1 = 0, solvent at
    X1 = H, on n1 x n2 elements (default the file's 10 x 20)."""
    return _seed_model("seed_9_1", values, backend, device, threads, _elements("seed_9_1", n1, n2))


def build_seed_9_2(values=None, backend=None, threads=None, n=None, device=None):
    """Seed 9.2 (examples/scenarios/seed_9_2.toml): the quarter sheet with symmetry on u0 and
    v0, solvent on u1 and v1, on n x n elements (default the file's 10 x 10)."""
    return _seed_model("seed_9_2", values, backend, device, threads, _elements("seed_9_2", n, n))


def build_seed_9_3(values=None, backend=None, threads=None, n_u=None, n_v=None, device=None):
    """Seed 9.3 (examples/scenarios/seed_9_3.toml): the arched strip (dry sizes) with both ends
    pinned and in the solvent, on n_u x n_v elements (default the file's 20 x 10)."""
    return _seed_model("seed_9_3", values, backend, device, threads, _elements("seed_9_3", n_u, n_v))


def _spec(backend, device):
    if device and backend and ":" not in backend:
        return f"{backend}:{device}"
    return backend


def build_scenario(values=None, backend=None, threads=None, scenario=None):
    """A scenario file (docs/scenarios.md) as a forward problem: the design values are dotted
    scenario paths (e.g. "gel.mu0", "gel.mu_i", "material.chi", "bc.0.value") applied by
    gelkernels.scenario.with_overrides, which re-validates the whole scenario (F10)."""
    from gelkernels.scenario import build_model, with_overrides

    if not scenario:
        raise ValueError("the scenario builder needs the option scenario=<path of a TOML file>")
    return build_model(with_overrides(scenario, dict(values or {})), backend=backend, threads=threads)


def scenario_path_range(path, scenario=None, **_options):
    """Range of a scenario path as a design variable: the path must name a number in the
    scenario (after its defaults); the allowed range is the schema's, checked when the value is
    applied (gelkernels.scenario.with_overrides raises ScenarioError naming the field)."""
    from gelkernels.scenario import load_scenario

    cur = load_scenario(scenario).to_dict()
    for key in path.split("."):
        if isinstance(cur, list) and key.isdigit() and int(key) < len(cur):
            cur = cur[int(key)]
        elif isinstance(cur, dict) and key in cur:
            cur = cur[key]
        else:
            raise ValueError(f"design-variable path {path!r} does not name a value of the scenario {scenario}")
    if cur is not None and (isinstance(cur, bool) or not isinstance(cur, (int, float))):
        raise ValueError(f"design-variable path {path!r} names a {type(cur).__name__}, not a number")
    return (-math.inf, math.inf, False, False)


@dataclass(frozen=True)
class Builder:
    """A registered model builder: fn(values, backend, threads, **options) -> GelModel and the
    admissible range of each design-variable path it understands (path_range(path, **options))."""

    fn: object
    path_range: object = gel_path_range


BUILDERS = {
    "seed_9_1": Builder(build_seed_9_1),
    "seed_9_2": Builder(build_seed_9_2),
    "seed_9_3": Builder(build_seed_9_3),
    "scenario": Builder(build_scenario, scenario_path_range),
}


def register_builder(name, fn, path_range=gel_path_range):
    """Register a model builder under `name` (workers resolve it by name; register it at import
    time of a module the workers import, or pass "module:function" as the builder instead)."""
    BUILDERS[name] = Builder(fn, path_range)


def get_builder(name):
    """The Builder registered as `name`, or the function named "package.module:function"."""
    if name in BUILDERS:
        return BUILDERS[name]
    if ":" in name:
        mod, _, attr = name.partition(":")
        obj = getattr(importlib.import_module(mod), attr)
        return obj if isinstance(obj, Builder) else Builder(obj, getattr(obj, "path_range", gel_path_range))
    raise ValueError(f"unknown problem builder {name!r}; registered: {sorted(BUILDERS)} "
                     "(or give 'module:function')")


@dataclass
class Observation:
    """The forward operator's output (F10): at each measurement time, the displacement u (n_t,
    n_p, 3) [mm] and chemical potential mu (n_t, n_p) [N mm/mol] at the sampled points, and
    the solve's statistics."""

    times: np.ndarray
    u: np.ndarray
    mu: np.ndarray
    info: dict = field(default_factory=dict)

    def field(self, name):
        """Flattened observation of one field ('u' or 'mu')."""
        if name == "u":
            return self.u.reshape(-1)
        if name == "mu":
            return self.mu.reshape(-1)
        raise ValueError(f"field must be 'u' or 'mu', got {name!r}")


class ForwardSolveError(RuntimeError):
    """A forward solve did not reach the last measurement time."""


def normalize_sample(sample):
    """None, ("cp", (indices...)) or ("uv", ((u, v), ...)) as hashable tuples; ValueError else."""
    if sample is None:
        return None
    kind, pts = sample
    if kind == "cp":
        return kind, tuple(int(i) for i in np.atleast_1d(pts))
    if kind == "uv":
        return kind, tuple((float(a), float(b)) for a, b in np.asarray(pts, dtype=float).reshape(-1, 2))
    raise ValueError(f"sample kind must be 'cp' or 'uv', got {kind!r}")


def _freeze(d):
    return tuple(sorted((str(k), v) for k, v in dict(d or {}).items()))


@dataclass(frozen=True)
class ForwardProblem:
    """Picklable forward problem s -> Observation (F10).

    builder: registered name (`BUILDERS`) or "module:function"; options: builder keyword
    options (mesh sizes, ...); fixed: design-path values applied on every evaluation (the
    scenario's other parameters); output_times: measurement times [s]; time program dt0,
    dt_max, grow: backward Euler grows dt by `grow` after EVERY accepted step (up to dt_max), so
    the step sequence does not depend on the parameters and the forward map stays smooth for
    finite differences (the adaptive rule of solve_transient would switch step sequences
    between neighbouring parameter values); sample: None for all control points, ("cp",
    indices) or ("uv", ((u, v), ...)) for sampled surface points; backend: spec such as
    'warp:cpu' (time_grid: the planned step ends); threads: Taichi CPU threads (1 gives
    bitwise-reproducible batches; None: whatever this process initialised Taichi with, else all
    cores; a count other than the initialised one raises, docs/architecture.md "Backends");
    newton_rtol: relative residual tolerance of each Newton solve."""

    builder: str
    output_times: tuple = (3600.0,)
    options: tuple = ()
    fixed: tuple = ()
    backend: str = "warp:cpu"
    threads: int = 1
    dt0: float = StepGrid.dt0
    dt_max: float = StepGrid.dt_max
    grow: float = StepGrid.grow
    sample: tuple = None
    newton_rtol: float = TransientOptions().newton.rtol

    def __post_init__(self):
        object.__setattr__(self, "options", _freeze(self.options))
        object.__setattr__(self, "fixed", _freeze(self.fixed))
        times = tuple(sorted(float(t) for t in np.atleast_1d(self.output_times)))
        if not times or times[0] <= 0 or not all(math.isfinite(t) for t in times):
            raise ValueError(f"output_times must be finite times > 0 [s], got {self.output_times!r}")
        object.__setattr__(self, "output_times", times)
        object.__setattr__(self, "sample", normalize_sample(self.sample))
        if not (self.dt0 > 0 and self.dt_max >= self.dt0 and self.grow >= 1.0):
            raise ValueError("time program: need dt0 > 0, dt_max >= dt0, grow >= 1, got "
                             f"dt0={self.dt0}, dt_max={self.dt_max}, grow={self.grow}")
        for path, _ in self.fixed:
            self.path_range(path)

    def time_grid(self):
        """The planned step ends: dt0 growing by `grow` per step up to dt_max, with the
        measurement times inserted.  They are passed to solve_transient as output times, so a
        step that must be cut back is subdivided and the run rejoins the same grid: neighbouring
        parameter values share one time discretisation except inside a cut-back interval."""
        return StepGrid(self.dt0, self.dt_max, self.grow).times(self.output_times[-1], self.output_times)

    def key(self):
        """Hashable identity of the problem (for caches and results files)."""
        return repr(self)

    def with_sample(self, sample):
        """The same problem sampled at other points."""
        return replace(self, sample=sample)

    def path_range(self, path):
        """Admissible (lower, upper, lower closed, upper closed) range of a design-variable path; ValueError if unknown."""
        return get_builder(self.builder).path_range(path, **dict(self.options))

    def build(self, values):
        """The GelModel with the fixed values and then `values` applied."""
        merged = {**dict(self.fixed), **dict(values)}
        return get_builder(self.builder).fn(merged, backend=self.backend, threads=self.threads,
                                             **dict(self.options))

    def evaluate(self, values):
        """Forward solve at design values `values` ({path: value}); Observation at the output
        times, or ForwardSolveError naming the values when the solve gives up."""
        t0 = time.perf_counter()
        m = self.build(values)
        res = self.solve(m)
        if not res.completed:
            raise ForwardSolveError(f"forward solve at {dict(values)} did not finish: {res.message}")
        return self.observe(m, res.times, res.states, res.step_log, res.failed_steps, t0)

    def program(self):
        """(t_end, keyword arguments of solve_transient) of the planned grid (F8, F10): the one
        time program of the forward solve and of its recorded run for the adjoint gradient."""
        from solvers.newton import NewtonOptions

        grid = self.time_grid()
        return grid[-1], dict(output_times=grid, dt0=self.dt0, dt_max=self.dt_max, grow=self.grow,
                              easy_iterations=10 ** 9, newton=NewtonOptions(rtol=self.newton_rtol))

    def solve(self, model):
        """solve_transient of `model` (one GelModel or a StackedGelModel) on the planned grid."""
        from solvers.transient import solve_transient

        t_end, kw = self.program()
        return solve_transient(model, t_end, **kw)

    def observe(self, m, times, states, step_log, failed_steps, t0):
        """The Observation of model m from its states on the grid (kept at the output times)."""
        at = {round(t, 6): k for k, t in enumerate(times)}
        keep = [at[round(t, 6)] for t in self.output_times]
        # control-point rows only: a multi-patch model's state carries its multipliers after them
        n_cp = getattr(m, "n_cp", len(m.disc.X))
        states = np.stack([states[k][:n_cp] for k in keep])       # (n_t, n_cp, 4)
        u = states[:, :, :3] - m.disc.X[None, :n_cp]
        mu = states[:, :, 3]
        if self.sample is not None:
            kind, pts = self.sample
            if kind == "cp":
                idx = np.asarray(pts, dtype=np.int64)
                u, mu = u[:, idx], mu[:, idx]
            else:
                uv = np.asarray(pts, dtype=float)
                u = np.stack([m.displacement_at(z[:, :3], uv[:, 0], uv[:, 1]) for z in states])
                mu = np.stack([_field_at(m, z[:, 3], uv) for z in states])
        info = {"steps": len(step_log), "failed_steps": failed_steps,
                "newton": int(sum(s[2] for s in step_log)), "wall_s": time.perf_counter() - t0}
        return Observation(np.asarray([times[k] for k in keep]), u, mu, info)


def _field_at(m, values, uv):
    """The NURBS interpolation sum_A R_A(u, v) f_A of a nodal scalar field at parameter points."""
    s = m.surface.copy()
    P = np.zeros_like(s.P)
    P[..., 0] = np.asarray(values).reshape(P.shape[:-1])
    s.P = P
    return s.evaluate(uv[:, 0], uv[:, 1])[:, 0]
