"""Incremental static solution with load stepping and cut-back (docs/architecture.md, "Newton,
line search, cut-back").

The load factor goes from 0 to 1 over the requested steps; a step whose Newton solve fails
is halved (up to `max_cuts` times in a row) and retried from the last converged state.
Every converged step is kept, so a run that must give up returns what it computed.
"""
from dataclasses import dataclass, field, replace

import numpy as np

from .linear import LinearSolverError, make_linear_solver
from .newton import NewtonFailure, NewtonLog, NewtonOptions, newton_solve


@dataclass
class StaticResult:
    """Converged load factors, control points, reactions (the forces the supports exert on the
    shell, full dof vector, zero at free dofs) and Newton logs per step."""

    load_factors: list = field(default_factory=list)
    states: list = field(default_factory=list)
    reactions: list = field(default_factory=list)
    logs: list = field(default_factory=list)
    info: dict = field(default_factory=dict)
    completed: bool = False
    message: str = ""

    @property
    def x(self):
        return self.states[-1]

    def displacement(self, model, step=-1):
        """Control-point displacement of a converged step from the initial state."""
        return self.states[step] - model.initial_state()[0]


def _attempt(model, x, lf, linear, opts, log_fn):
    """Newton from the last converged x to load factor lf; a failure without the line search
    is retried once with it before the caller cuts the step."""
    try:
        return newton_solve(model, model.apply_prescribed(x.copy(), lf), lf, linear, opts, log_fn)
    except NewtonFailure:
        if opts.line_search:
            raise
    return newton_solve(model, model.apply_prescribed(x.copy(), lf), lf, linear,
                        replace(opts, line_search=True), log_fn)


def solve_static(model, load_factors=(1.0,), linear_solver="direct", newton=None,
                 max_cuts=8, log_fn=None, raise_on_failure=True, on_step=None):
    """Follow the load factors (increasing sequence ending at the full load) by Newton.

    Returns a StaticResult; on failure after `max_cuts` halvings raises NewtonFailure with the
    partial result attached as `.result` (or returns it if raise_on_failure is False).
    `on_step(res)` is called after each converged step (res holds it last), e.g. to write
    results incrementally."""
    lfs = np.asarray(load_factors, dtype=float)
    if lfs.ndim != 1 or lfs.size == 0 or not np.all(np.isfinite(lfs)):
        raise ValueError("load_factors must be a non-empty 1-D sequence of finite numbers")
    linear = make_linear_solver(linear_solver) if isinstance(linear_solver, str) else linear_solver
    opts = newton or NewtonOptions()
    res = StaticResult(info={**model.info(), "linear_solver": linear.name})
    x, _ = model.initial_state()
    lf_done = 0.0
    targets = list(lfs)
    cuts = 0
    while targets:
        lf = targets[0]
        try:
            trial, log = _attempt(model, x, lf, linear, opts, log_fn)
        except NewtonFailure as exc:
            cuts += 1
            if cuts > max_cuts:
                res.message = f"gave up at load factor {lf:g} after {max_cuts} cut-backs: {exc}"
                if raise_on_failure:
                    err = NewtonFailure(res.message, exc.log)
                    err.result = res
                    raise err from exc
                return res
            mid = 0.5 * (lf_done + lf)
            if log_fn:
                log_fn(f"step to lf={lf:g} failed ({exc}); cutting back to {mid:g}")
            targets.insert(0, mid)
            continue
        cuts = 0
        targets.pop(0)
        x, lf_done = trial, lf
        R = log.residual
        res.load_factors.append(lf)
        res.states.append(x.copy())
        res.reactions.append(model.reactions(R))
        res.logs.append(log)
        if on_step is not None:
            on_step(res)
        if log_fn:
            log_fn(f"lf = {lf:.4g}: converged in {log.iterations} iterations, residuals "
                   + " ".join(f"{v:.1e}" for v in log.residuals))
    res.completed = True
    return res


def solve_linear(model, load_factor=1.0, linear_solver="direct", raise_on_failure=True):
    """Linear analysis (F6 linearised at the initial state): one solve of the tangent at the
    reference, K(X) u = -(R(X) + K(X) u_p) on the free dofs, u_p the prescribed displacements
    at `load_factor` (no load-factor scaling of a nonlinear solve).  The reactions are those
    of the linearised residual R(X) + K(X) u.  Returns a StaticResult with one state; when the
    tangent is singular raises NewtonFailure (the empty result attached as `.result`), or
    returns that result with its message if raise_on_failure is False."""
    linear = make_linear_solver(linear_solver) if isinstance(linear_solver, str) else linear_solver
    res = StaticResult(info={**model.info(), "linear_solver": linear.name, "analysis": "linear"})
    x0, _ = model.initial_state()
    red = model.reduced
    R0, K0 = model.residual(x0, load_factor, True)
    up = (model.apply_prescribed(x0.copy(), load_factor) - x0).reshape(-1)
    log = NewtonLog()
    try:
        du = linear.solve(red.matrix(K0), -red.vector(R0 + red.full_product(K0, up)),
                          near_nullspace=model.near_nullspace(x0) if linear.needs_near_nullspace else None)
    except LinearSolverError as exc:
        res.message = log.message = f"linear analysis: {exc}"
        if not raise_on_failure:
            return res
        err = NewtonFailure(log.message, log)
        err.result = res
        raise err from exc
    u = up + red.expand(du)
    R = R0 + red.full_product(K0, u)
    log.residuals.append(float(np.linalg.norm(red.vector(R))))
    log.increments.append(float(np.abs(du).max(initial=0.0)))
    log.converged, log.residual = True, R
    res.load_factors.append(float(load_factor))
    res.states.append(x0 + u.reshape(x0.shape))
    res.reactions.append(model.reactions(R))
    res.logs.append(log)
    res.completed = True
    return res
