"""Through-thickness integration of a point law (FORMULATION F3, F4), Warp.

Psi(a, b, phi) = T_d * sum_k w_k psi(g(s_k), G(s_k), phi) with
g(s) = a - 2 T~ s b, T~ = phi^(-1/3) T_d, and G(s) = A - 2 T_d s B (dry data).
Returns the packed derivatives of Psi in q = (a11, a22, a12, b11, b22, b12, phi):
row 0 the gradient, rows 1..7 the Hessian.  phi enters through the law and T~(phi).
"""
import warp as wp

from .types import f64, mat87, nd2, vec3, vec4


def make_thickness_integral(law):
    """Close the thickness integration over one point law (a wp.func)."""

    @wp.func
    def integrate(a: vec3, b: vec3, A: vec3, B: vec3, phi: f64, Td: f64, prm: vec4, sq: nd2) -> mat87:
        two = f64(2.0)
        Tsw = Td * wp.pow(phi, f64(-1.0) / f64(3.0))
        dT = -Tsw / (f64(3.0) * phi)
        ddT = f64(4.0) * Tsw / (f64(9.0) * phi * phi)
        out = mat87()
        for k in range(sq.shape[1]):
            s = sq[0, k]
            w = sq[1, k] * Td
            g = a - two * Tsw * s * b
            G = A - two * Td * s * B
            P = law(g, G, phi, prm)
            cb = -two * Tsw * s            # dg/db
            gphi = -two * s * dT * b       # dg/dphi
            gpp = -two * s * ddT * b       # d2g/dphi2
            dpsi_g = vec3(P[0, 0], P[0, 1], P[0, 2])
            Hg_gphi = vec3()               # psi_gg gphi + psi_gphi
            for i in range(3):
                Hg_gphi[i] = P[1 + i, 3]
                for j in range(3):
                    Hg_gphi[i] += P[1 + i, j] * gphi[j]
            for i in range(3):
                out[0, i] += w * dpsi_g[i]
                out[0, 3 + i] += w * cb * dpsi_g[i]
                for j in range(3):
                    h = w * P[1 + i, j]
                    out[1 + i, j] += h
                    out[1 + i, 3 + j] += cb * h
                    out[4 + i, j] += cb * h
                    out[4 + i, 3 + j] += cb * cb * h
                out[1 + i, 6] += w * Hg_gphi[i]
                out[7, i] += w * Hg_gphi[i]
                hb = w * (cb * Hg_gphi[i] - two * s * dT * dpsi_g[i])
                out[4 + i, 6] += hb
                out[7, 3 + i] += hb
            out[0, 6] += w * (wp.dot(dpsi_g, gphi) + P[0, 3])
            out[7, 6] += w * (wp.dot(Hg_gphi, gphi) + wp.dot(vec3(P[4, 0], P[4, 1], P[4, 2]), gphi)
                              + P[4, 3] + wp.dot(dpsi_g, gpp))
        return out

    return integrate
