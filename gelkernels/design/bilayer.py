"""Closed-form references for a swelling bilayer strip (FORMULATION F4, F4.1, F5; docs/verification.md,
"Bilayer strip"): the layers' free-swelling state, their incremental biaxial moduli about it, and
Timoshenko's bilayer curvature.

A flat, free bilayer in its bath (mu0 = 0) curls because its layers swell to different free
stretches lambda_l (Flory-Rehner, F5).  At small mismatch eps = lambda_0/lambda_1 - 1 the curvature
follows from force and moment balance of two layers of swollen thicknesses h_l, in-plane
(stretching) moduli S_l and bending moduli B_l (biaxial moduli per unit current volume, the
strip's isotropic mismatch curving it spherically):

    kappa = eps / (h/2 + (2/h) (B_0 h_0^3 + B_1 h_1^3)/12 (1/(S_0 h_0) + 1/(S_1 h_1))),

which is Timoshenko's formula (1925) kappa = 6 eps (1 + m)^2 / (h [3 (1 + m)^2 + (1 + m n)(m^2 +
1/(m n))]), m = h_0/h_1, n = E_0/E_1, when S_l = B_l = E_l.  In the bath a layer stretches
drained (its phi follows mu: S_l the drained modulus) but bends, in the model, at its one phi
(F4.1: B_l the undrained modulus 6 G_l phi_l^(1/3) of the incompressible swollen network);
sub-layers of the same gel make the bending drained too.  Neo-Hookean networks (F4) only.
"""
import math

from scipy.optimize import brentq


def _check(gel):
    if getattr(gel, "network", "neo_hookean") != "neo_hookean":
        raise ValueError(f"bilayer references: the neo-Hookean network only, got {gel.network!r}")


def free_swelling(gel):
    """(phi, lambda) of free isotropic swelling at mu = 0: the Flory-Rehner root of
    Gel.mu_free (F5), lambda = phi^(-1/3)."""
    _check(gel)
    phi = brentq(gel.mu_free, 1e-6, 1.0 - 1e-12, xtol=1e-16)
    return phi, phi ** (-1.0 / 3.0)


def biaxial_moduli(gel):
    """(drained, undrained) equibiaxial moduli [MPa] about the free-swollen state at mu = 0, per
    unit current volume (W = M eps^2 for an equibiaxial strain eps): with the in-plane stretch
    Lam and psi(Lam, phi) of F4 (thickness stretch c = 1/(phi Lam^2)), undrained
    psi_LL lam^2 / (2 lam^3) = 6 G phi^(1/3), drained (psi_LL - psi_Lphi^2 / psi_phiphi) lam^2 / (2 lam^3)
    (phi follows at mu = 0, F5)."""
    phi, lam = free_swelling(gel)
    G = gel.shear_modulus
    c2 = 1.0 / (phi * lam * lam) ** 2
    p_ll = 2.0 * G * (1.0 + 5.0 * c2 / lam ** 2)
    p_lphi = 4.0 * G * c2 / (phi * lam)
    L = math.log(1.0 - phi)
    mix2 = gel.RT / gel.omega * (2.0 * L / phi ** 3 + 1.0 / (phi * phi * (1.0 - phi)) + 1.0 / phi ** 2)
    p_phiphi = G * (3.0 * c2 - 1.0) / phi ** 2 + mix2
    scale = lam * lam / (2.0 * lam ** 3)
    return (p_ll - p_lphi ** 2 / p_phiphi) * scale, p_ll * scale


def bilayer_curvature(eps, h0, h1, S0, S1, B0, B1):
    """Curvature [1/mm] of a bilayer of thicknesses h0, h1 [mm] with the stretch mismatch eps,
    stretching moduli S_l and bending moduli B_l (module docstring)."""
    h = h0 + h1
    return eps / (h / 2.0 + 2.0 * (B0 * h0 ** 3 + B1 * h1 ** 3) / (12.0 * h) * (1.0 / (S0 * h0) + 1.0 / (S1 * h1)))


def timoshenko_curvature(eps, h0, h1, E0, E1):
    """Timoshenko's bilayer curvature 6 eps (1 + m)^2 / (h [3 (1 + m)^2 + (1 + m n)(m^2 + 1/(m n))]),
    m = h0/h1, n = E0/E1, h = h0 + h1."""
    m, n, h = h0 / h1, E0 / E1, h0 + h1
    return 6.0 * eps * (1.0 + m) ** 2 / (h * (3.0 * (1.0 + m) ** 2 + (1.0 + m * n) * (m * m + 1.0 / (m * n))))


def bilayer_reference(gel0, gel1, t0, t1):
    """The references of a bilayer of dry thicknesses t0, t1 [mm] (bottom gel0, top gel1) in its
    bath at mu0 = 0: dict with the mismatch eps = lambda_0/lambda_1 - 1, the swollen thicknesses
    h0, h1, the moduli, 'timoshenko' (classical, drained moduli) and 'model' (drained stretching,
    bending at each layer's phi: what one phi per layer gives, F4.1) curvatures [1/mm]."""
    (_, l0), (_, l1) = free_swelling(gel0), free_swelling(gel1)
    (S0, B0), (S1, B1) = biaxial_moduli(gel0), biaxial_moduli(gel1)
    eps, h0, h1 = l0 / l1 - 1.0, t0 * l0, t1 * l1
    return dict(eps=eps, h0=h0, h1=h1, drained=(S0, S1), undrained=(B0, B1),
                timoshenko=timoshenko_curvature(eps, h0, h1, S0, S1),
                model=bilayer_curvature(eps, h0, h1, S0, S1, B0, B1))
