"""Kirchhoff-Love shell element: residual and tangent at one quadrature point (FORMULATION F2, F6), Warp.

One thread per (element, quadrature point).  Strain variables
q = (a11, a22, a12, b11, b22, b12); their first variations for control point A
form the 6x3 matrix D_A; the tangent block of a pair (A, B) is
D_A^T Psi_qq D_B + sum_p Psi_q[p] d2 q_p/du_A du_B.  Contributions go by
atomic add straight into the fixed CSR pattern (row pointer per dof, neighbour
slot per element node pair).
"""
import warp as wp

from .types import f64, mat33, mat43, mat53, mat63, mat87, nd1, nd2, nd3, nd4, ni1, ni2, ni3, vec3, vec4, vec6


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
def metrics(geo: mat53) -> mat43:
    """Rows: unit normal n, metric (a11, a22, a12), curvature (b11, b22, b12), (|a1 x a2|, 0, 0)."""
    a1 = vec3(geo[0, 0], geo[0, 1], geo[0, 2])
    a2 = vec3(geo[1, 0], geo[1, 1], geo[1, 2])
    a3 = wp.cross(a1, a2)
    jac = wp.length(a3)
    n = a3 / jac
    out = mat43()
    for i in range(3):
        out[0, i] = n[i]
        out[2, i] = wp.dot(vec3(geo[2 + i, 0], geo[2 + i, 1], geo[2 + i, 2]), n)
    out[3, 0] = jac
    out[1, 0] = wp.dot(a1, a1)
    out[1, 1] = wp.dot(a2, a2)
    out[1, 2] = wp.dot(a1, a2)
    return out


@wp.func
def dry_reference(ref: nd3, wq: nd2, e: int, g: int, lam0: f64) -> mat33:
    """Dry reference data at (e, g) (F3): rows A_hat = A / lam0^2, B_hat = B / lam0 and
    (w, 0, 0) with w = Gauss weight x dry area density |A1 x A2| / lam0^2."""
    out = mat33()
    for i in range(3):
        out[0, i] = ref[e, g, i] / (lam0 * lam0)
        out[1, i] = ref[e, g, 3 + i] / lam0
    out[2, 0] = wq[e, g] * ref[e, g, 6] / (lam0 * lam0)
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
def dof_slot(rowptr: ni1, kpos: ni3, conn: ni2, e: int, a: int, b: int, i: int, blk: int) -> int:
    """CSR data index of (row blk*A+i, column blk*B) for the node pair (a, b) of element e."""
    return rowptr[blk * conn[e, a] + i] + blk * kpos[e, a, b]


@wp.func
def bending_resultant(geo: mat53, n: vec3, P: mat87) -> vec4:
    """H = sum_p (dPsi/db_p) x_,p split into its tangential part H_t (xyz) and H . n (w)."""
    H = P[0, 3] * vec3(geo[2, 0], geo[2, 1], geo[2, 2]) + P[0, 4] * vec3(geo[3, 0], geo[3, 1], geo[3, 2]) \
        + P[0, 5] * vec3(geo[4, 0], geo[4, 1], geo[4, 2])
    Hn = wp.dot(H, n)
    Ht = H - Hn * n
    return vec4(Ht[0], Ht[1], Ht[2], Hn)


@wp.func
def node_frame(geo: mat53, n: vec3, jac: f64, Hr: vec4, P: mat87, dR: nd4, ddR: nd4,
               e: int, g: int, a: int) -> mat43:
    """Per-node pieces of the second variation: rows v_A = N_A,2 a_1 - N_A,1 a_2, n x v_A,
    H_t x v_A / j, and (M_A = sum_p Psi_b_p N_A,p, N_A,1, N_A,2)."""
    N1 = dR[e, g, a, 0]
    N2 = dR[e, g, a, 1]
    v = N2 * vec3(geo[0, 0], geo[0, 1], geo[0, 2]) - N1 * vec3(geo[1, 0], geo[1, 1], geo[1, 2])
    nv = wp.cross(n, v)
    hv = wp.cross(vec3(Hr[0], Hr[1], Hr[2]), v) / jac
    M = P[0, 3] * ddR[e, g, a, 0] + P[0, 4] * ddR[e, g, a, 1] + P[0, 5] * ddR[e, g, a, 2]
    return mat43(v[0], v[1], v[2], nv[0], nv[1], nv[2], hv[0], hv[1], hv[2], M, N1, N2)


@wp.func
def pair_tangent(SA: mat63, DB: mat63, FA: mat43, FB: mat43, P: mat87, n: vec3, jac: f64,
                 Hr: vec4) -> mat33:
    """Mechanical tangent block (A, B): D_A^T Psi_qq D_B (SA = Psi_qq D_A) plus the second
    variations of a and b weighted by Psi_q (docs/kernels.md)."""
    Pn = wp.identity(n=3, dtype=f64) - wp.outer(n, n)
    va = vec3(FA[0, 0], FA[0, 1], FA[0, 2])
    vb = vec3(FB[0, 0], FB[0, 1], FB[0, 2])
    TA = skew(va)
    dnA = Pn @ TA / jac
    dnB = Pn @ skew(vb) / jac
    Ma = FA[3, 0]
    N1a = FA[3, 1]
    N2a = FA[3, 2]
    Mb = FB[3, 0]
    N1b = FB[3, 1]
    N2b = FB[3, 2]
    cab = N1a * N2b - N2a * N1b
    two = f64(2.0)
    smem = two * P[0, 0] * N1a * N1b + two * P[0, 1] * N2a * N2b + P[0, 2] * (N1a * N2b + N2a * N1b)
    Ht = vec3(Hr[0], Hr[1], Hr[2])
    Kab = wp.transpose(SA) @ DB
    Kab += smem * wp.identity(n=3, dtype=f64) + Ma * dnB + Mb * wp.transpose(dnA)
    Kab += (-cab * skew(Ht) - Hr[3] * (wp.transpose(TA) @ dnB)
            - wp.outer(vec3(FA[1, 0], FA[1, 1], FA[1, 2]), vec3(FB[2, 0], FB[2, 1], FB[2, 2]))
            - wp.outer(vec3(FA[2, 0], FA[2, 1], FA[2, 2]), vec3(FB[1, 0], FB[1, 1], FB[1, 2]))) / jac
    return Kab


@wp.func
def hessian_times(P: mat87, DA: mat63) -> mat63:
    """Psi_qq D_A (rows 1..6, columns 0..5 of the packed derivatives)."""
    SA = mat63()
    for p in range(6):
        for i in range(3):
            for r in range(6):
                SA[p, i] += P[1 + p, r] * DA[r, i]
    return SA


def make_shell_kernel(integrate):
    """Close the element kernel over one thickness-integrated law."""

    @wp.kernel(module="unique")
    def assemble_shell(x: nd2, conn: ni2, dR: nd4, ddR: nd4, wq: nd2, ref: nd3, phi: nd2,
                       prm: nd1, sq: nd2, Td: f64, lam0: f64, want_K: int,
                       rowptr: ni1, kpos: ni3, R: nd1, K: nd1):
        e, g = wp.tid()
        geo = surface_geometry(x, conn, dR, ddR, e, g)
        mt = metrics(geo)
        n = vec3(mt[0, 0], mt[0, 1], mt[0, 2])
        aq = vec3(mt[1, 0], mt[1, 1], mt[1, 2])
        bq = vec3(mt[2, 0], mt[2, 1], mt[2, 2])
        jac = mt[3, 0]
        dry = dry_reference(ref, wq, e, g, lam0)
        Ah = vec3(dry[0, 0], dry[0, 1], dry[0, 2])
        Bh = vec3(dry[1, 0], dry[1, 1], dry[1, 2])
        w = dry[2, 0]
        mp = vec4(prm[0], prm[1], prm[2], prm[3])
        P = integrate(aq, bq, Ah, Bh, phi[e, g], Td, mp, sq)
        Hr = bending_resultant(geo, n, P)
        for a in range(conn.shape[1]):
            DA = node_variation(geo, n, jac, bq, dR, ddR, e, g, a)
            ra = wp.transpose(DA) @ vec6(P[0, 0], P[0, 1], P[0, 2], P[0, 3], P[0, 4], P[0, 5])
            for i in range(3):
                wp.atomic_add(R, 3 * conn[e, a] + i, w * ra[i])
            if want_K != 0:
                SA = hessian_times(P, DA)
                FA = node_frame(geo, n, jac, Hr, P, dR, ddR, e, g, a)
                for b in range(conn.shape[1]):
                    DB = node_variation(geo, n, jac, bq, dR, ddR, e, g, b)
                    FB = node_frame(geo, n, jac, Hr, P, dR, ddR, e, g, b)
                    Kab = pair_tangent(SA, DB, FA, FB, P, n, jac, Hr)
                    for i in range(3):
                        s0 = dof_slot(rowptr, kpos, conn, e, a, b, i, 3)
                        for j in range(3):
                            wp.atomic_add(K, s0 + j, w * Kab[i, j])

    return assemble_shell
