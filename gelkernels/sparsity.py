"""Fixed CSR sparsity pattern of a 3-dof-per-node system, built once (DESIGN: data path).

Row 3A+i of the pattern holds the columns 3B+j of every control point B that shares an
element with A, sorted.  Element kernels write the (a, b) node-pair block of element e
at data index rowptr[3 A + i] + 3 kpos[e, a, b] + j, so assembly needs no search and no
COO rebuild.
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass
class BlockPattern:
    """CSR pattern with node-block structure: rowptr/indices of the dof matrix, and kpos."""

    n_nodes: int
    rowptr: np.ndarray   # int32 (3 n_nodes + 1)
    indices: np.ndarray  # int32 (nnz)
    kpos: np.ndarray     # int32 (E, nen, nen): slot of B among A's neighbours
    keys: np.ndarray     # int64 sorted A * n_nodes + B of every coupled node pair
    nptr: np.ndarray     # int64 (n_nodes + 1): start of node A's pairs in `keys`

    def pair_slots(self, conn):
        """kpos-style neighbour slots for another connectivity (e.g. edge elements)."""
        conn = np.asarray(conn, dtype=np.int64)
        nen = conn.shape[1]
        A = np.repeat(conn, nen, axis=1).ravel()
        B = np.tile(conn, (1, nen)).ravel()
        return (np.searchsorted(self.keys, A * self.n_nodes + B) - self.nptr[A]).reshape(-1, nen, nen)

    def block_index(self, conn):
        """CSR data indices (Ee, nen, nen, 3, 3) of every node-pair block of `conn`."""
        conn = np.asarray(conn, dtype=np.int64)
        slots = self.pair_slots(conn)
        start = self.rowptr.astype(np.int64)[3 * conn[:, :, None] + np.arange(3)]  # (Ee, nen, 3)
        return (start[:, :, None, :, None] + 3 * slots[:, :, :, None, None]
                + np.arange(3)[None, None, None, None, :])

    @property
    def ndof(self):
        return 3 * self.n_nodes

    @property
    def nnz(self):
        return int(self.rowptr[-1])

    def matrix(self, data):
        """scipy CSR matrix on this pattern (shares `data`)."""
        return sp.csr_matrix((data, self.indices, self.rowptr), shape=(self.ndof, self.ndof))


def build_block_pattern(conn, n_nodes, extra_pairs=None):
    """Pattern of the node graph given by element connectivity `conn` (E, nen).

    `extra_pairs` (k, 2) adds node couplings not implied by an element (e.g. a tie)."""
    conn = np.asarray(conn, dtype=np.int64)
    E, nen = conn.shape
    A = np.repeat(conn, nen, axis=1).ravel()
    B = np.tile(conn, (1, nen)).ravel()
    keys = A * n_nodes + B
    if extra_pairs is not None and len(extra_pairs):
        ep = np.asarray(extra_pairs, dtype=np.int64)
        keys = np.concatenate([keys, ep[:, 0] * n_nodes + ep[:, 1], ep[:, 1] * n_nodes + ep[:, 0]])
    ukeys = np.unique(np.concatenate([keys, np.arange(n_nodes) * (n_nodes + 1)]))
    rows = ukeys // n_nodes
    cols = ukeys % n_nodes
    nptr = np.zeros(n_nodes + 1, dtype=np.int64)
    np.add.at(nptr, rows + 1, 1)
    nptr = np.cumsum(nptr)
    nnb = np.diff(nptr)
    # dof rows: row 3A+i has 3*nnb[A] entries, starting at 9*nptr[A] + 3*i*nnb[A]
    rowptr = np.empty(3 * n_nodes + 1, dtype=np.int64)
    for i in range(3):
        rowptr[i:3 * n_nodes:3] = 9 * nptr[:-1] + 3 * i * nnb
    rowptr[-1] = 9 * nptr[-1]
    # column indices: for every node row, its neighbours expanded by 3, repeated for 3 dof rows
    nb_cols = (3 * cols[:, None] + np.arange(3)[None, :])          # (n_pairs, 3)
    idx = np.empty(rowptr[-1], dtype=np.int64)
    starts = nptr[:-1]
    for i in range(3):
        # position of pair k (row A) inside dof row 3A+i
        k_in_row = np.arange(len(rows)) - starts[rows]
        pos = rowptr[3 * rows + i][:, None] + 3 * k_in_row[:, None] + np.arange(3)[None, :]
        idx[pos.ravel()] = nb_cols.ravel()
    kpos = (np.searchsorted(ukeys, A * n_nodes + B) - nptr[A]).reshape(E, nen, nen)
    return BlockPattern(n_nodes, rowptr.astype(np.int32), idx.astype(np.int32), kpos.astype(np.int32),
                        ukeys, nptr)
