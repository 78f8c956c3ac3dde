"""A single-patch Kirchhoff-Love shell model: discretisation, material, loads, constraints,
backend (docs/architecture.md, "Data path of one static solve").  Solvers (solvers/) drive it
through the model protocol (solvers/protocol.py; docs/architecture.md, "Model protocol").
"""
import math

import numpy as np

from .assembly import ShellAssembler
from ..backends import get_backend
from .constraints import Constraints, ReducedSystem, host_values
from .discretization import discretize
from .edge_loads import EdgeForce, EdgeMoment
from .nullspace import rigid_body_modes
from .state import StateLayout
from .surface_loads import SurfaceLoad
from ..nurbs.element_data import side_dofs

_AXES = {"x": 0, "y": 1, "z": 2}


def _history(history):
    """A function of time from a callable or a table (times [s], values) interpolated
    linearly and held constant outside it."""
    if callable(history):
        return history
    try:
        tt, uu = (np.asarray(a, dtype=float) for a in history)
    except (TypeError, ValueError) as exc:
        raise ValueError("history must be a callable of t or a table (times, values)") from exc
    if tt.ndim != 1 or tt.shape != uu.shape or tt.size < 1 or np.any(np.diff(tt) <= 0) \
            or not (np.all(np.isfinite(tt)) and np.all(np.isfinite(uu))):
        raise ValueError("history table: times must increase strictly and match values in "
                         "length, all finite")
    return lambda t: float(np.interp(t, tt, uu))


def _components(components):
    comps = [_AXES.get(c) for c in components]
    if not components or None in comps:
        raise ValueError(f"components must be letters from 'xyz', got {components!r}")
    return comps


class ShellModel:
    """Kirchhoff-Love shell on one NURBS patch with a fixed-phi point law (F2, F4, F6, F8).

    The state is the control points x (n_cp, 3); `block` = 3 dofs per control point.

    The program time t of the model protocol is the load factor: loads scale with it
    (follower pressure, dead body force per unit initial area, dead point forces, edge
    tractions and edge moments, and prescribed displacements of constrained dofs)."""

    block = 3
    _kernel_pressure = True     # the shell element kernel applies a whole-surface pressure itself

    def __init__(self, surface, material, section, backend=None, device=None, ngauss=None, threads=None):
        self.surface, self.material, self.section = surface, material, section
        self.ngauss = ngauss
        self.disc = self._discretize(ngauss)
        self.backend = get_backend(backend, device, threads)
        self.assembler = self._make_assembler()
        self.constraints = Constraints(self.block * self.disc.n_nodes)
        self.pressure = 0.0
        self.body_force = np.zeros(3)
        self.point_forces = np.zeros(self.block * self.disc.n_nodes)
        self.edge_loads = []
        self.surface_loads = []     # (SurfaceLoad, history or None)
        self._reduced = None
        self._band_orders = None     # (ReducedSystem, its band_orderings())

    # --- material parameters per quadrature point (F4; issue 13) ----------------------
    @property
    def material_table(self):
        """The kernels' material parameters per quadrature point, (E, G, NPRM) (kernels/layout.py)."""
        return self.assembler.params

    def quadrature_points(self):
        """Where material fields are evaluated: the model's quadrature points (fields.QuadraturePoints;
        on a multi-patch model the parameter coordinates are NaN: per-element and radial fields only)."""
        from .fields import QuadraturePoints, quadrature_points

        d = self.disc
        if self.surface is None:
            X = np.einsum("ega,eai->egi", d.R, d.X[d.conn])
            return QuadraturePoints(uv=np.full(X.shape[:2] + (2,), np.nan), X=X, n_elements=d.conn.shape[0])
        pts = quadrature_points(self.surface, self.ngauss)
        if pts.X.shape[:2] != d.wq.shape:
            raise ValueError("quadrature points: the surface's element tables do not match the model's")
        return pts

    def set_material_fields(self, fields):
        """Let material parameters vary over the sheet: `fields` maps parameter names
        ('shear_modulus', 'chi', 'dry_thickness', 'omega', 'diffusivity') to fields (constant,
        per element, B-spline or radial: gelkernels/model/fields.py), evaluated at the quadrature
        points; the other parameters keep the material's values.  Validated before anything
        changes; a field on the dry thickness needs a flat reference where its sensitivities are
        taken (kernels/sensitivity.py)."""
        from .materials import field_parameters, point_parameters

        base = point_parameters(self.material, self.section, self.disc.wq.shape)
        self.assembler.set_parameters(field_parameters(base, dict(fields), self.quadrature_points()))

    def _discretize(self, ngauss):
        return discretize(self.surface, ngauss)

    def _make_assembler(self):
        return ShellAssembler(self.disc, self.material, self.section, self.backend)

    # --- boundary conditions (F8) -------------------------------------------------
    def side_nodes(self, side, layer=0):
        """Control points of the `layer`-th row from a side ('u0', 'u1', 'v0', 'v1'), ordered
        along the edge (F2; the nodes fix, clamp and the monitors act on)."""
        if side not in ("u0", "u1", "v0", "v1"):
            raise ValueError(f"side must be one of u0, u1, v0, v1, got {side!r}")
        return np.asarray(side_dofs(self.surface, side, layer), dtype=np.int64)

    def fix_nodes(self, nodes, components="xyz", value=0.0):
        """Fix (or prescribe, `value` per component at load factor 1) control-point components."""
        nodes = np.atleast_1d(np.asarray(nodes, dtype=np.int64))
        vals = np.broadcast_to(np.asarray(value, dtype=float), (len(components),))
        for c, v in zip(_components(components), vals):
            self.constraints.fix(self.block * nodes + c, v)
        self._reduced = None

    def fix(self, side, components="xyz", layer=0, value=0.0):
        """Fix components of the `layer`-th control-point row of a side."""
        self.fix_nodes(self.side_nodes(side, layer), components, value)

    def clamp(self, side):
        """Clamped edge: the first two rows of control points fixed in all components."""
        self.fix(side, "xyz", 0)
        self.fix(side, "xyz", 1)

    def symmetry(self, side, normal):
        """Symmetry plane with normal `normal` ('x', 'y' or 'z') through a side: the normal
        component of the edge row is fixed and the first interior row is tied to it in the
        two other components (zero slope across the plane)."""
        k = _components(normal)[0]
        edge, inner = self.side_nodes(side, 0), self.side_nodes(side, 1)
        self.fix_nodes(edge, normal)
        for c in range(3):
            if c != k:
                self.constraints.tie(self.block * inner + c, self.block * edge + c)
        self._reduced = None

    def rigid_diaphragm(self, side, normal):
        """Rigid diaphragm at a side lying in the plane with normal `normal`: the two in-plane
        components of the edge row are fixed, the normal one (and rotations) stay free."""
        self.fix(side, "".join(c for c in "xyz" if c != normal))

    # --- loads (F6) ---------------------------------------------------------------
    def add_pressure(self, p, elements=None, history=None):
        """Follower pressure p [MPa] on the current surface along a_1 x a_2, with its load
        stiffness (F6), on `elements` (global element indices, e.g. from a multi-patch model's
        patch_elements; default all), times history(t) (a callable of the program time t, or a
        table (times, values) interpolated linearly and held constant outside it).  Without a
        history it follows the program as every other load does: proportional to the load
        factor in a static program, constant in a transient one."""
        if elements is None and history is None and self._kernel_pressure:
            self.pressure += float(p)
            return
        load = SurfaceLoad(self.disc, self.assembler.pattern, self.backend, elements, pressure=p)
        self.surface_loads.append((load, None if history is None else _history(history)))

    def _add_surface_loads(self, x, t, default, R, K):
        """Add the element-restricted pressures at state x, program time t, into R and K: each
        scaled by its history(t), or by `default` without one (F6)."""
        for load, fn in self.surface_loads:
            f = default if fn is None else float(fn(t))
            if not math.isfinite(f):
                raise ValueError(f"pressure history returned {f!r} at t = {t!r} s")
            load.add(x, f, R, K)

    def add_body_force(self, f):
        """Dead force per unit initial area [N/mm^2] (e.g. gravity)."""
        self.body_force = self.body_force + np.asarray(f, dtype=float)

    def add_point_force(self, node, force):
        """Dead force [N] at a control point."""
        b = self.block * int(node)
        self.point_forces[b: b + 3] += np.asarray(force, dtype=float)

    def add_point_force_at(self, u, v, force):
        """Dead force [N] at the surface point of parameters (u, v), anywhere on the patch: the
        consistent nodal forces f_A = R_A(u, v) force, whose work f_A . x_A is force . x(u, v)
        (F2, F6); at a corner of the patch it is the corner control point's force."""
        (u0, u1), (v0, v1) = self.surface.domain
        if not (u0 <= u <= u1 and v0 <= v <= v1):
            raise ValueError(f"point force: (u, v) = ({u!r}, {v!r}) outside the parameter domain "
                             f"[{u0:g}, {u1:g}] x [{v0:g}, {v1:g}]")
        f = np.asarray(force, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ValueError(f"point force: force must be a finite 3-vector, got {force!r}")
        b = self.surface.basis(np.array([float(u)]), np.array([float(v)]))
        idx = self.block * b.conn[0][:, None] + np.arange(3)
        np.add.at(self.point_forces, idx, b.R[0][:, None] * f)

    def boundary_nodes(self):
        """Control points on the four sides of the patch (sorted, each once)."""
        return np.unique(np.concatenate([self.side_nodes(s) for s in ("u0", "u1", "v0", "v1")]))

    def add_edge_force(self, side, force):
        """Dead traction [N/mm] per unit initial length on a side."""
        self.side_nodes(side)
        self.edge_loads.append(EdgeForce(self.disc, self.assembler.pattern, side, force))

    def add_edge_moment(self, side, axis, moment):
        """Moment [N mm/mm] per unit initial length on a side about a fixed axis."""
        self.side_nodes(side)
        self.edge_loads.append(EdgeMoment(self.disc, self.assembler.pattern, side, axis, moment))

    # --- the model protocol (solvers/protocol.py) -----------------------------------
    @property
    def state_layout(self):
        """StateLayout: n_nodes rows of `block` dofs, no history."""
        return StateLayout(self.disc.n_nodes, self.block, None)

    def initial_state(self):
        """(the initial control points X, no history)."""
        return self.disc.X.copy(), None

    @property
    def tangent_on_device(self):
        """Whether residual() hands the tangent values over as a device (CuPy) array where the
        backend runs on CUDA (for solvers/cudss.py: no host round trip); numpy otherwise, and
        always with edge or surface loads (they add into K on the host).  Default False."""
        return bool(self.assembler.device_tangent)

    @tangent_on_device.setter
    def tangent_on_device(self, on):
        self.assembler.device_tangent = bool(on)

    @property
    def reduced(self):
        """Full-to-free dof reduction (rebuilt only when constraints change)."""
        if self._reduced is None:
            self._reduced = ReducedSystem(self.assembler.pattern, self.constraints.reduction())
        return self._reduced

    def band_orderings(self):
        """Orders of the reduced unknowns that a banded factorisation may use (the sweep along
        the mesh, ReducedSystem.sweep_order; solvers/linear.py DirectSolver.set_orderings),
        made once per reduction."""
        red = self.reduced
        kept = self._band_orders
        if kept is None or kept[0] is not red:
            order = red.sweep_order(self.disc.X, self.block)
            kept = self._band_orders = (red, () if order is None else (order,))
        return kept[1]

    def field_masks(self):
        """(name, mask over the reduced dofs, round-off floor of its residual) of each field of
        the convergence test."""
        return [("x", np.ones(self.reduced.n, dtype=bool), 0.0)]

    def path_mask(self):
        """All reduced dofs measure the path (no multipliers), for arc-length norms."""
        return np.ones(self.reduced.n, dtype=bool)

    def near_nullspace(self, x):
        """The six rigid-body modes of the control points x on the free dofs (AMG, F6)."""
        return rigid_body_modes(x, self.reduced)

    def apply_prescribed(self, x, t):
        """Set the constrained components of x (n_cp, 3) to X + t * prescribed value (t: the
        load factor, F8)."""
        d, v = self.constraints.prescribed()
        xf = x.reshape(-1)
        xf[d] = self.disc.X.reshape(-1)[d] + t * v
        return x

    def external_force(self, t):
        """Dead external forces that do not depend on the state (point forces) at load factor
        t, full vector (F6)."""
        return t * self.point_forces

    def residual(self, x, t=1.0, want_K=True):
        """Full residual R = F_int - F_ext and tangent CSR data at control points x, load
        factor t (F6, F8)."""
        R, K = self.assembler.assemble(x, t * self.pressure, t * self.body_force, want_K)
        if self.edge_loads or self.surface_loads:
            K = host_values(K)        # the loads add into K on the host
        R -= self.external_force(t)
        for load in self.edge_loads:
            load.add(x, t, R, K)
        self._add_surface_loads(x, t, t, R, K)
        return R, K

    def load_rate(self, x, want_K=True):
        """(G, K_G) = (R(x, 1) - R(x, 0), K(x, 1) - K(x, 0)), full residual and tangent CSR data:
        the loads' part of the residual, which is affine in the load factor t (F6:
        R(x, t) = R(x, 0) + t G(x), G = -q(x)), without assembling the internal forces.  A
        surface load with a history contributes history(1) - history(0) times itself.
        solvers/continuation.py uses it (checked once against the two residuals) to halve the
        assemblies per corrector iteration."""
        G, K = self.assembler.assemble_loads(x, self.pressure, self.body_force, want_K)
        G -= self.external_force(1.0) - self.external_force(0.0)
        for load in self.edge_loads:
            load.add(x, 1.0, G, K)
        for load, fn in self.surface_loads:
            f = 1.0 if fn is None else float(fn(1.0)) - float(fn(0.0))
            if not math.isfinite(f):
                raise ValueError(f"pressure history returned a non-finite value at t = 0 or 1: {f!r}")
            load.add(x, f, G, K)
        return G, K

    def reactions(self, R):
        """Support reactions (F8): the full residual R at every constrained dof, ties resolved:
        a dof tied to a fixed master (e.g. a symmetry slope tie) adds its residual to the
        master's, so each tie group's reaction is its summed residual, reported at its fixed
        master (zero at the tied dofs); zero at free dofs."""
        dofs, targets = self.constraints.reaction_targets()
        reac = np.zeros_like(R)
        np.add.at(reac, targets, R[dofs])
        return reac

    def deformed_surface(self, x):
        """The NURBS surface with control points x (same knots and weights)."""
        s = self.surface.copy()
        s.P = np.asarray(x, dtype=float).reshape(s.P.shape).copy()
        return s

    def displacement_at(self, x, u, v):
        """Mid-surface displacement x(u, v) - X(u, v) at parameter points (arrays)."""
        return self.deformed_surface(x).evaluate(u, v) - self.surface.evaluate(u, v)

    def info(self):
        """Backend, device and versions, for results files and logs."""
        return {"backend": self.backend.name, "device": self.backend.device,
                "backend_version": str(self.backend.version),
                "n_elements": int(self.disc.n_elements), "n_dofs": int(self.block * self.disc.n_nodes)}
