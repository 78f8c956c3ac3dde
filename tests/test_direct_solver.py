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


def _strip(nx, ny, block=4, seed=0):
    """A nonsymmetric tangent-like matrix of an nx x ny grid of nodes with `block` dofs each,
    coupled to the nodes within two rows and columns (a quadratic spline patch's pattern)."""
    rng = np.random.default_rng(seed)
    idx = np.arange(nx * ny).reshape(nx, ny)
    rows, cols = [], []
    for dx in range(-2, 3):
        for dy in range(-2, 3):
            a = idx[max(0, -dx):nx - max(0, dx), max(0, -dy):ny - max(0, dy)].ravel()
            b = idx[max(0, dx):nx - max(0, -dx) or None, max(0, dy):ny - max(0, -dy) or None].ravel()
            rows.append(a)
            cols.append(b)
    r, c = np.concatenate(rows), np.concatenate(cols)
    br = (r[:, None] * block + np.arange(block)).repeat(block, axis=1).ravel()
    bc = np.tile(c[:, None] * block + np.arange(block), (1, block)).ravel()
    n = nx * ny * block
    K = sp.csr_matrix((rng.standard_normal(br.size), (br, bc)), shape=(n, n))
    K = K + sp.diags(np.full(n, 30.0))
    return sp.csr_matrix(K)


def test_narrow_band_takes_the_banded_lu():
    """A long strip's tangent (seed 9.1's shape, smaller) is factorised by the banded LU: the
    solution is SuperLU's to round-off, several right-hand sides at once, the determinant's sign
    is the matrix's, a second tangent of the pattern reuses the plan and gives bitwise the fresh
    solver's solution (a restarted run repeats the uninterrupted one)."""
    from solvers.linear import _BandPlan, _SuperLUPlan

    K = _strip(20, 5)
    n = K.shape[0]
    rng = np.random.default_rng(2)
    b = rng.standard_normal((n, 2))
    s = DirectSolver(threads=1)
    x = s.solve(K, b)
    plan = s._orders[(0, n)]
    assert isinstance(plan, _BandPlan) and plan.kl < n // 4
    ref = spla.spsolve(sp.csc_matrix(K), b)
    assert np.abs(x - ref).max() <= 1e-12 * np.abs(ref).max()
    assert s.last_pivots.det_sign == np.linalg.slogdet(K.toarray())[0]
    K2 = K.copy()
    K2.data = K2.data * (1.0 + 0.1 * rng.standard_normal(K2.nnz))
    x2 = s.solve(K2, b[:, 0])
    assert s._orders[(0, n)] is plan
    assert np.array_equal(x2, DirectSolver(threads=1).solve(K2, b[:, 0]))
    inertia = DirectSolver(threads=1, inertia=True)     # diagonal pivots: always SuperLU
    xi = inertia.solve(K, b)
    assert isinstance(inertia._orders[(0, n)], _SuperLUPlan)
    assert np.abs(xi - ref).max() <= 1e-12 * np.abs(ref).max()


def test_banded_lu_gives_the_inertia_without_interchanges():
    """A symmetric, strongly diagonally dominant indefinite strip: partial pivoting interchanges
    no rows, and the banded LU's pivots count the negative eigenvalues."""
    K = _strip(16, 4, seed=3)
    K = sp.csr_matrix(0.5 * (K + K.T))
    n = K.shape[0]
    d = np.where(np.arange(n) % 7 == 0, -200.0, 200.0)
    K = sp.csr_matrix(K + sp.diags(d))
    s = DirectSolver(threads=1)
    s.solve(K, np.ones(n))
    eig = np.linalg.eigvalsh(K.toarray())
    assert s.last_pivots.negative_pivots == int(np.sum(eig < 0)) > 0
    assert s.last_pivots.det_sign == (-1 if np.sum(eig < 0) % 2 else 1)


def test_wide_band_and_blocks_keep_superlu():
    """Where the band costs many times SuperLU's operations (a pattern that couples far-apart
    unknowns), and for independent blocks solved in threads, the plan is SuperLU's."""
    from solvers.linear import _SuperLUPlan

    rng = np.random.default_rng(5)
    n = 400
    A = sp.random(n, n, density=0.01, random_state=rng)
    K = sp.csr_matrix(A + A.T + sp.eye(n) * 10.0)
    s = DirectSolver(threads=1)
    x = s.solve(K, np.ones(n))
    assert isinstance(s._orders[(0, n)], _SuperLUPlan)
    assert np.abs(K @ x - 1.0).max() <= 1e-10
    stack = sp.block_diag([_strip(10, 3, seed=k) for k in range(3)]).tocsr()
    s2 = DirectSolver(threads=2)
    s2.solve(stack, np.ones(stack.shape[0]))
    assert s2.stats["blocks"] == 3
    assert all(isinstance(p, _SuperLUPlan) for p in s2._orders.values())


def test_singular_banded_tangent_is_reported():
    """A tangent of a banded pattern whose row 5 repeats row 6 (same pattern: one node's dofs;
    equal entries in columns 5 and 6, so that the diagonal scaling keeps the rows equal): the
    banded LU meets an exact zero pivot and says so."""
    K = _strip(12, 3)
    s = DirectSolver(threads=1)
    s.solve(K, np.ones(K.shape[0]))
    K2 = K.tolil()
    K2[6, 5] = K2[6, 6]
    K2[5, :] = K2[6, :]
    with pytest.raises(LinearSolverError, match=r"singular \(banded LU: zero pivot"):
        s.solve(sp.csr_matrix(K2), np.ones(K.shape[0]))


@pytest.mark.parametrize("case", ["banded", "superlu", "blocks-permuted"])
def test_resolve_reuses_the_last_factorisation(case):
    """resolve(b) (Newton's chord step) solves with the last solve's factors: the banded LU,
    SuperLU and independent blocks in a permuted order give spsolve's solution of the last
    matrix for a new right-hand side (one or several), not the solution of the matrix now;
    without a factorisation it says so."""
    from solvers.linear import _BandPlan, _SuperLUPlan

    rng = np.random.default_rng(7)
    if case == "banded":
        K, threads = _strip(20, 5), 1
    elif case == "superlu":
        A = sp.random(300, 300, density=0.01, random_state=rng)
        K, threads = sp.csr_matrix(A + A.T + sp.eye(300) * 10.0), 1
    else:
        K = sp.block_diag(_blocks([12, 15, 18])).tocsr()
        p = rng.permutation(K.shape[0])
        K, threads = K[p][:, p].tocsr(), 2
    n = K.shape[0]
    s = DirectSolver(threads=threads)
    with pytest.raises(LinearSolverError, match="no factorisation to reuse"):
        s.resolve(np.ones(n))
    s.solve(K, rng.standard_normal(n))
    plan = {"banded": _BandPlan, "superlu": _SuperLUPlan}.get(case)
    if plan is not None:
        assert isinstance(s._orders[(0, n)], plan)
    else:
        assert s.stats["blocks"] == 3
    b = rng.standard_normal((n, 2))
    ref = spla.spsolve(sp.csc_matrix(K), b)
    for rhs, want in ((b[:, 0], ref[:, 0]), (b, ref)):
        x = s.resolve(rhs)
        assert np.abs(x - want).max() <= 1e-12 * np.abs(want).max()


def test_mesh_sweep_narrows_the_band(backend):
    """A seed 9.1-like sheet (10 x 20 mm, 5 x 10 quadratic elements, pinned at u0, solvent at
    u1): the model's sweep along its long side (ShellModel.band_orderings) gives the banded LU
    a narrower band than reverse Cuthill-McKee, the plan takes it once the solver has it
    (set_orderings; new orders drop the old plan), and both solve the system to round-off."""
    from gelkernels.model.gel import GelModel
    from gelkernels.model.materials import Gel
    from gelkernels.nurbs.geometry import rectangle
    from solvers.linear import _BandPlan

    m = GelModel(rectangle(10.0, 20.0, nx=5, ny=10), Gel(0.1, 0.1, diffusivity=5e-3), 1.0, backend=backend)
    m.fix("u0", "xyz")
    m.solvent_contact("u1")
    z, phi = m.initial_state()
    m.begin_step(5.0, phi)
    R, K = m.residual(m.apply_prescribed(z.copy(), 5.0), 5.0, True)
    red = m.reduced
    Kr, b = red.matrix(K), -red.vector(R)
    (sweep,) = m.band_orderings()
    assert np.array_equal(np.sort(sweep), np.arange(red.n)) and m.band_orderings()[0] is sweep
    s = DirectSolver(threads=1)
    x0 = s.solve(Kr, b)
    rcm = s._orders[(0, red.n)]
    s.set_orderings([sweep])
    assert s._orders == {}
    x1 = s.solve(Kr, b)
    plan = s._orders[(0, red.n)]
    assert isinstance(rcm, _BandPlan) and isinstance(plan, _BandPlan)
    assert plan.kl < 0.8 * rcm.kl and np.array_equal(plan.p, sweep)
    # the coupled tangent mixes scales (forces, solvent rows): its unscaled spsolve is no
    # reference; both plans' solutions must leave a residual at round-off of the scaled system
    d = 1.0 / np.sqrt(np.abs(Kr.diagonal()))
    for x in (x0, x1):
        assert np.abs(d * (Kr @ x - b)).max() <= 1e-12 * np.abs(d * b).max()
    s.set_orderings([sweep.copy()])              # the same orders: the plan is kept
    assert s._orders[(0, red.n)] is plan
    print(f"{backend}: band {rcm.kl} (reverse Cuthill-McKee) -> {plan.kl} (sweep)")


def test_pattern_layout_gives_the_scaled_matrix_of_every_solve():
    """The one-block layout (solvers.linear._Layout) gives the diagonal and the scaled, zero-free
    matrix that K.diagonal() and _scaled_rows give (bitwise: the same operations), also when
    explicit zeros of the fixed pattern come and go between solves; a solver fed the same
    tangents in an unsorted copy of the pattern (no layout: the general path) solves bitwise
    alike."""
    from solvers.linear import _Layout, _scaled_rows

    K = _strip(12, 4, seed=5)
    n = K.shape[0]
    rng = np.random.default_rng(5)
    lay = _Layout(K)
    off = np.nonzero(lay.rows != K.indices)[0]          # zeros off the diagonal only
    fast, plain = DirectSolver(threads=1), DirectSolver(threads=1)
    for zeros in (0, 7, 7, 0, 13):
        Kz = K.copy()
        Kz.data = K.data * (1.0 + 0.1 * rng.standard_normal(K.nnz))
        if zeros:
            Kz.data[off[::zeros]] = 0.0
        d = 1.0 / np.sqrt(np.abs(Kz.diagonal()))
        assert np.array_equal(lay.diagonal(Kz.data), Kz.diagonal())
        A, ref = lay.scaled(Kz, d), _scaled_rows(Kz, d, 0, n)
        assert A.nnz < K.nnz if zeros else A.nnz == K.nnz
        for got, want in ((A.data, ref.data), (A.indices, ref.indices), (A.indptr, ref.indptr)):
            assert np.array_equal(got, want)
        shuffled = Kz.copy()
        order = np.concatenate([np.arange(a, b)[::-1] for a, b in zip(Kz.indptr[:-1], Kz.indptr[1:])])
        shuffled.indices, shuffled.data = Kz.indices[order].copy(), Kz.data[order].copy()
        shuffled.has_sorted_indices = False
        b = rng.standard_normal(n)
        assert np.array_equal(fast.solve(Kz, b), plain.solve(shuffled, b))
        assert fast._pattern[4] is not None and plain._pattern[4] is None
