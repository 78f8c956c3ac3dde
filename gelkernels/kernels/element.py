"""Kirchhoff-Love shell element kinematics at one quadrature point (FORMULATION F2, F6): the
pieces the shell, gel and load kernels share; backend-neutral kernel source
(gelkernels/kernels/lang.py).

`point_frame` evaluates everything a quadrature point's kernels read of the geometry (current
and dry) once, packed in the rows of layout PF_*.  Strain variables q = (a11, a22, a12, b11,
b22, b12); their first variations for control point A form the 6x3 matrix D_A
(`node_variation`); the tangent block of a pair (A, B) is D_A^T Psi_qq D_B + sum_p Psi_q[p]
d2 q_p/du_A du_B (`pair_tangent`, docs/kernels.md).  Contributions go straight into the fixed CSR
pattern (row pointer per dof, neighbour slot per element node pair) by `scatter_add`: plain adds
in a colour's launch, atomic adds in one launch over all elements, or stores into a buffer per
(element, point) that `gather_points` (gather.py) sums into the pattern in a fixed order.  The internal
tangent is symmetric (K_BA = K_AB^T), so the element kernels evaluate `pair_tangent` for the
pairs b >= a only and add its transpose for (b, a) (`add_block`).
"""
from .lang import (NL, atomic_add, cross, dot, f64, framemat, func, layprm, length, mat33, mat43, mat53, mat63, nd1, nd2,
                   nd3, nd4, ni1, ni2, ni3, outer, qmat, transpose, vec3, vec4, vec6)
from .layout import GRAD, HESS, NPRM, PF_A, PF_AH, PF_B, PF_BH, PF_N, PF_S, Q_B


@func
def skew(v: vec3) -> mat33:
    """skew(v) w = v x w."""
    return mat33(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)


@func
def eye3() -> mat33:
    """The 3x3 identity."""
    return mat33(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


@func
def row3(M: mat53, r: int) -> vec3:
    """Row r of a 5x3 matrix as a vector."""
    return vec3(M[r, 0], M[r, 1], M[r, 2])


@func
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


@func
def metrics(geo: mat53) -> mat43:
    """Rows: unit normal n, metric (a11, a22, a12), curvature (b11, b22, b12), (|a1 x a2|, 0, 0)."""
    a1 = row3(geo, 0)
    a2 = row3(geo, 1)
    a3 = cross(a1, a2)
    jac = length(a3)
    n = a3 / jac
    out = mat43()
    for i in range(3):
        out[0, i] = n[i]
        out[2, i] = dot(row3(geo, 2 + i), n)
    out[3, 0] = jac
    out[1, 0] = dot(a1, a1)
    out[1, 1] = dot(a2, a2)
    out[1, 2] = dot(a1, a2)
    return out


@func
def dry_reference(ref: nd3, wq: nd2, e: int, g: int, lam0: f64) -> mat33:
    """Dry reference data at (e, g) (F3): rows A_hat = A / lam0^2, B_hat = B / lam0 and
    (w, 0, 0) with w = Gauss weight x dry area density |A1 x A2| / lam0^2."""
    out = mat33()
    for i in range(3):
        out[0, i] = ref[e, g, i] / (lam0 * lam0)
        out[1, i] = ref[e, g, 3 + i] / lam0
    out[2, 0] = wq[e, g] * ref[e, g, 6] / (lam0 * lam0)
    return out


@func
def point_frame(x: nd2, conn: ni2, dR: nd4, ddR: nd4, ref: nd3, wq: nd2, e: int, g: int, lam0: f64) -> framemat:
    """The point frame of quadrature point (e, g) (layout PF_*): the current mid-surface geometry
    (surface_geometry, metrics) and the dry reference data (dry_reference, F3)."""
    geo = surface_geometry(x, conn, dR, ddR, e, g)
    mt = metrics(geo)
    dry = dry_reference(ref, wq, e, g, lam0)
    out = framemat()
    for i in range(3):
        for r in range(5):
            out[r, i] = geo[r, i]
        out[PF_N, i] = mt[0, i]
        out[PF_A, i] = mt[1, i]
        out[PF_B, i] = mt[2, i]
        out[PF_AH, i] = dry[0, i]
        out[PF_BH, i] = dry[1, i]
    out[PF_S, 0] = mt[3, 0]
    out[PF_S, 1] = dry[2, 0]
    out[PF_S, 2] = 1.0 / mt[3, 0]
    return out


@func
def pf_vec(pf: framemat, r: int) -> vec3:
    """Row r of a point frame as a vector."""
    return vec3(pf[r, 0], pf[r, 1], pf[r, 2])


@func
def point_material(prm: nd3, e: int, g: int) -> layprm:
    """The material parameters of quadrature point (e, g): one row per layer (prm[e, g, l * NPRM + k])."""
    p = layprm()
    for l in range(NL):
        for k in range(NPRM):
            p[l, k] = prm[e, g, l * NPRM + k]
    return p


@func
def node_variation(pf: framemat, dR: nd4, ddR: nd4, e: int, g: int, a: int) -> mat63:
    """D_A: rows d(a11, a22, a12, b11, b22, b12)/d(u_A) (paper Eqs. 13-14)."""
    n = pf_vec(pf, PF_N)
    ij = pf[PF_S, 2]
    bq = pf_vec(pf, PF_B)
    N1 = dR[e, g, a, 0]
    N2 = dR[e, g, a, 1]
    a1 = pf_vec(pf, 0)
    a2 = pf_vec(pf, 1)
    v = N2 * a1 - N1 * a2
    D = mat63()
    for i in range(3):
        D[0, i] = 2.0 * N1 * a1[i]
        D[1, i] = 2.0 * N2 * a2[i]
        D[2, i] = N1 * a2[i] + N2 * a1[i]
    for p in range(3):
        h = pf_vec(pf, 2 + p)
        t = cross(h - bq[p] * n, v) * ij
        for i in range(3):
            D[Q_B + p, i] = ddR[e, g, a, p] * n[i] + t[i]
    return D


@func
def dof_slot(rowptr: ni1, kpos: ni3, conn: ni2, e: int, a: int, b: int, i: int, blk: int) -> int:
    """CSR data index of (row blk*A+i, column blk*B) for the node pair (a, b) of element e."""
    return rowptr[blk * conn[e, a] + i] + blk * kpos[e, a, b]


@func
def scatter_add(K: nd1, s: int, v: f64, target: int):
    """Add v at slot s of K by the schedule's target (model/assembly.py, docs/architecture.md,
    "Deterministic assembly"): 0 an atomic add into the CSR arrays; 1 a plain add (a colour's
    launch, whose threads never share an entry: no compare-and-swap loop per float64 add on
    Taichi's CPU threads); 2 a store into the point buffer, where every slot belongs to one
    (element, point) thread and is written once (`entry_slot`, `row_slot`)."""
    if target == 2:
        K[s] = v
    else:
        if target == 1:
            K[s] = K[s] + v
        else:
            atomic_add(K, s, v)


@func
def row_slot(conn: ni2, e: int, a: int, i: int, blk: int, target: int, item: int, nit: int) -> int:
    """Slot of residual row blk*A+i (A = conn[e, a]): the global row, or in the point buffer
    (target 2) the local row (blk*a+i) of point item `item` of `nit` (local-row-major, so that
    neighbouring threads write neighbouring slots)."""
    s = blk * conn[e, a] + i
    if target == 2:
        s = (blk * a + i) * nit + item
    return s


@func
def entry_slot(rowptr: ni1, kpos: ni3, conn: ni2, e: int, a: int, b: int, i: int, j: int, blk: int, target: int,
               item: int, nit: int) -> int:
    """Slot of tangent entry (row blk*A+i, column blk*B+j) of element e's node pair (a, b): the
    CSR data index (dof_slot), or in the point buffer (target 2) the local entry
    ((blk*a+i) * nen*blk + blk*b+j) of point item `item` of `nit`."""
    s = dof_slot(rowptr, kpos, conn, e, a, b, i, blk) + j
    if target == 2:
        s = ((blk * a + i) * (conn.shape[1] * blk) + blk * b + j) * nit + item
    return s


@func
def add_block(K: nd1, rowptr: ni1, kpos: ni3, conn: ni2, e: int, a: int, b: int, blk: int, Kab: mat33,
              target: int, item: int, nit: int):
    """Add the 3x3 displacement block Kab into the rows of node a, columns of node b (block size
    blk; target, item, nit: scatter_add, entry_slot)."""
    for i in range(3):
        for j in range(3):
            scatter_add(K, entry_slot(rowptr, kpos, conn, e, a, b, i, j, blk, target, item, nit), Kab[i, j], target)


@func
def bending_resultant(pf: framemat, P: qmat) -> vec4:
    """H = sum_p (dPsi/db_p) x_,p split into its tangential part H_t (xyz) and H . n (w)."""
    n = pf_vec(pf, PF_N)
    H = P[GRAD, Q_B] * pf_vec(pf, 2) + P[GRAD, Q_B + 1] * pf_vec(pf, 3) + P[GRAD, Q_B + 2] * pf_vec(pf, 4)
    Hn = dot(H, n)
    Ht = H - Hn * n
    return vec4(Ht[0], Ht[1], Ht[2], Hn)


@func
def node_frame(pf: framemat, Hr: vec4, P: qmat, dR: nd4, ddR: nd4, e: int, g: int, a: int) -> mat43:
    """Per-node pieces of the second variation: rows v_A = N_A,2 a_1 - N_A,1 a_2, n x v_A,
    H_t x v_A / j, and (M_A = sum_p Psi_b_p N_A,p, N_A,1, N_A,2)."""
    N1 = dR[e, g, a, 0]
    N2 = dR[e, g, a, 1]
    n = pf_vec(pf, PF_N)
    v = N2 * pf_vec(pf, 0) - N1 * pf_vec(pf, 1)
    nv = cross(n, v)
    hv = cross(vec3(Hr[0], Hr[1], Hr[2]), v) * pf[PF_S, 2]
    M = P[GRAD, Q_B] * ddR[e, g, a, 0] + P[GRAD, Q_B + 1] * ddR[e, g, a, 1] + P[GRAD, Q_B + 2] * ddR[e, g, a, 2]
    return mat43(v[0], v[1], v[2], nv[0], nv[1], nv[2], hv[0], hv[1], hv[2], M, N1, N2)


@func
def frame_row(F: mat43, r: int) -> vec3:
    """Row r of a node frame as a vector."""
    return vec3(F[r, 0], F[r, 1], F[r, 2])


@func
def pair_tangent(SA: mat63, DB: mat63, FA: mat43, FB: mat43, P: qmat, pf: framemat, Hr: vec4) -> mat33:
    """Mechanical tangent block (A, B) (FORMULATION F6; docs/kernels.md, "Second variations"):
    D_A^T Psi_qq D_B (SA = Psi_qq D_A) plus the second variations of a and b weighted by Psi_q,
    with M_A dn_B + M_B dn_A^T - H_n T_A^T dn_B / j expanded through dn_B = (T_B - n (n x v_B)^T)/j,
    T^T = -T, skew(a) skew(b) = b a^T - (a . b) I and skew(v_A) n = -(n x v_A): three outer
    products and one skew matrix instead of the products of 3x3 matrices (docs/kernels.md)."""
    Ma = FA[3, 0]
    N1a = FA[3, 1]
    N2a = FA[3, 2]
    Mb = FB[3, 0]
    N1b = FB[3, 1]
    N2b = FB[3, 2]
    ij = pf[PF_S, 2]
    hn = Hr[3] * ij * ij
    n = pf_vec(pf, PF_N)
    vA = frame_row(FA, 0)
    vB = frame_row(FB, 0)
    nvA = frame_row(FA, 1)
    nvB = frame_row(FB, 1)
    cab = N1a * N2b - N2a * N1b
    smem = 2.0 * P[GRAD, 0] * N1a * N1b + 2.0 * P[GRAD, 1] * N2a * N2b + P[GRAD, 2] * (N1a * N2b + N2a * N1b)
    Ht = vec3(Hr[0], Hr[1], Hr[2])
    Kab = transpose(SA) @ DB
    Kab += (smem - hn * dot(vA, vB)) * eye3() + skew((Ma * vB - Mb * vA - cab * Ht) * ij)
    Kab += (outer(nvA, hn * nvB - (frame_row(FB, 2) + Mb * n) * ij) - outer((Ma * n + frame_row(FA, 2)) * ij, nvB)
            + hn * outer(vB, vA))
    return Kab


@func
def hessian_times(P: qmat, DA: mat63) -> mat63:
    """Psi_qq D_A (rows HESS..HESS+5, columns 0..5 of the packed derivatives)."""
    SA = mat63()
    for p in range(6):
        for i in range(3):
            for r in range(6):
                SA[p, i] += P[HESS + p, r] * DA[r, i]
    return SA


@func
def strain_gradient(P: qmat) -> vec6:
    """dPsi/dq for the six strain variables (row GRAD, columns 0..5)."""
    return vec6(P[GRAD, 0], P[GRAD, 1], P[GRAD, 2], P[GRAD, 3], P[GRAD, 4], P[GRAD, 5])
