"""The Method of Moving Asymptotes (Svanberg 1987, Int. J. Numer. Meth. Eng. 24:359-373) for
min f0(x) subject to f_i(x) <= 0 (i = 1..m) and xmin <= x <= xmax (FORMULATION F10).

Each iteration replaces f0 and f_i by separable convex approximations in 1/(U - x) and
1/(x - L) about the current iterate, with moving asymptotes L < x < U, and solves that
subproblem exactly: for m = 0 in closed form per variable, otherwise through its concave dual
in the multipliers lambda >= 0 (smooth, maximised with L-BFGS-B), with artificial variables y_i
(cost c_i y_i + d_i y_i^2 / 2) that keep the subproblem feasible (Svanberg 1987, section 4).
Asymptote rules of the 1987 paper: the first two iterations L, U = x -/+ asyinit (xmax - xmin);
then each asymptote's distance from x grows by asyincr when the last two steps of x_j had the
same sign and shrinks by asydecr when they oscillated (kept within 10 (xmax - xmin)).  The small terms 0.001|df| + 1e-5/(xmax - xmin)
of Svanberg's 2007 notes make the approximations strictly convex (a unique subproblem minimiser
even where a derivative vanishes).  Move limits alpha, beta as in the paper (0.9 L + 0.1 x)
together with a relative move limit.

The state between iterations (iteration count, the two previous iterates, the asymptotes) is
the plain data of `MMAState`, so a stopped optimisation continues exactly where it stopped.

Why not a library: the only maintained MMA on PyPI that is compatible with BSD-3 is nlopt's
(MIT), which runs its own driver loop (the globally convergent CCSA variant with inner
iterations): it exposes neither the asymptotes (needed for resumable runs) nor the boundary
between outer iterations (needed for the paper's stopping rule); `mmapy` is GPL-3.  See
docs/inverse.md.
"""
from dataclasses import dataclass

import numpy as np


@dataclass
class MMAState:
    """What an MMA iteration needs from the previous ones (plain arrays; None before use)."""

    iteration: int = 0
    xold1: np.ndarray = None
    xold2: np.ndarray = None
    low: np.ndarray = None
    upp: np.ndarray = None

    def as_dict(self):
        """Arrays by name (for results files); missing ones omitted."""
        d = {"iteration": np.array(self.iteration)}
        for k in ("xold1", "xold2", "low", "upp"):
            v = getattr(self, k)
            if v is not None:
                d[k] = np.asarray(v, dtype=float)
        return d

    @classmethod
    def from_dict(cls, d):
        return cls(int(np.asarray(d["iteration"])), *(None if d.get(k) is None else np.array(d[k], dtype=float)
                                                        for k in ("xold1", "xold2", "low", "upp")))


class MMA:
    """MMA with box bounds xmin < xmax and optional inequality constraints (module docstring).

    asyinit, asyincr, asydecr: asymptote rules; move: relative move limit per iteration (of
    xmax - xmin); albefa: the 0.1 of alpha = L + albefa (x - L); c, d: costs of the artificial
    variables of the constraints; asymin: the least distance of an asymptote from x (of
    xmax - xmin).  Svanberg's 2007 code keeps asymptotes 0.01 (xmax - xmin) away; with the
    1987 approximations (monotone in each variable but for the small convexity terms) every
    step then goes to a move limit at least 0.009 (xmax - xmin) away and the iterates cycle
    instead of converging, so the default lets the asymptotes close in as in the 1987 paper."""

    def __init__(self, xmin, xmax, asyinit=0.5, asyincr=1.2, asydecr=0.7, move=0.5, albefa=0.1,
                 c=1000.0, d=1.0, asymin=1e-9):
        self.xmin = np.asarray(xmin, dtype=float)
        self.xmax = np.asarray(xmax, dtype=float)
        if self.xmin.shape != self.xmax.shape or self.xmin.ndim != 1:
            raise ValueError("xmin and xmax must be 1-D arrays of equal length")
        if not np.all(np.isfinite(self.xmin)) or not np.all(np.isfinite(self.xmax)):
            raise ValueError("MMA needs finite bounds xmin, xmax")
        if not np.all(self.xmin < self.xmax):
            raise ValueError(f"MMA needs xmin < xmax, got xmin={self.xmin}, xmax={self.xmax}")
        if not (0 < asyinit and asyincr >= 1.0 and 0 < asydecr < 1.0 and 0 < move <= 1.0 and 0 < albefa < 1):
            raise ValueError("MMA parameters: need asyinit > 0, asyincr >= 1, 0 < asydecr < 1, "
                             "0 < move <= 1, 0 < albefa < 1")
        self.asyinit, self.asyincr, self.asydecr = asyinit, asyincr, asydecr
        self.move, self.albefa, self.c, self.d, self.asymin = move, albefa, c, d, asymin

    def _asymptotes(self, x, st):
        w = self.xmax - self.xmin
        if st.iteration < 2 or st.xold2 is None:
            low, upp = x - self.asyinit * w, x + self.asyinit * w
        else:
            sgn = (x - st.xold1) * (st.xold1 - st.xold2)
            fac = np.where(sgn > 0, self.asyincr, np.where(sgn < 0, self.asydecr, 1.0))
            low = x - fac * (st.xold1 - st.low)
            upp = x + fac * (st.upp - st.xold1)
            low = np.clip(low, x - 10.0 * w, x - self.asymin * w)
            upp = np.clip(upp, x + self.asymin * w, x + 10.0 * w)
        return low, upp

    def step(self, x, f0, df0, state=None, fc=None, dfc=None, curvature=None):
        """One MMA iteration from x with objective value f0 and gradient df0 (and constraint
        values fc (m,) <= 0 wanted, gradients dfc (m, n)); returns (new x, new MMAState).

        curvature: optional lower bounds h_j >= 0 of the objective's second derivatives (e.g.
        the Gauss-Newton diagonal of a least-squares objective).  The same rho_j is then added
        to df+ and df- in p_j / (U - x)^2 and q_j / (x - L)^2, which keeps the approximation's
        value and gradient at x and raises its second derivative 2 (df+ + rho)/(U - x) +
        2 (df- + rho)/(x - L) to at least h_j (a generalisation of the 2007 convexity term)."""
        x = np.asarray(x, dtype=float)
        df0 = np.asarray(df0, dtype=float)
        st = state or MMAState()
        if x.shape != self.xmin.shape or df0.shape != x.shape:
            raise ValueError("x and df0 must have the length of xmin")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(df0)) and np.isfinite(f0)):
            raise ValueError(f"MMA got a non-finite objective or gradient: f0={f0}, df0={df0}")
        w = self.xmax - self.xmin
        low, upp = self._asymptotes(x, st)
        alpha = np.maximum.reduce([self.xmin, low + self.albefa * (x - low), x - self.move * w])
        beta = np.minimum.reduce([self.xmax, upp - self.albefa * (upp - x), x + self.move * w])
        ux2, xl2 = (upp - x) ** 2, (x - low) ** 2
        eps = 1e-5 / w

        def pq(df):
            dp, dm = np.maximum(df, 0.0), np.maximum(-df, 0.0)
            return ux2 * (1.001 * dp + 0.001 * dm + eps), xl2 * (0.001 * dp + 1.001 * dm + eps)

        p0, q0 = pq(df0)
        if curvature is not None:
            h = np.maximum(np.asarray(curvature, dtype=float), 0.0)
            iu, il = 1.0 / (upp - x), 1.0 / (x - low)
            have = 2.0 * (p0 * iu ** 3 + q0 * il ** 3)
            rho = np.maximum(0.0, (h - have) / (2.0 * (iu + il)))
            p0, q0 = p0 + ux2 * rho, q0 + xl2 * rho
        if fc is None:
            xn = self._xmin_of(p0, q0, low, upp, alpha, beta)
        else:
            fc = np.atleast_1d(np.asarray(fc, dtype=float))
            dfc = np.atleast_2d(np.asarray(dfc, dtype=float))
            P, Q = zip(*(pq(row) for row in dfc))
            P, Q = np.array(P), np.array(Q)
            b = P @ (1.0 / (upp - x)) + Q @ (1.0 / (x - low)) - fc
            xn = self._dual_solve(p0, q0, P, Q, b, low, upp, alpha, beta)
        new = MMAState(st.iteration + 1, x.copy(), None if st.xold1 is None else st.xold1.copy(), low, upp)
        return xn, new

    @staticmethod
    def _xmin_of(p, q, low, upp, alpha, beta):
        sp, sq = np.sqrt(p), np.sqrt(q)
        return np.clip((sp * low + sq * upp) / (sp + sq), alpha, beta)

    def _dual_solve(self, p0, q0, P, Q, b, low, upp, alpha, beta):
        m = len(b)
        c = np.full(m, float(self.c))
        d = np.full(m, float(self.d))

        def neg_dual(lam):
            p, q = p0 + lam @ P, q0 + lam @ Q
            xs = self._xmin_of(p, q, low, upp, alpha, beta)
            y = np.maximum(0.0, (lam - c) / d)
            iu, il = 1.0 / (upp - xs), 1.0 / (x_minus_low(xs))
            W = np.sum(p * iu + q * il) - lam @ b + np.sum(c * y + 0.5 * d * y * y - lam * y)
            grad = P @ iu + Q @ il - b - y
            return -W, -grad

        def x_minus_low(xs):
            return xs - low

        from scipy.optimize import minimize      # here: scipy.optimize costs ~0.2 s to import, and
                                                 # `gelshell run` imports this module without solving
        r = minimize(neg_dual, np.ones(m), jac=True, method="L-BFGS-B", bounds=[(0.0, None)] * m,
                     options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 1000})
        lam = np.maximum(r.x, 0.0)
        return self._xmin_of(p0 + lam @ P, q0 + lam @ Q, low, upp, alpha, beta)


def mma_minimize(fun, x0, xmin, xmax, constraints=None, max_iter=100, xtol=1e-9, **options):
    """Minimise fun(x) -> (f, grad) under bounds (and constraints(x) -> (g, dg), g <= 0 wanted)
    with MMA; stops when the step is below xtol (max norm, relative to xmax - xmin).  Returns
    (x, f, iterations).  A convenience for analytic problems; the inverse analysis drives
    `MMA.step` itself (F10 stopping rule, resumable state)."""
    mma = MMA(xmin, xmax, **options)
    x = np.asarray(x0, dtype=float)
    st = None
    for k in range(max_iter):
        f, g = fun(x)
        gc, dgc = constraints(x) if constraints else (None, None)
        xn, st = mma.step(x, f, g, st, gc, dgc)
        done = np.max(np.abs(xn - x) / (mma.xmax - mma.xmin)) < xtol
        x = xn
        if done:
            break
    return x, fun(x)[0], k + 1
