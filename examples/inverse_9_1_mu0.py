"""Well-posed identification (FORMULATION F10): the environment chemical potential mu0 of the
seed 9.1 sheet (target -200 J/mol, start 10 % off, prior = start, beta = 0) from the shape and mu
at 1, 2 and 6 h, under the two noise widths of the paper (eta in [-0.5, 0.5] and [-1, 1]).

Full seed mesh (10 x 20), forward-difference gradients with Delta s = 0.01 s as batches in a
process pool, MMA, the paper's stopping rule.  Prints the recovered mu0, iterations, the
noise-implied sigma and the sensitivities; writes out/inverse_9_1_mu0.json and
out/inverse_9_1_mu0_{history,shape}.png.

    python examples/inverse_9_1_mu0.py
"""
import argparse
import os
import time

from inverse_common import (
    COMPONENTS,
    plot_histories,
    plot_shapes,
    seed_problem,
    write_json,
)

from gelkernels.inverse import DesignVariable, invert, synthetic
from gelkernels.units import J_PER_MOL

MU0 = -200.0 * J_PER_MOL


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--coarse", action="store_true", help="5 x 10 mesh of the same geometry")
    ap.add_argument("--executor", default="process", choices=["serial", "process"])
    ap.add_argument("--out", default="out")
    a = ap.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    problem = seed_problem("9.1", [1, 2, 6], a.coarse)
    design = [DesignVariable("model.mu0", start=1.1 * MU0, lower=2.0 * MU0, upper=0.5 * MU0)]
    runs, out = [], {}
    for noise in (0.5, 1.0):
        t0 = time.perf_counter()
        meas, target_obs = synthetic(problem, {"model.mu0": MU0}, noise, seed=42)
        r = invert(problem, design, meas, components=COMPONENTS["9.1"], executor=a.executor,
                   target={"model.mu0": MU0}, log=print)
        rep = r.identifiability["model.mu0"]
        runs.append(r)
        out[f"eta_pm{noise:g}"] = {"mu0_J_per_mol": r.values["model.mu0"] / J_PER_MOL,
                                   "error_percent": 100 * abs(r.values["model.mu0"] / MU0 - 1),
                                   "iterations": r.iterations, "stop_reason": r.stop_reason,
                                   "sigma_J_per_mol": rep["sigma"] / J_PER_MOL,
                                   "sigma_fisher_J_per_mol": rep["sigma_fisher"] / J_PER_MOL,
                                   "sensitivity_u": rep["sensitivity_u"], "sensitivity_mu": rep["sensitivity_mu"],
                                   "n_forward": r.n_forward, "wall_s": time.perf_counter() - t0,
                                   "history": r.history}
        print(f"eta in [-{noise:g}, {noise:g}]: mu0 = {r.values['model.mu0'] / J_PER_MOL:.3f} J/mol "
              f"+- {rep['sigma'] / J_PER_MOL:.3f} (target -200), {r.iterations} iterations, "
              f"{out[f'eta_pm{noise:g}']['wall_s']:.0f} s")
    plot_histories(runs, os.path.join(a.out, "inverse_9_1_mu0_history.png"), ["eta +-0.5", "eta +-1"])
    plot_shapes(problem, {"model.mu0": MU0}, target_obs, runs[-1], os.path.join(a.out, "inverse_9_1_mu0_shape.png"))
    write_json(os.path.join(a.out, "inverse_9_1_mu0.json"), {"mesh": dict(problem.options), **out})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
