"""Shared parts of the disk examples 9.4 and 9.5 (seed paper sections 9.4, 9.5): the
transient run of a shipped disk scenario (examples/scenarios/seed_9_4.toml, seed_9_5.toml: the
model, its time program and the monitored point and support), force-displacement data,
deformed shapes coloured by phi, JSON summary."""
import json
import os
import time

import numpy as np

from gelkernels.io.progress import StepBar
from gelkernels.scenario.build import monitor_function, transient_arguments
from solvers.transient import solve_transient


def run_disk(m, scn, name, shape_times, out_dir, extra=None, figures=True, log_fn=None):
    """Run model m of scenario scn with the scenario's time program; return (summary dict,
    TransientResult).  The force-displacement curve is the scenario's monitor
    ([output].monitor: the vertical displacement of point A and the vertical reaction summed
    over the supports B) at every output; the summary also carries the global vertical
    balance of all reactions and loads.  Shapes are drawn at `shape_times` [s]."""
    kw = transient_arguments(scn)
    t0 = time.perf_counter()
    with StepBar(kw["t_end"], name) as bar:          # the progress bar of gelshell run
        res = solve_transient(m, log_fn=log_fn, on_step=bar, **kw)
    wall = time.perf_counter() - t0
    monitor = monitor_function(scn, m)
    curve = {"t_s": [], "u_A_mm": [], "F_B_N": [], "F_all_supports_N": []}
    for t, z, reac in zip(res.times, res.states, res.reactions):
        u_a, f_b = monitor(z, reac)
        curve["t_s"].append(t)
        curve["u_A_mm"].append(u_a)
        curve["F_B_N"].append(f_b)
        curve["F_all_supports_N"].append(float(reac.reshape(-1, m.block)[:m.n_cp, 2].sum()))
    out = {**res.info, "completed": res.completed, "message": res.message, "wall_s": wall,
           "failed_steps": res.failed_steps, "steps": len(res.step_log),
           "newton_total": int(sum(s[2] for s in res.step_log)),
           "force_displacement": curve,
           "step_log": [{"t_s": t, "dt_s": dt, "newton": it} for t, dt, it in res.step_log],
           **(extra(m, res) if extra else {})}
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, f"{name}.json"), "w") as f:
        json.dump(out, f, indent=1)
    if figures and res.times:
        shapes_figure(m, res, shape_times, os.path.join(out_dir, f"{name}_shapes.png"))
    return out, res


def quadrature_points(m, z):
    """Deformed positions of all quadrature points (E*G, 3) from the element tables."""
    xc = np.asarray(z)[:, :3][m.disc.conn]                       # (E, nen, 3)
    return np.einsum("ega,eai->egi", m.disc.R, xc).reshape(-1, 3)


def shapes_figure(m, res, shape_times, path):
    """Deformed mid-surface at `shape_times` as quadrature points coloured by phi."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    idx = [int(np.argmin(np.abs(np.array(res.times) - t))) for t in shape_times
           if min(np.abs(np.array(res.times) - t)) < 1e-6]
    fig = plt.figure(figsize=(4 * max(len(idx), 1), 4))
    lo = min(float(res.phi[i].min()) for i in idx) if idx else 0.0
    hi = max(float(res.phi[i].max()) for i in idx) if idx else 1.0
    for j, i in enumerate(idx):
        ax = fig.add_subplot(1, len(idx), j + 1, projection="3d")
        p = quadrature_points(m, res.states[i])
        sc = ax.scatter(p[:, 0], p[:, 1], p[:, 2], c=res.phi[i].ravel(), s=2, cmap="viridis",
                        vmin=lo, vmax=hi)
        ax.set_title(f"{res.times[i] / 60:.0f} min")
        ax.set_box_aspect((1, 1, 0.5))
    if idx:
        fig.colorbar(sc, ax=fig.axes, shrink=0.6, label="phi")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def force_displacement_figure(curves, path, xlabel="centre displacement u_A [mm]"):
    """Reaction at B against the centre displacement, one line per run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 4))
    for label, c in curves.items():
        ax.plot(c["u_A_mm"], c["F_B_N"], marker=".", label=label)
    ax.set(xlabel=xlabel, ylabel="reaction at B (vertical) [N]")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
