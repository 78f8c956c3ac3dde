"""Shared parts of the seed-paper examples 9.x: the run of a shipped seed scenario
(examples/scenarios/seed_9_*.toml: the model and its time program), profile figures, JSON
summary.  Parameters as in the seed paper section 9, corrected by FORMULATION F9."""
import json
import os
import time

import numpy as np
from scipy.optimize import brentq

from gelkernels.inverse.problems import seed_gel  # noqa: F401  (the seed-paper gel, section 9)
from gelkernels.io.progress import StepBar
from gelkernels.nurbs.element_data import element_basis
from gelkernels.scenario import transient_arguments
from gelkernels.units import J_PER_MOL
from solvers.cudss import CuDSSUnavailable
from solvers.transient import solve_transient


def example_parser(doc):
    """The examples' command line: --backend, --device (default: GELSHELL_BACKEND or taichi:cpu),
    --linear (the Newton steps' linear solver, default the scenario's [solver] linear) and --out
    (output folder); callers may add their own arguments."""
    import argparse

    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--backend", default=None)
    ap.add_argument("--device", default=None)
    ap.add_argument("--linear", default=None, choices=("direct", "amg", "cudss", "auto"),
                    help="linear solver of the Newton steps (solvers/linear.py, solvers/cudss.py; "
                         "default: the scenario's [solver] linear)")
    ap.add_argument("--out", default="out")
    return ap


def line_profile(m, phi, v=0.5):
    """phi at the quadrature points nearest the parameter line v, ordered along u."""
    pts = element_basis(m.surface).uv.reshape(-1, 2)
    near = np.abs(pts[:, 1] - v) <= np.abs(pts[:, 1] - v).min() + 1e-12
    order = np.argsort(pts[near, 0])
    return pts[near, 0][order], phi.reshape(-1)[near][order]


def quadrature_grid(m, z, phi):
    """Deformed positions (nu, nv, 3) and phi (nu, nv) on the tensor grid of quadrature points
    of a single-patch model; x = sum_A R_A x_A at each point (F2)."""
    eb = element_basis(m.surface)
    xq = np.einsum("egn,enk->egk", eb.R, z[eb.conn, :3]).reshape(-1, 3)
    uv = eb.uv.reshape(-1, 2)
    iu = np.unique(np.round(uv[:, 0], 12), return_inverse=True)[1]
    iv = np.unique(np.round(uv[:, 1], 12), return_inverse=True)[1]
    grid, field = np.zeros((iu.max() + 1, iv.max() + 1, 3)), np.zeros((iu.max() + 1, iv.max() + 1))
    grid[iu, iv], field[iu, iv] = xq, phi.reshape(-1)
    return grid, field


def plot_deformed(m, res, path, hours):
    """Deformed sheet at the output times (`hours`) coloured by the polymer fraction phi (one
    colour scale, one length scale in mm on all axes: gelkernels.io.figures.axes3d_mm)."""
    import matplotlib.pyplot as plt
    from matplotlib import cm, colors

    from gelkernels.io.figures import axes3d_mm

    fig = plt.figure(figsize=(3.2 * len(res.states) + 1.0, 3.4))
    lo = min(float(p.min()) for p in res.phi)
    norm = colors.Normalize(lo, max(float(p.max()) for p in res.phi))
    grids = [quadrature_grid(m, z, phi) for z, phi in zip(res.states, res.phi)]
    allpts = np.concatenate([g.reshape(-1, 3) for g, _ in grids])
    for k, (h, (g, f)) in enumerate(zip(hours, grids)):
        ax = fig.add_subplot(1, len(grids), k + 1, projection="3d")
        ax.plot_surface(g[..., 0], g[..., 1], g[..., 2], facecolors=cm.viridis(norm(f)), linewidth=0,
                        antialiased=False, shade=False, rstride=1, cstride=1)
        axes3d_mm(ax, allpts)
        ax.set_title(f"{h:g} h", fontsize=10)
    fig.subplots_adjust(left=0.0, right=0.9, bottom=0.02, top=0.92, wspace=0.12)
    fig.colorbar(cm.ScalarMappable(norm, cm.viridis), ax=fig.axes, shrink=0.7, pad=0.06, label="phi")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def steady_state(build, backend, device):
    """The example's sheet in chemical equilibrium with the environment (mu = mu_bar(t) at
    every control point, so diffusion plays no part) followed to t = 40 t_d, where
    mu_bar = mu0 to 4e-18 of mu_i: the steady state the transient tends to (F8, F9.6)."""
    m = build(backend, device)
    m.solvent_contact_nodes(np.arange(m.disc.n_nodes))
    with StepBar(40.0 * m.t_d, "steady state") as bar:
        res = solve_transient(m, 40.0 * m.t_d, dt0=5.0, on_step=bar)
    if not res.completed:
        raise RuntimeError(f"steady state: {res.message}")
    phi = res.phi[-1]
    return {"phi_min": float(phi.min()), "phi_max": float(phi.max()), "phi_median": float(np.median(phi)),
            "J_median": float(1 / np.median(phi)), "steps": len(res.step_log)}


def run_seed(m, scn, paper, out_dir, v_line=0.5, xlabel="X1/H", extra=None, build=None, linear=None):
    """Run model m of scenario scn with the scenario's time program (6 h, outputs at 1, 2, 4,
    5, 6 h for the seed cases); write <name>.json, <name>_profiles.png and <name>_shapes.png;
    with `build` (the example's model builder) also its steady state; `linear` replaces the
    scenario's linear solver.

    `extra(m, res)` may return more fields for the JSON.  Returns (exit code, TransientResult)."""
    name = scn.name
    kw = transient_arguments(scn)
    if linear is not None:
        kw["linear_solver"] = linear
    hours = [t / 3600.0 for t in kw["output_times"]]
    t0 = time.perf_counter()
    try:
        with StepBar(kw["t_end"], name) as bar:       # the progress bar of gelshell run
            res = solve_transient(m, **kw, on_step=bar)
    except CuDSSUnavailable as exc:                   # --linear cudss without a GPU: one line, no traceback
        raise SystemExit(f"error: {exc}") from None
    wall = time.perf_counter() - t0
    os.makedirs(out_dir, exist_ok=True)
    phi_free = brentq(m.material.mu_free, 1e-6, 1 - 1e-9, xtol=1e-15)
    out = {**res.info, "linear_solver": kw["linear_solver"], "completed": res.completed, "message": res.message, "wall_s": wall,
           "steps": len(res.step_log), "newton_total": int(sum(s[2] for s in res.step_log)),
           "mu_i_J_per_mol": m.mu_i / J_PER_MOL,
           "equilibrium_free_swelling": {"phi": phi_free, "lambda": phi_free ** (-1 / 3)},
           "paper": paper, "failed_steps": res.failed_steps,
           "step_log": [{"t_s": t, "dt_s": dt, "newton": it} for t, dt, it in res.step_log],
           "profiles": {}, **(extra(m, res) if extra else {})}
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for h, phi in zip(hours, res.phi):
        up, php = line_profile(m, phi, v_line)
        out["profiles"][f"{h:g}h"] = {"u": up.tolist(), "phi": php.tolist()}
        ax[0].plot(up, php, label=f"{h:g} h")
        ax[1].plot(up, 1 / php, label=f"{h:g} h")
    ax[0].axhline(phi_free, ls="--", c="k", lw=0.8, label="free-swelling equilibrium")
    ax[0].set(xlabel=xlabel, ylabel="polymer fraction phi")
    ax[1].set(xlabel=xlabel, ylabel="volume swelling ratio J = 1/phi")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, f"{name}_profiles.png"), dpi=110)
    plt.close(fig)
    if res.states:
        plot_deformed(m, res, os.path.join(out_dir, f"{name}_shapes.png"), hours)
    if build is not None:
        out["steady_state"] = steady_state(build, m.backend.name, m.backend.device)
        ss = out["steady_state"]
        print(f"steady state: phi {ss['phi_min']:.4f} .. {ss['phi_max']:.4f} (median {ss['phi_median']:.4f}, "
              f"J = {ss['J_median']:.3f}); paper phi_eq {paper['phi_eq']}, lambda_eq {paper['lambda_eq']}")
    with open(os.path.join(out_dir, f"{name}.json"), "w") as f:
        json.dump(out, f, indent=1)
    print(f"{name} on {res.info['backend']}:{res.info['device']}: {len(res.step_log)} steps, "
          f"{out['newton_total']} Newton iterations, {wall:.1f} s; completed={res.completed}")
    if res.phi:
        print(f"phi at {hours[-1]:g} h: min {res.phi[-1].min():.4f} max {res.phi[-1].max():.4f}; free-swelling "
              f"equilibrium of this model {phi_free:.5f} (paper's value {paper['phi_eq']})")
    return (0 if res.completed else 1), res
