"""Newton-Raphson with backtracking line search on a reduced (free-dof) system (DESIGN: tangents).

Convergence test (stated): a step converges when the free-dof residual satisfies
  ||r||_2 <= max(rtol * scale, atol),  scale = max(||r_0||_2, ||f_ext||_2)
and the last increment satisfies ||du||_inf <= utol * L_ref (L_ref: model size).
"""
import math
from dataclasses import dataclass, field

import numpy as np

from .linear import LinearSolverError, rigid_body_modes


@dataclass
class NewtonOptions:
    """Tolerances and limits of one Newton solve."""

    rtol: float = 1e-10
    atol: float = 1e-14
    utol: float = 1e-10
    max_iter: int = 30
    line_search: bool = True
    max_backtracks: int = 6

    def __post_init__(self):
        for name in ("rtol", "atol", "utol"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"newton.{name} must be > 0, got {v!r}")
        if self.max_iter < 1:
            raise ValueError(f"newton.max_iter must be >= 1, got {self.max_iter!r}")


@dataclass
class NewtonLog:
    """Residual and increment norms per iteration of one solve."""

    residuals: list = field(default_factory=list)
    increments: list = field(default_factory=list)
    steps: list = field(default_factory=list)
    converged: bool = False
    message: str = ""

    @property
    def iterations(self):
        return len(self.increments)


class NewtonFailure(RuntimeError):
    """Newton did not converge; `log` holds what it computed."""

    def __init__(self, message, log):
        super().__init__(message)
        self.log = log


def newton_solve(model, x, lf, linear, options=None, log_fn=None):
    """Solve R(x; lf) = 0 for the free dofs starting at x (modified in place, returned).

    `model` provides residual(x, lf, want_K), reduced (a ReducedSystem), external_force(lf)."""
    opt = options or NewtonOptions()
    red = model.reduced
    log = NewtonLog()
    lref = float(np.ptp(model.disc.X, axis=0).max()) or 1.0
    fscale = np.linalg.norm(red.vector(model.external_force(lf)))
    R, K = model.residual(x, lf, True)
    r = red.vector(R)
    rnorm = np.linalg.norm(r)
    scale = max(rnorm, fscale)
    log.residuals.append(rnorm)
    du_inf = np.inf
    for it in range(opt.max_iter + 1):
        if not math.isfinite(rnorm):
            log.message = f"non-finite residual at iteration {it}"
            raise NewtonFailure(log.message, log)
        if it == 0:
            done = rnorm <= opt.atol
        else:
            done = rnorm <= max(opt.rtol * scale, opt.atol) and du_inf <= opt.utol * lref
        if done:
            log.converged = True
            return x, log
        if it == opt.max_iter:
            break
        try:
            du = linear.solve(red.matrix(K), -r, near_nullspace=rigid_body_modes(x, red)
                              if linear.name == "amg" else None)
        except LinearSolverError as exc:
            log.message = str(exc)
            raise NewtonFailure(log.message, log) from exc
        dfull = red.expand(du).reshape(-1, 3)
        alpha = 1.0
        for _ in range(opt.max_backtracks if opt.line_search else 0):
            Rt, _ = model.residual(x + alpha * dfull, lf, False)
            rt = np.linalg.norm(red.vector(Rt))
            if math.isfinite(rt) and rt <= (1.0 - 1e-4 * alpha) * rnorm + opt.rtol * scale:
                break
            alpha *= 0.5
        x += alpha * dfull
        du_inf = float(np.abs(alpha * du).max()) if du.size else 0.0
        R, K = model.residual(x, lf, True)
        r = red.vector(R)
        rnorm = np.linalg.norm(r)
        log.residuals.append(rnorm)
        log.increments.append(du_inf)
        log.steps.append(alpha)
        if log_fn:
            log_fn(f"  newton {it + 1:2d}: |r| = {rnorm:.3e}  |du|inf = {du_inf:.3e}  alpha = {alpha:g}")
    log.message = (f"no convergence in {opt.max_iter} iterations (|r| = {rnorm:.3e}, "
                   f"target {max(opt.rtol * scale, opt.atol):.3e})")
    raise NewtonFailure(log.message, log)
