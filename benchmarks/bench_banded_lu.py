"""The direct solver's two plans on gel-sheet Newton tangents: SuperLU against LAPACK's banded LU
(solvers/linear.py `_plan`, docs/performance.md "Banded LU").

For each mesh (seed 9.1's sheet, examples/scenarios/seed_9_1.toml, with nx x ny quadratic
elements) the first 30 s of the transient run on warp:cpu and the reduced tangent and
right-hand side of the 5th Newton solve are kept.  On that system: the operation counts the plan
compares (SuperLU's sum over the pivots of 2 |L column| |U row| in its MMD order, the band's
2 n kl (kl + ku) in reverse Cuthill-McKee order), the plan DirectSolver picks, and the wall time
of DirectSolver.solve (scaling, factorisation and solve, the plan kept as in a run) with each
plan forced (BAND_ADVANTAGE 0: SuperLU; infinite, without the storage limit: banded), medians of --repeats calls after one;
the two solutions' largest difference relative to the largest entry.

    python benchmarks/bench_banded_lu.py
    python benchmarks/bench_banded_lu.py --meshes 5x10 10x20 --repeats 20

Writes benchmarks/results/banded_lu<tag>_<hostname>.json.
"""
import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from _common import REPO, header, write_results

import solvers.linear as linear
from gelkernels.scenario.run import run

SCENARIO = REPO / "examples" / "scenarios" / "seed_9_1.toml"


def tangent(nx, ny, tmp):
    """(K, b) of the 5th Newton solve of seed 9.1's first 30 s on an nx x ny mesh."""
    text = SCENARIO.read_text().replace("elements = [10, 20]", f"elements = [{nx}, {ny}]")
    text = text.replace("t_end = 21600.0", "t_end = 30.0")
    text = text.replace("output_times = [3600.0, 7200.0, 14400.0, 18000.0, 21600.0]", "output_times = [30.0]")
    path = Path(tmp) / f"sheet_{nx}x{ny}.toml"
    path.write_text(text)
    kept, solve = [], linear.DirectSolver.solve

    def keep(self, K, b, near_nullspace=None):
        if len(kept) < 5:
            kept.append((sp.csr_matrix(K, copy=True), np.array(b, copy=True)))
        return solve(self, K, b, near_nullspace)

    linear.DirectSolver.solve = keep
    try:
        run(str(path), backend="warp", results=str(Path(tmp) / f"r_{nx}x{ny}.h5"), quiet=True, figures=False)
    finally:
        linear.DirectSolver.solve = solve
    return kept[-1]


def timed(K, b, advantage, repeats):
    """(median wall s of DirectSolver.solve, solution, plan name) with BAND_ADVANTAGE = advantage
    (and no storage limit when it is infinite)."""
    keep = linear.BAND_ADVANTAGE, linear.BAND_STORAGE
    linear.BAND_ADVANTAGE = advantage
    if advantage == float("inf"):
        linear.BAND_STORAGE = advantage
    try:
        s = linear.DirectSolver(threads=1)
        x = s.solve(K, b)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            s.solve(K, b)
            times.append(time.perf_counter() - t0)
        return statistics.median(times), x, type(s._orders[(0, K.shape[0])]).__name__
    finally:
        linear.BAND_ADVANTAGE, linear.BAND_STORAGE = keep


def operations(K):
    """(SuperLU's operations, the band's, kl, ku) of K's scaled block, as `_plan` counts them."""
    d = 1.0 / np.sqrt(np.abs(K.diagonal()))
    A = linear._scaled_rows(K, d, 0, K.shape[0])
    At = sp.csc_matrix((A.data, A.indices, A.indptr), shape=A.shape[::-1])
    lu = linear.spla.splu(At, permc_spec="MMD_AT_PLUS_A", **linear._superlu_options(0.1))
    band = linear._BandPlan.of(A)
    return linear._superlu_operations(lu), band.operations, band.kl, band.ku


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--meshes", nargs="+", default=["5x10", "10x20", "20x40", "40x40"],
                    help="nx x ny quadratic elements (default 5x10 10x20 20x40 40x40)")
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("--tag", default="")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for mesh in a.meshes:
            nx, ny = (int(v) for v in mesh.split("x"))
            K, b = tangent(nx, ny, tmp)
            superlu_ops, band_ops, kl, ku = operations(K)
            reps = a.repeats if K.shape[0] < 5000 else max(3, a.repeats // 3)
            t_slu, x_slu, _ = timed(K, b, 0.0, reps)
            t_band, x_band, _ = timed(K, b, float("inf"), reps)
            _, _, chosen = timed(K, b, linear.BAND_ADVANTAGE, 1)
            row = {"mesh": mesh, "unknowns": K.shape[0], "entries": K.nnz, "kl": kl, "ku": ku,
                   "superlu_ops": superlu_ops, "band_ops": band_ops, "ops_ratio": band_ops / superlu_ops,
                   "superlu_ms": 1e3 * t_slu, "banded_ms": 1e3 * t_band, "time_ratio": t_band / t_slu,
                   "chosen": chosen, "difference": float(np.abs(x_band - x_slu).max() / np.abs(x_slu).max())}
            rows.append(row)
            print(f"{mesh}: {row['unknowns']} unknowns, band {kl}/{ku}, operations band/SuperLU "
                  f"{row['ops_ratio']:.1f}, time SuperLU {row['superlu_ms']:.2f} ms, banded "
                  f"{row['banded_ms']:.2f} ms ({row['time_ratio']:.2f}), chosen {chosen}, "
                  f"difference {row['difference']:.1e}")
    write_results(f"banded_lu{a.tag}", {**header(), "benchmark": "banded_lu", "band_advantage": linear.BAND_ADVANTAGE,
                                        "repeats": a.repeats, "rows": rows})


if __name__ == "__main__":
    main()
