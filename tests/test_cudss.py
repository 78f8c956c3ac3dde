"""The cudss linear solver's host-side logic (solvers/cudss.py) without a GPU: the one-line
error where a dependency is missing and the "auto" fallback, the device reduction map on
numpy against ReducedSystem, and the block-diagonal (stacked batch) layout and the Newton
path through the same code with SuperLU as the factoriser.  The solves on the card are in
tests/test_gpu.py (marker gpu)."""
import sys
import types

import numpy as np
import pytest
import scipy.sparse as sp

from gelkernels.model.constraints import Constraints, ReducedSystem
from gelkernels.model.sparsity import build_block_pattern
from solvers import cudss
from solvers.cudss import CuDSSSolver, CuDSSUnavailable, ReductionMap, block_diagonal
from solvers.linear import DirectSolver, make_linear_solver


def _fake_cupy(devices):
    runtime = types.SimpleNamespace(getDeviceCount=lambda: devices)
    return types.SimpleNamespace(cuda=types.SimpleNamespace(runtime=runtime))


def test_missing_dependencies_raise_one_line_naming_them(monkeypatch):
    monkeypatch.setitem(sys.modules, "cupy", None)           # import cupy -> ImportError
    with pytest.raises(CuDSSUnavailable) as exc:
        CuDSSSolver()
    msg = str(exc.value)
    assert "\n" not in msg and "CuPy is not importable" in msg and msg.startswith("linear solver 'cudss'")
    monkeypatch.setitem(sys.modules, "cupy", _fake_cupy(0))
    assert cudss.missing() == "no CUDA device (CuPy sees none)"
    monkeypatch.setitem(sys.modules, "cupy", _fake_cupy(1))
    monkeypatch.setitem(sys.modules, "nvmath", None)
    monkeypatch.setitem(sys.modules, "nvmath.sparse", None)
    monkeypatch.setitem(sys.modules, "nvmath.sparse.advanced", None)
    assert cudss.missing().startswith("nvmath-python is not importable")
    with pytest.raises(CuDSSUnavailable, match="nvmath-python"):
        make_linear_solver("cudss")


def test_auto_falls_back_to_direct_with_a_one_line_notice(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "cupy", None)
    lin = make_linear_solver("auto")
    assert isinstance(lin, DirectSolver)
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "'cudss' is unavailable" in err and "using 'direct'" in err
    notes = []
    assert isinstance(cudss.make_cudss_or_direct(notice=notes.append), DirectSolver) and len(notes) == 1


def _reduced(ties=True, seed=0):
    """A ReducedSystem of a 4-dof-per-node pattern on a 5 x 4 grid of bilinear elements, with
    fixed dofs and (optionally) tie groups, some of them chained onto a fixed master."""
    nx, ny = 6, 5
    nodes = np.arange(nx * ny).reshape(ny, nx)
    conn = np.array([[nodes[j, i], nodes[j, i + 1], nodes[j + 1, i], nodes[j + 1, i + 1]]
                     for j in range(ny - 1) for i in range(nx - 1)])
    pattern = build_block_pattern(conn, nx * ny, block=4)
    c = Constraints(pattern.ndof)
    c.fix(4 * nodes[:, 0] + 0)                      # x fixed on one edge
    c.fix(4 * nodes[:, 0] + 3, 0.5)                 # mu prescribed there
    if ties:
        c.tie(4 * nodes[:, 1] + 2, 4 * nodes[:, 2] + 2)        # z of column 1 = column 2
        c.tie(4 * nodes[1:, 3] + 1, 4 * nodes[0, 3] + 1)        # a group of 5 onto one master
        c.tie(4 * nodes[:, 4] + 0, 4 * nodes[:, 0] + 0)        # tied onto fixed dofs
    return pattern, ReducedSystem(pattern, c.reduction())


@pytest.mark.parametrize("ties", [False, True])
def test_reduction_map_equals_reduced_system_bitwise(ties):
    pattern, red = _reduced(ties)
    rng = np.random.default_rng(1)
    full = rng.standard_normal(pattern.nnz) * 10.0 ** rng.uniform(-8, 8, pattern.nnz)
    ref = red.matrix(full)
    rmap = ReductionMap(red)
    assert rmap.one_to_one == (not ties) and (ties or len(rmap.groups) == 1)
    if ties:
        assert max(c for c, _, _ in rmap.groups) >= 3     # entries summed from several
    got = rmap.matrix(full)
    assert np.array_equal(got.indptr, ref.indptr) and np.array_equal(got.indices, ref.indices)
    assert np.array_equal(got.data, ref.data)          # the same additions in the same order
    # through the solver's entry point, also from values held as a foreign array type
    lin = CuDSSSolver(factoriser="scipy")
    assert np.array_equal(lin.matrix(red, full).data, ref.data)
    assert lin.reduction_map(red) is lin.reduction_map(red)


def _member(n, seed):
    """A nonsymmetric sparse matrix with rows of scales 1e-6 ... 1e6 (like the force and
    solvent rows of the gel tangent) and a well-conditioned scaled form."""
    rng = np.random.default_rng(seed)
    A = sp.random(n, n, density=4.0 / n, random_state=rng, format="csr")
    A = A + A.T * 0.5 + sp.diags(4.0 + rng.uniform(0, 1, n))
    s = 10.0 ** rng.uniform(-3, 3, n)
    return sp.csr_matrix(sp.diags(s) @ A @ sp.diags(s))


def test_block_diagonal_batch_equals_members_solved_one_by_one():
    members = [_member(n, k) for k, n in enumerate((40, 55, 40, 70))]
    data, indices, indptr, n = block_diagonal(members)
    K = sp.csr_matrix((data, indices, indptr), shape=(n, n))
    assert (K - sp.block_diag(members, format="csr")).count_nonzero() == 0
    rng = np.random.default_rng(7)
    b = rng.standard_normal(n)
    lin = CuDSSSolver(factoriser="scipy")
    x = lin.solve(K, b)
    off = 0
    for A in members:
        m = A.shape[0]
        one = CuDSSSolver(factoriser="scipy").solve(A, b[off:off + m])
        assert np.abs(x[off:off + m] - one).max() <= 1e-12 * np.abs(one).max()
        assert np.abs(one - DirectSolver(threads=1).solve(A, b[off:off + m])).max() <= 1e-12 * np.abs(one).max()
        off += m
    # a new matrix of the same pattern: analysed once, refactorised; several right-hand sides
    x2 = lin.solve(sp.csr_matrix((2.0 * data, indices, indptr), shape=(n, n)), np.stack([b, -b], axis=1))
    assert lin.stats == {"solves": 2, "analyses": 1, "factorisations": 2}
    assert np.abs(x2[:, 0] - 0.5 * x).max() <= 1e-12 * np.abs(x).max()
    assert np.array_equal(x2[:, 1], -x2[:, 0])
    # resolve (Newton's chord step): the last factorisation (of 2 K) for a new right-hand side
    c = rng.standard_normal(n)
    xr = lin.resolve(c)
    assert lin.stats == {"solves": 3, "analyses": 1, "factorisations": 2}
    ref = DirectSolver(threads=1).solve(sp.csr_matrix((2.0 * data, indices, indptr), shape=(n, n)), c)
    assert np.abs(xr - ref).max() <= 1e-12 * np.abs(ref).max()
    lin.free()
    with pytest.raises(cudss.LinearSolverError, match="no factorisation to reuse"):
        lin.resolve(c)


def test_newton_through_the_cudss_path_equals_direct(backend):
    """One backward-Euler step of a stacked batch of two gel sheets (the block-diagonal layout
    of gelkernels/model/stacked.py): Newton with the cudss code path (full values reduced by the
    ReductionMap, diagonal scaling; SuperLU in place of cuDSS) and with DirectSolver."""
    from gelkernels.model.gel import GelModel
    from gelkernels.model.materials import Gel
    from gelkernels.model.stacked import StackedGelModel
    from gelkernels.nurbs.geometry import rectangle
    from gelkernels.units import J_PER_MOL
    from solvers.newton import newton_solve

    def member(mu0, stretch):
        m = GelModel(rectangle(4.0, 2.0, nx=4, ny=2), Gel(0.1, 0.1, diffusivity=0.05), 0.5,
                     mu0=mu0 * J_PER_MOL, backend=backend)
        m.fix("u0", "xyz")
        m.fix("u1", "x", value=stretch)
        m.solvent_contact("u1")
        return m

    states = {}
    for name, lin in (("cudss", CuDSSSolver(factoriser="scipy")), ("direct", DirectSolver(threads=1))):
        stack = StackedGelModel([member(-200.0, 0.3), member(-400.0, -0.2)])
        z, phi = stack.initial_state()
        stack.begin_step(20.0, phi)
        z = stack.apply_prescribed(z.copy(), 20.0)
        z, log = newton_solve(stack, z, 20.0, lin)
        assert log.converged
        states[name] = (z, log)
    (zc, lc), (zd, ld) = states["cudss"], states["direct"]
    assert lc.iterations == ld.iterations
    for sl in (slice(0, 3), slice(3, 4)):
        scale = np.abs(zd[:, sl]).max()
        assert np.abs(zc[:, sl] - zd[:, sl]).max() <= 1e-10 * scale


@pytest.mark.parametrize("members", [1, 3])
def test_gpu_cases_of_cudss_pass_on_the_cpu_with_superlu(backend, members):
    """The GPU tests' cases and assertions (tests/test_gpu.py check_cudss_*, gpu_cases.cudss_*)
    run through on a CPU backend with SuperLU as the cudss path's factoriser: what the GPU run
    adds is cuDSS itself and the tangent on the card."""
    from . import gpu_cases
    from .test_gpu import check_cudss_newton, check_cudss_solve

    make = lambda: CuDSSSolver(factoriser="scipy")     # noqa: E731
    if members == 1:
        got = gpu_cases.cudss_solve(backend, make)
        assert not got["K_on_card0"]
        check_cudss_solve(got, backend)
    check_cudss_newton(gpu_cases.cudss_newton(backend, members, make), f"{backend} members {members}")
