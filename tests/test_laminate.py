"""Layers through the thickness (FORMULATION F4.1, F5.1): a laminate of identical layers is the
single layer; the packed derivatives, the coupled local solve and the coupled gel element of a
laminate of different layers against finite differences and the Flory-Rehner roots."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from gelkernels.backends import get_backend
from gelkernels.kernels.layout import NPRM, NST
from gelkernels.model.assembly import GelAssembler
from gelkernels.model.discretization import discretize
from gelkernels.model.materials import Gel, Laminate, Layer, Section, point_parameters
from gelkernels.model.point_eval import local_phi, point_derivatives
from gelkernels.model.sparsity import build_block_pattern
from gelkernels.nurbs.geometry import cylindrical_panel

from .gel_fd import assert_coupled_tangent_matches_fd

GEL = Gel(shear_modulus=0.1, chi=0.1)
TRI = Laminate((Layer(0.3, Gel(0.1, 0.1)), Layer(0.5, Gel(0.25, 0.3)), Layer(0.2, Gel(0.05, 0.0))))
BI = Laminate((Layer(0.4, Gel(0.1, 0.1)), Layer(0.6, Gel(0.3, 0.35))))
SEC = Section(1.0, n_thickness=5)


def _states(a, b, A, B, phi, mu):
    """Point state rows (a, b, A_hat, B_hat, phi_0, mu, phi_1..) for phi (n, L)."""
    n = len(a)
    phi = np.broadcast_to(np.asarray(phi, dtype=float).reshape(n, -1), (n, np.shape(phi)[-1]))
    return np.column_stack([a, b, np.broadcast_to(A, (n, 3)), np.broadcast_to(B, (n, 3)), phi[:, 0],
                            np.broadcast_to(mu, n), phi[:, 1:]])


def _bent(n, rng, curvature=0.1):
    A = np.array([1.0, 1.2, 0.1])
    a = A * (1.5 + 0.3 * rng.random((n, 1))) + 0.05 * rng.standard_normal((n, 3))
    return A, a, curvature * rng.standard_normal((n, 3))


def test_identical_layers_are_the_single_layer(laminate_backend):
    """Two layers of the same gel (fractions 0.3, 0.7) at one phi: Psi_q, the phi-derivatives
    summed over the layers (the chain rule of phi_0 = phi_1 = phi) and the Hessian blocks
    contracted likewise equal the single layer's to 1e-10 (thin, bent states: the composite
    thickness rule integrates the same smooth integrand)."""
    bk = get_backend(laminate_backend)
    rng = np.random.default_rng(3)
    A, a, b = _bent(5, rng, curvature=0.005)
    B = np.array([0.002, -0.001, 0.001])
    phi = 0.1 + 0.5 * rng.random(5)
    two = Laminate((Layer(0.3, GEL), Layer(0.7, GEL)))
    P1 = point_derivatives(bk, GEL, SEC, _states(a, b, A, B, phi[:, None], 0.0))
    P2 = point_derivatives(bk, two, SEC, _states(a, b, A, B, np.column_stack([phi, phi]), 0.0))
    # chain rule: d/dphi = d/dphi_0 + d/dphi_1 (columns and rows 6, 7 -> 6)
    S = np.zeros((8, 7))
    S[:7, :7] = np.eye(7)
    S[7, 6] = 1.0
    grad = P2[:, :1, :] @ S
    hess = S.T @ P2[:, 1:, :] @ S
    Pc = np.concatenate([grad, hess], axis=1)
    scale = np.abs(P1).max(axis=(1, 2))[:, None, None]
    assert np.all(np.abs(Pc - P1) <= 1e-10 * scale)
    mu = GEL.mu_free(0.2)
    s1, _, ok1 = local_phi(bk, GEL, SEC, _states(a, b * 0.0, A, B * 0.0, np.full((5, 1), 0.5), mu))
    s2, _, ok2 = local_phi(bk, two, SEC, _states(a, b * 0.0, A, B * 0.0, np.full((5, 2), 0.5), mu))
    assert ok1.all() and ok2.all()
    assert np.abs(s2 - s1[:, None]).max() <= 1e-13


@pytest.mark.parametrize("material", [BI, TRI], ids=["bilayer", "trilayer"])
def test_laminate_derivatives_match_fd(laminate_backend, material):
    """Gradient and Hessian in (a, b, phi_0..phi_{L-1}) of a laminate of different layers (G, chi)
    on random bent swollen states against central differences of the gradient (relative 1e-6);
    the Hessian is symmetric."""
    bk = get_backend(laminate_backend)
    L = material.n_layers
    rng = np.random.default_rng(7)
    n = 6
    A, a, b = _bent(n, rng)
    B = np.array([0.05, -0.03, 0.02])
    phi = 0.1 + 0.5 * rng.random((n, L))
    q = np.column_stack([a, b, phi])
    P = point_derivatives(bk, material, SEC, _states(a, b, A, B, phi, 0.0))
    assert P.shape == (n, 7 + L, 6 + L)
    h = 1e-6
    scale = np.abs(P[:, 1:, :]).max(axis=(1, 2))[:, None]
    for k in range(6 + L):
        qp, qm = q.copy(), q.copy()
        qp[:, k] += h * np.maximum(1.0, np.abs(q[:, k]))
        qm[:, k] -= h * np.maximum(1.0, np.abs(q[:, k]))
        dq = qp[:, k] - qm[:, k]
        Pp = point_derivatives(bk, material, SEC, _states(qp[:, :3], qp[:, 3:6], A, B, qp[:, 6:], 0.0))
        Pm = point_derivatives(bk, material, SEC, _states(qm[:, :3], qm[:, 3:6], A, B, qm[:, 6:], 0.0))
        fd = (Pp[:, 0, :] - Pm[:, 0, :]) / dq[:, None]
        assert np.all(np.abs(P[:, 1 + k, :] - fd) <= 1e-6 * scale), f"column {k}"
    assert np.allclose(P[:, 1:, :], np.transpose(P[:, 1:, :], (0, 2, 1)), rtol=0, atol=1e-10 * scale.max())


def _free_root(gel):
    """phi of free isotropic swelling at mu = 0 (Flory-Rehner, F5)."""
    return brentq(gel.mu_free, 1e-6, 1 - 1e-12, xtol=1e-16)


def test_each_layer_swells_to_its_flory_rehner_root(laminate_backend):
    """A flat laminate held at the free-swelling stretch of one of its layers (mu = 0): that
    layer's phi is its Flory-Rehner root (the layers decouple in a flat state), for every layer."""
    bk = get_backend(laminate_backend)
    for l, layer in enumerate(TRI.layers):
        phi_f = _free_root(layer.material)
        lam2 = phi_f ** (-2.0 / 3.0)
        st = _states(np.array([[lam2, lam2, 0.0]]), np.zeros((1, 3)), np.array([1.0, 1.0, 0.0]), np.zeros(3),
                     np.full((1, 3), 0.5), 0.0)
        phi, _, ok = local_phi(bk, TRI, SEC, st)
        assert ok[0]
        assert abs(phi[0, l] - phi_f) <= 1e-12 * phi_f


def test_coupled_local_solve_is_a_root(laminate_backend):
    """On bent states (the layers couple through z) the L x L local solve converges and its phi
    makes every layer's omega_phi_l = Psi_phi_l - mu C_l' vanish to round-off."""
    bk = get_backend(laminate_backend)
    rng = np.random.default_rng(11)
    n = 8
    A, a, b = _bent(n, rng, curvature=0.2)
    B = np.zeros(3)
    mu = TRI.layers[0].material.mu_free(0.25)
    phi, its, ok = local_phi(bk, TRI, SEC, _states(a, b, A, B, np.full((n, 3), 0.5), mu))
    assert ok.all() and its.max() < 60
    P = point_derivatives(bk, TRI, SEC, _states(a, b, A, B, phi, mu))
    prm = point_parameters(TRI, SEC, (1,))[0]
    td, om = prm[NPRM * np.arange(3) + 5], prm[NPRM * np.arange(3) + 4]
    r = P[:, 0, 6:] - mu * (-td / (om * phi ** 2))
    assert np.abs(r).max() <= 1e-9 * np.abs(P[:, 0, 6:]).max()


def _gel_setup(spec, material, thickness=1.0):
    sec = Section(thickness, 5, lambda0=0.999 ** (-1 / 3), phi=0.999)
    d = discretize(cylindrical_panel(10.0, 8.0, 40.0, n_u=3, n_v=2))
    pat = build_block_pattern(d.conn, d.n_nodes, block=4)
    asm = GelAssembler(d, material, sec, get_backend(spec), pat)
    return d, pat, asm


def test_laminate_gel_tangent_matches_fd(laminate_backend):
    """The coupled (x, mu) tangent of a bilayer of different G and chi (the condensation
    Psi_qq - Psi_qphi H^-1 Psi_phiq and both coupling blocks through dphi/dq = -H^-1 Psi_phiq,
    dphi/dmu = H^-1 C') against central differences of the residual, every block to 1e-6."""
    d, pat, asm = _gel_setup(laminate_backend, BI)
    rng = np.random.default_rng(0)
    x = d.X * 1.3 + 0.05 * rng.standard_normal(d.X.shape)
    mu = GEL.mu_free(0.3) + 1e5 * rng.standard_normal(d.n_nodes)
    asm.set_history(np.full(d.wq.shape + (2,), 0.35))
    assert_coupled_tangent_matches_fd(asm, pat, x, mu, 10.0)
    assert asm.phi.shape == d.wq.shape + (2,)
    assert np.abs(asm.phi[..., 0] - asm.phi[..., 1]).min() > 1e-3      # the layers differ


def test_identical_layers_gel_residual_is_the_single_layer(laminate_backend):
    """A flat sheet stretched in its plane (phi the same in both halves): the coupled residual
    and phi of two identical layers equal the single layer's to 1e-10."""
    out = []
    for material in (GEL, Laminate((Layer(0.35, GEL), Layer(0.65, GEL)))):
        from gelkernels.nurbs.geometry import rectangle

        sec = Section(0.2, 5, lambda0=0.999 ** (-1 / 3), phi=0.999)
        d = discretize(rectangle(4.0, 3.0, nx=3, ny=2))
        pat = build_block_pattern(d.conn, d.n_nodes, block=4)
        asm = GelAssembler(d, material, sec, get_backend(laminate_backend), pat)
        x = d.X * np.array([1.8, 2.1, 1.0])
        mu = GEL.mu_free(0.15) + 1e4 * np.sin(d.X[:, 0])
        asm.set_history(0.3)
        R, _ = asm.assemble(x, mu, 5.0, False)
        out.append((R, asm.phi))
    (R1, p1), (R2, p2) = out
    assert np.abs(R2 - R1).max() <= 1e-10 * np.abs(R1).max()
    assert np.abs(p2 - p1[..., None]).max() <= 1e-12


def _strip(backend, delta, sublayers=1):
    from gelkernels.design.bilayer import bilayer_reference
    from gelkernels.design.equilibrium import steady_state
    from gelkernels.design.problems import bilayer_strip, strip_curvature

    g0, g1 = Gel(0.1, 0.1), Gel(0.1 * (1.0 + delta), 0.1)
    m = bilayer_strip(g0, g1, sublayers=sublayers, backend=backend)
    st = steady_state(m)
    kappa, spread = strip_curvature(m, st.z)
    Td = m.section.dry_thickness
    return kappa, spread, bilayer_reference(g0, g1, 0.5 * Td, 0.5 * Td), st


def test_bilayer_strip_curls_to_the_bilayer_curvature(laminate_backend):
    """A free flat bilayer strip in its bath (mu0 = 0, steady state; the top layer's G 2% higher,
    so it swells less) curls uniformly to the curvature of force and moment balance of its two
    layers (drained stretching, bending at each layer's phi: design/bilayer.py) within 0.5%; its
    layers' phi straddle their free-swelling roots (the softer layer is held back)."""
    from gelkernels.design.bilayer import free_swelling

    kappa, spread, ref, st = _strip(laminate_backend, 0.02)
    assert abs(kappa / ref["model"] - 1.0) <= 5e-3
    assert spread <= 1e-3 * kappa
    phi = st.phi.reshape(-1, 2).mean(axis=0)
    p0, p1 = free_swelling(Gel(0.1, 0.1))[0], free_swelling(Gel(0.102, 0.1))[0]
    assert p0 < phi[0] < phi[1] < p1


@pytest.mark.slow
def test_bilayer_strip_converges_to_timoshenko(laminate_backend):
    """As the mismatch falls (G of the top layer 4%, 2%, 1% higher) the strip's curvature error
    against the two-layer balance falls in proportion (below 0.5%, 0.25%, 0.12%); with each layer
    split into 4 sub-layers (their bending drained too) the curvature is Timoshenko's (drained
    moduli) within 2% (docs/verification.md, "Bilayer strip")."""
    errs = []
    for delta in (0.04, 0.02, 0.01):
        kappa, _, ref, _ = _strip(laminate_backend, delta)
        errs.append(abs(kappa / ref["model"] - 1.0))
    assert errs[0] <= 5e-3 and errs[1] <= 0.6 * errs[0] and errs[2] <= 0.6 * errs[1]
    kappa, _, ref, _ = _strip(laminate_backend, 0.02, sublayers=4)
    assert abs(kappa / ref["timoshenko"] - 1.0) <= 2e-2


@pytest.mark.parametrize("layers, message", [
    ((Layer(0.5, GEL), Layer(0.4, GEL)), r"^layers: the fractions must sum to 1"),
    ((Layer(-0.2, GEL), Layer(1.2, GEL)), r"^layers\[0\]\.fraction must lie in \(0, 1\]"),
    ((Layer(0.5, GEL), Layer(0.5, Gel(0.1, network="gent", jm=10.0))), r"^layers\[1\]\.material\.network must be"),
    ((Layer(1.0, "gel"),), r"^layers\[0\]: must be a Layer"),
])
def test_bad_laminates_are_refused(layers, message):
    """A laminate whose fractions are not positive or do not sum to 1, or whose layers mix network
    laws: a one-line error naming the field, before anything is built."""
    with pytest.raises(ValueError, match=message):
        Laminate(layers)


def test_layer_fields_set_one_layer():
    """A field named layers.<l>.<parameter> sets that layer's column only; a plain name every
    layer's; the dry thickness keeps the layers' fractions; a layer that does not exist is refused."""
    from gelkernels.model.fields import ConstantField, QuadraturePoints
    from gelkernels.model.materials import field_parameters

    pts = QuadraturePoints(uv=np.zeros((2, 3, 2)), X=np.zeros((2, 3, 3)), n_elements=2)
    base = point_parameters(BI, SEC, (2, 3))
    out = field_parameters(base, {"layers.1.shear_modulus": ConstantField(0.7), "dry_thickness": ConstantField(2.0)},
                           pts)
    assert np.all(out[..., NPRM + 0] == 0.7) and np.all(out[..., 0] == base[..., 0])
    assert np.allclose(out[..., 5], 0.8) and np.allclose(out[..., NPRM + 5], 1.2)
    with pytest.raises(ValueError, match=r"^fields\.layers\.2\.chi: layer 2 does not exist"):
        field_parameters(base, {"layers.2.chi": ConstantField(0.2)}, pts)
