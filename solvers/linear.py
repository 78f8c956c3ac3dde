"""Linear solvers for the Newton systems, selectable by name (DESIGN: linear solvers).

- "direct": scipy's sparse LU (SuperLU through scipy.sparse.linalg.splu) of the symmetrically
  diagonal-scaled system D^-1/2 K D^-1/2, MMD ordering on A^T + A, SuperLU's symmetric mode
  with a diagonal pivot threshold of 0.1.  The coupled gel tangent mixes force rows (~G T L)
  and time-integrated solvent rows (~dt M / Omega) whose scales differ by many orders; without
  the scaling, partial pivoting leaves the diagonal and the fill grows near to dense (a
  6888-unknown gel system: 2.9e7 factor entries and 19 s, against 3.3e6 and 0.45 s scaled).  Its API cannot reuse a symbolic factorisation across calls; scikit-umfpack (which
  could) does not build on this platform without SuiteSparse, so it is not offered.
- "amg": pyamg smoothed aggregation with the rigid-body near-nullspace (translations and
  rotations about the current control points) as the preconditioner of scipy CG (symmetric
  tangents) or GMRES (follower loads), on the diagonally scaled system.  A saddle-point
  system (Lagrange-multiplier rows: zero diagonal) is solved by GMRES on the whole system with
  an augmented-Lagrangian block-triangular preconditioner (docs/multipatch.md):
      P = [[K + g B^T B, B^T], [0, -I/g]],
  K, B the scaled displacement block and constraint rows, g = 1; (K + g B^T B)^-1 by one AMG
  cycle (it is SPD even where K alone is singular on the C0 space, e.g. interface hinges).
"""
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


class LinearSolverError(RuntimeError):
    """A linear solve failed (singular matrix, Krylov method did not converge)."""


class DirectSolver:
    """Sparse LU (SuperLU) of each Newton tangent, diagonally scaled, in symmetric mode."""

    name = "direct"
    method = "superlu"

    def __init__(self):
        self.stats = {"solves": 0}

    def solve(self, K, b, near_nullspace=None):
        diag = np.abs(K.diagonal())
        if not np.all(np.isfinite(diag)):
            raise LinearSolverError("direct solver: non-finite entries on the tangent's diagonal")
        d = 1.0 / np.sqrt(np.where(diag > 0, diag, 1.0))   # zero blocks (multipliers) unscaled
        S = sp.diags(d)
        self.stats["solves"] += 1
        try:
            lu = spla.splu(sp.csc_matrix(S @ K @ S), permc_spec="MMD_AT_PLUS_A",
                           diag_pivot_thresh=0.1, options={"SymmetricMode": True})
        except RuntimeError as exc:
            raise LinearSolverError(f"direct solver: {exc}") from exc
        dc = d if np.ndim(b) == 1 else d[:, None]     # one or several right-hand sides
        x = dc * lu.solve(dc * b)
        if not np.all(np.isfinite(x)):
            raise LinearSolverError("direct solver: the tangent is singular (non-finite solution)")
        return x


class AMGKrylovSolver:
    """Krylov method preconditioned by pyamg smoothed aggregation.

    The system is first scaled symmetrically by its diagonal (D^-1/2 K D^-1/2: the parametric
    metric makes raw KL-shell rows differ by many orders of magnitude), the rigid-body modes
    are the near-nullspace (scaled alike), and the preconditioner is a W-cycle.  CG runs
    when K is symmetric (conservative loads), GMRES otherwise (follower pressure)."""

    name = "amg"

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


SOLVERS = {"direct": DirectSolver, "amg": AMGKrylovSolver}


def make_linear_solver(name="direct", **kw):
    """Linear solver by name: one of SOLVERS."""
    if name not in SOLVERS:
        raise ValueError(f"linear_solver must be one of {sorted(SOLVERS)}, got {name!r}")
    return SOLVERS[name](**kw)


def rigid_body_modes(x, reduced):
    """Six rigid-body modes (3 translations, 3 rotations about the centroid) restricted to the
    free dofs of `reduced` (ties map onto their master)."""
    x = np.asarray(x).reshape(-1, 3)
    c = x - x.mean(axis=0)
    n = x.shape[0]
    B = np.zeros((3 * n, 6))
    for k in range(3):
        B[k::3, k] = 1.0
    e = np.eye(3)
    for k in range(3):
        B[:, 3 + k] = np.cross(e[k], c).ravel()
    Br = np.zeros((reduced.n, 6))
    Br[reduced.free_red] = B[reduced.free_full]
    return Br
