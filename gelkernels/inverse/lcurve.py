"""The residual L-curve (FORMULATION F10, seed paper section 8): the inverse solved for a
log-spaced sequence of Tikhonov weights beta (warm starts: each solve starts from the previous
beta's solution; the prior stays gamma0), the data residual |r| against beta on log-log axes,
and the knee between the flat under-regularised branch (the residual at the noise level) and the
rising over-regularised branch chosen automatically.

First criterion: the point of maximum (positive, convex) curvature
kappa = y'' / (1 + y'^2)^(3/2) of y = log10 |r| over x = log10 beta, by second-order finite
differences on the (possibly non-uniform) points.  Second criterion, as a check: the Kneedle
algorithm (kneed.KneeLocator, convex, increasing) on the same points.  Both are reported; the
first is chosen, and a disagreement by more than one point is flagged.  Kneedle assumes a
single convex branch, so it sees the points up to the steepest rise only (the sigmoid's
inflection; beyond it lies the concave shoulder of the over-regularised end).
"""
from dataclasses import dataclass, field

import numpy as np

from .identify import invert


@dataclass
class LCurveResult:
    """betas (ascending), residual norms |r|, regularisation norms |gamma - gamma0|, the inverse
    result per beta, the index chosen by maximum curvature, the Kneedle index (None when it
    finds no knee), whether they agree, the curvature per point and the figure path."""

    betas: np.ndarray
    residuals: np.ndarray
    reg_norms: np.ndarray
    results: list
    chosen: int
    kneedle: int
    agree: bool
    curvature: np.ndarray
    figure: str = None
    notes: list = field(default_factory=list)

    @property
    def beta(self):
        return float(self.betas[self.chosen])

    @property
    def result(self):
        return self.results[self.chosen]


def curvature(x, y):
    """Signed curvature y''/(1 + y'^2)^1.5 at interior points of a curve sampled at increasing x
    (three-point finite differences on non-uniform spacing); NaN at the two ends."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    k = np.full(x.size, np.nan)
    for i in range(1, x.size - 1):
        h1, h2 = x[i] - x[i - 1], x[i + 1] - x[i]
        d1 = (y[i + 1] - y[i - 1]) / (h1 + h2)
        d2 = 2.0 * (h1 * y[i + 1] - (h1 + h2) * y[i] + h2 * y[i - 1]) / (h1 * h2 * (h1 + h2))
        k[i] = d2 / (1.0 + d1 * d1) ** 1.5
    return k


def choose_knee(betas, residuals):
    """(index by maximum convex curvature, Kneedle index or None, curvature) of the residual
    L-curve log10 |r| over log10 beta (module docstring)."""
    from kneed import KneeLocator

    x, y = np.log10(betas), np.log10(residuals)
    if x.size < 3:
        raise ValueError("the L-curve needs at least three beta values")
    k = curvature(x, y)
    kk = np.where(np.isfinite(k), k, -np.inf)
    chosen = int(np.argmax(kk))
    # Kneedle assumes one convex branch: use the points up to the steepest rise (the
    # inflection between the convex corner and the concave shoulder of the over-regularised end)
    slope = np.diff(y) / np.diff(x)
    top = int(np.argmax(slope)) + 1
    kn = None
    if top >= 2:
        kl = KneeLocator(x[:top + 1], y[:top + 1], curve="convex", direction="increasing")
        kn = None if kl.knee is None else int(np.argmin(np.abs(x - kl.knee)))
    return chosen, kn, k


def lcurve(problem, design, measurements, betas, figure=None, log=None, results=None, **invert_kw):
    """Solve the inverse for each beta (ascending, warm starts), choose the knee (module
    docstring), save the plot to `figure` (PNG path) when given.  `results`: HDF5 path; each
    beta's run is recorded in <stem>_beta<k>.h5 (with resume=True a restarted L-curve skips the
    finished betas and continues the unfinished one).  invert_kw go to `invert`."""
    betas = np.sort(np.asarray(betas, dtype=float))
    if np.any(betas <= 0) or not np.all(np.isfinite(betas)):
        raise ValueError("L-curve betas must be finite and > 0 (log axes)")
    runs, start = [], None
    say = log or (lambda m: None)
    for i, b in enumerate(betas):
        path = None if results is None else f"{results.removesuffix('.h5')}_beta{i}.h5"
        r = invert(problem, design, measurements, beta=float(b), start=start, log=log, results=path,
                   **invert_kw)
        say(f"beta = {b:.3g}: |r| = {r.misfit_norm:.6e}, |gamma - gamma0| = {r.reg_norm:.3e}, "
            f"{r.iterations} iterations, {r.values}")
        runs.append(r)
        start = r.s
    res = np.array([r.misfit_norm for r in runs])
    regs = np.array([r.reg_norm for r in runs])
    chosen, kn, k = choose_knee(betas, res)
    agree = kn is not None and abs(kn - chosen) <= 1
    notes = [] if agree else [f"Kneedle picks index {kn} (beta = {betas[kn] if kn is not None else None}), "
                              f"maximum curvature index {chosen}: check the plot"]
    out = LCurveResult(betas, res, regs, runs, chosen, kn, agree, k, figure, notes)
    if figure:
        plot_lcurve(out, figure)
    return out


def plot_lcurve(lc, path, title="residual L-curve"):
    """Log-log plot of |r| over beta with the chosen knee (and the Kneedle point)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.loglog(lc.betas, lc.residuals, "o-", label="|r| (data residual)")
    ax.loglog([lc.beta], [lc.residuals[lc.chosen]], "r*", ms=14, label=f"max curvature: beta = {lc.beta:.3g}")
    if lc.kneedle is not None:
        ax.loglog([lc.betas[lc.kneedle]], [lc.residuals[lc.kneedle]], "ks", mfc="none", ms=10,
                  label=f"Kneedle: beta = {lc.betas[lc.kneedle]:.3g}")
    ax.set(xlabel="regularisation parameter beta", ylabel="residual norm |r|", title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
