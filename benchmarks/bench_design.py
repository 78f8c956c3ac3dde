"""Shape-design figures of docs/performance.md and docs/verification.md (issue 13).

gradient: the cost of one adjoint gradient of the dome's objective with 10, 100 and 1000
coefficients of G(r) on the same mesh, against one forward Newton solve of its steady state
(re-converged after a small design change: the solve a design iteration does); median of
`--repeats`, in wall time and in the CPU time of this process (all its threads: less sensitive
to other work sharing the cores, which a busy machine's wall times are not).
thickness: the dome designed at t/R = 0.02, 0.01, 0.005 (n_coeffs 100): RMS distance to the
sphere and the difference between the designed G(r) and the metric reference.

    python benchmarks/bench_design.py gradient
    python benchmarks/bench_design.py thickness
"""
import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import header, write_results  # noqa: E402

from gelkernels.design.adjoint import equilibrium_sensitivity  # noqa: E402
from gelkernels.design.optimize import optimize  # noqa: E402
from gelkernels.design.problems import dome, dome_metric_check  # noqa: E402
from solvers.newton import NewtonOptions, newton_solve  # noqa: E402


def gradient_cost(spec, sizes, repeats):
    """Per size: the adjoint gradient's wall time (transposed solve + partials kernel + field
    pull-back) and a forward Newton re-solve after a 1e-3 relative design change."""
    rows = []
    for n in sizes:
        prob = dome(n_coeffs=n, backend=spec)
        d = prob.design
        d.start()
        c = d.vector()
        ev = d.evaluate(c)
        m, st = d.model, ev.state
        nn = m.disc.n_nodes
        x = st.z[:nn, :3]
        _, dJdx = d.objective.value_and_gradient(x)
        dJdz = np.zeros_like(st.z)
        dJdz[:nn, :3] = dJdx
        grad_t, newton_t, grad_c, newton_c, its = [], [], [], [], []
        for k in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            sens = equilibrium_sensitivity(m, st.z, st.t, dJdz, d.linear)
            sens.field_gradient("shear_modulus", d.fields["shear_modulus"], d.points)
            grad_t.append(time.perf_counter() - t0)
            grad_c.append(time.process_time() - c0)
            table = d.table(c * (1 + 1e-3 * (-1) ** k))
            m.assembler.set_parameters(table)
            t0, c0 = time.perf_counter(), time.process_time()
            _, log = newton_solve(m, m.apply_prescribed(st.z.copy(), st.t), st.t, d.linear, NewtonOptions(rtol=1e-12))
            newton_t.append(time.perf_counter() - t0)
            newton_c.append(time.process_time() - c0)
            its.append(log.iterations)
            m.assembler.set_parameters(d.table(c))
        rows.append({"n_coeffs": n, "gradient_s": statistics.median(grad_t), "newton_s": statistics.median(newton_t),
                     "gradient_cpu_s": statistics.median(grad_c), "newton_cpu_s": statistics.median(newton_c),
                     "newton_iterations": statistics.median(its), "dofs": int(4 * nn)})
        print(rows[-1], flush=True)
    return rows


def thickness_sweep(spec, thicknesses):
    rows = []
    for T in thicknesses:
        prob = dome(T=T, backend=spec)
        t0 = time.perf_counter()
        res = optimize(prob.design, max_iter=60)
        wall = time.perf_counter() - t0
        m = prob.design.model
        shape = prob.objective.evaluate(res.state.z[:m.disc.n_nodes, :3])
        chk = dome_metric_check(prob, res.fields["shear_modulus"])
        rows.append({"T": T, "t_over_R": T / prob.R, "rms_over_rho": shape.rms / prob.rho,
                     "iterations": res.history[-1]["iteration"], "wall_s": wall,
                     **{k: v for k, v in chk.items() if k not in ("r", "G", "G_ref")}})
        print(rows[-1], flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("gradient", "thickness"))
    ap.add_argument("--backend", default="taichi:cpu")
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 100, 1000])
    ap.add_argument("--thicknesses", type=float, nargs="+", default=[0.2, 0.1, 0.05])
    ap.add_argument("--repeats", type=int, default=9)
    a = ap.parse_args()
    if a.what == "gradient":
        rows = gradient_cost(a.backend, a.sizes, a.repeats)
    else:
        rows = thickness_sweep(a.backend, a.thicknesses)
    path = write_results(f"design_{a.what}", {**header(backend=a.backend), "rows": rows})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
