"""The Newton system K du = -r on the GPU: NVIDIA cuDSS through nvmath-python's sparse direct
solver (nvmath.sparse.advanced.DirectSolver), the reduced tangent held in device memory
(docs/gpu.md, "The cudss linear solver"; issue 17 item 1).

K is the reduced (free-dof) tangent of the monolithic Newton iteration on (x, mu) of one
backward-Euler step (docs/FORMULATION.md F8: "monolithic Newton on (x, mu) each step"; its
rows: the mechanical balance F6 and the time-integrated solvent balance F7, F5's condensation
in the coupling blocks, so K is not symmetric in general and is factorised as a general matrix
with pivoting).  What happens per Newton iteration:

1. The full CSR values of the fixed pattern (gelkernels/model/sparsity.py) arrive as a host
   array (the default assembly), a CuPy array, or any device array that CuPy can view through
   DLPack or __cuda_array_interface__ (a Warp array; a Taichi ndarray through
   gelkernels.backends' device_view): `device_values`.
2. `ReductionMap` takes them to the reduced CSR values on the device: the free-dof map of the
   constraints (gelkernels/model/constraints.py ReducedSystem: fixed dofs dropped, the entries
   of tied dofs summed onto their master) as a precomputed gather, the summed entries grouped
   by their number of contributions, so every reduced entry is the sum of its full entries in
   one fixed order (no atomics: bitwise reproducible).  The same code runs on numpy.
3. The reduced system is scaled symmetrically by its diagonal, D^-1/2 K D^-1/2, as DirectSolver
   does (solvers/linear.py: the force and solvent rows differ by many orders).
4. The first matrix of a pattern is analysed once (cuDSS reordering and symbolic
   factorisation: DirectSolver.plan); every later matrix of that pattern is written into the
   same device buffer in place and only refactorised numerically (factorize), then solved
   (solve) on the device.  Only the right-hand side (n values) goes up and the solution (n
   values) comes back.

A stacked batch (gelkernels/model/stacked.py) arrives as one block-diagonal system and is
factorised as one: cuDSS's reordering keeps the independent blocks apart, and one
factorisation and one solve serve all members (`block_diagonal` builds that layout from member
matrices, for tests and benchmarks).

Where no GPU, CuPy, nvmath-python or the cuDSS library is present, CuDSSSolver() raises
CuDSSUnavailable naming what is missing (one line); make_linear_solver("auto") then falls back
to DirectSolver with a one-line notice.  `factoriser="scipy"` runs every step above on the
host with numpy and SuperLU in place of cuDSS: the CPU tests check the reduction, the scaling
and the block-diagonal layout through it.
"""
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from gelkernels.model.constraints import host_values

from .linear import LinearSolverError, pattern_rows_diagonal


class CuDSSUnavailable(RuntimeError):
    """The cudss solver cannot run here (no GPU, CuPy, nvmath-python or cuDSS library)."""


def _first_line(exc):
    text = str(exc).strip().splitlines()
    return (text[0] if text else type(exc).__name__)[:200]


def missing():
    """What the cudss solver lacks on this machine (one line), or None when it can run: CuPy, a
    CUDA device, nvmath-python, and the cuDSS library (libcudss.so.0 of nvidia-cudss-cu13 0.8,
    the version nvmath-python 1.0 requires).  GELKERNELS_CUDSS_LIB, when set, names the library
    file to load first (docs/gpu.md: the wheel unpacked outside site-packages)."""
    try:
        import cupy
    except Exception as exc:        # ImportError, or a CuPy that finds no CUDA runtime
        return f"CuPy is not importable ({_first_line(exc)})"
    try:
        n = cupy.cuda.runtime.getDeviceCount()
    except Exception as exc:
        return f"no CUDA device ({_first_line(exc)})"
    if n < 1:
        return "no CUDA device (CuPy sees none)"
    lib = os.environ.get("GELKERNELS_CUDSS_LIB")
    if lib:
        import ctypes

        try:                       # cuDSS links libcublas.so.13: load it the way nvmath would
            from cuda import pathfinder

            for dep in ("cublasLt", "cublas"):
                pathfinder.load_nvidia_dynamic_lib(dep)
        except Exception:
            pass                   # then LD_LIBRARY_PATH must find it
        try:
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
        except OSError as exc:
            return f"the cuDSS library GELKERNELS_CUDSS_LIB={lib} does not load ({_first_line(exc)})"
    try:
        import nvmath.sparse.advanced  # noqa: F401
        from nvmath.bindings import cudss
    except Exception as exc:
        return f"nvmath-python is not importable ({_first_line(exc)})"
    try:
        version = (cudss.get_property(0), cudss.get_property(1))
    except Exception as exc:
        return f"the cuDSS library does not load (nvidia-cudss-cu13 0.8; {_first_line(exc)})"
    if version != (0, 8):
        # nvmath-python 1.0 checks this itself; say it before a solve is attempted
        return f"cuDSS {version[0]}.{version[1]} found, nvmath-python 1.0 needs 0.8"
    return None


def available():
    """True when CuDSSSolver() can be built here."""
    return missing() is None


def device_values(a):
    """A device (CuPy) array viewing the values `a` without a copy where `a` is already on the
    GPU: a CuPy array, an object with __cuda_array_interface__ (Warp, PyTorch, Numba) or
    __dlpack__ on a CUDA device; a host array is uploaded (one copy)."""
    import cupy

    if isinstance(a, cupy.ndarray):
        return a
    if hasattr(a, "__cuda_array_interface__"):
        return cupy.asarray(a)
    dev = getattr(a, "__dlpack_device__", None)
    if dev is not None and dev()[0] != 1:         # kDLCPU = 1: anything else is a device
        return cupy.from_dlpack(a)
    return cupy.asarray(np.asarray(a))


def _is_device(a):
    return type(a).__module__.split(".")[0] in ("cupy", "cupyx")


class ReductionMap:
    """The free-dof map of ReducedSystem (constraints.py) as gathers on `xp` (numpy or cupy):
    reduced value t = sum over its full entries s of full[s], the contributions of each reduced
    entry in the order of the full pattern (as ReducedSystem.matrix's bincount takes them).

    Reduced entries are grouped by their number of contributions c: group c is an index
    array (m_c, c) into the full values, summed along its rows; a map without ties is one
    group, c = 1, a plain gather.  The reduced pattern (indptr, indices) is ReducedSystem's."""

    def __init__(self, red, xp=np):
        self.xp, self.n, self.nnz = xp, int(red.n), int(red.nnz)
        src = np.asarray(red.src, dtype=np.int64)
        target = np.asarray(red.target, dtype=np.int64)
        order = np.argsort(target, kind="stable")          # stable: the full pattern's order
        src, target = src[order], target[order]
        counts = np.bincount(target, minlength=self.nnz)
        if np.any(counts == 0):
            raise ValueError("reduction map: a reduced entry without a full entry")
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.groups = []
        for c in np.unique(counts):
            tgt = np.nonzero(counts == c)[0]
            idx = src[starts[tgt][:, None] + np.arange(c)[None, :]]
            self.groups.append((int(c), xp.asarray(tgt), xp.asarray(idx)))
        self.one_to_one = len(self.groups) == 1 and self.groups[0][0] == 1
        self._gather = xp.ascontiguousarray(self.groups[0][2][:, 0]) if self.one_to_one else None
        self.indptr = xp.asarray(np.asarray(red.indptr, dtype=np.int32))
        self.indices = xp.asarray(np.asarray(red.indices, dtype=np.int32))
        self.free_full = np.asarray(red.free_full)
        self.free_red = np.asarray(red.free_red)

    def values(self, full):
        """Reduced CSR values from the full CSR values (an `xp` array)."""
        xp = self.xp
        if self.one_to_one:
            return full[self._gather]
        out = xp.empty(self.nnz, dtype=full.dtype)
        for c, tgt, idx in self.groups:
            g = full[idx]
            acc = g[:, 0].copy()
            for j in range(1, c):              # left to right: one order on every device
                acc += g[:, j]
            out[tgt] = acc
        return out

    def matrix(self, full):
        """The reduced tangent as a CSR matrix of `xp` (scipy or cupyx)."""
        data = self.values(full)
        shape = (self.n, self.n)
        if self.xp is np:
            return sp.csr_matrix((data, self.indices, self.indptr), shape=shape)
        import cupyx.scipy.sparse as csp

        return csp.csr_matrix((data, self.indices, self.indptr), shape=shape)


def block_diagonal(mats, xp=np):
    """The block-diagonal CSR arrays (data, indices, indptr, n) of square CSR matrices `mats`
    (scipy or cupyx), in order: the layout of a stacked batch (gelkernels/model/stacked.py)."""
    data, indices, indptr, off, nnz = [], [], [xp.zeros(1, dtype=np.int32)], 0, 0
    for A in mats:
        data.append(xp.asarray(A.data))
        indices.append(xp.asarray(A.indices).astype(np.int32) + off)
        indptr.append(xp.asarray(A.indptr[1:]).astype(np.int32) + nnz)
        off += A.shape[0]
        nnz += int(A.indptr[-1])
    return xp.concatenate(data), xp.concatenate(indices), xp.concatenate(indptr), off


class _ScipyFactoriser:
    """SuperLU on the host in place of cuDSS (tests): analyse keeps nothing (SuperLU's API
    cannot reuse a symbolic factorisation), factor factorises the scaled CSR arrays as
    DirectSolver does (solvers/linear.py _factor_solve), solve solves one column."""

    name = "superlu (host, through the cudss code path)"

    def analyse(self, data, indices, indptr, n):
        self.analyses = getattr(self, "analyses", 0) + 1

    def factor(self, data, indices, indptr, n):
        At = sp.csc_matrix((data, indices, indptr), shape=(n, n))     # the CSR arrays of A = CSC of A^T
        try:
            self.lu = spla.splu(At, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1,
                                options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise LinearSolverError(f"cudss (scipy factoriser): the tangent is singular ({_first_line(exc)})") from exc

    def solve(self, rhs):
        return self.lu.solve(rhs, trans="T")

    def free(self):
        self.lu = None


class _NvmathFactoriser:
    """cuDSS through nvmath.sparse.advanced.DirectSolver on CuPy operands: one solver object per
    sparsity pattern, planned (reordering + symbolic factorisation) once; a new matrix of the
    pattern is written into the solver's own value buffer in place and refactorised
    (nvmath's documented way to keep the plan: reset_operands(a=...) would discard it)."""

    name = "cudss"

    def __init__(self, device_id=0, reordering=None, hybrid_memory=False, refinement_steps=0):
        import cupy
        import cupyx.scipy.sparse as csp
        import nvmath.sparse.advanced as nva

        self.cupy, self.csp, self.nva = cupy, csp, nva
        self.device_id, self.reordering, self.hybrid = device_id, reordering, hybrid_memory
        self.refinement_steps = int(refinement_steps)
        self.solver = self.A = self.b = None
        self.analyses = 0

    def analyse(self, data, indices, indptr, n):
        self.free()
        cp, nva = self.cupy, self.nva
        self.A = self.csp.csr_matrix((data.copy(), indices, indptr), shape=(n, n))
        self.b = cp.zeros(n, dtype=cp.float64)
        options = nva.DirectSolverOptions(sparse_system_type=nva.DirectSolverMatrixType.GENERAL)
        execution = nva.ExecutionCUDA(device_id=self.device_id)
        if self.hybrid:
            execution = nva.ExecutionCUDA(device_id=self.device_id,
                                          hybrid_memory_mode_options=nva.HybridMemoryModeOptions(
                                              hybrid_memory_mode=True))
        self.solver = nva.DirectSolver(self.A, self.b, options=options, execution=execution)
        if self.reordering is not None:
            self.solver.plan_config.reordering_algorithm = getattr(nva.DirectSolverReorderingAlg,
                                                                   self.reordering)
        if self.refinement_steps:
            self.solver.solution_config.ir_num_steps = self.refinement_steps
        self.solver.plan()
        self.analyses += 1

    def factor(self, data, indices, indptr, n):
        self.A.data[...] = data                  # in place: the plan stays valid
        self.info = self.solver.factorize()

    def solve(self, rhs):
        self.b[...] = rhs                        # the RHS buffer in place, too
        return self.solver.solve()

    def free(self):
        if self.solver is not None:
            self.solver.free()
        self.solver = self.A = self.b = None


class CuDSSSolver:
    """Sparse LU of each Newton tangent on the GPU by cuDSS (module docstring): the pattern
    analysed once, numeric refactorisation per call, the solve on the device.

    solve(K, b) takes K as a scipy CSR matrix (uploaded), a cupyx CSR matrix (used in place), or
    the result of `matrix(red, full_values)`, which reduces device-resident full values on the
    device (newton_solve calls it when `accepts_full_data`); b on the host, one right-hand side
    or several as columns; returns x on the host (numpy), or on the device with
    `host_result=False`.  `factoriser`: "cudss" (default) or "scipy" (every step on the host with
    numpy and SuperLU: the CPU tests).  `reordering`: a DirectSolverReorderingAlg name (None:
    cuDSS's default); `hybrid_memory`: cuDSS's hybrid memory mode (factors in host memory, for
    systems whose factors exceed the card); `refinement_steps`: cuDSS's iterative refinement
    steps per solve (0: none, as SuperLU).  last_pivots is None: the general (LU) mode gives
    no inertia, so arc-length continuation's critical-point detection needs "direct"."""

    name = "cudss"
    needs_near_nullspace = False
    supports_multiple_rhs = True
    accepts_full_data = True          # newton_solve hands the full values to matrix()
    reuses_factorisation = True       # resolve(b): the factorisation on the device, solve phase only
    last_pivots = None

    def __init__(self, factoriser="cudss", device_id=0, reordering=None, hybrid_memory=False,
                 refinement_steps=0, host_result=True, timing=False):
        if factoriser == "cudss":
            why = missing()
            if why is not None:
                raise CuDSSUnavailable(f"linear solver 'cudss' is unavailable: {why}")
            import cupy

            self.xp = cupy
            self._factoriser = _NvmathFactoriser(device_id, reordering, hybrid_memory, refinement_steps)
        elif factoriser == "scipy":
            self.xp = np
            self._factoriser = _ScipyFactoriser()
        else:
            raise ValueError(f"factoriser must be 'cudss' or 'scipy', got {factoriser!r}")
        self.host_result = host_result
        # timing: wall seconds of each phase of the last solve in last_times (the device
        # synchronised after each phase: for benchmarks; off, the phases overlap as they may)
        self.timing, self.last_times = bool(timing), {}
        self.method = self._factoriser.name
        self.stats = {"solves": 0, "analyses": 0, "factorisations": 0}
        self._maps = {}           # id(ReducedSystem) -> (ReducedSystem, ReductionMap)
        self._pattern = None      # (indptr, indices) of the analysed pattern, on xp
        self._rows = self._diag = None
        self._scaling = None      # D^-1/2 of the factorisation in place (resolve), None without one

    # -- the reduced system on the device -------------------------------------------------
    def reduction_map(self, red):
        """The ReductionMap of a ReducedSystem on this solver's array module (built once per
        ReducedSystem object: a model builds a new one when its constraints change)."""
        hit = self._maps.get(id(red))
        if hit is None or hit[0] is not red:
            if len(self._maps) > 8:
                self._maps.clear()
            hit = self._maps[id(red)] = (red, ReductionMap(red, self.xp))
        return hit[1]

    def matrix(self, red, full):
        """The reduced tangent of the full CSR values `full` (host or device array) as a CSR
        matrix of this solver's array module, reduced where the values are."""
        xp = self.xp
        if not all(hasattr(red, a) for a in ("src", "target", "indptr", "indices", "nnz")):
            return red.matrix(host_values(full))       # a FreeDofMap other than ReducedSystem: on the host
        if xp is np:
            full = host_values(full)
        else:
            full = device_values(full)
        return self.reduction_map(red).matrix(full)

    # -- the solve ------------------------------------------------------------------------
    def _arrays(self, K):
        xp = self.xp
        if xp is np:
            if _is_device(K):
                K = K.get()
            K = sp.csr_matrix(K)
            return K.data.astype(float, copy=False), K.indices, K.indptr, K.shape[0]
        if _is_device(K):
            K = K.tocsr() if K.format != "csr" else K
            return K.data, K.indices, K.indptr, K.shape[0]
        K = sp.csr_matrix(K)
        return (xp.asarray(K.data, dtype=np.float64), xp.asarray(K.indices, dtype=np.int32),
                xp.asarray(K.indptr, dtype=np.int32), K.shape[0])

    def _same_pattern(self, indices, indptr):
        p = self._pattern
        if p is None:
            return False
        if p[0] is indptr and p[1] is indices:
            return True
        xp = self.xp
        return (p[0].shape == indptr.shape and p[1].shape == indices.shape
                and bool(xp.array_equal(p[0], indptr)) and bool(xp.array_equal(p[1], indices)))

    def _mark(self, name, t0):
        """With timing: synchronise the device, add the phase's wall time; the new start."""
        if not self.timing:
            return t0
        if self.xp is not np:
            self.xp.cuda.Device().synchronize()
        t1 = time.perf_counter()
        self.last_times[name] = self.last_times.get(name, 0.0) + t1 - t0
        return t1

    def _begin(self):
        """Start a solve's phase timing (earlier device work first, with timing); its start."""
        self._mark("pending", time.perf_counter())
        self.last_times = {}
        return time.perf_counter()

    def solve(self, K, b, near_nullspace=None):
        xp = self.xp
        t0 = self._begin()
        data, indices, indptr, n = self._arrays(K)
        t0 = self._mark("upload", t0)
        if K.shape[0] != K.shape[1]:
            raise ValueError(f"cudss: the tangent is not square ({K.shape})")
        new = not self._same_pattern(indices, indptr)
        if new:
            rows, diag, has_diag = pattern_rows_diagonal(host_values(indptr), host_values(indices), n)
            self._rows, self._diag, self._has_diag = xp.asarray(rows), xp.asarray(diag), xp.asarray(has_diag)
        dd = xp.abs(xp.where(self._has_diag, data[self._diag], 0.0))
        if not bool(xp.all(xp.isfinite(dd))):
            raise LinearSolverError("cudss: non-finite entries on the tangent's diagonal")
        d = 1.0 / xp.sqrt(xp.where(dd > 0, dd, 1.0))        # zero rows (multipliers) unscaled
        scaled = data * d[self._rows] * d[indices]
        t0 = self._mark("scale", t0)
        f = self._factoriser
        if new:
            f.analyse(scaled, indices, indptr, n)
            self._pattern = (indptr, indices)
            self.stats["analyses"] += 1
            t0 = self._mark("analyse", t0)
        self._scaling = None
        f.factor(scaled, indices, indptr, n)
        self._scaling = d
        self.stats["factorisations"] += 1
        self.stats["solves"] += 1
        t0 = self._mark("factor", t0)
        x = self._solve_factored(b)
        self._mark("solve", t0)
        return x

    def set_orderings(self, orders):
        """cuDSS reorders the pattern itself (its analysis): the orders are ignored."""

    def resolve(self, b):
        """Solve with the last factorisation for a new right-hand side b (Newton's chord step,
        solvers/newton.py): the solve phase only.  LinearSolverError when there is none."""
        if self._scaling is None:
            raise LinearSolverError("cudss: no factorisation to reuse")
        t0 = self._begin()
        self.stats["solves"] += 1
        x = self._solve_factored(b)
        self._mark("solve", t0)
        return x

    def _solve_factored(self, b):
        """x from the factorisation in place (D^1/2 scaled), b on the host or the device."""
        xp, f, d = self.xp, self._factoriser, self._scaling
        bd = xp.asarray(b, dtype=np.float64)
        if bd.ndim == 1:
            x = d * xp.asarray(f.solve(d * bd))
        else:
            x = xp.empty_like(bd)
            for j in range(bd.shape[1]):           # one factorisation, one solve per column
                x[:, j] = d * xp.asarray(f.solve(d * bd[:, j]))
        if not bool(xp.all(xp.isfinite(x))):
            raise LinearSolverError("cudss: the tangent is singular (non-finite solution)")
        if xp is not np and self.host_result:
            x = xp.asnumpy(x)
        return x

    def free(self):
        """Release the device factorisation (also done when the solver is collected)."""
        self._factoriser.free()
        self._pattern = self._scaling = None

    def __del__(self):
        try:
            self._factoriser.free()
        except Exception:
            pass


def make_cudss_or_direct(notice=None, **kw):
    """CuDSSSolver(**kw) where it can run, else solvers.linear.DirectSolver() with a one-line
    notice (printed to stderr, or passed to `notice`): linear_solver="auto"."""
    from .linear import DirectSolver

    try:
        return CuDSSSolver(**kw)
    except CuDSSUnavailable as exc:
        msg = f"{exc}; using 'direct' (SuperLU on the host)"
        if notice is None:
            print(msg, file=sys.stderr)
        else:
            notice(msg)
        return DirectSolver()
