"""Stacked batches: N gel models of one mesh as one block-diagonal system (docs/architecture.md,
"Batches and scale-out").

The members share the mesh, the point law and the section's thickness rule and swelling
stretch (what the element kernel reads globally) and may differ in their material parameters
(the kernels read a table per quadrature point: the members' tables are stacked) and in
everything the boundary carries: the environment mu0, the dry-state mu_i of the
solvent-contact program, t_d, prescribed displacements and their time histories, point forces
(F8); pressure and edge loads are not stacked.  Their
discretisations are concatenated (connectivity offset by k n_cp), so one kernel launch covers
N x elements on the fixed block-diagonal pattern, and one Newton iteration solves all members
at once.  A common time step serves every member: solve_transient on a StackedGelModel cuts
back when any member fails and grows when all were easy.  Members are independent blocks, so a
stacked solve agrees with the members solved one by one on the same time steps to the Newton
tolerance.
"""
import numpy as np

from .assembly import GelAssembler
from .constraints import Constraints
from .discretization import PatchDiscretization
from .gel import GelModel
from .sparsity import build_block_pattern


def _same(members, what, get):
    ref = get(members[0])
    for k, m in enumerate(members[1:], 1):
        other = get(m)
        if not np.array_equal(np.asarray(ref), np.asarray(other)):
            raise ValueError(f"members[{k}]: {what} differs from members[0]; a stack shares the mesh, "
                             "point law and section (vary material values and boundary data only)")


def _tile(a, n):
    return np.ascontiguousarray(np.concatenate([a] * n, axis=0))


class StackedGelModel(GelModel):
    """N GelModels on one mesh solved as one block-diagonal coupled system (F5-F8)."""

    def __init__(self, members):
        members = list(members)
        if not members or not all(isinstance(m, GelModel) for m in members):
            raise ValueError("members must be a non-empty list of GelModel")
        first = members[0]
        _same(members, "backend", lambda m: id(m.backend))
        _same(members, "mesh (control points)", lambda m: m.disc.X)
        _same(members, "mesh (connectivity)", lambda m: m.disc.conn)
        _same(members, "material law", lambda m: np.array([m.material.law]))
        _same(members, "section", lambda m: m.section.thickness_rule())
        _same(members, "section thickness", lambda m: (m.section.dry_thickness, m.section.lambda0))
        for k, m in enumerate(members):
            if m.edge_loads or m.surface_loads:
                raise ValueError(f"members[{k}]: edge and surface loads (pressure) are not supported "
                                 "in a stack; solve such members one by one")
        self.members = members
        self.n_members = n = len(members)
        self.surface, self.material, self.section = first.surface, first.material, first.section
        self.phi0, self.mu0, self.t_d, self.mu_i = first.phi0, first.mu0, first.t_d, first.mu_i
        self.backend, self.dt = first.backend, 1.0
        d, nn = first.disc, first.disc.n_nodes
        conn = np.ascontiguousarray(np.concatenate([d.conn + k * nn for k in range(n)]), dtype=np.int32)
        pattern = build_block_pattern(conn, n * nn, block=4)
        self.disc = PatchDiscretization(first.surface, _tile(d.X, n), conn, _tile(d.R, n), _tile(d.dR, n),
                                        _tile(d.ddR, n), _tile(d.wq, n), _tile(d.ref, n), pattern)
        params = np.concatenate([m.assembler.params for m in members])
        self.assembler = GelAssembler(self.disc, self.material, self.section, self.backend, pattern, params)
        self.constraints = Constraints(4 * n * nn)
        for k, m in enumerate(members):
            off = 4 * nn * k
            for dof, v in m.constraints.fixed.items():
                self.constraints.fixed[dof + off] = v
            for s, t in m.constraints.ties.items():
                self.constraints.ties[s + off] = t + off
        self.point_forces = np.concatenate([m.point_forces for m in members])
        self.edge_loads, self.surface_loads, self.histories = [], [], []   # members apply their own
        self._reduced = None
        self._band_orders = None
        self._nn = nn

    def split(self, a):
        """Per-member views of a stacked nodal array (n_members * n_cp, ...) or of quadrature-point
        data (n_members * E, G)."""
        return np.split(np.asarray(a), self.n_members)

    def initial_state(self):
        """Stacked initial states and phi histories of the members."""
        z, phi = zip(*(m.initial_state() for m in self.members))
        return np.concatenate(z), np.concatenate(phi)

    def apply_prescribed(self, z, t):
        """Each member's prescribed displacements and mu_bar(t) on its block of z."""
        for m, zk in zip(self.members, self.split(z)):
            m.apply_prescribed(zk, t)
        return z

    def solvent_content(self, phi):
        """Total solvent [mol] of each member (list)."""
        return [m.solvent_content(p) for m, p in zip(self.members, self.split(phi))]

    def info(self):
        return {**self.members[0].info(), "n_members": self.n_members,
                "n_dofs": int(4 * self.disc.n_nodes)}
