"""Newton-Raphson with backtracking line search on a reduced (free-dof) system
(docs/architecture.md, "Tangents" and "Newton, line search, cut-back").

Convergence test (stated), per field (x; and mu for the gel): a solve converges when every
field's free-dof residual satisfies
  ||r_f||_2 <= max(rtol * scale_f, atol, floor_f),  scale_f = max(||r_f,0||_2, ||f_ext,f||_2),
(floor_f: the model's round-off level of that field's residual, e.g. 1e-13 G T L for forces),
or, once round-off bounds the residual (stiff materials at small loads, small signals), when
  ||r_f||_2 <= 1e-4 scale_f  and one of: ||du_f||_inf <= utol ||z_f - z_f,0||_inf;
  ||du_f||_inf <= 1e-13 ||z_f||_inf (the round-off of the state); or the last iteration did
  not halve ||r_f|| (no progress left at round-off; Newton at 1e-4 would square it)
(z_0: the state at the start of the solve), or, whatever ||r_f|| / scale_f, when the last
iteration did not halve ||r_f|| and its update was at the round-off of the state,
  ||du_f||_inf <= 1e-13 ||z_f||_inf:
the residual is then the round-off floor of the field itself (the forces of a state known to
round-off), also where scale_f is that round-off (a load far below it: the issue 14 case
|r| = 3.8e-14 of scale 3.8e-14, which no relative test can pass).
"""
import math
from dataclasses import dataclass, field

import numpy as np

from .linear import LinearSolverError


@dataclass
class NewtonOptions:
    """Tolerances and limits of one Newton solve."""

    rtol: float = 1e-10
    atol: float = 0.0
    utol: float = 1e-8
    max_iter: int = 30
    line_search: bool = False
    max_backtracks: int = 6
    chord: bool = True      # reuse the last factorisation where a chord step is predicted to converge

    def __post_init__(self):
        for name in ("rtol", "utol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"newton.{name} must be > 0, got {v!r}")
        if not (math.isfinite(self.atol) and self.atol >= 0):
            raise ValueError(f"newton.atol must be >= 0, got {self.atol!r}")
        if self.max_iter < 1:
            raise ValueError(f"newton.max_iter must be >= 1, got {self.max_iter!r}")


@dataclass
class NewtonLog:
    """Residual and increment norms per iteration of one solve."""

    residuals: list = field(default_factory=list)
    field_residuals: list = field(default_factory=list)   # per iteration: norm of each field
    increments: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    converged: bool = False
    message: str = ""
    tangent_reassemblies: int = 0   # tangents assembled after an expected convergence did not come
    chord_updates: list = field(default_factory=list)   # iterations whose update reused the last factorisation
    residual: np.ndarray = None     # the full residual at the returned state (reactions, influx)

    @property
    def iterations(self):
        return len(self.increments)

    @property
    def chord_steps(self):
        """How many updates were chord steps (_chord_pays)."""
        return len(self.chord_updates)


class NewtonFailure(RuntimeError):
    """Newton did not converge; `log` holds what it computed."""

    def __init__(self, message, log):
        super().__init__(message)
        self.log = log


def _converged(r, r_prev, du, moved, zabs, fields, scales, opt):
    """The per-field test of the module docstring; `du` is None before the first update."""
    for (_, m, floor), scale in zip(fields, scales):
        rf = np.linalg.norm(r[m])
        if du is None:
            if rf > max(opt.atol, floor):
                return False
            continue
        if rf <= max(opt.rtol * scale, opt.atol, floor):
            continue
        du_f = np.abs(du[m]).max(initial=0.0)
        state_roundoff = du_f <= 1e-13 * zabs[m].max(initial=0.0)
        stalled = rf >= 0.5 * np.linalg.norm(r_prev[m])
        if state_roundoff and stalled:
            continue                     # the field's own round-off floor (module docstring)
        at_roundoff = (du_f <= opt.utol * np.abs(moved[m]).max(initial=0.0) or state_roundoff or stalled)
        if not (rf <= 1e-4 * scale and at_roundoff):
            return False
    return True


def _predicted(r, r_prev, power, fields, scales, opt):
    """Whether ||r|| rho^power passes the rtol test with a margin of 10, field by field, where
    rho = ||r|| / ||r_prev|| <= 0.1 is the last iteration's reduction (a field already 10 times
    inside its tolerance counts as passing)."""
    for (_, m, floor), scale in zip(fields, scales):
        rf, rp = np.linalg.norm(r[m]), np.linalg.norm(r_prev[m])
        limit = 0.1 * max(opt.rtol * scale, opt.atol, floor)
        if rf <= limit:
            continue                      # a field well inside its tolerance already
        if rp == 0.0 or rf > 0.1 * rp or rf * (rf / rp) ** power > limit:
            return False
    return True


def _expect_convergence(r, r_prev, it, fields, scales, opt):
    """Whether the residual after the Newton update now taken is expected to pass the rtol test:
    quadratic convergence from the last reduction predicts ||r_next|| ~ ||r|| rho^2 with
    rho = ||r|| / ||r_prev|| per field.  The residual is then assembled without its tangent
    (the tangent at a converged state is never used); a wrong guess costs one more assembly
    with the tangent, never a different iterate."""
    return it > 0 and _predicted(r, r_prev, 2, fields, scales, opt)


def _chord_pays(r, r_prev, it, fields, scales, opt):
    """Whether, after the Newton update now taken, one chord step (the next update solved with
    this iteration's factorisation, DirectSolver.resolve) is predicted to converge: the Newton
    update leaves ||r_next|| ~ ||r|| rho^2, and a chord step with the tangent one iterate
    behind contracts by about that update's reduction, rho^2 again, so ||r_next_next|| ~
    ||r|| rho^4.  Then the next residual is assembled without its tangent and the chord step
    saves a tangent and its factorisation; where the chord step's residual does not pass, the
    tangent is assembled there (one iteration more than Newton at most, the tolerance the same)."""
    return it > 0 and _predicted(r, r_prev, 4, fields, scales, opt)


def line_search(model, x, dfull, du, r, t, opt):
    """Step length along du from the projected residual g(alpha) = du . r(x + alpha du)
    (the slope of the energy for conservative problems): the full step is kept when
    |g(1)| <= eta |g(0)| or the slope is still negative; otherwise the root of g in (0, 1)
    is bracketed by the Illinois method, at most `max_backtracks` residual evaluations."""
    red = model.reduced
    g0 = float(du @ r)
    if not (g0 < 0.0):
        return 1.0

    def g(a):
        Rt, _ = model.residual(x + a * dfull, t, False)
        return float(du @ red.vector(Rt))

    eta = 0.5
    a_hi, g_hi = 1.0, g(1.0)
    if not math.isfinite(g_hi):
        g_hi = abs(g0) * 1e6
    if g_hi <= 0.0 or abs(g_hi) <= eta * abs(g0):
        return 1.0
    a_lo, g_lo = 0.0, g0
    a = 1.0
    side = 0
    for _ in range(opt.max_backtracks):
        a = (a_lo * g_hi - a_hi * g_lo) / (g_hi - g_lo)
        a = min(max(a, a_lo + 0.05 * (a_hi - a_lo)), a_hi - 0.05 * (a_hi - a_lo))
        ga = g(a)
        if not math.isfinite(ga):
            a_hi, g_hi = a, abs(g0) * 1e6
            continue
        if abs(ga) <= eta * abs(g0):
            return a
        if ga > 0.0:
            a_hi, g_hi = a, ga
            if side == -1:
                g_lo *= 0.5
            side = -1
        else:
            a_lo, g_lo = a, ga
            if side == 1:
                g_hi *= 0.5
            side = 1
    return a


def newton_solve(model, x, t, linear, options=None, log_fn=None):
    """Solve R(x; t) = 0 for the free dofs starting at x (modified in place, returned); t is
    the program time (the load factor of a static program, the time of a transient one).

    `model` is a SolverModel (solvers/protocol.py): residual, reduced, external_force,
    field_masks, near_nullspace; `linear` a LinearSolver."""
    opt = options or NewtonOptions()
    red = model.reduced
    linear.set_orderings(model.band_orderings())     # the mesh's sweep, for a banded LU
    fields = model.field_masks()
    log = NewtonLog()
    fext = red.vector(model.external_force(t))
    R, K = model.residual(x, t, True)
    r = red.vector(R)
    rnorm = np.linalg.norm(r)
    scales = [max(np.linalg.norm(r[m]), np.linalg.norm(fext[m])) for _, m, _ in fields]
    log.residuals.append(rnorm)
    log.field_residuals.append([float(np.linalg.norm(r[m])) for _, m, _ in fields])
    moved = np.zeros(red.n)
    du = None
    r_prev = r
    reuse = opt.chord and getattr(linear, "reuses_factorisation", False)
    was_chord = False
    for it in range(opt.max_iter + 1):
        if not math.isfinite(rnorm):
            log.message = f"non-finite residual at iteration {it}"
            raise NewtonFailure(log.message, log)
        zabs = np.zeros(red.n)
        zabs[red.free_red] = np.abs(x.reshape(-1)[red.free_full])
        if _converged(r, r_prev, du, moved, zabs, fields, scales, opt):
            log.converged = True
            log.residual = R
            return x, log
        if it == opt.max_iter:
            break
        # no tangent here (convergence or a chord step was expected): a chord step where the
        # last Newton update's reduction predicts that it converges (_chord_pays), else the
        # tangent after all
        chord = K is None and reuse and not was_chord and _predicted(r, r_prev, 1, fields, scales, opt)
        if K is None and not chord:
            R, K = model.residual(x, t, True)
            r = red.vector(R)
            log.tangent_reassemblies += 1
        try:
            if chord:
                du = linear.resolve(-r)
                log.chord_updates.append(it)
            else:
                Kr = linear.matrix(red, K) if getattr(linear, "accepts_full_data", False) else red.matrix(K)
                du = linear.solve(Kr, -r, near_nullspace=model.near_nullspace(x)
                                  if linear.needs_near_nullspace else None)
        except LinearSolverError as exc:
            log.message = str(exc)
            raise NewtonFailure(log.message, log) from exc
        dfull = red.expand(du).reshape(x.shape)
        alpha = line_search(model, x, dfull, du, r, t, opt) if opt.line_search else 1.0
        x += alpha * dfull
        du = alpha * du
        moved += du
        # the next residual without its tangent where it is expected to converge, or where a
        # chord step from it is (a chord step is taken only where its residual is expected to
        # pass, and is followed by a Newton update)
        was_chord = chord
        tangent = not (chord or _expect_convergence(r, r_prev, it, fields, scales, opt)
                       or (reuse and alpha == 1.0 and _chord_pays(r, r_prev, it, fields, scales, opt)))
        R, K = model.residual(x, t, tangent)
        r_prev, r = r, red.vector(R)
        rnorm = np.linalg.norm(r)
        du_inf = float(np.abs(du).max()) if du.size else 0.0
        log.residuals.append(rnorm)
        log.field_residuals.append([float(np.linalg.norm(r[m])) for _, m, _ in fields])
        log.increments.append(du_inf)
        log.steps.append(alpha)
        if log_fn:
            log_fn(f"  newton {it + 1:2d}: |r| = {rnorm:.3e}  |du|inf = {du_inf:.3e}  alpha = {alpha:g}"
                   + ("  (chord step)" if was_chord else ""))
    log.message = (f"no convergence in {opt.max_iter} iterations (|r| = {rnorm:.3e}; per field "
                   + ", ".join(f"{n}: {np.linalg.norm(r[m]):.3e} of scale {s:.3e}"
                               for (n, m, _), s in zip(fields, scales)) + ")")
    raise NewtonFailure(log.message, log)
