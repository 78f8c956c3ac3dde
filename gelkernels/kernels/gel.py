"""Coupled gel shell element (FORMULATION F5-F7, F5.1): unknowns (x, y, z, mu) per control point;
backend-neutral kernel source (gelkernels/kernels/lang.py).

One thread per element, its quadrature points in order: the local solve gives the layers' phi(q, mu); the
mechanical part is the shell element with the condensed Hessian
Psi_qq - Psi_qphi H^-1 Psi_phiq, H = Psi_phiphi - mu diag(C_l'') (L x L, LDL^T; one layer:
Psi_qq - Psi_qphi Psi_phiq / omega_phiphi); the chemical part is the backward-Euler balance
multiplied by dt, (C(phi) - C(phi_n)) plus dt times the diffusion with the mobility
M^ab = sum_l D_l t_l (1 - phi_l) a^ab / (Omega_l R theta phi_l) on the dry mid-surface
(C = sum_l C_l).  Both coupling blocks follow from dphi/dmu = H^-1 C' and
dphi/dq = -H^-1 Psi_phiq.  The pair loop runs over b >= a: the displacement block is symmetric
(element.pair_tangent, added transposed for (b, a)), and each node's share of the coupling blocks
(node_coupling) gives both the (a, b) and the (b, a) block.  Material parameters are per
quadrature point and layer; the phi arrays hold the layers of point (e, g) at columns g * NL + l.
"""
from .lang import (NL, f64, func, grid, kernel, lay3, lay6, laymat, layprm, layvec, mat25, mat33, mat43,
                   mat63, nd1, nd2, nd3, nd4, ni1, ni2, ni3, prmvec, qmat, transpose, vec3, vec6)
from .local_solve import integrate_frame, ldl, ldl_forward, ldl_solve, solve_phi_frame
from .layout import GRAD, HESS, PF_A, PF_S, PRM_DIFF, PRM_OMEGA, PRM_RT, PRM_TD, Q_PHI
from .element import (add_block, bending_resultant, entry_slot, hessian_times, node_frame, node_variation,
                      pair_tangent, pf_vec, point_frame, point_material, row_slot, scatter_add, strain_gradient)
from .thickness import layer_params

BLK = 4


@func
def mobility_flux(aq: vec3, m: f64, gmu: vec3) -> mat25:
    """Reference flux f = m a^-1 grad mu (2-vector, column 0) for the mobility factor m and its
    derivatives: columns 1..3 d f/d(a11, a22, a12), column 4 a^-1 grad mu (d f/d m)."""
    det = aq[0] * aq[1] - aq[2] * aq[2]
    i11 = aq[1] / det
    i22 = aq[0] / det
    i12 = -aq[2] / det
    out = mat25()
    out[0, 0] = m * (i11 * gmu[0] + i12 * gmu[1])
    out[1, 0] = m * (i12 * gmu[0] + i22 * gmu[1])
    out[0, 4] = i11 * gmu[0] + i12 * gmu[1]
    out[1, 4] = i12 * gmu[0] + i22 * gmu[1]
    ddet = vec3(aq[1], aq[0], -2.0 * aq[2])
    # d(adjugate)/da_k: a11 -> [[0,0],[0,1]], a22 -> [[1,0],[0,0]], a12 -> [[0,-1],[-1,0]]
    adj11 = vec3(0.0, 1.0, 0.0)
    adj22 = vec3(1.0, 0.0, 0.0)
    adj12 = vec3(0.0, 0.0, -1.0)
    for k in range(3):
        d11 = adj11[k] / det - i11 * ddet[k] / det
        d22 = adj22[k] / det - i22 * ddet[k] / det
        d12 = adj12[k] / det - i12 * ddet[k] / det
        out[0, 1 + k] = m * (d11 * gmu[0] + d12 * gmu[1])
        out[1, 1 + k] = m * (d12 * gmu[0] + d22 * gmu[1])
    return out


@func
def mobility_factor(mp: prmvec, dt: f64) -> f64:
    """dt D T_d / (Omega R theta): the mobility of F7 without its (1 - phi)/phi, times the step."""
    return mp[PRM_DIFF] * mp[PRM_TD] / (mp[PRM_OMEGA] * mp[PRM_RT]) * dt


@func
def layer_mobility(mp: layprm, phi: layvec, dt: f64) -> lay3:
    """Per layer l (F7, F5.1): (mob_l, m_l, dm_l/dphi_l) with mob_l = mobility_factor of its
    row and m_l = mob_l (1 - phi_l)/phi_l its share of the mobility factor."""
    out = lay3()
    for l in range(NL):
        mob = mobility_factor(layer_params(mp, l), dt)
        out[l, 0] = mob
        out[l, 1] = mob * (1.0 - phi[l]) / phi[l]
        out[l, 2] = -mob / (phi[l] * phi[l])
    return out


@func
def history_phi(arr: nd2, e: int, g: int) -> layvec:
    """The layers' phi of quadrature point (e, g) from a phi array (E, G * NL)."""
    out = layvec()
    for l in range(NL):
        out[l] = arr[e, g * NL + l]
    return out


@func
def phi_hessian(P: qmat, mu: f64, c2: layvec) -> laymat:
    """H = Psi_phiphi - mu diag(C_l''), the local solve's Jacobian (F5.1)."""
    H = laymat()
    for m in range(NL):
        for n in range(NL):
            H[m, n] = P[HESS + Q_PHI + m, Q_PHI + n]
        H[m, m] = P[HESS + Q_PHI + m, Q_PHI + m] - mu * c2[m]
    return H


@func
def strain_phi(P: qmat, p: int) -> layvec:
    """Psi_q_p phi_l for every layer l: strain variable p's row of the mixed Hessian (F5.1)."""
    out = layvec()
    for m in range(NL):
        out[m] = P[HESS + p, Q_PHI + m]
    return out


@func
def phi_by_strain(P: qmat, F: laymat) -> lay6:
    """dphi/dq = -H^-1 Psi_phiq (rows: layers; F the LDL^T factors of H, F5.1)."""
    out = lay6()
    for p in range(6):
        x = ldl_solve(F, strain_phi(P, p))
        for m in range(NL):
            out[m, p] = -x[m]
    return out


@func
def condensed(P: qmat, F: laymat) -> qmat:
    """P with Psi_qq replaced by Psi_qq - Psi_qphi H^-1 Psi_phiq = Psi_qq - sum_m v_m v_m^T / D_m,
    v = L^-1 Psi_phiq (F the LDL^T factors of H; one layer: Psi_qphi Psi_phiq / omega_phiphi)."""
    V = lay6()
    for p in range(6):
        v = ldl_forward(F, strain_phi(P, p))
        for m in range(NL):
            V[m, p] = v[m]
    Pc = P
    for p in range(6):
        for r in range(6):
            acc = P[HESS + p, r]
            for m in range(NL):
                acc -= V[m, p] * V[m, r] / F[m, m]
            Pc[HESS + p, r] = acc
    return Pc


@func
def point_mu(mu: nd1, conn: ni2, Rb: nd3, dR: nd4, e: int, g: int) -> vec3:
    """The chemical potential at quadrature point (e, g) and its parametric gradient (mu, mu_,1, mu_,2)."""
    out = vec3(0.0, 0.0, 0.0)
    for a in range(conn.shape[1]):
        A = conn[e, a]
        out[0] += Rb[e, g, a] * mu[A]
        out[1] += dR[e, g, a, 0] * mu[A]
        out[2] += dR[e, g, a, 1] * mu[A]
    return out


@func
def phi_column(P: qmat, m: int) -> vec6:
    """Psi_qphi_m for the six strain variables (column Q_PHI + m of the Hessian rows)."""
    return vec6(P[HESS, Q_PHI + m], P[HESS + 1, Q_PHI + m], P[HESS + 2, Q_PHI + m], P[HESS + 3, Q_PHI + m],
                P[HESS + 4, Q_PHI + m], P[HESS + 5, Q_PHI + m])


@func
def layer_storage(mp: layprm, phi: layvec, phin: layvec) -> lay3:
    """Per layer l (F3, F5.1): (C_l'(phi_l), C_l''(phi_l), C_l(phi_l) - C_l(phi_n,l)),
    C_l = t_l (1/phi_l - 1)/Omega_l."""
    out = lay3()
    for l in range(NL):
        Td = mp[l, PRM_TD]
        Omega = mp[l, PRM_OMEGA]
        out[l, 0] = -Td / (Omega * phi[l] * phi[l])
        out[l, 1] = 2.0 * Td / (Omega * phi[l] * phi[l] * phi[l])
        out[l, 2] = Td * (1.0 / phi[l] - 1.0) / Omega - Td * (1.0 / phin[l] - 1.0) / Omega
    return out


@func
def layer_column(t: lay3, c: int) -> layvec:
    """Column c of a per-layer table (layer_storage, layer_mobility) as a layer vector."""
    out = layvec()
    for l in range(NL):
        out[l] = t[l, c]
    return out


@func
def layer_total(t: lay3, c: int) -> f64:
    """Column c of a per-layer table summed over the layers (the solvent change of F3, the
    mobility factor of F7)."""
    out = 0.0
    for l in range(NL):
        out += t[l, c]
    return out


@func
def node_coupling(P: qmat, DA: mat63, Na: f64, ga: vec3, c1: layvec, mobs: lay3, fl: mat25, dphi_dmu: layvec,
                  dphi_dq: lay6) -> mat43:
    """Node A's share of the coupling blocks (F5-F7, F5.1): with r_l = d(residual_mu,A)/d phi_l
    (storage and mobility) and d(residual_x,A)/d phi_l = D_A^T Psi_qphi_l, rows 0-1 the 6-vector
    u_A = sum_l r_l dphi_l/dq + d(residual_mu,A)/d(a11, a22, a12) (K_mu x of (A, B) = D_B^T u_A),
    row 2 x_A = sum_l D_A^T Psi_qphi_l dphi_l/dmu (K_x mu of (A, B) = x_A N_B) and row 3
    (s_A = sum_l r_l dphi_l/dmu, 0, 0) (K_mu mu of (A, B) = s_A N_B + the mobility block)."""
    u = vec6(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    xa = vec3(0.0, 0.0, 0.0)
    sa = 0.0
    for k in range(3):
        u[k] = ga[0] * fl[0, 1 + k] + ga[1] * fl[1, 1 + k]
    for l in range(NL):
        r = Na * c1[l] + ga[0] * (mobs[l, 2] * fl[0, 4]) + ga[1] * (mobs[l, 2] * fl[1, 4])
        xa += (transpose(DA) @ phi_column(P, l)) * dphi_dmu[l]
        sa += r * dphi_dmu[l]
        for p in range(6):
            u[p] += r * dphi_dq[l, p]
    return mat43(u[0], u[1], u[2], u[3], u[4], u[5], xa[0], xa[1], xa[2], sa, 0.0, 0.0)


@func
def add_gel_block(K: nd1, rowptr: ni1, kpos: ni3, conn: ni2, e: int, a: int, b: int, w: f64, Kab: mat33,
                  DB: mat63, CA: mat43, Nb: f64, mob: f64, target: int, item: int, nit: int):
    """Add the 4x4 block of the pair (a, b), weight w: K_xx = Kab (weighted), K_x mu = w x_A N_B,
    K_mu x = w D_B^T u_A, K_mu mu = w s_A N_B + mob (weighted; CA = node_coupling of a; target,
    item, nit: element.scatter_add, element.entry_slot)."""
    add_block(K, rowptr, kpos, conn, e, a, b, BLK, Kab, target, item, nit)
    for i in range(3):
        scatter_add(K, entry_slot(rowptr, kpos, conn, e, a, b, i, 3, BLK, target, item, nit), w * CA[2, i] * Nb,
                    target)
    mux = transpose(DB) @ vec6(CA[0, 0], CA[0, 1], CA[0, 2], CA[1, 0], CA[1, 1], CA[1, 2])
    for j in range(3):
        scatter_add(K, entry_slot(rowptr, kpos, conn, e, a, b, 3, j, BLK, target, item, nit), w * mux[j], target)
    scatter_add(K, entry_slot(rowptr, kpos, conn, e, a, b, 3, 3, BLK, target, item, nit), w * CA[3, 0] * Nb + mob,
                target)


@kernel
def assemble_gel(x: nd2, mu: nd1, conn: ni2, Rb: nd3, dR: nd4, ddR: nd4, wq: nd2, ref: nd3,
                 phi_n: nd2, phi_it: nd2, status: nd2, prm: nd3, sq: nd2, lam0: f64,
                 dt: f64, want_K: int, rowptr: ni1, kpos: ni3, R: nd1, K: nd1,
                 elems: ni1, split: int, target: int):
    """Residual and (want_K != 0) tangent of the coupled (x, mu) gel shell (F5-F7, F5.1), added into
    R, K by `target` (element.scatter_add; threads, points and items as shell.assemble_shell);
    phi_it (warm start in, solution out; E x G * NL) and status (1 solved, 0 no admissible root)
    per point."""
    for t in grid(elems.shape[0] * split):
        e = elems[t % elems.shape[0]]
        nit = elems.shape[0] * split
        for k in range(wq.shape[1] // split):
            g = t // elems.shape[0] + k
            pf = point_frame(x, conn, dR, ddR, ref, wq, e, g, lam0)
            w = pf[PF_S, 1]
            mp = point_material(prm, e, g)
            mu3 = point_mu(mu, conn, Rb, dR, e, g)
            mu_h = mu3[0]
            gmu = vec3(mu3[1], mu3[2], 0.0)
            sol = solve_phi_frame(pf, mu_h, history_phi(phi_it, e, g), mp, sq)
            phi = layvec()
            for l in range(NL):
                phi[l] = sol[l]
                phi_it[e, g * NL + l] = sol[l]
            status[e, g] = sol[NL + 1]
            P = integrate_frame(pf, phi, mp, sq)
            cs = layer_storage(mp, phi, history_phi(phi_n, e, g))
            c1 = layer_column(cs, 0)
            c2 = layer_column(cs, 1)
            storage = layer_total(cs, 2)
            F = ldl(phi_hessian(P, mu_h, c2))
            dphi_dmu = ldl_solve(F, c1)
            Pc = condensed(P, F)                           # condensed Hessian (F5, F5.1) in place of Psi_qq
            dphi_dq = phi_by_strain(P, F)
            mobs = layer_mobility(mp, phi, dt)
            m_pt = layer_total(mobs, 1)                    # mobility factor and a^-1 (F7)
            aq = pf_vec(pf, PF_A)
            fl = mobility_flux(aq, m_pt, gmu)
            ainv = vec3(aq[1], aq[0], -aq[2]) / (aq[0] * aq[1] - aq[2] * aq[2])
            Hr = bending_resultant(pf, P)
            for a in range(conn.shape[1]):
                DA = node_variation(pf, dR, ddR, e, g, a)
                ra = transpose(DA) @ strain_gradient(P)
                for i in range(3):
                    scatter_add(R, row_slot(conn, e, a, i, BLK, target, t, nit), w * ra[i], target)
                Na = Rb[e, g, a]
                ga = vec3(dR[e, g, a, 0], dR[e, g, a, 1], 0.0)
                scatter_add(R, row_slot(conn, e, a, 3, BLK, target, t, nit),
                            w * (Na * storage + ga[0] * fl[0, 0] + ga[1] * fl[1, 0]), target)
                if want_K != 0:
                    SA = hessian_times(Pc, DA)
                    FA = node_frame(pf, Hr, P, dR, ddR, e, g, a)
                    CA = node_coupling(P, DA, Na, ga, c1, mobs, fl, dphi_dmu, dphi_dq)
                    for b in range(a, conn.shape[1]):            # the pair (b, a) with it
                        DB = node_variation(pf, dR, ddR, e, g, b)
                        FB = node_frame(pf, Hr, P, dR, ddR, e, g, b)
                        Nb = Rb[e, g, b]
                        gb = vec3(dR[e, g, b, 0], dR[e, g, b, 1], 0.0)
                        Kab = w * pair_tangent(SA, DB, FA, FB, P, pf, Hr)
                        # the mobility block ga . M gb of K_mu mu, symmetric in (a, b)
                        mob = w * m_pt * (ga[0] * (ainv[0] * gb[0] + ainv[2] * gb[1])
                                          + ga[1] * (ainv[2] * gb[0] + ainv[1] * gb[1]))
                        add_gel_block(K, rowptr, kpos, conn, e, a, b, w, Kab, DB, CA, Nb, mob, target, t, nit)
                        if b > a:
                            CB = node_coupling(P, DB, Nb, gb, c1, mobs, fl, dphi_dmu, dphi_dq)
                            add_gel_block(K, rowptr, kpos, conn, e, b, a, w, transpose(Kab), DA, CB, Na, mob,
                                          target, t, nit)
