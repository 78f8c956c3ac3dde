"""Kirchhoff-Love shell element: residual and tangent at one quadrature point (FORMULATION F2, F6), Taichi.

One thread per (element, quadrature point).  Strain variables
q = (a11, a22, a12, b11, b22, b12); their first variations for control point A
form the 6x3 matrix D_A; the tangent block of a pair (A, B) is
D_A^T Psi_qq D_B + sum_p Psi_q[p] d2 q_p/du_A du_B.  Contributions go by
atomic add straight into the fixed CSR pattern (row pointer per dof, neighbour
slot per element node pair).
"""
import taichi as ti

from .types import f64, mat33, mat53, mat63, nd1, nd2, nd3, nd4, ni1, ni2, ni3, vec3, vec4


@ti.func
def skew(v: vec3) -> mat33:
    """skew(v) w = v x w."""
    return mat33([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@ti.func
def surface_geometry(x: nd2, conn: ni2, dR: nd4, ddR: nd4, e: int, g: int) -> mat53:
    """Rows: a_1, a_2, a_1,1, a_2,2, a_1,2 of the current mid-surface at (e, g)."""
    out = mat53(0.0)
    for a in range(conn.shape[1]):
        A = conn[e, a]
        xa = vec3(x[A, 0], x[A, 1], x[A, 2])
        for r in ti.static(range(2)):
            for i in ti.static(range(3)):
                out[r, i] += dR[e, g, a, r] * xa[i]
        for r in ti.static(range(3)):
            for i in ti.static(range(3)):
                out[2 + r, i] += ddR[e, g, a, r] * xa[i]
    return out


@ti.func
def node_variation(geo: mat53, n: vec3, jac: f64, bq: vec3, dR: nd4, ddR: nd4, e: int, g: int, a: int) -> mat63:
    """D_A: rows d(a11, a22, a12, b11, b22, b12)/d(u_A) (paper Eqs. 13-14)."""
    N1 = dR[e, g, a, 0]
    N2 = dR[e, g, a, 1]
    a1 = vec3(geo[0, 0], geo[0, 1], geo[0, 2])
    a2 = vec3(geo[1, 0], geo[1, 1], geo[1, 2])
    v = N2 * a1 - N1 * a2
    D = mat63(0.0)
    for i in ti.static(range(3)):
        D[0, i] = 2.0 * N1 * a1[i]
        D[1, i] = 2.0 * N2 * a2[i]
        D[2, i] = N1 * a2[i] + N2 * a1[i]
    for p in ti.static(range(3)):
        h = vec3(geo[2 + p, 0], geo[2 + p, 1], geo[2 + p, 2])
        t = (h - bq[p] * n).cross(v) / jac
        for i in ti.static(range(3)):
            D[3 + p, i] = ddR[e, g, a, p] * n[i] + t[i]
    return D


@ti.func
def dof_slot(rowptr: ni1, kpos: ni3, conn: ni2, e: int, a: int, b: int, i: int) -> int:
    """CSR data index of (row 3A+i, column 3B) for the node pair (a, b) of element e."""
    return rowptr[3 * conn[e, a] + i] + 3 * kpos[e, a, b]


def make_shell_kernel(integrate):
    """Close the element kernel over one thickness-integrated law."""

    @ti.kernel
    def assemble_shell(x: nd2, conn: ni2, dR: nd4, ddR: nd4, wq: nd2, ref: nd3, phi: nd2,
                       prm: nd1, sq: nd2, Td: f64, lam0: f64, want_K: int,
                       rowptr: ni1, kpos: ni3, R: nd1, K: nd1):
        for e, g in ti.ndrange(conn.shape[0], wq.shape[1]):
            geo = surface_geometry(x, conn, dR, ddR, e, g)
            a1 = vec3(geo[0, 0], geo[0, 1], geo[0, 2])
            a2 = vec3(geo[1, 0], geo[1, 1], geo[1, 2])
            a3 = a1.cross(a2)
            jac = a3.norm()
            n = a3 / jac
            aq = vec3(a1.dot(a1), a2.dot(a2), a1.dot(a2))
            bq = vec3(0.0, 0.0, 0.0)
            for p in ti.static(range(3)):
                bq[p] = vec3(geo[2 + p, 0], geo[2 + p, 1], geo[2 + p, 2]).dot(n)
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
            Ht = H - H.dot(n) * n
            Hn = H.dot(n)
            Pn = ti.Matrix.identity(f64, 3) - n.outer_product(n)
            nen = conn.shape[1]
            for a in range(nen):
                DA = node_variation(geo, n, jac, bq, dR, ddR, e, g, a)
                ra = vec3(0.0, 0.0, 0.0)
                for p in ti.static(range(6)):
                    for i in ti.static(range(3)):
                        ra[i] += P[0, p] * DA[p, i]
                for i in ti.static(range(3)):
                    ti.atomic_add(R[3 * conn[e, a] + i], w * ra[i])
                if want_K != 0:
                    SA = ti.Matrix.zero(f64, 6, 3)  # Psi_qq D_A, reused for every B
                    for p in ti.static(range(6)):
                        for i in ti.static(range(3)):
                            for r in ti.static(range(6)):
                                SA[p, i] += P[1 + p, r] * DA[r, i]
                    N1a, N2a = dR[e, g, a, 0], dR[e, g, a, 1]
                    va = N2a * a1 - N1a * a2
                    TA = skew(va)
                    dnA = Pn @ TA / jac
                    Ma = m[0] * ddR[e, g, a, 0] + m[1] * ddR[e, g, a, 1] + m[2] * ddR[e, g, a, 2]
                    nva = n.cross(va)                 # T_A^T n
                    Hva = Ht.cross(va) / jac          # dn_A^T H
                    for b in range(nen):
                        DB = node_variation(geo, n, jac, bq, dR, ddR, e, g, b)
                        N1b, N2b = dR[e, g, b, 0], dR[e, g, b, 1]
                        vb = N2b * a1 - N1b * a2
                        TB = skew(vb)
                        dnB = Pn @ TB / jac
                        Mb = m[0] * ddR[e, g, b, 0] + m[1] * ddR[e, g, b, 1] + m[2] * ddR[e, g, b, 2]
                        cab = N1a * N2b - N2a * N1b
                        smem = 2.0 * P[0, 0] * N1a * N1b + 2.0 * P[0, 1] * N2a * N2b \
                            + P[0, 2] * (N1a * N2b + N2a * N1b)
                        Kab = SA.transpose() @ DB
                        Kab += smem * ti.Matrix.identity(f64, 3) + Ma * dnB + Mb * dnA.transpose()
                        Kab += (-cab * skew(Ht) - Hn * (TA.transpose() @ dnB)
                                - nva.outer_product(Ht.cross(vb) / jac)
                                - Hva.outer_product(n.cross(vb))) / jac
                        for i in ti.static(range(3)):
                            s0 = dof_slot(rowptr, kpos, conn, e, a, b, i)
                            for j in ti.static(range(3)):
                                ti.atomic_add(K[s0 + j], w * Kab[i, j])

    return assemble_shell
