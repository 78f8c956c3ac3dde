"""Time stepping of the coupled gel model (FORMULATION F8, F8.1; docs/time_integration.md).

Two programs.  The default, the paper's: backward Euler with a Newton-driven dt: a step that
fails (Newton, linear solver or the local phi solve) is retried with dt halved; after easy
steps (at most `easy_iterations` Newton iterations) dt grows by `grow`, up to dt_max.  With
`rtol_time` (F8.1): variable-step BDF2 (its storage term written as a backward-Euler one
through model.combine_histories, so the model and kernels are those of backward Euler) with
dt set by a local error estimate: Milne's device on the quadrature-point phi against a
quadratic extrapolation of the last three steps, relative to phi, kept below
rtol_time * dt / t_end (error per unit step: the estimates sum to at most rtol_time).  In
both, each step solves the monolithic (x, mu) system by Newton, output times are hit exactly
and every accepted step is kept, so a run that must give up returns what it computed.

Newton's start (option `predictor`): "constant" (default) starts from the last state z;
"quadratic" extrapolates the quadratic through the last three accepted states,
z + s r_n + s (s + h_n) (r_n - r_n-1) / (h_n + h_n-1) for a step s, with r_k = (z_k - z_k-1) / h_k
the rates of the last two steps; "linear" keeps its first two terms.  The prescribed values of
the new time are set on top; before there are two past steps the order falls to what they
allow.  A step's changes far below the largest of their field (round-off, such as a flat
sheet's out-of-plane displacement) are not extrapolated (_rate): carried from step to step
below what Newton resolves, they would grow into an imperfection.  A step that fails from the
extrapolated state is retried once from z with the same dt before dt is halved; that retry is
counted in TransientResult.predictor_fallbacks, not in failed_steps (the step did not fail,
its start did).
The start changes the iterates, not the tolerance: on the same steps, where the step's
equilibrium is the one both starts reach, the results agree to the Newton tolerance (with the
adaptive dt the iteration counts also steer the steps, and the outputs then differ by the time
discretisation's error); the quadratic start saves a quarter of the Newton iterations of the
seed 9.1 sheet (192 -> 146; linear 171; docs/time_integration.md).  It is not the default
because where several equilibria are near, it can reach another one: a pinned flat sheet swelling in its plane (tests/scenarios/small_sheet.toml
with t_d = 30 s, mu0 = -195869 N mm/mol) came out buckled (|u_z| = 1.5 mm at 180 s) from the
quadratic start and flat from the constant one, while at mu0 = -195000 and -196500 both starts
stay flat (docs/time_integration.md).

Checkpoints and restart: `on_step` receives a StepRecord after every accepted step, holding the
complete step-loop state (TransientState: t, z, phi_n, the step-size controller's next dt, the
next output index, the counters and the predictor's last two rates and steps) at full
float64; passing that state back as `start` continues the integration exactly as if it had
not stopped (bitwise on a deterministic backend: warp:cpu, or taichi:cpu at any thread count
with the deterministic assembly, docs/architecture.md); for BDF2 the state carries the two
previous phi histories, step sizes and the last step's influx.
"""
import math
from dataclasses import dataclass, field, replace

import numpy as np

from gelkernels.model.state import LocalSolveError, StepRecord, TransientState

from .linear import make_linear_solver
from .newton import NewtonFailure, NewtonOptions, newton_solve


@dataclass
class TransientResult:
    """States at the output times, the step log (t, dt, Newton iterations) and the Newton log
    (residual norms per iteration and field) of every accepted step."""

    times: list = field(default_factory=list)
    states: list = field(default_factory=list)
    phi: list = field(default_factory=list)
    reactions: list = field(default_factory=list)
    step_log: list = field(default_factory=list)
    newton_logs: list = field(default_factory=list)
    failed_steps: int = 0          # attempts rejected and retried with a smaller dt
    predictor_fallbacks: int = 0   # attempts from the extrapolated start retried from the last state
    influx: float = 0.0            # time-integrated solvent influx through mu-Dirichlet dofs [mol]
    completed: bool = False
    message: str = ""
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TransientOptions:
    """The adaptive time program of solve_transient (F8) and its defaults, the only place they
    are written: first step dt0 [s], smallest step dt_min [s] before giving up, largest step
    dt_max [s] (None: t_end), growth factor `grow` after an easy step (at most
    `easy_iterations` Newton iterations), and the Newton options of each step.
    rtol_time: None (default) for backward Euler with that program (F8); a number in
    [1e-8, 0.1] for error-controlled BDF2 (F8.1): the local error estimate of each step dt,
    relative to phi at every quadrature point, stays below rtol_time * dt / t_end, so that the
    estimates of a run sum to at most rtol_time (grow and easy_iterations then unused).
    predictor: Newton's start of each step, "quadratic" or "linear" (extrapolation of the last
    two steps or of the last one) or "constant" (the last state); see the module docstring."""

    dt0: float = 10.0
    dt_min: float = 1e-3
    dt_max: float = None
    grow: float = 1.5
    easy_iterations: int = 5
    newton: NewtonOptions = field(default_factory=lambda: NewtonOptions(rtol=1e-9))
    rtol_time: float = None
    predictor: str = "constant"

    def __post_init__(self):
        if self.predictor not in PREDICTORS:
            raise ValueError(f"predictor must be one of {', '.join(PREDICTORS)}, got {self.predictor!r}")
        r = self.rtol_time
        lo, hi = RTOL_TIME
        if r is not None and not (isinstance(r, (int, float)) and math.isfinite(r) and lo <= r <= hi):
            raise ValueError(f"rtol_time must lie in [{lo:g}, {hi:g}] (or None: backward "
                             f"Euler), got {r!r}")


RTOL_TIME = (1e-8, 0.1)     # allowed range of TransientOptions.rtol_time
PREDICTORS = {"constant": 0, "linear": 1, "quadratic": 2}   # TransientOptions.predictor: its order
RATE_FLOOR = 1e-6     # changes of a step below this fraction of its field's largest are not extrapolated (_rate)
# BDF2 step controller (F8.1): with e = est * t_end / step (error per unit step),
# new step = step * clip(SAFETY * (rtol / e)^(1/2), SHRINK, GROW_MAX);
# GROW_MAX < 1 + sqrt(2) keeps variable-step BDF2 zero-stable.
SAFETY, SHRINK, GROW_MAX = 0.9, 0.2, 2.0


@dataclass(frozen=True)
class StepGrid:
    """A step sequence planned in advance: dt0 [s] growing by `grow` after EVERY step up to
    dt_max [s].  For forward maps that must be smooth in their parameters (finite-difference
    gradients of the inverse problem, F10): the adaptive rule of TransientOptions would switch
    step sequences between neighbouring parameter values."""

    dt0: float = 5.0
    dt_max: float = 600.0
    grow: float = 1.5

    def times(self, t_end, also=()):
        """The planned step ends up to t_end, with the times `also` inserted (sorted)."""
        t, dt, grid = 0.0, self.dt0, []
        while t < t_end * (1 - 1e-12):
            t = min(t + dt, t_end)
            grid.append(t)
            dt = min(dt * self.grow, self.dt_max)
        return sorted(set(grid) | set(also))


def _bdf2(step, past_dt):
    """Variable-step BDF2 (F8.1) as a backward-Euler step: (weights of C(phi_n), C(phi_{n-1}))
    of its storage history and the effective step, step / a0, a0 = (1 + 2w)/(1 + w),
    w = step / h_n.  Normalised, BDF2 reads C - [(1 + w)^2 C_n - w^2 C_{n-1}] / (1 + 2w)
    + (step / a0) div(flux) = 0."""
    w = step / past_dt[0]
    b = w * w / (1.0 + 2.0 * w)
    return (1.0 + b, -b), step * (1.0 + w) / (1.0 + 2.0 * w)


def _bdf2_error(step, phi, phi_n, past_phi, past_dt):
    """Milne's estimate of the local error of the BDF2 step `step` to phi (F8.1), relative to
    phi, max over the quadrature points: kappa |phi - P| / phi with P the quadratic through the
    last three phi extrapolated to the new time and kappa = c_B / (c_B - c_P) from the leading
    error terms c_B y''' of BDF2 and c_P y''' of P (docs/time_integration.md)."""
    h, h1, h2 = step, past_dt[0], past_dt[1]
    w = h / h1
    c_b = h ** 3 * (1.0 + w) ** 2 / (6.0 * w * (1.0 + 2.0 * w))
    c_p = -h * (h + h1) * (h + h1 + h2) / 6.0
    l2 = h * (h + h1) / (h2 * (h1 + h2))
    l1 = -h * (h + h1 + h2) / (h2 * h1)
    l0 = (h + h1 + h2) * (h + h1) / ((h1 + h2) * h1)
    pred = l0 * phi_n + l1 * past_phi[0] + l2 * past_phi[1]
    return float(np.max(c_b / (c_b - c_p) * np.abs(phi - pred) / phi))


def _rate(z_new, z, step, n_cp):
    """The predictor's rate (z_new - z) / step of an accepted step, with the changes below
    RATE_FLOOR of the largest change of their field (of the first n_cp rows, the control points:
    the displacement columns x, y, z together, and mu; the rows after them, a multi-patch
    model's Lagrange multipliers, together) set to zero: a change that small is round-off or
    Newton tolerance, not motion.
    Extrapolated, it would be carried into the next step's start below what Newton resolves and
    accumulate from step to step: a flat sheet's out-of-plane displacement, zero by symmetry,
    grew from 1e-18 to 1e-13 mm over 10 steps, enough to seed buckling where the flat state is
    unstable (module docstring)."""
    d = z_new - z
    for f in (d[:n_cp, :3], d[:n_cp, 3:], d[n_cp:]):     # views: the fields of the state (StateLayout)
        f[np.abs(f) <= RATE_FLOOR * np.abs(f).max(initial=0.0)] = 0.0
    return d / step


def _predict(z, step, rates, rate_dt, order):
    """Newton's start of a step of length `step` from z (module docstring): the extrapolation of
    order min(order, len(rates)) through z and the past rates (newest first) of steps rate_dt."""
    p = z + step * rates[0]
    if order == 2 and len(rates) == 2:
        p += (step * (step + rate_dt[0]) / (rate_dt[0] + rate_dt[1])) * (rates[0] - rates[1])
    return p


def _next_step(dt, t, target):
    """The step toward the next output time `target` for the error-controlled program: dt, the
    remainder once it is at most dt, half the remainder below 2 dt (no sliver steps, F8.1)."""
    rest = target - t
    if rest <= dt:
        return rest
    return 0.5 * rest if rest < 2.0 * dt else dt


def solve_transient(model, t_end, output_times=None, dt0=None, dt_min=None, dt_max=None, grow=None,
                    easy_iterations=None, linear_solver="direct", newton=None, log_fn=None,
                    on_step=None, start=None, options=None, rtol_time=None, predictor=None):
    """Integrate a TransientModel (solvers/protocol.py) to t_end [s] (F8, F8.1); see the module
    docstring.

    The time program is `options` (a TransientOptions; default TransientOptions()), with the
    keywords dt0, dt_min, dt_max, grow, easy_iterations, newton, rtol_time and predictor replacing its
    fields where they are given (not None).
    on_step: called with a StepRecord after every accepted step (e.g. to write a checkpoint).
    start: a TransientState to continue from (default: the model's initial state at t = 0);
    the result then holds the steps and outputs after it only."""
    given = dict(dt0=dt0, dt_min=dt_min, dt_max=dt_max, grow=grow, easy_iterations=easy_iterations,
                 newton=newton, rtol_time=rtol_time, predictor=predictor)
    prog = replace(options or TransientOptions(), **{k: v for k, v in given.items() if v is not None})
    dt0, dt_min, dt_max = prog.dt0, prog.dt_min, prog.dt_max
    grow, easy_iterations, rtol = prog.grow, prog.easy_iterations, prog.rtol_time
    if not (math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a finite number > 0 [s], got {t_end!r}")
    if not (math.isfinite(dt0) and 0 < dt_min <= dt0):
        raise ValueError(f"dt0 must satisfy 0 < dt_min <= dt0, got dt0={dt0!r}, dt_min={dt_min!r}")
    outs = sorted(set(float(t) for t in (output_times if output_times is not None else [t_end])))
    if outs[0] <= 0 or outs[-1] > t_end:
        raise ValueError(f"output_times must lie in (0, t_end], got {outs}")
    dt_max = dt_max or t_end
    linear = make_linear_solver(linear_solver) if isinstance(linear_solver, str) else linear_solver
    opts = prog.newton
    res = TransientResult(info={**model.info(), "linear_solver": linear.name,
                                "integrator": "backward_euler" if rtol is None else "bdf2"})
    past_phi, past_dt, step_influx = [], [], 0.0     # the BDF2 program's past (F8.1), newest first
    rates, rate_dt, plain = [], [], False   # the predictor's past, newest first; retry from z (module docstring)
    order = PREDICTORS[prog.predictor]
    n_cp = getattr(model, "n_cp", model.state_layout.n_nodes)     # control-point rows of the state (_rate)
    if start is None:
        z, phi_n = model.initial_state()
        t, dt, k_out, n_steps = 0.0, float(dt0), 0, 0
    else:
        z, phi_n = np.array(start.z, dtype=np.float64), np.array(start.phi_n, dtype=np.float64)
        t, dt, k_out, n_steps = float(start.t), float(start.dt), int(start.k_out), int(start.n_steps)
        res.failed_steps, res.influx = int(start.failed_steps), float(start.influx)
        lay = model.state_layout
        if z.shape != lay.shape or phi_n.shape != lay.history_shape:
            raise ValueError(f"start: state shapes z {z.shape}, phi_n {phi_n.shape} do not match the "
                             f"model {lay.shape}, {lay.history_shape}")
        if rtol is not None and start.past_phi is not None:
            past_phi = [np.array(p, dtype=np.float64) for p in start.past_phi]
            past_dt, step_influx = [float(h) for h in start.past_dt], float(start.step_influx)
        if start.rates is not None:
            rates = [np.array(r, dtype=np.float64) for r in start.rates]
            rate_dt = [float(h) for h in start.rate_dt]
    while t < t_end * (1 - 1e-12):
        target = outs[k_out] if k_out < len(outs) else t_end
        step = min(dt, target - t) if rtol is None else _next_step(dt, t, target)
        predicted = order > 0 and len(rates) > 0 and not plain
        try:
            if past_phi:      # BDF2: its storage term through the history of a backward-Euler step
                weights, dt_eff = _bdf2(step, past_dt)
                model.begin_step(dt_eff, model.combine_histories([phi_n, past_phi[0]], weights))
            else:
                model.begin_step(step, phi_n)
            trial = model.apply_prescribed(_predict(z, step, rates, rate_dt, order) if predicted else z.copy(),
                                           t + step)
            trial, log = newton_solve(model, trial, t + step, linear, opts, None)
        except (NewtonFailure, LocalSolveError) as exc:
            if predicted:
                plain = True
                res.predictor_fallbacks += 1
                if log_fn:
                    log_fn(f"t = {t:g} s: step {step:g} s from the extrapolated state failed ({exc}); "
                           "retrying from the last state")
                continue
            res.failed_steps += 1
            dt = 0.5 * step
            if log_fn:
                log_fn(f"t = {t:g} s: step {step:g} s failed ({exc}); retrying with {dt:g} s")
            if dt < dt_min:
                res.message = f"gave up at t = {t:g} s: dt below dt_min = {dt_min:g} s ({exc})"
                return res
            continue
        R = log.residual
        if rtol is not None:
            # error per unit step: the local errors of the steps sum to at most rtol by t_end
            err = (_bdf2_error(step, model.history(), phi_n, past_phi, past_dt) * t_end / step
                   if len(past_phi) == 2 else None)
            factor = GROW_MAX if not err else min(GROW_MAX, SAFETY * math.sqrt(rtol / err))
            if err is not None and err > rtol:
                res.failed_steps += 1
                dt = step * max(SHRINK, factor)
                if log_fn:
                    log_fn(f"t = {t:g} s: step {step:g} s rejected (time error {err:.2e} > {rtol:g}); "
                           f"retrying with {dt:g} s")
                if dt < dt_min:
                    res.message = f"gave up at t = {t:g} s: dt below dt_min = {dt_min:g} s (time error {err:.2e})"
                    return res
                continue
            # the solvent the BDF2 storage history carries over from the last step (F8.1)
            step_influx = model.influx(R) + (-weights[1] * step_influx if past_phi else 0.0)
            res.influx += step_influx
            past_phi, past_dt = [phi_n] + past_phi[:1], [step] + past_dt[:1]
            if err is not None:
                dt = min(step * factor, dt_max)
        else:
            res.influx += model.influx(R)           # mu-rows are time-integrated (mol)
        rates, rate_dt, plain = [_rate(trial, z, step, n_cp)] + rates[:1], [step] + rate_dt[:1], False
        z, t = trial, t + step
        phi_n = model.history()
        res.step_log.append((t, step, log.iterations))
        res.newton_logs.append(log)
        if log_fn:
            log_fn(f"t = {t:9.2f} s  dt = {step:8.3f} s  newton {log.iterations}")
        n_steps += 1
        is_out = k_out < len(outs) and abs(t - outs[k_out]) <= 1e-9 * max(1.0, t)
        reac = None
        if is_out:
            res.times.append(t)
            res.states.append(z.copy())
            res.phi.append(phi_n.copy())
            reac = model.reactions(R)
            res.reactions.append(reac)
            k_out += 1
        if rtol is None and log.iterations <= easy_iterations:
            dt = min(step * grow, dt_max) if step >= dt else dt
        if on_step is not None:
            state = TransientState(t, z, phi_n, dt, k_out, n_steps, res.failed_steps, res.influx,
                                   rates=np.array(rates), rate_dt=tuple(rate_dt))
            if rtol is not None:
                state = replace(state, past_phi=np.array(past_phi), past_dt=tuple(past_dt), step_influx=step_influx)
            on_step(StepRecord(step, log, is_out, reac, state))
    res.completed = True
    return res
