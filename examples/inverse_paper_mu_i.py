"""The seed paper's inverse protocol (sections 8-9) on examples 9.1, 9.2 and 9.3: identify the
dry-state chemical potential mu_i (target -14392.9 J/mol, FORMULATION F9.2) from the shape and
the chemical potential at 6 h.

Exactly as the paper: experiment-like data u_meas = u_forw (1 + 0.01 eta), eta ~ U[-0.5, 0.5]
(seeded) for u and mu at every control point (in-plane components of u for the flat sheets
9.1 and 9.2, docs/inverse.md); objective Eq. 104 normalised by the maximum
measured values with the Tikhonov term beta |gamma - gamma0|^2 (gamma = mu_i / |start|, prior
gamma0 = the start, 10 % off the target); MMA; forward-difference gradients with
Delta s = 0.01 s (the two solves of one gradient as one batch, in a process pool); stopping
rule |L_i - L_{i-1}| / L_0 <= 1e-3, cap 25 iterations; beta from the residual L-curve (knee by
maximum curvature, Kneedle as a check), then the inverse at that beta from the start.  Runs are
recorded in out/inverse_mu_i_<case>*.h5 and a restarted run resumes from them.  Reports mu_i, iterations and the noise-implied sigma
(F10): at 6 h the shape depends only weakly on mu_i, so sigma is wide.

Writes out/inverse_mu_i_<case>.json and figures out/inverse_mu_i_<case>_{lcurve,history,shape}.png.

    python examples/inverse_paper_mu_i.py --case all            # full seed meshes (~40 min on 2 cores)
    python examples/inverse_paper_mu_i.py --case 9.1 --coarse   # half meshes, minutes
"""
import argparse
import os
import time

import numpy as np
from inverse_common import (
    COMPONENTS,
    PAPER_MU_I,
    plot_histories,
    plot_shapes,
    seed_problem,
    write_json,
)

from gelkernels.inverse import DesignVariable, invert, lcurve, synthetic
from gelkernels.inverse.problems import seed_gel
from gelkernels.units import J_PER_MOL

MU_TAR = seed_gel().mu_free(0.999)        # -14392.9 J/mol in N mm/mol


def run_case(case, coarse, out, executor, betas, seed=2026):
    t0 = time.perf_counter()
    problem = seed_problem(case, [6], coarse)
    truth = {"model.mu_i": MU_TAR}
    meas, target_obs = synthetic(problem, truth, noise_halfwidth=0.5, seed=seed)
    start = 1.1 * MU_TAR
    design = [DesignVariable("model.mu_i", start=start, lower=2.0 * MU_TAR, upper=0.5 * MU_TAR)]
    tag = f"{case}{'_coarse' if coarse else ''}"
    os.makedirs(out, exist_ok=True)
    lc = lcurve(problem, design, meas, betas, figure=os.path.join(out, f"inverse_mu_i_{tag}_lcurve.png"),
                executor=executor, max_iter=25, target=truth, components=COMPONENTS[case], log=print,
                results=os.path.join(out, f"inverse_mu_i_{tag}.h5"), resume=True)
    # the inverse at the chosen beta from the start (the L-curve's runs are warm-started)
    r = invert(problem, design, meas, beta=lc.beta, executor=executor, max_iter=25, target=truth,
               components=COMPONENTS[case], log=print, results=os.path.join(out, f"inverse_mu_i_{tag}_final.h5"),
               resume=True)
    rep = r.identifiability["model.mu_i"]
    mu = r.values["model.mu_i"]
    within = abs(mu - MU_TAR) <= 3 * rep["sigma"]
    plot_histories([r], os.path.join(out, f"inverse_mu_i_{tag}_history.png"), [f"beta = {lc.beta:.3g}"])
    plot_shapes(problem, truth, target_obs, r, os.path.join(out, f"inverse_mu_i_{tag}_shape.png"),
                view="xz" if case == "9.3" else "xy")
    data = {"case": case, "coarse": coarse, "components": COMPONENTS[case], "mesh": dict(problem.options), "target_J_per_mol": MU_TAR / J_PER_MOL,
            "start_J_per_mol": start / J_PER_MOL, "prior_J_per_mol": start / J_PER_MOL,
            "beta_chosen": lc.beta, "kneedle_beta": None if lc.kneedle is None else float(lc.betas[lc.kneedle]),
            "knee_criteria_agree": lc.agree, "lcurve": {"beta": lc.betas, "residual": lc.residuals,
                                                       "reg_norm": lc.reg_norms,
                                                       "mu_i_J_per_mol": [x.values["model.mu_i"] / J_PER_MOL for x in lc.results],
                                                       "iterations": [x.iterations for x in lc.results]},
            "mu_i_J_per_mol": mu / J_PER_MOL, "iterations": r.iterations, "stop_reason": r.stop_reason,
            "sigma_J_per_mol": rep["sigma"] / J_PER_MOL, "sigma_reg_J_per_mol": rep["sigma_reg"] / J_PER_MOL,
            "sigma_fisher_J_per_mol": rep["sigma_fisher"] / J_PER_MOL,
            "sensitivity_u": rep["sensitivity_u"], "sensitivity_mu": rep["sensitivity_mu"],
            "target_within_3_sigma": bool(within), "error_percent": 100 * abs(mu - MU_TAR) / abs(MU_TAR),
            "n_forward_total": int(sum(x.n_forward for x in lc.results)), "wall_s": time.perf_counter() - t0,
            "paper": PAPER_MU_I[case], "history": r.history}
    write_json(os.path.join(out, f"inverse_mu_i_{tag}.json"), data)
    print(f"{case}: mu_i = {mu / J_PER_MOL:.1f} J/mol +- {rep['sigma'] / J_PER_MOL:.1f} (1 sigma), target "
          f"{MU_TAR / J_PER_MOL:.1f}, beta = {lc.beta:.3g}, {r.iterations} iterations, within 3 sigma: {within}; "
          f"paper {PAPER_MU_I[case]['mu_inv_J_per_mol']}; {data['wall_s']:.0f} s")
    return data


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="all", choices=["9.1", "9.2", "9.3", "all"])
    ap.add_argument("--coarse", action="store_true", help="half meshes of the same geometry")
    ap.add_argument("--executor", default="process", choices=["serial", "process"])
    ap.add_argument("--betas", default="1e-5,1e-4,1e-3,1e-2,1e-1,1")
    ap.add_argument("--out", default="out")
    a = ap.parse_args(argv)
    betas = np.array([float(b) for b in a.betas.split(",")])
    cases = ["9.1", "9.2", "9.3"] if a.case == "all" else [a.case]
    for c in cases:
        run_case(c, a.coarse, a.out, a.executor, betas)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
