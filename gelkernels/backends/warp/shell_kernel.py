"""Kirchhoff-Love shell element: residual and tangent at one quadrature point (FORMULATION F2, F6), Warp.

One thread per (element, quadrature point).  Strain variables
q = (a11, a22, a12, b11, b22, b12); their first variations for control point A
form the 6x3 matrix D_A; the tangent block of a pair (A, B) is
D_A^T Psi_qq D_B + sum_p Psi_q[p] d2 q_p/du_A du_B.  Contributions go by
atomic add straight into the fixed CSR pattern (row pointer per dof, neighbour
slot per element node pair).
"""
import warp as wp

from .types import f64, mat33, mat53, mat63, nd1, nd2, nd3, nd4, ni1, ni2, ni3, vec3, vec4


@wp.func
def skew(v: vec3) -> mat33:
    """skew(v) w = v x w."""
    z = f64(0.0)
    return mat33(z, -v[2], v[1], v[2], z, -v[0], -v[1], v[0], z)


@wp.func
def surface_geometry(x: nd2, conn: ni2, dR: nd4, ddR: nd4, e: int, g: int) -> mat53:
    """Rows: a_1, a_2, a_1,1, a_2,2, a_1,2 of the current mid-surface at (e, g)."""
    out = mat53()
    for a in range(conn.shape[1]):
        A = conn[e, a]
        xa = vec3(x[A, 0], x[A, 1], x[A, 2])
        for r in range(2):
            for i in range(3):
                out[r, i] += dR[e, g, a, r] * xa[i]
        for r in range(3):
            for i in range(3):
                out[2 + r, i] += ddR[e, g, a, r] * xa[i]
    return out


@wp.func
def node_variation(geo: mat53, n: vec3, jac: f64, bq: vec3, dR: nd4, ddR: nd4, e: int, g: int, a: int) -> mat63:
    """D_A: rows d(a11, a22, a12, b11, b22, b12)/d(u_A) (paper Eqs. 13-14)."""
    N1 = dR[e, g, a, 0]
    N2 = dR[e, g, a, 1]
    a1 = vec3(geo[0, 0], geo[0, 1], geo[0, 2])
    a2 = vec3(geo[1, 0], geo[1, 1], geo[1, 2])
    v = N2 * a1 - N1 * a2
    D = mat63()
    for i in range(3):
        D[0, i] = f64(2.0) * N1 * a1[i]
        D[1, i] = f64(2.0) * N2 * a2[i]
        D[2, i] = N1 * a2[i] + N2 * a1[i]
    for p in range(3):
        h = vec3(geo[2 + p, 0], geo[2 + p, 1], geo[2 + p, 2])
        t = wp.cross(h - bq[p] * n, v) / jac
        for i in range(3):
            D[3 + p, i] = ddR[e, g, a, p] * n[i] + t[i]
    return D


@wp.func
def dof_slot(rowptr: ni1, kpos: ni3, conn: ni2, e: int, a: int, b: int, i: int) -> int:
    """CSR data index of (row 3A+i, column 3B) for the node pair (a, b) of element e."""
    return rowptr[3 * conn[e, a] + i] + 3 * kpos[e, a, b]


def make_shell_kernel(integrate):
    """Close the element kernel over one thickness-integrated law."""

    @wp.kernel(module="unique")
    def assemble_shell(x: nd2, conn: ni2, dR: nd4, ddR: nd4, wq: nd2, ref: nd3, phi: nd2,
                       prm: nd1, sq: nd2, Td: f64, lam0: f64, want_K: int,
                       rowptr: ni1, kpos: ni3, R: nd1, K: nd1):
        e, g = wp.tid()
        geo = surface_geometry(x, conn, dR, ddR, e, g)
        a1 = vec3(geo[0, 0], geo[0, 1], geo[0, 2])
        a2 = vec3(geo[1, 0], geo[1, 1], geo[1, 2])
        a3 = wp.cross(a1, a2)
        jac = wp.length(a3)
        n = a3 / jac
        aq = vec3(wp.dot(a1, a1), wp.dot(a2, a2), wp.dot(a1, a2))
        bq = vec3()
        for p in range(3):
            bq[p] = wp.dot(vec3(geo[2 + p, 0], geo[2 + p, 1], geo[2 + p, 2]), n)
        # dry reference data (F3): A_hat = A / lam0^2, B_hat = B / lam0, dA_hat = dA / lam0^2
        Ah = vec3(ref[e, g, 0], ref[e, g, 1], ref[e, g, 2]) / (lam0 * lam0)
        Bh = vec3(ref[e, g, 3], ref[e, g, 4], ref[e, g, 5]) / lam0
        w = wq[e, g] * ref[e, g, 6] / (lam0 * lam0)
        mp = vec4(prm[0], prm[1], prm[2], prm[3])
        P = integrate(aq, bq, Ah, Bh, phi[e, g], Td, mp, sq)
        # bending resultant combination (second variation of b, see docs/kernels.md)
        m = vec3(P[0, 3], P[0, 4], P[0, 5])
        H = m[0] * vec3(geo[2, 0], geo[2, 1], geo[2, 2]) + m[1] * vec3(geo[3, 0], geo[3, 1], geo[3, 2]) \
            + m[2] * vec3(geo[4, 0], geo[4, 1], geo[4, 2])
        Ht = H - wp.dot(H, n) * n
        Hn = wp.dot(H, n)
        Pn = wp.identity(n=3, dtype=f64) - wp.outer(n, n)
        nen = conn.shape[1]
        for a in range(nen):
            DA = node_variation(geo, n, jac, bq, dR, ddR, e, g, a)
            ra = vec3()
            for p in range(6):
                for i in range(3):
                    ra[i] += P[0, p] * DA[p, i]
            for i in range(3):
                wp.atomic_add(R, 3 * conn[e, a] + i, w * ra[i])
            if want_K != 0:
                SA = mat63()  # Psi_qq D_A, reused for every B
                for p in range(6):
                    for i in range(3):
                        for r in range(6):
                            SA[p, i] += P[1 + p, r] * DA[r, i]
                N1a = dR[e, g, a, 0]
                N2a = dR[e, g, a, 1]
                va = N2a * a1 - N1a * a2
                TA = skew(va)
                dnA = Pn @ TA / jac
                Ma = m[0] * ddR[e, g, a, 0] + m[1] * ddR[e, g, a, 1] + m[2] * ddR[e, g, a, 2]
                nva = wp.cross(n, va)                 # T_A^T n
                Hva = wp.cross(Ht, va) / jac          # dn_A^T H
                for b in range(nen):
                    DB = node_variation(geo, n, jac, bq, dR, ddR, e, g, b)
                    N1b = dR[e, g, b, 0]
                    N2b = dR[e, g, b, 1]
                    vb = N2b * a1 - N1b * a2
                    TB = skew(vb)
                    dnB = Pn @ TB / jac
                    Mb = m[0] * ddR[e, g, b, 0] + m[1] * ddR[e, g, b, 1] + m[2] * ddR[e, g, b, 2]
                    cab = N1a * N2b - N2a * N1b
                    smem = f64(2.0) * P[0, 0] * N1a * N1b + f64(2.0) * P[0, 1] * N2a * N2b \
                        + P[0, 2] * (N1a * N2b + N2a * N1b)
                    Kab = wp.transpose(SA) @ DB
                    Kab += smem * wp.identity(n=3, dtype=f64) + Ma * dnB + Mb * wp.transpose(dnA)
                    Kab += (-cab * skew(Ht) - Hn * (wp.transpose(TA) @ dnB)
                            - wp.outer(nva, wp.cross(Ht, vb) / jac)
                            - wp.outer(Hva, wp.cross(n, vb))) / jac
                    for i in range(3):
                        s0 = dof_slot(rowptr, kpos, conn, e, a, b, i)
                        for j in range(3):
                            wp.atomic_add(K, s0 + j, w * Kab[i, j])

    return assemble_shell
