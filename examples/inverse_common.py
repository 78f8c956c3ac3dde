"""Shared parts of the inverse examples (FORMULATION F10): the seed problems, history and
shape figures, JSON output."""
import json
import os

import numpy as np

from gelkernels.inverse import ForwardProblem
from gelkernels.units import J_PER_MOL

HOUR = 3600.0
# full seed meshes (examples 9.1-9.3) and coarse ones of the same geometry for quick runs
MESHES = {"9.1": ("seed_9_1", {"n1": 10, "n2": 20}, {"n1": 5, "n2": 10}),
          "9.2": ("seed_9_2", {"n": 10}, {"n": 5}),
          "9.3": ("seed_9_3", {"n_u": 20, "n_v": 10}, {"n_u": 10, "n_v": 5})}
PAPER_MU_I = {"9.1": {"mu_inv_J_per_mol": -14398, "iterations": 25, "beta": None},
              "9.2": {"mu_inv_J_per_mol": -14412, "iterations": 20, "beta": 1.0},
              "9.3": {"mu_inv_J_per_mol": -14406, "iterations": 25, "beta": 0.1}}


# measured displacement components: the flat sheets 9.1 and 9.2 swell in their plane, their
# out-of-plane displacement is a symmetry-breaking round-off mode (1e-3 mm, not smooth in the
# parameters), not data; the arch 9.3 deforms out of plane
COMPONENTS = {"9.1": "xy", "9.2": "xy", "9.3": "xyz"}


def seed_problem(case, hours, coarse=False, backend="warp:cpu"):
    """ForwardProblem of seed example `case` ('9.1', '9.2', '9.3') with measurements at `hours`.

    Time program dt0 = 0.5 s growing by 1.3 per step up to 600 s: with the examples' dt0 = 5 s
    the 9.3 arch snaps to the upper or the lower side depending on mu0 (a first-step artefact);
    with this start it follows the upward branch for all parameters tried."""
    builder, full, small = MESHES[case]
    return ForwardProblem(builder, output_times=tuple(h * HOUR for h in hours),
                          options=small if coarse else full, backend=backend, dt0=0.5, grow=1.3)


def plot_histories(results, path, labels, target=None):
    """Objective L and the L2 error norms |meas - model| / |meas| per iteration (paper Figs 6,
    10, 13), one line per result."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    for r, lab in zip(results, labels):
        it = [h["iteration"] for h in r.history]
        ax[0].semilogy(it, [h["L"] for h in r.history], "o-", label=lab)
        for f, ls in (("u", "-"), ("mu", "--")):
            if f in r.history[0]["l2_error"]:
                ax[1].semilogy(it, [h["l2_error"][f] for h in r.history], ls, marker="o", label=f"{lab}: {f}")
    ax[0].set(xlabel="iteration", ylabel="objective L (Eq. 104)")
    ax[1].set(xlabel="iteration", ylabel="L2 error |meas - model| / |meas|")
    ax[0].legend(fontsize=8)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_shapes(problem, target_values, target_obs, result, path, view="xy"):
    """Target vs reconstructed mid-surface at the last measurement time (paper Figs 6, 10, 14):
    iso-parameter lines of the deformed surfaces."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = {"xy": (0, 1), "xz": (0, 2)}[view]
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.2), sharex=True, sharey=True)
    rec_obs = result.observation if result.observation is not None else problem.evaluate(result.values)
    for axis, vals, obs, title in ((ax[0], target_values, target_obs, "target"),
                                   (ax[1], result.values, rec_obs, "reconstructed")):
        m = problem.build(vals)
        x = m.disc.X + obs.u[-1]
        surf = m.deformed_surface(x)
        t = np.linspace(0, 1, 41)
        for c in np.linspace(0, 1, 11):
            for uu, vv in ((np.full_like(t, c), t), (t, np.full_like(t, c))):
                P = surf.evaluate(uu, vv)
                axis.plot(P[:, a], P[:, b], "k-", lw=0.6)
        axis.set_title(f"{title}: " + ", ".join(f"{k} = {v / J_PER_MOL if 'mu' in k else v:.6g}"
                                                for k, v in vals.items()), fontsize=8)
        axis.set_aspect("equal" if view == "xy" else "auto")
        axis.set_xlabel("xyz"[a] + " [mm]")
    ax[0].set_ylabel("xyz"[b] + " [mm]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_json(path, data):
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w") as f:
        json.dump(data, f, indent=1, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
