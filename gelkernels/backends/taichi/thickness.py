"""Through-thickness integration of a point law (FORMULATION F3, F4), Taichi.

Psi(a, b, phi) = T_d * sum_k w_k psi(g(s_k), G(s_k), phi) with
g(s) = a - 2 T~ s b, T~ = phi^(-1/3) T_d, and G(s) = A - 2 T_d s B (dry data).
Returns the packed derivatives of Psi in q = (a11, a22, a12, b11, b22, b12, phi):
row 0 the gradient, rows 1..7 the Hessian.  phi enters through the law and T~(phi).
"""
import taichi as ti

from .types import f64, mat87, nd2, vec3, vec4


def make_thickness_integral(law):
    """Close the thickness integration over one point law (a ti.func)."""

    @ti.func
    def integrate(a: vec3, b: vec3, A: vec3, B: vec3, phi: f64, Td: f64, prm: vec4, sq: nd2) -> mat87:
        Tsw = Td * ti.pow(phi, -1.0 / 3.0)
        dT = -Tsw / (3.0 * phi)
        ddT = 4.0 * Tsw / (9.0 * phi * phi)
        out = mat87(0.0)
        for k in range(sq.shape[1]):
            s = sq[0, k]
            w = sq[1, k] * Td
            g = a - 2.0 * Tsw * s * b
            G = A - 2.0 * Td * s * B
            P = law(g, G, phi, prm)
            cb = -2.0 * Tsw * s            # dg/db
            gphi = -2.0 * s * dT * b       # dg/dphi
            gpp = -2.0 * s * ddT * b       # d2g/dphi2
            dpsi_g = vec3(P[0, 0], P[0, 1], P[0, 2])
            Hg_gphi = vec3(0.0, 0.0, 0.0)  # psi_gg gphi + psi_gphi
            for i in ti.static(range(3)):
                Hg_gphi[i] = P[1 + i, 3]
                for j in ti.static(range(3)):
                    Hg_gphi[i] += P[1 + i, j] * gphi[j]
            for i in ti.static(range(3)):
                out[0, i] += w * dpsi_g[i]
                out[0, 3 + i] += w * cb * dpsi_g[i]
                for j in ti.static(range(3)):
                    h = w * P[1 + i, j]
                    out[1 + i, j] += h
                    out[1 + i, 3 + j] += cb * h
                    out[4 + i, j] += cb * h
                    out[4 + i, 3 + j] += cb * cb * h
                out[1 + i, 6] += w * Hg_gphi[i]
                out[7, i] += w * Hg_gphi[i]
                hb = w * (cb * Hg_gphi[i] - 2.0 * s * dT * dpsi_g[i])
                out[4 + i, 6] += hb
                out[7, 3 + i] += hb
            out[0, 6] += w * (dpsi_g.dot(gphi) + P[0, 3])
            out[7, 6] += w * (Hg_gphi.dot(gphi) + vec3(P[4, 0], P[4, 1], P[4, 2]).dot(gphi)
                              + P[4, 3] + dpsi_g.dot(gpp))
        return out

    return integrate
