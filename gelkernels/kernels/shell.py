"""Kirchhoff-Love shell element: residual and tangent at one quadrature point (FORMULATION F2,
F4, F6); backend-neutral kernel source (gelkernels/kernels/lang.py).

One thread per element running its quadrature points in order (split = 1), or one thread per
(element, point) (split = the points per element: the point-buffer schedule, model/assembly.py).  Strain variables q = (a11, a22, a12,
b11, b22, b12); their first variations for control point A form the 6x3 matrix D_A
(element.node_variation); the tangent block of a pair (A, B) is D_A^T Psi_qq D_B + sum_p Psi_q[p]
d2 q_p/du_A du_B (element.pair_tangent, docs/kernels.md), evaluated for b >= a and added
transposed for (b, a).  Contributions go straight into the fixed CSR pattern (row pointer per
dof, neighbour slot per element node pair) by element.scatter_add, or into the point buffer
(target 2) that gather.gather_points sums into the pattern.  The material parameters are per
quadrature point and layer (prm[e, g, l * NPRM + PRM_*]); phi is fixed per point and layer
(phi[e, g * NL + l]).
"""
from .element import (add_block, bending_resultant, hessian_times, node_frame, node_variation, pair_tangent,
                      point_frame, point_material, row_slot, scatter_add, strain_gradient)
from .lang import f64, grid, kernel, nd1, nd2, nd3, nd4, ni1, ni2, ni3, transpose
from .layout import PF_S
from .gel import history_phi
from .local_solve import integrate_frame


@kernel
def assemble_shell(x: nd2, conn: ni2, dR: nd4, ddR: nd4, wq: nd2, ref: nd3, phi: nd2, prm: nd3, sq: nd2,
                   lam0: f64, want_K: int, rowptr: ni1, kpos: ni3, R: nd1, K: nd1,
                   elems: ni1, split: int, target: int):
    """Residual and (want_K != 0) tangent of the shell at fixed phi (F2, F4, F6), added into R, K
    by `target` (element.scatter_add): thread t runs element elems[t % n] (n = elems.shape[0])
    and its points t // n + k, k < G / split (split 1: all G points; split G: point t // n,
    item t of the point buffer's n G)."""
    for t in grid(elems.shape[0] * split):
        e = elems[t % elems.shape[0]]
        nit = elems.shape[0] * split                  # point items of the launch (split = G)
        for k in range(wq.shape[1] // split):
            g = t // elems.shape[0] + k
            pf = point_frame(x, conn, dR, ddR, ref, wq, e, g, lam0)
            w = pf[PF_S, 1]
            P = integrate_frame(pf, history_phi(phi, e, g), point_material(prm, e, g), sq)
            Hr = bending_resultant(pf, P)
            for a in range(conn.shape[1]):
                DA = node_variation(pf, dR, ddR, e, g, a)
                ra = transpose(DA) @ strain_gradient(P)
                for i in range(3):
                    scatter_add(R, row_slot(conn, e, a, i, 3, target, t, nit), w * ra[i], target)
                if want_K != 0:
                    SA = hessian_times(P, DA)
                    FA = node_frame(pf, Hr, P, dR, ddR, e, g, a)
                    for b in range(a, conn.shape[1]):           # K_ba = K_ab^T (element.pair_tangent)
                        DB = node_variation(pf, dR, ddR, e, g, b)
                        FB = node_frame(pf, Hr, P, dR, ddR, e, g, b)
                        Kab = w * pair_tangent(SA, DB, FA, FB, P, pf, Hr)
                        add_block(K, rowptr, kpos, conn, e, a, b, 3, Kab, target, t, nit)
                        if b > a:
                            add_block(K, rowptr, kpos, conn, e, b, a, 3, transpose(Kab), target, t, nit)
