"""Point laws psi(g, G_hat, phi) per unit dry volume (FORMULATION F4), Warp.

Each law takes the current metric g = (g11, g22, g12) at a thickness point, the
dry reference metric G = (G11, G22, G12) at the same point, the polymer volume
fraction phi and a parameter vector, and returns the packed derivatives
(row 0: d psi / d(g11, g22, g12, phi); rows 1..4: the Hessian).  g12 is one
independent scalar (the tensor component g_12 = g_21), so d psi/d g12 = S^12.
"""
import warp as wp

from .types import f64, mat33, mat54, vec3, vec4


@wp.func
def contravariant(G: vec3) -> vec3:
    """Inverse metric (G^11, G^22, G^12) of the symmetric 2x2 metric G."""
    det = G[0] * G[1] - G[2] * G[2]
    return vec3(G[1] / det, G[0] / det, -G[2] / det)


@wp.func
def svk_voigt(Gi: vec3, lam: f64, mu: f64) -> mat33:
    """Plane-stress isotropic tensor C^{abcd} = lam G^ab G^cd + mu (G^ac G^bd + G^ad G^bc)
    in the scalar ordering (11, 22, 12) with the multiplicity of the 12 entries folded in."""
    g11 = Gi[0]
    g22 = Gi[1]
    g12 = Gi[2]
    two = f64(2.0)
    D = mat33()
    D[0, 0] = lam * g11 * g11 + two * mu * g11 * g11
    D[1, 1] = lam * g22 * g22 + two * mu * g22 * g22
    D[0, 1] = lam * g11 * g22 + two * mu * g12 * g12
    D[0, 2] = two * (lam * g11 * g12 + two * mu * g11 * g12)
    D[1, 2] = two * (lam * g22 * g12 + two * mu * g22 * g12)
    D[2, 2] = f64(4.0) * (lam * g12 * g12 + mu * (g11 * g22 + g12 * g12))
    D[1, 0] = D[0, 1]
    D[2, 0] = D[0, 2]
    D[2, 1] = D[1, 2]
    return D


@wp.func
def svk_law(g: vec3, G: vec3, phi: f64, prm: vec4) -> mat54:
    """Saint Venant-Kirchhoff: psi = 1/2 E:C:E, E = (g - G)/2, prm = (E, nu, -, -).

    Independent of phi (a purely mechanical law for the classical benchmarks)."""
    E = prm[0]
    nu = prm[1]
    lam = E * nu / (f64(1.0) - nu * nu)
    mu = f64(0.5) * E / (f64(1.0) + nu)
    D = svk_voigt(contravariant(G), lam, mu)
    strain = f64(0.5) * (g - G)
    grad = f64(0.5) * (D @ strain)
    out = mat54()
    for i in range(3):
        out[0, i] = grad[i]
        for j in range(3):
            out[1 + i, j] = f64(0.25) * D[i, j]
    return out


@wp.func
def neo_hookean_law(g: vec3, G: vec3, phi: f64, prm: vec4) -> mat54:
    """Incompressible neo-Hookean from the dry state (FORMULATION F4), prm = (G_shear, -, -, -):
    psi = G/2 (G^ab g_ab + C33 - 3 + 2 ln phi),  C33 = det G / (phi^2 det g)."""
    mu = prm[0]
    half = f64(0.5)
    two = f64(2.0)
    Gi = contravariant(G)
    detg = g[0] * g[1] - g[2] * g[2]
    c33 = (G[0] * G[1] - G[2] * G[2]) / (phi * phi * detg)
    # y = (g11, g22, g12, phi); derivatives of det g
    dd = vec4(g[1], g[0], -two * g[2], f64(0.0))
    dc = -c33 / detg * dd
    dc[3] = -two * c33 / phi
    out = mat54()
    out[0, 0] = half * mu * (Gi[0] + dc[0])
    out[0, 1] = half * mu * (Gi[1] + dc[1])
    out[0, 2] = half * mu * (two * Gi[2] + dc[2])
    out[0, 3] = half * mu * (dc[3] + two / phi)
    for i in range(4):
        for j in range(4):
            out[1 + i, j] = half * mu * two * c33 / (detg * detg) * dd[i] * dd[j]
    # - C33/det g * d2(det g): d2 det/dg11 dg22 = 1, d2 det/dg12^2 = -2
    out[1, 1] += -half * mu * c33 / detg
    out[2, 0] += -half * mu * c33 / detg
    out[3, 2] += half * mu * two * c33 / detg
    # phi couplings: d2C33/dg dphi = 2 C33 dd/(phi det g), d2C33/dphi2 = 6 C33/phi^2
    for i in range(3):
        out[1 + i, 3] += half * mu * two * c33 * dd[i] / (phi * detg)
        out[4, i] += half * mu * two * c33 * dd[i] / (phi * detg)
    out[4, 3] += half * mu * (f64(6.0) * c33 / (phi * phi) - two / (phi * phi))
    return out


@wp.func
def flory_huggins(phi: f64, RT_Omega: f64, chi: f64) -> vec3:
    """Mixing energy per unit dry volume (F4) and its first two phi-derivatives:
    psi_mix = (R theta / Omega) (1/phi) [(1 - phi) ln(1 - phi) + chi phi (1 - phi)]."""
    one = f64(1.0)
    L = wp.log(one - phi)
    f = (one - phi) / phi * L + chi * (one - phi)
    f1 = -L / (phi * phi) - one / phi - chi
    f2 = f64(2.0) * L / (phi * phi * phi) + one / (phi * phi * (one - phi)) + one / (phi * phi)
    return RT_Omega * vec3(f, f1, f2)


@wp.func
def gel_law(g: vec3, G: vec3, phi: f64, prm: vec4) -> mat54:
    """Swelling gel (F4): neo-Hookean network from the dry state plus Flory-Huggins mixing,
    prm = (G_shear, R theta / Omega, chi, -)."""
    out = neo_hookean_law(g, G, phi, prm)
    mix = flory_huggins(phi, prm[1], prm[2])
    out[0, 3] += mix[1]
    out[4, 3] += mix[2]
    return out
