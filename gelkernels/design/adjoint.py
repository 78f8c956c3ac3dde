"""Discrete adjoint sensitivities of gel-shell equilibria (docs/design.md, "Adjoint
sensitivities"; FORMULATION F5-F7).

At a converged state z of R(z; p) = 0 (free rows; constrained dofs prescribed), a scalar
objective J(z) has

    dJ/dp = -lam^T dR/dp,           K_ff^T lam_f = dJ/dz_f,
    dJ/du_D = dJ/dz_D - (K^T lam)_D  for the prescribed values u_D (fixed displacements, the
                                      bath's mu on solvent-contact dofs),

one transposed solve with the tangent of the forward run and one kernel pass
(kernels/sensitivity.py: lam . dR/dp per quadrature point and material slot), whatever the
number of design variables; a material field's coefficients then get J_field^T (dJ/dp at the
points).  The steady state a designer targets — the sheet in chemical equilibrium with its
bath, every mu dof prescribed — is such an equilibrium: its mu rows are constrained, so lam
lives on the x rows and the step length dt plays no part.
"""
from dataclasses import dataclass

import numpy as np

from ..kernels.layout import NPRM
from ..model.materials import field_columns


@dataclass
class Sensitivity:
    """dJ/dp at every quadrature point and material slot, `points` (E, G, L * NPRM), and dJ/du_D at
    every prescribed dof of the full state, `prescribed` (n_dofs; 0 at free dofs)."""

    points: np.ndarray
    prescribed: np.ndarray
    flat_reference: bool

    def field_gradient(self, name, field, qpoints):
        """dJ/d(coefficients) of a material field `name` ('shear_modulus', 'chi', 'dry_thickness',
        'omega', 'diffusivity' in every layer, or 'layers.<l>.<parameter>' in one layer of a
        laminate; materials.field_columns) evaluated at `qpoints`: J_field^T summed over the
        columns the field sets (F4.1; a laminate's dry-thickness derivative, all layers scaled
        together, is in layer 0's column, kernels/sensitivity.py)."""
        param, cols = field_columns(name, self.points.shape[-1] // NPRM)
        if param == "dry_thickness" and not self.flat_reference:
            raise ValueError("dry_thickness: sensitivities need a flat dry reference (B_hat = 0 at every "
                             "quadrature point); this sheet is curved")
        return field.jacobian(qpoints).T @ self.points[..., cols].sum(axis=-1).reshape(-1)


def equilibrium_sensitivity(model, z, t, dJdz, linear):
    """Adjoint sensitivities (Sensitivity) of J at the converged equilibrium z (n_nodes, 4) of the
    gel model `model` at time t; dJdz (n_cp, 4) is the objective's gradient in the full state,
    `linear` the forward run's linear solver (gets the transposed reduced tangent)."""
    if not hasattr(model.assembler, "parameter_partials"):
        raise ValueError("model: adjoint parameter sensitivities are available for gel models (GelModel)")
    z = np.asarray(z, dtype=float)
    g = np.asarray(dJdz, dtype=float).reshape(-1)
    if g.size != z.size:
        raise ValueError(f"dJdz: {g.size} entries for a state of {z.size}")
    _, K = model.residual(z, t, True)
    red = model.reduced
    lam_f = linear.solve(red.matrix(K).T.tocsr(), red.vector(g))
    lam = red.expand(lam_f)
    n = model.disc.n_nodes            # multi-patch states carry multiplier rows after the control points
    s = model.assembler.parameter_partials(z[:n, :3], z[:n, 3], model.dt, lam)
    Kfull = model.assembler.pattern.matrix(K)
    prescribed = g - Kfull.T @ lam
    prescribed[red.free_full] = 0.0
    flat = bool(np.abs(model.disc.ref[..., 3:6]).max() <= 1e-12 * max(1.0, np.abs(model.disc.ref[..., :3]).max()))
    return Sensitivity(points=-s, prescribed=prescribed, flat_reference=flat)


@dataclass
class TransientRecord:
    """Every accepted step of a transient run (F8), what its adjoint needs: times t_n, step
    sizes dt_n, states z_n and quadrature-point phi_n for n = 0 (the initial state) .. N."""

    t: list
    dt: list
    z: list
    phi: list


def solve_transient_recorded(model, t_end, **kw):
    """solve_transient (solvers/transient.py) that also keeps every step (TransientRecord);
    returns (result, record).  A design gradient needs the steps, not only the outputs; the
    adjoint is that of backward Euler (F8), so the BDF2 program (rtol_time, F8.1) is refused."""
    from solvers.transient import solve_transient

    opts = kw.get("options")
    if kw.get("rtol_time") is not None or getattr(opts, "rtol_time", None) is not None:
        raise ValueError("rtol_time: the transient adjoint is that of backward Euler (F8); run the recorded "
                         "solve without the error-controlled BDF2 program (F8.1)")

    z0, phi0 = model.initial_state()
    rec = TransientRecord([0.0], [0.0], [z0.copy()], [phi0.copy()])
    user = kw.pop("on_step", None)

    def keep(step):
        st = step.state
        rec.t.append(float(st.t))
        rec.dt.append(float(step.step))
        rec.z.append(np.array(st.z, dtype=float))
        rec.phi.append(np.array(st.phi_n, dtype=float))
        if user:
            user(step)

    res = solve_transient(model, t_end, on_step=keep, **kw)
    return res, rec


def transient_sensitivity(model, record, dJdz, linear):
    """Adjoint sensitivities of J(z_1, .., z_N) over a backward-Euler run (F8) with the same
    step sequence (docs/design.md, "Transient adjoint"): `dJdz` maps step indices n (1..N, as
    in `record`) to dJ/dz_n (n_nodes, 4).  Backward in n: K_n^T lam_n = dJ/dz_n - (dR_{n+1}/dz_n)^T
    lam_{n+1}, where R_{n+1} depends on z_n through the storage C(phi_n) of its mu rows;
    dJ/dp = -sum_n lam_n^T dR_n/dp (phi_{n-1} following p too).  Returns a Sensitivity whose
    `prescribed` is (N + 1, n_dofs): dJ/du_{D,n} per step (row 0 unused: the initial state is
    given)."""
    if not hasattr(model.assembler, "history_partials"):
        raise ValueError("model: adjoint parameter sensitivities are available for gel models (GelModel)")
    N = len(record.z) - 1
    if N < 1:
        raise ValueError("record: no steps")
    bad = [k for k in dJdz if not (isinstance(k, (int, np.integer)) and 1 <= k <= N)]
    if bad:
        raise ValueError(f"dJdz: step indices must lie in 1..{N}, got {bad}")
    asm, red = model.assembler, model.reduced
    n_nodes = model.disc.n_nodes
    ndof = asm.pattern.ndof
    points = np.zeros(asm.params.shape)
    prescribed = np.zeros((N + 1, ndof))
    carry = np.zeros(ndof)                        # (dR_{n+1}/dz_n)^T lam_{n+1}
    for n in range(N, 0, -1):
        z = record.z[n]
        model.dt = record.dt[n]
        asm.set_history(record.phi[n - 1], record.phi[n])
        _, K = model.residual(z, record.t[n], True)
        g = np.zeros(ndof) - carry
        if n in dJdz:
            g += np.asarray(dJdz[n], dtype=float).reshape(-1)
        lam = red.expand(linear.solve(red.matrix(K).T.tocsr(), red.vector(g)))
        points -= asm.parameter_partials(z[:n_nodes, :3], z[:n_nodes, 3], record.dt[n], lam)
        pres = g - asm.pattern.matrix(K).T @ lam
        pres[red.free_full] = 0.0
        prescribed[n] = pres
        carry = np.zeros(ndof)
        if n > 1:
            zp = record.z[n - 1]
            asm.set_history(record.phi[n - 2], record.phi[n - 1])
            carry, hp = asm.history_partials(zp[:n_nodes, :3], zp[:n_nodes, 3], lam)
            points -= hp
    flat = bool(np.abs(model.disc.ref[..., 3:6]).max() <= 1e-12 * max(1.0, np.abs(model.disc.ref[..., :3]).max()))
    return Sensitivity(points=points, prescribed=prescribed, flat_reference=flat)
