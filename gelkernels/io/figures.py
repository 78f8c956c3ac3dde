"""Figures of the seed paper's kinds (matplotlib, Agg): from a results file, profiles along a
parameter line at the output times, the deformed surface coloured by a field, force against
displacement, the material pattern on the flat sheet; from arrays, the L-curve and optimiser
histories (used by the inverse driver) and the pattern panel (used by design figures).

Profiles use the stored quadrature-point phi nearest the line (no interpolation), against the
position along the line on the initial sheet in mm; shapes use the sampled NURBS surface
(gelkernels.io.export.Sampler, every patch of a multi-patch sheet) in 3D panels of one common, equal scale on all three axes, in mm
with labelled axes (`axes3d_mm`, also used by the design figures and the examples), with the displacement magnified (and the factor stated) when it is too small to see.
Files are named <results stem>.<kind>.png, next to the results, so that they never take the
name of an example's figure (<name>_profiles.png, ...) or of another run's.
"""
import logging
import os

import numpy as np

_log = logging.getLogger(__name__)

_LABEL = {"phi": "polymer fraction phi", "mu": "chemical potential mu [N mm/mol]",
          "J": "volume swelling ratio J = 1/phi", "thickness": "thickness [mm]",
          "displacement": "|u| [mm]"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


_PRELOAD = {}


def preload():
    """Import matplotlib (Agg, pyplot, the 3D axes) in a background thread, so that the figures
    at the end of a run do not wait for it (about 0.7 s on the 2-core VM, docs/performance.md):
    while the solve runs in kernels and in SuperLU, which release the GIL, the import runs
    beside it.  Idempotent; a figure that starts before the import has finished waits for it
    on the import lock, and an import error surfaces there, as it would without the preload."""
    if "thread" in _PRELOAD:
        return
    import threading

    def work():
        try:
            _plt()
            import mpl_toolkits.mplot3d  # noqa: F401  (the shape figure's 3D axes)
        except Exception:                # the figure's own import reports it
            pass

    _PRELOAD["thread"] = t = threading.Thread(target=work, name="gelkernels-figures-preload", daemon=True)
    t.start()


def _time_label(t):
    return f"{t / 3600:g} h" if t >= 3600 else f"{t:g} s"


def line_profile(uv, q, along="u", at=0.5):
    """Quadrature-point values q (E, G) on the points nearest the parameter line
    {other parameter = at}, ordered along it: (parameter, values)."""
    pts = uv.reshape(-1, 2)
    i, j = (0, 1) if along == "u" else (1, 0)
    dist = np.abs(pts[:, j] - at)
    near = dist <= dist.min() + 1e-12
    order = np.argsort(pts[near, i])
    return pts[near, i][order], np.asarray(q).reshape(-1)[near][order]


def line_position(surface, along, at, params):
    """Arc length [mm] on `surface` from the start of the parameter line {other parameter = at}
    to the parameters `params` along it (the line sampled at 2001 points)."""
    t = np.linspace(0.0, 1.0, 2001)
    uv = (t, np.full_like(t, at)) if along == "u" else (np.full_like(t, at), t)
    P = surface.evaluate(*uv)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    return np.interp(params, t, s)


def plot_profiles(results, path, along=None, at=None):
    """phi and J = 1/phi along a parameter line ([output].profile: along, at, and its patch on
    a multi-patch sheet) at every output time of a gel run (F3), against the position along
    the line on the initial sheet [mm]."""
    from .results import Results

    plt = _plt()
    with Results(results) if isinstance(results, (str, os.PathLike)) else _nullctx(results) as r:
        if not r.is_gel:
            raise ValueError("profiles: needs a gel_transient results file")
        prof = r.scenario["output"]["profile"]
        along, at = along or prof["along"], prof["at"] if at is None else at
        patch = prof.get("patch") or 0
        els = r.patch_elements(patch)
        uv = r.mesh()[0]["uv"][els]
        ref = r.surface(patch=patch)
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        for i, t in enumerate(r.times):
            par, php = line_profile(uv, r.phi(i)[els], along, at)
            s = line_position(ref, along, at, par)
            ax[0].plot(s, php, label=_time_label(t))
            ax[1].plot(s, 1.0 / php, label=_time_label(t))
        other = "v" if along == "u" else "u"
        where = f" of patch {patch}" if r.n_patches > 1 else ""
        for a, lab in zip(ax, ("polymer fraction phi", "volume swelling ratio J = 1/phi")):
            a.set(xlabel=f"position along the line {other} = {at:g}{where} on the initial sheet [mm]", ylabel=lab)
        ax[0].legend(fontsize=8)
        fig.suptitle(f"{r.name}: profiles at the {r.n_outputs} output times")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


class _nullctx:
    def __init__(self, r):
        self.r = r

    def __enter__(self):
        return self.r

    def __exit__(self, *exc):
        return False


def _nice(x):
    """The largest of 1, 2, 5 times a power of ten not above x > 0."""
    k = 10.0 ** np.floor(np.log10(x))
    return max(m * k for m in (1, 2, 5) if m * k <= x * (1 + 1e-12))


def axes3d_mm(ax, points, flat=0.05):
    """One scale on all three axes of a 3D panel of `points` (..., 3) [mm]: limits to their
    bounding box, box aspect in proportion to its extents (an extent below `flat` of the largest
    is drawn that thin, so a flat sheet shows as a thin slab, not a line), axes labelled in mm
    with ticks at round lengths: the panel's length scale (a thin axis gets one tick, at its
    middle)."""
    from matplotlib.ticker import MaxNLocator

    P = np.asarray(points, dtype=float).reshape(-1, 3)
    lo, hi = P.min(axis=0), P.max(axis=0)
    big = float((hi - lo).max()) or 1.0
    ext = np.maximum(hi - lo, flat * big)
    mid = (lo + hi) / 2
    for setter, c, e in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, ext):
        setter(c - e / 2, c + e / 2)
    ax.set_box_aspect(tuple(ext))         # a tuple: matplotlib scales an array argument in place
    for axis, c, e in zip((ax.xaxis, ax.yaxis, ax.zaxis), mid, ext):
        if e < 0.2 * big:
            axis.set_ticks([float(f"{c:.2g}") if abs(c) > 1e-9 * big else 0.0])
        else:
            axis.set_major_locator(MaxNLocator(4))
    ax.set_xlabel("x [mm]", labelpad=-2)
    ax.set_ylabel("y [mm]", labelpad=-2)
    ax.set_zlabel("z [mm]", labelpad=-2)
    ax.tick_params(labelsize=7, pad=0)


def magnification(X, displacements, invisible=0.01, target=0.1):
    """Displacement factor of a shape figure: 1 unless the largest displacement is below
    `invisible` of the size of the initial points X (a linear benchmark's), else the 1-2-5
    number that makes it about `target` of that size."""
    size = float(np.ptp(np.asarray(X).reshape(-1, 3), axis=0).max())
    umax = max(float(np.abs(d).max()) for d in displacements)
    if umax == 0.0 or umax >= invisible * size:
        return 1.0
    return _nice(target * size / umax)


def _colour_surface(ax, P, colours):
    """The quads of a grid of points P (n, m, 3) as one Poly3DCollection on a 3D axes, quad
    (i, j) filled with colours[i, j] (n, m, 4): what ``plot_surface(..., facecolors=colours,
    linewidth=0, antialiased=True, shade=False)`` draws at stride 1 (the same polygons, corner
    order and colours), with the colours passed as one array instead of a list of rows, which
    matplotlib converts colour by colour (about 0.3 s of a five-panel shape figure).  The axes'
    limits are set by the caller (axes3d_mm)."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    quads = np.stack([P[:-1, :-1], P[:-1, 1:], P[1:, 1:], P[1:, :-1]], axis=2).reshape(-1, 4, 3)
    fc = np.ascontiguousarray(colours[:-1, :-1].reshape(-1, colours.shape[-1]))
    ax.add_collection3d(Poly3DCollection(quads, facecolors=fc, edgecolors=fc, linewidth=0, antialiased=True,
                                         shade=False))


#: at most this many outputs in a shape figure (all of them when there are no more)
MAX_SHAPE_PANELS = 6


def plot_shape(results, path, field=None, outputs=None, samples=(31, 31)):
    """Deformed surface at every output time (at most MAX_SHAPE_PANELS, evenly picked with the
    first and the last, said in the title), coloured by `field` (phi, mu, J, thickness or
    displacement magnitude; default phi for gels, displacement otherwise), one colour scale and
    one length scale (axes3d_mm) for all panels; displacements too small to see are magnified
    by the factor stated in the title (magnification)."""
    from .export import sheet_samplers
    from .results import Results

    plt = _plt()
    with Results(results) if isinstance(results, (str, os.PathLike)) else _nullctx(results) as r:
        if r.n_outputs == 0:
            raise ValueError("shape: the results file has no outputs")
        field = field or r.scenario["output"].get("field") or ("phi" if r.is_gel else "displacement")
        if field != "displacement" and not r.is_gel:
            raise ValueError(f"shape: field {field!r} needs a gel run (allowed here: displacement)")
        n = r.n_outputs
        pick = outputs if outputs is not None else sorted(set(
            np.linspace(0, n - 1, min(n, MAX_SHAPE_PANELS)).round().astype(int)))
        smps = sheet_samplers(r, samples)
        frames = []             # per output: (index, per patch: displacement, colour values)
        for i in pick:
            parts = []
            for smp in smps:
                _, data = smp.fields(int(i))
                c = np.linalg.norm(data["displacement"], axis=1) if field == "displacement" else data[field]
                parts.append((data["displacement"], c.reshape(samples)))
            frames.append((int(i), parts))
        labels = [(_time_label(r.times[i]) if r.is_gel else f"load factor {r.load_factors[i]:g}") for i, _ in frames]
        name, X = r.name, [smp.X for smp in smps]
    mag = magnification(np.concatenate(X), [u for _, parts in frames for u, _ in parts])
    shapes = [[(X0 + mag * u).reshape(*samples, 3) for X0, (u, _) in zip(X, parts)] for _, parts in frames]
    lo = min(c.min() for _, parts in frames for _, c in parts)
    hi = max(c.max() for _, parts in frames for _, c in parts)
    span = hi - lo if hi > lo else 1.0
    fig = plt.figure(figsize=(3.7 * len(frames) + 1.0, 3.9))
    cmap = plt.cm.viridis
    allpts = np.concatenate([P.reshape(-1, 3) for patches in shapes for P in patches])
    for k, (patches, (_, parts), lab) in enumerate(zip(shapes, frames, labels)):
        ax = fig.add_subplot(1, len(frames), k + 1, projection="3d")
        for P, (_, c) in zip(patches, parts):
            _colour_surface(ax, P, cmap((c - lo) / span))
        axes3d_mm(ax, allpts)
        ax.set_title(lab, fontsize=10)
    sm = plt.cm.ScalarMappable(cmap=cmap)
    sm.set_array(np.array([lo, hi]))
    fig.subplots_adjust(left=0.0, right=0.9, bottom=0.02, top=0.86, wspace=0.12)
    fig.colorbar(sm, ax=fig.axes, shrink=0.6, pad=0.06, label=_LABEL[field])
    shown = "" if len(frames) == n else f", {len(frames)} of {n} outputs"
    fig.suptitle(f"{name}: deformed shape coloured by {field}"
                 + (f", displacement magnified {mag:g}x" if mag != 1.0 else "") + shown)
    save_tight(fig, path, dpi=110)
    plt.close(fig)
    return path


def save_tight(fig, path, dpi, pad_inches=0.1):
    """Save an Agg figure as PNG cropped to what it draws plus `pad_inches`: what
    ``savefig(path, dpi=dpi, bbox_inches="tight")`` gives, from one draw instead of two (the
    tight box of 3D axes takes a draw of its own: a third of a five-panel shape figure's time).
    The crop is the box of the pixels that differ from the figure's background colour."""
    import matplotlib.image as mimage
    from matplotlib.colors import to_rgba

    fig.set_dpi(dpi)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())
    background = np.round(np.array(to_rgba(fig.get_facecolor())) * 255).astype(np.int16)
    ink = np.any(img.astype(np.int16) != background, axis=2)
    rows, cols = np.nonzero(ink.any(axis=1))[0], np.nonzero(ink.any(axis=0))[0]
    if rows.size:
        pad = int(round(pad_inches * dpi))
        out = np.empty((rows[-1] - rows[0] + 1 + 2 * pad, cols[-1] - cols[0] + 1 + 2 * pad, 4), dtype=img.dtype)
        out[...] = background                  # the pad, also where the drawing reaches the figure's edge
        out[pad:-pad or None, pad:-pad or None] = img[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
        img = out
    mimage.imsave(path, img, dpi=dpi, format="png")


def force_displacement(r):
    """(displacement at the monitor point, support reaction, time or load factor) per output:
    the monitor the run recorded ([output].monitor, /outputs/monitor): the component of the
    displacement at the point, and of the forces the supports exert on the shell (the residual
    at the constrained dofs) summed over the monitored supports, or over all of them (F6)."""
    mon = r.monitor()
    if mon is None:
        raise ValueError(f"force_displacement: {r.path} has no monitor (written before results format 3; "
                         "rerun the scenario)")
    par = r.times if r.is_gel else r.load_factors
    return mon[0], mon[1], np.asarray(par)


def plot_force_displacement(results, path):
    """Support reaction against the displacement of the monitor point, and both against time
    (gel) or load factor (static).  A run with fewer than two outputs has no curve: nothing is
    drawn, the log says so, and None is returned."""
    from .results import Results

    plt = _plt()
    with Results(results) if isinstance(results, (str, os.PathLike)) else _nullctx(results) as r:
        if r.n_outputs < 2:
            _log.info(f"figures: force_displacement of {r.name} skipped: {r.n_outputs} output (a curve needs two)")
            return None
        d, f, par = force_displacement(r)
        comp = r.scenario["output"]["monitor"]["component"]
        xlab = "time [s]" if r.is_gel else "load factor"
        name = r.name
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(d, f, "o-")
    ax[0].set(xlabel=f"displacement u_{comp} at the monitor point [mm]", ylabel=f"support reaction F_{comp} [N]")
    ax[1].plot(par, f, "o-", label=f"F_{comp} [N]")
    ax2 = ax[1].twinx()
    ax2.plot(par, d, "s--", c="C1", label=f"u_{comp} [mm]")
    ax[1].set(xlabel=xlab, ylabel=f"F_{comp} [N]")
    ax2.set_ylabel(f"u_{comp} [mm]")
    fig.suptitle(f"{name}: force-displacement")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_lcurve(residual_norms, solution_norms, betas, chosen, path):
    """L-curve (log-log: misfit norm against regularisation norm, F10), each point labelled by
    its beta; `chosen` is the index of the chosen beta (int) or the beta value itself (float)."""
    plt = _plt()
    rn, sn, b = (np.asarray(a, dtype=float) for a in (residual_norms, solution_norms, betas))
    if not (rn.shape == sn.shape == b.shape and rn.ndim == 1 and rn.size >= 2):
        raise ValueError("lcurve: residual_norms, solution_norms, betas must be 1-D of one length >= 2")
    if not (np.all(np.isfinite(rn)) and np.all(np.isfinite(sn)) and np.all(rn > 0) and np.all(sn > 0)):
        raise ValueError("lcurve: norms must be finite and > 0 for a log-log plot")
    if isinstance(chosen, (int, np.integer)) and not isinstance(chosen, bool):
        if not 0 <= chosen < b.size:
            raise ValueError(f"lcurve: chosen index {chosen} outside 0..{b.size - 1}")
        k = int(chosen)
    else:
        k = int(np.argmin(np.abs(np.log(b / float(chosen))))) if np.all(b > 0) else int(np.argmin(np.abs(b - chosen)))
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.loglog(rn, sn, "o-")
    for x, y, bb in zip(rn, sn, b):
        ax.annotate(f"{bb:.3g}", (x, y), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.loglog([rn[k]], [sn[k]], "r*", ms=14, label=f"chosen beta = {b[k]:.3g}")
    ax.set(xlabel="misfit norm", ylabel="regularisation norm", title="L-curve")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_history(history_dict, path):
    """Optimiser histories: one panel per key (objective, design variables, ...) against the
    iteration; 2-D entries plot one line per column; log scale for positive data spanning
    more than two decades."""
    plt = _plt()
    if not history_dict:
        raise ValueError("history: empty history_dict")
    items = [(k, np.asarray(v, dtype=float)) for k, v in history_dict.items()]
    fig, axes = plt.subplots(len(items), 1, figsize=(6, 2.4 * len(items)), sharex=True, squeeze=False)
    for ax, (k, v) in zip(axes[:, 0], items):
        if v.ndim not in (1, 2) or v.shape[0] == 0:
            raise ValueError(f"history: {k!r} must be a non-empty 1-D or 2-D array")
        ax.plot(np.arange(v.shape[0]), v, "o-", ms=3)
        fin = v[np.isfinite(v)]
        if fin.size and fin.min() > 0 and fin.max() / fin.min() > 100:
            ax.set_yscale("log")
        ax.set_ylabel(k)
    from matplotlib.ticker import MaxNLocator

    axes[-1, 0].xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[-1, 0].set_xlabel("iteration")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def pattern_panel(fig, ax, X, values, label, title="on the flat sheet", uv=None):
    """A material pattern as a colour map over the flat initial sheet: `values` at the points
    X (n, 3) [mm] (the quadrature points), Gouraud-shaded on a triangulation of the points,
    equal axes in mm, a colour bar labelled `label` (docs/scenarios.md, "Figures").  X and
    values (and uv) may be lists, one entry per patch, drawn on one colour scale.  With `uv`
    (the points' (n, 2) parameters) the triangles come from the parameter domain, so that a
    patch that is not convex (a ring sector) is not filled beyond itself; without it, from the
    Delaunay triangulation in x-y."""
    import matplotlib.tri as mtri
    from scipy.spatial import Delaunay

    Xs = X if isinstance(X, list) else [X]
    vals = [np.asarray(v, dtype=float).reshape(-1) for v in (values if isinstance(values, list) else [values])]
    uvs = uv if isinstance(uv, list) else [uv] * len(Xs)
    lo, hi = min(v.min() for v in vals), max(v.max() for v in vals)
    for P, v, w in zip(Xs, vals, uvs):
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        tri = None if w is None else Delaunay(np.asarray(w, dtype=float).reshape(-1, 2)).simplices
        tc = ax.tripcolor(mtri.Triangulation(P[:, 0], P[:, 1], tri), v, shading="gouraud", cmap="viridis",
                          vmin=lo, vmax=hi)
    ax.set_aspect("equal")
    ax.set_xlabel("X [mm]")
    ax.set_ylabel("Y [mm]")
    ax.set_title(title)
    fig.colorbar(tc, ax=ax, shrink=0.8, label=label)
    return tc


#: material fields drawn by plot_fields: (slot of Results.material(), label)
_FIELD_LABELS = {"gel": (("modulus", "G [MPa]"), ("chi", "chi"), ("dry_thickness", "dry thickness T_d [mm]"),
                         ("omega", "Omega [mm^3/mol]"), ("diffusivity", "D [mm^2/s]")),
                 "shell": (("dry_thickness", "thickness [mm]"),)}


def plot_fields(results, path):
    """The material pattern on the flat sheet: one panel per parameter that varies over the
    sheet (a [fields] table, issue 13), over the quadrature points of the initial
    configuration.  Returns the path, or None when no parameter varies (nothing drawn)."""
    from .results import Results

    with Results(results) if isinstance(results, (str, os.PathLike)) else _nullctx(results) as r:
        table = r.material()
        if table is None:
            return None
        panels = [(table[k], lab) for k, lab in _FIELD_LABELS["gel" if r.is_gel else "shell"]
                  if np.ptp(table[k]) > 1e-12 * max(abs(table[k]).max(), 1e-300)]
        if not panels:
            return None
        uv_all = r.mesh()[0]["uv"]
        els = [r.patch_elements(k) for k in range(r.n_patches)]
        uv = [uv_all[e].reshape(-1, 2) for e in els]
        X = [r.surface(patch=k).evaluate(w[:, 0], w[:, 1]) for k, w in enumerate(uv)]
        name = r.name
    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.4), squeeze=False)
    for ax, (v, lab) in zip(axes[0], panels):
        pattern_panel(fig, ax, X, [v[e] for e in els], lab, title=lab.split(" [")[0], uv=uv)
    fig.suptitle(f"{name}: material fields on the flat sheet")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


#: figures drawn after a run when [output].figures is not given ("fields" only when a field varies)
DEFAULT_KINDS = {"gel": ["profiles", "shape", "fields"], "shell": ["shape", "force_displacement", "fields"]}

_KINDS = {"profiles": plot_profiles, "shape": plot_shape, "force_displacement": plot_force_displacement,
          "fields": plot_fields}


def figure_path(results_path, out_dir, kind):
    """Where make_figures writes figure `kind` of a results file: <out_dir>/<results stem>.<kind>.png."""
    return os.path.join(out_dir, f"{os.path.splitext(os.path.basename(results_path))[0]}.{kind}.png")


def make_figures(results_path, out_dir, kinds):
    """Write figure_path(results_path, out_dir, kind) for each kind in `kinds` (profiles, shape,
    force_displacement: with two outputs or more, fields: the material pattern, drawn only when
    a parameter varies); return the paths written."""
    from .results import Results

    bad = set(kinds) - set(_KINDS)
    if bad:
        raise ValueError(f"figures: unknown kinds {sorted(bad)} (allowed: {', '.join(_KINDS)})")
    os.makedirs(out_dir, exist_ok=True)
    out = []
    with Results(results_path) as r:
        if r.n_outputs == 0:
            return out
        for k in kinds:
            if k == "profiles" and not r.is_gel:
                continue
            drawn = _KINDS[k](r, figure_path(results_path, out_dir, k))
            if drawn:
                out.append(drawn)
    return out
