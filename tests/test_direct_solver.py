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


def test_kept_ordering_gives_the_fresh_factorisation():
    """A second tangent of the same pattern is factorised in the first one's MMD order (Q A Q^T,
    natural order): its solution, determinant sign and inertia are bitwise those of a fresh
    solver's factorisation (a restarted run repeats the uninterrupted one) and the eigenvalues'
    signs; a tangent of another pattern (an exact zero more) is ordered anew."""
    rng = np.random.default_rng(4)
    n = 60
    A = sp.random(n, n, density=0.15, random_state=rng)
    base = sp.csr_matrix(A + A.T + sp.diags(rng.uniform(-3.0, 3.0, n)) + sp.eye(n) * 0.5)
    b = rng.standard_normal(n)
    kept = DirectSolver(threads=1, inertia=True)
    kept.solve(base, b)
    first = kept._orders[(0, n)]
    for trial in range(3):
        K = base.copy()
        K.data = K.data * (1.0 + 0.3 * rng.standard_normal(K.nnz))
        K = sp.csr_matrix(K + K.T)                # same pattern, symmetric, indefinite
        x = kept.solve(K, b)
        assert kept._orders[(0, n)] is first      # the kept ordering was used
        fresh = DirectSolver(threads=1, inertia=True)
        ref = fresh.solve(K, b)
        assert np.array_equal(x, ref)
        assert kept.last_pivots == fresh.last_pivots and kept.last_pivots.negative_pivots is not None
        eig = np.linalg.eigvalsh(K.toarray())
        assert kept.last_pivots.negative_pivots == int(np.sum(eig < 0))
        assert kept.last_pivots.det_sign == (-1 if np.sum(eig < 0) % 2 else 1)
    K = base.tolil()
    i, j = base.nonzero()
    off = np.nonzero(i != j)[0][0]
    K[i[off], j[off]] = 0.0
    K[j[off], i[off]] = 0.0
    kept.solve(sp.csr_matrix(K), b)
    assert kept._orders[(0, n)] is not first
