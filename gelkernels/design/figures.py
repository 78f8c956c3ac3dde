"""Figures of a design (docs/design.md): the pattern as a colour map on the flat sheet and the
achieved shape coloured by its distance to the target, in mm with one scale on the three axes
(io.figures.axes3d_mm)."""
import numpy as np


def design_figure(model, values, label, x, distance, path, title=""):
    """Two panels: `values` (E, G) at the quadrature points over the initial sheet (a material
    field, e.g. G [MPa]; io.figures.pattern_panel) and the steady-state mid-surface x (n_cp, 3)
    at the quadrature points coloured by `distance` (E, G) to the target [mm]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.tri as mtri

    from ..io.figures import axes3d_mm, pattern_panel

    X0 = model.quadrature_points().X.reshape(-1, 3)
    p = np.einsum("ega,eai->egi", model.disc.R, np.asarray(x)[model.disc.conn]).reshape(-1, 3)
    fig = plt.figure(figsize=(11, 4.8))
    pattern_panel(fig, fig.add_subplot(1, 2, 1), X0, values, label, title="design on the flat sheet")
    tri = mtri.Triangulation(X0[:, 0], X0[:, 1])
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    d = np.asarray(distance).reshape(-1)
    lim = float(np.abs(d).max()) or 1.0
    surf = ax3.plot_trisurf(p[:, 0], p[:, 1], p[:, 2], triangles=tri.triangles, cmap="coolwarm",
                            linewidth=0.0, antialiased=True)
    surf.set_array(np.mean(d[tri.triangles], axis=1))
    surf.set_clim(-lim, lim)
    axes3d_mm(ax3, p)
    ax3.set_title("steady state, distance to the target")
    fig.colorbar(surf, ax=ax3, shrink=0.7, label="signed distance [mm]")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
