"""Linear solvers for the Newton systems, selectable by name (docs/architecture.md, "Linear
solvers").

- "direct": scipy's sparse LU (SuperLU through scipy.sparse.linalg.splu) of the symmetrically
  diagonal-scaled system D^-1/2 K D^-1/2, MMD ordering on A^T + A, SuperLU's symmetric mode
  with a diagonal pivot threshold of 0.1.  The coupled gel tangent mixes force rows (~G T L)
  and time-integrated solvent rows (~dt M / Omega) whose scales differ by many orders; without
  the scaling, partial pivoting leaves the diagonal and the fill grows near to dense (a
  6888-unknown gel system: 2.9e7 factor entries and 19 s, against 3.3e6 and 0.45 s scaled).
  Independent blocks (stacked batches) are factorised in parallel threads.  Its API cannot
  reuse a symbolic factorisation across calls; scikit-umfpack (which could) does not build on
  this platform without SuiteSparse, so it is not offered.  What is reused is the ordering:
  the MMD order of a pattern's first factorisation permutes the later tangents of that pattern
  symmetrically, which SuperLU then factorises in natural order (`_factor_solve`).  A single
  block whose band in reverse Cuthill-McKee order costs at most a few times SuperLU's
  operations (small sheets: seed 9.1's 968 unknowns) is factorised by LAPACK's banded LU
  instead, about twice as fast there (`_plan`, docs/performance.md, "Banded LU").
- "cudss" (solvers/cudss.py): NVIDIA cuDSS on the GPU through nvmath-python, the pattern
  analysed once, numeric refactorisation per call, the reduced system extracted and solved on
  the device; "auto": "cudss" where a GPU, CuPy, nvmath-python and cuDSS are present, else
  "direct" with a one-line notice.
- "amg": pyamg smoothed aggregation with the rigid-body near-nullspace (translations and
  rotations about the current control points) as the preconditioner of scipy CG (symmetric
  tangents) or GMRES (follower loads), on the diagonally scaled system.  A saddle-point
  system (Lagrange-multiplier rows: zero diagonal) is solved by GMRES on the whole system with
  an augmented-Lagrangian block-triangular preconditioner (docs/multipatch.md):
      P = [[K + g B^T B, B^T], [0, -I/g]],
  K, B the scaled displacement block and constraint rows, g = 1; (K + g B^T B)^-1 by one AMG
  cycle (it is SPD even where K alone is singular on the C0 space, e.g. interface hinges).
"""
from concurrent.futures import ThreadPoolExecutor
from functools import partial

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from scipy.linalg import lapack

from gelkernels.backends import cpu_cores


class LinearSolverError(RuntimeError):
    """A linear solve failed (singular matrix, Krylov method did not converge)."""


class DirectSolver:
    """Sparse LU (SuperLU) of each Newton tangent, diagonally scaled, in symmetric mode, or
    LAPACK's banded LU where a single block's band is cheaper (`_plan`).

    A tangent that falls apart into independent blocks (the members of a stacked batch,
    gelkernels/model/stacked.py, or any disconnected system) is factorised block by block by
    SuperLU in a thread pool: SuperLU releases the GIL, so the blocks of an N-member stack run
    on `threads` cores at once, and each block gets the ordering and pivots that SuperLU gives
    that member solved alone (a member solved alone may take the banded LU: the same solution
    to round-off, not bitwise).  The
    blocks are the connected components of the matrix graph (scipy.sparse.csgraph), found once
    per sparsity pattern; more than 4 x threads components are merged, in order, into 4 x
    threads block-diagonal chunks of similar size.  `threads`: worker threads (None: the
    process's CPU affinity; 1: serial)."""

    name = "direct"
    method = "superlu"
    needs_near_nullspace = False
    supports_multiple_rhs = True      # b may hold several right-hand sides as columns
    accepts_full_data = False         # solve() takes the reduced matrix (ReducedSystem.matrix)
    reuses_factorisation = True       # resolve(b): the last factors for a new right-hand side

    def __init__(self, threads=None, inertia=False):
        if threads is not None and (int(threads) != threads or threads < 1):
            raise ValueError(f"threads must be an integer >= 1 or None, got {threads!r}")
        self.threads = int(threads) if threads is not None else cpu_cores()
        # inertia: diagonal pivots only (pivot threshold 0), so that every factorisation of a
        # symmetric tangent gives its inertia (PivotInfo); the default threshold 0.1 may pivot
        # off the diagonal, and then only the determinant's sign is known
        self.pivot_threshold = 0.0 if inertia else 0.1
        self.stats = {"solves": 0, "blocks": 1}
        self._pattern = None      # (indptr, indices, permutation or None, chunk bounds)
        self._pool = None
        self._lus = None          # per block of the last factorisation: its PivotInfo, made on call
        self._last_pivots = None
        self._last = None         # (scaling, permutation, bounds, per-block solves) of it: resolve()
        self._orders = {}         # per block (lo, hi): the plan of its last pattern (_factor_solve)
        self._candidates = ()     # orders of the unknowns the banded LU may take (set_orderings)

    def matrix(self, reduced, full_data):
        """The reduced tangent on the host (the FreeDofMap's scatter)."""
        return reduced.matrix(full_data)

    def set_orderings(self, orders):
        """Orders of the unknowns (permutations, e.g. a model's sweep along its mesh,
        gelkernels/model/shell.py band_orderings) that the banded LU of a single block weighs
        beside reverse Cuthill-McKee (`_BandPlan.of`); newton_solve passes its model's.  New
        orders drop the plans made without them."""
        orders = tuple(np.asarray(o, dtype=np.int64) for o in orders)
        same = len(orders) == len(self._candidates) and all(
            a.shape == b.shape and np.array_equal(a, b) for a, b in zip(orders, self._candidates))
        if not same:
            self._candidates = orders
            self._orders = {}

    def solve(self, K, b, near_nullspace=None):
        K = sp.csr_matrix(K)
        perm, bounds, layout = self._blocks(K)
        diag = np.abs(K.diagonal() if layout is None else layout.diagonal(K.data))
        if not np.all(np.isfinite(diag)):
            raise LinearSolverError("direct solver: non-finite entries on the tangent's diagonal")
        d = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))   # zero blocks (multipliers) unscaled
        self.stats["solves"] += 1
        self._lus = self._last_pivots = self._last = None   # the last factors go before the next ones come
        dc = d if np.ndim(b) == 1 else d[:, None]           # one or several right-hand sides
        rhs = dc * b
        if perm is not None:
            K, rhs, d, dc = K[perm][:, perm], rhs[perm], d[perm], dc[perm]

        def block(lo_hi):
            lo, hi = lo_hi
            where = "" if len(bounds) == 2 else f" (independent block of rows {lo}:{hi})"
            A = layout.scaled(K, d) if layout is not None else _scaled_rows(K, d, lo, hi)
            return _factor_solve(A, rhs[lo:hi], where, self.pivot_threshold, self._orders, (lo, hi), banded,
                                 self._candidates)

        # the banded LU holds the GIL (scipy's LAPACK wrappers): a system of independent blocks
        # keeps SuperLU, whose blocks run in parallel threads; the inertia mode pivots on the diagonal
        banded = len(bounds) == 2 and self.pivot_threshold > 0

        if len(bounds) == 2:
            parts = [block((0, K.shape[0]))]
        else:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="superlu")
            parts = list(self._pool.map(block, zip(bounds[:-1], bounds[1:])))
        y = np.concatenate([p[0] for p in parts])
        self._lus = [p[1] for p in parts]
        self._last = (d, perm, bounds, [p[2] for p in parts])
        return _unscaled(dc * y, perm)

    def resolve(self, b):
        """Solve with the factors of the last solve() for a new right-hand side b (one, or
        several as columns): the chord step of Newton's method (solvers/newton.py), two
        triangular solves instead of a factorisation.  LinearSolverError when there are none."""
        if self._last is None:
            raise LinearSolverError("direct solver: no factorisation to reuse")
        d, perm, bounds, solves = self._last
        dc = d if np.ndim(b) == 1 else d[:, None]
        rhs = dc * (b if perm is None else b[perm])
        y = np.concatenate([solve(rhs[lo:hi]) for solve, lo, hi in zip(solves, bounds[:-1], bounds[1:])])
        return _unscaled(dc * y, perm)

    @property
    def last_pivots(self):
        """PivotInfo of the last factorisation, worked out from its factors on first access (the
        diagonal of U and the permutations' parities cost as much as a tenth of a small
        factorisation, and a Newton solve never asks for them).  The factors are kept until the
        next solve starts."""
        if self._last_pivots is None and self._lus is not None:
            self._last_pivots = _combine_pivots([pivots() for pivots in self._lus])
        return self._last_pivots

    def _blocks(self, K):
        """(permutation making the blocks contiguous or None, chunk bounds, the pattern's _Layout
        where it is one block in canonical form (sorted, no duplicates), else None) of K's pattern."""
        p = self._pattern
        if p is not None and np.array_equal(p[0], K.indptr) and np.array_equal(p[1], K.indices):
            return p[2:]
        perm, bounds = None, np.array([0, K.shape[0]])
        if self.threads > 1:
            n_comp, labels = csgraph.connected_components(K, directed=False)
            if n_comp > 1:
                order = np.argsort(labels, kind="stable")
                starts = np.searchsorted(labels[order], np.arange(n_comp + 1))
                bounds = starts
                if n_comp > 4 * self.threads:           # merge into 4 x threads chunks
                    targets = np.linspace(0, K.shape[0], 4 * self.threads + 1)
                    bounds = np.unique(starts[np.searchsorted(starts, targets)])
                perm = None if np.array_equal(order, np.arange(K.shape[0])) else order
        self.stats["blocks"] = len(bounds) - 1
        layout = _Layout(K) if len(bounds) == 2 and K.has_canonical_format else None
        self._pattern = (K.indptr.copy(), K.indices.copy(), perm, bounds, layout)
        return perm, bounds, layout


def _unscaled(x, perm):
    """The solution in the caller's order from the scaled, permuted one; LinearSolverError
    when it is not finite (a singular tangent)."""
    if perm is not None:
        x[perm] = x.copy()
    if not np.all(np.isfinite(x)):
        raise LinearSolverError("direct solver: the tangent is singular (non-finite solution)")
    return x


def pattern_rows_diagonal(indptr, indices, n):
    """(row of each stored entry, position of each row's diagonal entry (0 where it has none),
    whether it has one) of an n x n CSR pattern given on the host: the diagonal scaling of
    DirectSolver (_Layout) and CuDSSSolver."""
    rows = np.repeat(np.arange(n), np.diff(indptr))
    on = rows == indices
    diag = np.zeros(n, dtype=np.int64)
    diag[rows[on]] = np.nonzero(on)[0]
    has_diag = np.zeros(n, dtype=bool)
    has_diag[rows[on]] = True
    return rows, diag, has_diag


class _Layout:
    """What DirectSolver.solve needs of a one-block pattern in canonical form, made once per
    pattern: each entry's row, the diagonal's entries, and the pattern without the explicit
    zeros of the last matrix (`scaled`).  `diagonal` and `scaled` give what K.diagonal() and
    `_scaled_rows(K, d, 0, n)` give (the same floating-point operations), without building the
    rows, the matrix and its zero-free copy again at every solve (docs/performance.md, "The end
    of a process, Taichi's front end, the rest of a warm run")."""

    def __init__(self, K):
        self.shape = K.shape
        self.rows, self.diag, self.has_diag = pattern_rows_diagonal(K.indptr, K.indices, K.shape[0])
        self.mask = self.indptr = self.indices = None

    def diagonal(self, data):
        """K's diagonal from its data (0 where the pattern has no diagonal entry)."""
        return np.where(self.has_diag, data[self.diag], 0.0)

    def scaled(self, K, d):
        """D^-1/2 K D^-1/2 (d = diag^-1/2) without its explicit zeros, as `_scaled_rows` of the
        whole matrix; the zero-free pattern is kept while the zeros stay where they were."""
        data = K.data * d[self.rows] * d[K.indices]
        keep = data != 0
        if self.mask is None or not np.array_equal(keep, self.mask):
            self.mask = keep
            self.indices = K.indices[keep]
            self.indptr = np.zeros(self.shape[0] + 1, dtype=K.indptr.dtype)
            np.cumsum(np.bincount(self.rows[keep], minlength=self.shape[0]), out=self.indptr[1:])
        return sp.csr_matrix((data[keep], self.indices, self.indptr), shape=self.shape)


def _scaled_rows(K, d, lo, hi):
    """Rows lo:hi of the CSR matrix K, scaled to D^-1/2 K D^-1/2 (d = diag^-1/2), as a square
    block without its explicit zeros: rows lo:hi of a block-diagonal K hold no entry outside
    columns lo:hi."""
    p0, p1 = K.indptr[lo], K.indptr[hi]
    indptr, cols = K.indptr[lo:hi + 1] - p0, K.indices[p0:p1] - lo
    rows = np.repeat(np.arange(hi - lo), np.diff(indptr))
    data = K.data[p0:p1] * d[lo:hi][rows] * d[lo:hi][cols]
    A = sp.csr_matrix((data, cols, indptr), shape=(hi - lo, hi - lo))
    A.eliminate_zeros()      # the fixed pattern's exact zeros (e.g. flat-sheet couplings) would
    return A                 # be factorised as entries: half the time on a flat gel sheet


class PivotInfo(tuple):
    """(det_sign, negative_pivots) of a factorised tangent (solvers/continuation.py reads it to
    detect critical points): det_sign = sign of det K (+1 or -1); negative_pivots = the number of
    negative eigenvalues of K (Sylvester's law of inertia: the pivots of a symmetric
    factorisation P^T D^-1/2 K D^-1/2 P = L U with diagonal pivots only, diag U = the D of L D L^T,
    have the signs of K's eigenvalues), or None when SuperLU pivoted off the diagonal (then
    only the determinant's sign is known)."""

    __slots__ = ()

    def __new__(cls, det_sign, negative_pivots):
        return super().__new__(cls, (int(det_sign), None if negative_pivots is None else int(negative_pivots)))

    det_sign = property(lambda self: self[0])
    negative_pivots = property(lambda self: self[1])


def _permutation_sign(perm):
    """+1 or -1: the parity of a permutation, (-1)^(n - number of cycles) (the cycles are the
    connected components of the graph i -> perm[i])."""
    n = perm.size
    graph = sp.csr_matrix((np.ones(n), (np.arange(n), perm)), shape=(n, n))
    cycles = csgraph.connected_components(graph, directed=True, connection="weak")[0]
    return -1 if (n - cycles) % 2 else 1


def _pivots(lu):
    """PivotInfo of a SuperLU factorisation Pr A Pc = L U (L unit lower triangular): det A =
    sign(Pr) sign(Pc) prod(diag U); inertia from diag U when Pr = Pc^T (perm_r == perm_c)."""
    du = lu.U.diagonal()
    sign = _permutation_sign(lu.perm_r) * _permutation_sign(lu.perm_c) * (-1 if np.sum(du < 0) % 2 else 1)
    symmetric = np.array_equal(lu.perm_r, lu.perm_c)
    return PivotInfo(sign, int(np.sum(du < 0)) if symmetric else None)


def _band_pivots(diag_u, piv):
    """PivotInfo of a banded LU of P A P^T (LAPACK's row interchanges `piv`, 0-based): det A =
    (-1)^(interchanges) prod(diag U), the inertia from diag U when no row was interchanged (then
    P A P^T = L U without pivoting: L D L^T for a symmetric A)."""
    swaps = int(np.count_nonzero(piv != np.arange(piv.size)))
    neg = int(np.sum(diag_u < 0))
    return PivotInfo(-1 if (swaps + neg) % 2 else 1, neg if swaps == 0 else None)


def _combine_pivots(infos):
    """PivotInfo of a block-diagonal matrix from those of its blocks."""
    sign = int(np.prod([i.det_sign for i in infos]))
    neg = None if any(i.negative_pivots is None for i in infos) else sum(i.negative_pivots for i in infos)
    return PivotInfo(sign, neg)


def _factor_solve(A, rhs, where, pivot_threshold, orders, key, banded, candidates=()):
    """The factorisation of one scaled block: its solve, a callable making its PivotInfo
    (`_pivots`, `_band_pivots`) and one solving with its factors for another right-hand side
    (DirectSolver.resolve): SuperLU (MMD on A^T + A, symmetric mode, diagonal pivot threshold 0.1, or 0 for
    the inertia of every factorisation), or, where `banded` allows it and it costs fewer
    operations by the measure of `_plan`, LAPACK's banded LU in a reverse Cuthill-McKee order.

    `orders` (a dict the solver keeps, `key` this block's entry) holds the plan of the last
    pattern seen (`_plan`), so that the ordering work is done once per pattern and every solve of
    a pattern runs the same factorisation whatever came before (a restarted run is bitwise the
    uninterrupted one)."""
    kept = orders.get(key)
    if kept is None or not (np.array_equal(kept.indptr, A.indptr) and np.array_equal(kept.indices, A.indices)):
        kept = orders[key] = _plan(A, pivot_threshold, banded, where, candidates)
    return kept.factor_solve(A, rhs, where)


def _superlu_options(pivot_threshold):
    return dict(diag_pivot_thresh=pivot_threshold, options={"SymmetricMode": True})


def _superlu_error(where, exc):
    return LinearSolverError(f"direct solver: the tangent{where} is singular or could not be "
                             f"factorised (SuperLU: {str(exc).strip()})")


# A pattern is factorised by LAPACK's banded LU when that takes at most BAND_ADVANTAGE times
# SuperLU's floating-point operations: dense band kernels ran 8-9x faster per operation than
# SuperLU's on the Newton tangents of gel sheets of 288 to 6888 unknowns, one thread
# (docs/performance.md, "Banded LU"), so the band wins below a ratio of about 8.
BAND_ADVANTAGE = 6.0
BAND_STORAGE = 4.0    # and when its storage is at most this many times SuperLU's factor entries
_BLAS = None          # threadpoolctl's controller, made at the first banded factorisation


def _plan(A, pivot_threshold, banded, where, candidates=()):
    """How one pattern of a scaled block is factorised. The MMD column order of SuperLU's
    factorisation of A^T (A's CSR arrays are A^T's CSC arrays) gives SuperLU's plan: Q A^T Q^T
    in natural order, the same ordering and fill as MMD inside SuperLU without MMD's work on every
    factorisation (a quarter of one of seed 9.1's, docs/performance.md, "CPU threads"); that
    factorisation's factors are discarded.  Where `banded` (not for the inertia of every
    factorisation: the band LU pivots by rows) and a band of A in the cheapest of reverse
    Cuthill-McKee order and the `candidates` of A's size (`_BandPlan.of`),
    P A P^T with lower and upper bandwidths kl, ku, costs 2 n kl (kl + ku) operations at most
    BAND_ADVANTAGE times SuperLU's (sum over the pivots of 2 |L column| |U row|) and takes at
    most BAND_STORAGE times SuperLU's factor entries of memory, the plan is LAPACK's dgbtrf/dgbtrs
    (partial pivoting) instead."""
    At = sp.csc_matrix((A.data, A.indices, A.indptr), shape=A.shape[::-1])
    try:
        lu = spla.splu(At, permc_spec="MMD_AT_PLUS_A", **_superlu_options(pivot_threshold))
    except RuntimeError as exc:
        raise _superlu_error(where, exc) from exc
    if banded and A.shape[0] > 1:
        band = _BandPlan.of(A, candidates)
        if (band.operations <= BAND_ADVANTAGE * _superlu_operations(lu)
                and band.storage <= BAND_STORAGE * (lu.L.nnz + lu.U.nnz)):
            return band
    return _SuperLUPlan(A, At, lu.perm_c, pivot_threshold)


def _superlu_operations(lu):
    """Floating-point operations of a SuperLU factorisation: over its pivots, 2 |L column| |U row|
    multiply-adds and |L column| divisions (the diagonal excluded)."""
    lc = np.diff(lu.L.tocsc().indptr) - 1.0
    ur = np.diff(lu.U.tocsr().indptr) - 1.0
    return float(np.sum(2.0 * lc * ur + lc))


class _SuperLUPlan:
    """SuperLU of Q A^T Q^T in natural order, Q from MMD (`_plan`); solves A x = rhs as
    (A^T)^T x = rhs (det and inertia of A^T, and of Q A^T Q^T, are those of A)."""

    def __init__(self, A, At, perm_c, pivot_threshold):
        self.indptr, self.indices = A.indptr.copy(), A.indices.copy()
        self.q, self.data_map, self.p_indices, self.p_indptr = _symmetric_permutation(At, perm_c)
        self.options = _superlu_options(pivot_threshold)

    def factor_solve(self, A, rhs, where):
        q = self.q
        try:
            lu = spla.splu(sp.csc_matrix((A.data[self.data_map], self.p_indices, self.p_indptr), shape=A.shape),
                           permc_spec="NATURAL", **self.options)
        except RuntimeError as exc:
            raise _superlu_error(where, exc) from exc
        solve = partial(_superlu_solve, lu, q)
        return solve(rhs), partial(_pivots, lu), solve


class _BandPlan:
    """LAPACK's banded LU with partial pivoting (dgbtrf, dgbtrs through scipy.linalg.lapack) of
    P A P^T, P a reverse Cuthill-McKee order of A + A^T's graph, on one BLAS thread (threadpoolctl:
    the band is narrow, and more threads were slower, docs/performance.md, "Banded LU").  The
    band storage (2 kl + ku + 1 rows, n columns, Fortran order) is made at the first
    factorisation (a plan whose cost `_plan` rejects never allocates it), kept with the plan and
    overwritten by every factorisation; `flat` places A's entries in it."""

    def __init__(self, A, p, kl, ku, flat):
        self.indptr, self.indices = A.indptr.copy(), A.indices.copy()
        self.p, self.kl, self.ku, self.flat = p, kl, ku, flat
        self.ab = None
        self.storage = (2 * kl + ku + 1) * A.shape[0]
        self.operations = 2.0 * A.shape[0] * kl * (kl + ku)

    @classmethod
    def of(cls, A, candidates=()):
        """The plan of A in the order of fewest operations among reverse Cuthill-McKee's and the
        `candidates` (permutations of A's unknowns; others are ignored), the first on ties."""
        n = A.shape[0]
        G = sp.csr_matrix((np.ones(A.nnz), A.indices, A.indptr), shape=A.shape)
        rcm = csgraph.reverse_cuthill_mckee((G + G.T).tocsr(), symmetric_mode=True).astype(np.int64)
        best, entry_rows = None, np.repeat(np.arange(n), np.diff(A.indptr))
        for p in (rcm,) + tuple(c for c in candidates if c.shape == (n,)):
            pinv = np.empty(n, dtype=np.int64)
            pinv[p] = np.arange(n)
            rows, cols = pinv[entry_rows], pinv[A.indices]
            kl, ku = int(max(0, np.max(rows - cols))), int(max(0, np.max(cols - rows)))
            if best is None or kl * (kl + ku) < best[1] * (best[1] + best[2]):
                best = (p, kl, ku, rows, cols)
        p, kl, ku, rows, cols = best
        return cls(A, p, kl, ku, (kl + ku + rows - cols) + cols * (2 * kl + ku + 1))

    def factor_solve(self, A, rhs, where):
        global _BLAS
        if _BLAS is None:
            from threadpoolctl import ThreadpoolController
            _BLAS = ThreadpoolController()
        if self.ab is None:
            self.ab = np.zeros((2 * self.kl + self.ku + 1, A.shape[0]), order="F")
        ab, p = self.ab, self.p
        ab.fill(0.0)
        ab.reshape(-1, order="F")[self.flat] = A.data
        with _BLAS.limit(limits=1, user_api="blas"):
            lub, piv, info = lapack.dgbtrf(ab, self.kl, self.ku, overwrite_ab=1)
            if info > 0:
                raise LinearSolverError(f"direct solver: the tangent{where} is singular (banded LU: "
                                        f"zero pivot {info} of {A.shape[0]})")
        solve = partial(_band_solve, lub, self.kl, self.ku, piv, p)
        return solve(rhs), partial(_band_pivots, lub[self.kl + self.ku].copy(), piv.copy()), solve


def _superlu_solve(lu, q, rhs):
    """A x = rhs from SuperLU's factors of Q A^T Q^T (`_SuperLUPlan`)."""
    x = np.empty_like(rhs)
    x[q] = lu.solve(rhs[q], trans="T")
    return x


def _band_solve(lub, kl, ku, piv, p, rhs):
    """A x = rhs from LAPACK's banded LU of P A P^T (`_BandPlan`), on one BLAS thread; the
    factors are the plan's band storage, valid until its next factorisation."""
    with _BLAS.limit(limits=1, user_api="blas"):
        y, _ = lapack.dgbtrs(lub, kl, ku, rhs[p], piv)
    x = np.empty_like(rhs)
    x[p] = y
    return x


def _symmetric_permutation(At, perm_c):
    """(q, data map, indices, indptr) of Q At Q^T for SuperLU's column order perm_c (column j of
    At goes to perm_c[j]): q = perm_c^-1, so that (Q At Q^T)[i, j] = At[q[i], q[j]], and its CSC
    arrays as a gather of At's data (sorted indices)."""
    q = np.empty_like(perm_c)
    q[perm_c] = np.arange(perm_c.size)
    tag = sp.csc_matrix((np.arange(1, At.nnz + 1, dtype=np.float64), At.indices, At.indptr), shape=At.shape)
    P = sp.csc_matrix(tag[q][:, q])
    P.sort_indices()
    return q, P.data.astype(np.int64) - 1, P.indices.copy(), P.indptr.copy()


class AMGKrylovSolver:
    """Krylov method preconditioned by pyamg smoothed aggregation.

    The system is first scaled symmetrically by its diagonal (D^-1/2 K D^-1/2: the parametric
    metric makes raw KL-shell rows differ by many orders of magnitude), the rigid-body modes
    are the near-nullspace (scaled alike), and the preconditioner is a W-cycle.  CG runs
    when K is symmetric (conservative loads), GMRES otherwise (follower pressure)."""

    name = "amg"
    needs_near_nullspace = True       # the model's near_nullspace(x) seeds the aggregation
    supports_multiple_rhs = False
    accepts_full_data = False
    reuses_factorisation = False      # no factors to reuse: Newton takes no chord steps
    last_pivots = None                # no factorisation: no determinant or inertia

    def resolve(self, b):
        """There are no factors to reuse (reuses_factorisation is False)."""
        raise LinearSolverError("amg: an iterative solver keeps no factorisation to reuse")

    def set_orderings(self, orders):
        """Orders do not matter to AMG's aggregation: ignored."""

    def matrix(self, reduced, full_data):
        """The reduced tangent on the host (the FreeDofMap's scatter)."""
        return reduced.matrix(full_data)

    def __init__(self, rtol=1e-12, maxiter=5000, restart=200, cycle="W", saddle_gamma=1.0):
        self.rtol, self.maxiter, self.restart, self.cycle = rtol, maxiter, restart, cycle
        if not (np.isfinite(saddle_gamma) and saddle_gamma > 0):
            raise ValueError(f"saddle_gamma must be a finite number > 0, got {saddle_gamma!r}")
        self.saddle_gamma = float(saddle_gamma)
        self.stats = {"solves": 0, "krylov_iterations": []}

    def solve(self, K, b, near_nullspace=None):
        import pyamg

        K = sp.csr_matrix(K)
        diag = np.abs(K.diagonal())
        if np.any(diag == 0):
            return self._saddle(K, b, diag == 0, near_nullspace)
        d = 1.0 / np.sqrt(diag)
        D = sp.diags(d)
        A = (D @ K @ D).tocsr()
        B = near_nullspace / d[:, None] if near_nullspace is not None else np.ones((K.shape[0], 1))
        ml = pyamg.smoothed_aggregation_solver(A, B=B, strength=("symmetric", {"theta": 0.0}),
                                               smooth="energy", max_coarse=300)
        M = ml.aspreconditioner(cycle=self.cycle)
        count = [0]

        def cb(_):
            count[0] += 1

        symmetric = abs(A - A.T).max() <= 1e-12 * abs(A).max()
        if symmetric:
            y, info = spla.cg(A, d * b, M=M, rtol=self.rtol, atol=0.0, maxiter=self.maxiter, callback=cb)
        else:
            y, info = spla.gmres(A, d * b, M=M, rtol=self.rtol, atol=0.0, restart=self.restart,
                                 maxiter=max(1, self.maxiter // self.restart), callback=cb,
                                 callback_type="pr_norm")
        x = d * y
        self.stats["solves"] += 1
        self.stats["krylov_iterations"].append(count[0])
        if info != 0 or not np.all(np.isfinite(x)):
            res = np.linalg.norm(K @ x - b) / max(np.linalg.norm(b), 1e-300)
            raise LinearSolverError(f"amg: {'CG' if symmetric else 'GMRES'} did not reach "
                                    f"rtol={self.rtol:g} in {count[0]} iterations "
                                    f"(relative residual {res:.2e})")
        return x


    def _saddle(self, K, b, is_mult, near_nullspace):
        """Saddle point [[K, B^T], [B, 0]]: GMRES with the augmented-Lagrangian preconditioner
        of the module docstring (rows with zero diagonal are the multiplier rows)."""
        import pyamg

        u, m = np.nonzero(~is_mult)[0], np.nonzero(is_mult)[0]
        Kuu = K[u][:, u]
        Bm = K[m][:, u]
        if abs(Bm - K[u][:, m].T).max() > 1e-12 * max(abs(Bm).max(), 1e-300):
            raise LinearSolverError("amg: zero-diagonal rows are not a symmetric constraint block")
        d = 1.0 / np.sqrt(np.abs(Kuu.diagonal()))
        if not np.all(np.isfinite(d)):
            raise LinearSolverError("amg: zero on the displacement diagonal (an unconstrained dof?)")
        rn = np.sqrt(np.asarray(Bm.multiply(Bm).sum(axis=1)).ravel() * 1.0)
        Bs = sp.diags(1.0 / (rn * 1.0)) @ Bm @ sp.diags(d)      # unit rows on the scaled dofs
        rn_scaled = np.sqrt(np.asarray(Bs.multiply(Bs).sum(axis=1)).ravel())
        if np.any(rn_scaled == 0):
            raise LinearSolverError("amg: an empty constraint row")
        Bs = sp.diags(1.0 / rn_scaled) @ Bs
        e = rn * rn_scaled                                         # B = diag(e) Bs D^-1
        A = (sp.diags(d) @ Kuu @ sp.diags(d)).tocsr()
        gam = self.saddle_gamma
        Ag = (A + gam * (Bs.T @ Bs)).tocsr()
        B = near_nullspace[u] / d[:, None] if near_nullspace is not None else np.ones((len(u), 1))
        ml = pyamg.smoothed_aggregation_solver(Ag, B=B, strength=("symmetric", {"theta": 0.0}),
                                               smooth="energy", max_coarse=300)
        Mg = ml.aspreconditioner(cycle=self.cycle)
        nu, nm = len(u), len(m)
        S = sp.bmat([[A, Bs.T], [Bs, None]]).tocsr()

        def prec(v):
            y2 = -gam * v[nu:]
            y1 = Mg @ (v[:nu] - Bs.T @ y2)
            return np.concatenate([y1, y2])

        M = spla.LinearOperator((nu + nm, nu + nm), matvec=prec)
        rhs = np.concatenate([d * b[u], b[m] / e])
        count = [0]

        def cb(_):
            count[0] += 1

        y, info = spla.gmres(S, rhs, M=M, rtol=self.rtol, atol=0.0, restart=self.restart,
                             maxiter=max(1, self.maxiter // self.restart), callback=cb,
                             callback_type="pr_norm")
        x = np.empty_like(b, dtype=float)
        x[u] = d * y[:nu]
        x[m] = y[nu:] / e
        self.stats["solves"] += 1
        self.stats["krylov_iterations"].append(count[0])
        if info != 0 or not np.all(np.isfinite(x)):
            res = np.linalg.norm(K @ x - b) / max(np.linalg.norm(b), 1e-300)
            raise LinearSolverError(f"amg: saddle-point GMRES did not reach rtol={self.rtol:g} in "
                                    f"{count[0]} iterations (relative residual {res:.2e})")
        return x


def _cudss(**kw):
    from .cudss import CuDSSSolver

    return CuDSSSolver(**kw)


def _auto(**kw):
    from .cudss import make_cudss_or_direct

    return make_cudss_or_direct(**kw)


#: "cudss": cuDSS on the GPU (solvers/cudss.py; raises CuDSSUnavailable without a GPU, CuPy,
#: nvmath-python or cuDSS); "auto": cudss where it can run, else "direct" with a one-line notice
SOLVERS = {"direct": DirectSolver, "amg": AMGKrylovSolver, "cudss": _cudss, "auto": _auto}


def make_linear_solver(name="direct", **kw):
    """Linear solver by name: one of SOLVERS."""
    if name not in SOLVERS:
        raise ValueError(f"linear_solver must be one of {sorted(SOLVERS)}, got {name!r}")
    return SOLVERS[name](**kw)

