"""The direct solver's block path (solvers/linear.py DirectSolver): a tangent of independent
blocks is factorised block by block in threads and solves as the whole matrix does."""
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from solvers.linear import DirectSolver, LinearSolverError


def _blocks(sizes, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    for n in sizes:
        A = sp.random(n, n, density=0.3, random_state=rng) + sp.eye(n) * n
        out.append(sp.csr_matrix(A + A.T))
    return out


@pytest.mark.parametrize("permuted", [False, True])
@pytest.mark.parametrize("n_blocks, threads, chunks", [(5, 2, 5), (20, 2, 8), (5, 1, 1)])
def test_block_solve_equals_whole_solve(n_blocks, threads, chunks, permuted):
    K = sp.block_diag(_blocks([10 + 3 * k for k in range(n_blocks)])).tocsr()
    rng = np.random.default_rng(1)
    if permuted:                   # blocks interleaved: components found through the graph
        p = rng.permutation(K.shape[0])
        K = K[p][:, p].tocsr()
    b = rng.standard_normal((K.shape[0], 3))
    solver = DirectSolver(threads=threads)
    x = solver.solve(K, b)
    ref = spla.spsolve(sp.csc_matrix(K), b)
    assert solver.stats["blocks"] == chunks
    assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()
    x1 = solver.solve(K, b[:, 1])            # the cached pattern, one right-hand side
    assert np.abs(x1 - ref[:, 1]).max() <= 1e-12 * np.abs(ref).max()


def test_singular_block_is_reported():
    blocks = _blocks([8, 8, 8])
    blocks[1] = sp.csr_matrix((np.ones(8), (np.arange(8), np.zeros(8, int))), shape=(8, 8))
    K = sp.block_diag(blocks).tocsr()
    with pytest.raises(LinearSolverError, match=r"block of rows 8:16\) is singular"):
        DirectSolver(threads=2).solve(K, np.ones(24))


@pytest.mark.parametrize("threads", [0, 1.5, -2])
def test_bad_thread_count_is_refused(threads):
    with pytest.raises(ValueError, match="threads must be an integer >= 1"):
        DirectSolver(threads=threads)
