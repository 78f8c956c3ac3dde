"""Displacement constraints as a map from full to reduced dofs (FORMULATION F8).

Every full dof is free (its own reduced dof), fixed/prescribed (-1), or tied to a master
dof (same reduced dof: u_slave = u_master, used for zero-slope symmetry rows).  The
reduced tangent is K_red = T^T K T for the 0/1 matrix T; on the fixed pattern this is a
precomputed scatter of the full CSR data (np.bincount), not a sparse product.
"""
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp


@dataclass
class Constraints:
    """Fixed dofs (with prescribed values relative to the initial position) and ties."""

    ndof: int
    fixed: dict = field(default_factory=dict)   # dof -> prescribed displacement (scale at load factor 1)
    ties: dict = field(default_factory=dict)    # slave dof -> master dof

    def fix(self, dofs, value=0.0):
        """Fix dofs to a prescribed displacement `value` (scalar or per dof)."""
        dofs = np.atleast_1d(np.asarray(dofs, dtype=np.int64))
        vals = np.broadcast_to(np.asarray(value, dtype=float), dofs.shape)
        for d, v in zip(dofs.tolist(), vals.tolist()):
            if not 0 <= d < self.ndof:
                raise ValueError(f"constraint dof {d} outside 0..{self.ndof - 1}")
            self.fixed[d] = v
            self.ties.pop(d, None)

    def tie(self, slaves, masters):
        """Tie u[slave] = u[master] for each pair."""
        for s, m in zip(np.atleast_1d(slaves).tolist(), np.atleast_1d(masters).tolist()):
            if s == m:
                continue
            if s in self.fixed:
                continue
            self.ties[int(s)] = int(m)

    def _masters(self):
        """(the master of every dof after following chains of ties, itself when untied;
        the mask of the dofs that are fixed directly or through their master)."""
        master = np.arange(self.ndof)
        for s, m in self.ties.items():
            master[s] = m
        for _ in range(8):
            nxt = master[master]
            if np.array_equal(nxt, master):
                break
            master = nxt
        fixed = np.zeros(self.ndof, dtype=bool)
        if self.fixed:
            fixed[np.fromiter(self.fixed.keys(), dtype=np.int64)] = True
        return master, fixed | fixed[master]

    def reduction(self):
        """Full-to-reduced dof map (int64, -1 for fixed dofs)."""
        master, fixed = self._masters()
        independent = (master == np.arange(self.ndof)) & ~fixed
        red_of_master = -np.ones(self.ndof, dtype=np.int64)
        red_of_master[independent] = np.arange(independent.sum())
        red = red_of_master[master]
        red[fixed] = -1
        return red

    def reaction_targets(self):
        """(dofs, targets): every constrained dof, fixed directly or tied to a fixed master
        (possibly through a chain of ties), and the dof its reaction is reported at: itself,
        or the fixed master of its tie (F8; docs/architecture.md, "Constraints")."""
        master, fixed = self._masters()
        dofs = np.nonzero(fixed)[0]
        return dofs, master[dofs]

    def prescribed(self):
        """(dofs, values) of the fixed dofs."""
        d = np.fromiter(self.fixed.keys(), dtype=np.int64, count=len(self.fixed))
        v = np.fromiter(self.fixed.values(), dtype=float, count=len(self.fixed))
        return d, v


def host_values(a):
    """A numpy array of values that may live on the device (a CuPy array of a CUDA assembly
    handed over for solvers/cudss.py: its host copy); None stays None."""
    if a is None or isinstance(a, np.ndarray):
        return a
    get = getattr(a, "get", None)
    return get() if callable(get) else np.asarray(a)


class ReducedSystem:
    """Scatter maps from the full pattern to the reduced (free) system, built once."""

    def __init__(self, pattern, red):
        self.red = red
        self.n = int(red.max()) + 1 if red.size and red.max() >= 0 else 0
        rows = np.repeat(np.arange(pattern.ndof), np.diff(pattern.rowptr))
        cols = pattern.indices.astype(np.int64)
        rr, rc = red[rows], red[cols]
        keep = (rr >= 0) & (rc >= 0)
        self.src = np.nonzero(keep)[0]
        keys = rr[keep] * self.n + rc[keep]
        ukeys, self.target = np.unique(keys, return_inverse=True)
        self.nnz = len(ukeys)
        r = ukeys // self.n
        self.indices = (ukeys % self.n).astype(np.int32)
        self.indptr = np.zeros(self.n + 1, dtype=np.int64)
        np.add.at(self.indptr, r + 1, 1)
        self.indptr = np.cumsum(self.indptr).astype(np.int32)
        self.one_to_one = len(self.src) == self.nnz
        if self.one_to_one:
            order = np.empty(self.nnz, dtype=np.int64)
            order[self.target] = self.src
            self.gather = order
        self.free_full = np.nonzero(red >= 0)[0]
        self.free_red = red[self.free_full]
        self._rows, self._cols = rows, cols

    def matrix(self, full_data):
        """Reduced CSR tangent from the full CSR data (on the host: device values, a CuPy array
        of a CUDA assembly handed over for solvers/cudss.py, are copied to the host first)."""
        full_data = host_values(full_data)
        if self.one_to_one:
            data = full_data[self.gather]
        else:
            data = np.bincount(self.target, weights=full_data[self.src], minlength=self.nnz)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def full_product(self, full_data, v):
        """K v over the full (unconstrained) pattern, for the full CSR data of K and a full
        vector v (the linearised residual of solvers.static.solve_linear)."""
        return np.bincount(self._rows, weights=host_values(full_data) * v[self._cols], minlength=self.red.shape[0])

    def sweep_order(self, X, block):
        """The reduced unknowns sorted by their node's reference position along the axis of the
        largest extent of X (n_nodes, 3), then along the next axes, then by node and component: a
        sweep across the mesh whose band is the mesh's short side (seed 9.1's sheet: 107
        against reverse Cuthill-McKee's 170; the direct solver weighs it, solvers/linear.py
        _plan).  Positions are compared to 1e-9 of the extent, so that a row of control points
        stays together; an unknown stands for the lowest full dof tied to it.  None when the
        unknowns are not dofs of the nodes of X (a stacked batch)."""
        if self.n == 0:
            return None
        rep = np.full(self.n, np.iinfo(np.int64).max)
        np.minimum.at(rep, self.free_red, self.free_full)
        node, comp = rep // block, rep % block
        if node.max() >= X.shape[0]:
            return None
        extent = np.ptp(X, axis=0)
        scale = max(float(extent.max()), np.finfo(float).tiny)
        axes = np.argsort(-extent, kind="stable")
        keys = [np.round(X[node, a] / scale, 9) for a in axes]
        return np.lexsort((comp, node, keys[2], keys[1], keys[0]))

    def vector(self, full):
        """Reduced residual: sum of the full entries onto their reduced dof."""
        return np.bincount(self.free_red, weights=full[self.free_full], minlength=self.n)

    def expand(self, du_red):
        """Full increment from a reduced one (fixed dofs get 0)."""
        out = np.zeros(self.red.shape[0])
        out[self.free_full] = du_red[self.free_red]
        return out
