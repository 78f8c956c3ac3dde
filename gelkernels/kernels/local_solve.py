"""Per-quadrature-point solve for the layers' phi given mu (FORMULATION F5, F5.1); backend-neutral
kernel source (gelkernels/kernels/lang.py).

phi = (phi_0..phi_{L-1}) is the root of omega_phi_l = Psi_phi_l - mu C_l'(phi_l) = 0 for every layer
l, C_l(phi_l) = t_l (1/phi_l - 1)/Omega_l (one layer: the scalar F5 solve). Safeguarded Newton on
the L x L system H dphi = -omega_phi, H = Psi_phiphi - mu diag(C_l'') (LDL^T, `ldl`), with a bracket
[lo_l, hi_l] per layer from the sign of omega_phi_l linearised at the other layers' Newton values
(omega_phi_l + sum_{n != l} H_ln dphi_n, which has the sign of -dphi_l; one layer: omega_phi): a
component whose Newton value leaves its bracket, or every component when H is not positive definite,
is bisected instead (a Newton step at round-off, below, is taken wherever it lands: at a root phi
has just become a bracket end, and a step below half an ulp rounds onto it; bisecting there cost
up to 50 iterations of a point warm-started at its root). With one layer (and in flat states, where the layers decouple) the brackets
only shrink; otherwise a layer's bracket, found at the other layers' old phi, is widened after each
iteration by twice the first-order shift of its root, sum_n |H_mn/H_mm| |dphi_n|. Converged when
every component took a Newton step of |dphi_l| <= 2e-15 phi_l or has a collapsed bracket (F5 asks
1e-13; near the dry state 1 - phi ~ 1e-3 carries the signal, hence tighter). A trial phi at which
the metric g(z) = a - 2 z b is not positive definite at a thickness Gauss point of any layer, or at
which a layer's energy is not finite (`law_domain`), is inadmissible and counts as "phi too small"
in every layer. Also: the LDL^T helpers the condensation uses (gel.py, sensitivity.py) and point
kernels that evaluate the packed derivatives and the local solve on arrays of point states (tests,
output).
"""
from .element import pf_vec
from .lang import (NL, abs, f64, framemat, func, grid, kernel, law_domain, laymat, layprm, layvec, max, min, nd2,
                   nd3, qmat, solvec, vec3)
from .layout import (GRAD, HESS, LG_TSW, LG_ZC, LG_ZETA, NPRM, PF_A, PF_AH, PF_B, PF_BH, PRM_OMEGA, PRM_TD, Q_PHI,
                     NST, ST_A, ST_AH, ST_B, ST_BH, ST_MU, ST_PHI)
from .thickness import integrate, layer_geometry, layer_params

PHI_RTOL = 2e-15
MAX_ITER = 200


@func
def ldl(H: laymat) -> laymat:
    """LDL^T of a symmetric L x L matrix without pivoting: D on the diagonal, the unit lower
    factor below it (one layer: H itself)."""
    F = laymat()
    for i in range(NL):
        for j in range(NL):
            if j <= i:
                v = H[i, j]
                for k in range(NL):
                    if k < j:
                        v -= F[i, k] * F[j, k] * F[k, k]
                if j == i:
                    F[i, i] = v
                else:
                    F[i, j] = v / F[j, j]
    return F


@func
def ldl_positive(F: laymat) -> int:
    """1 if every pivot of the LDL^T factors is positive (the matrix is positive definite)."""
    ok = 1
    for i in range(NL):
        if F[i, i] <= 0.0:
            ok = 0
    return ok


@func
def ldl_forward(F: laymat, r: layvec) -> layvec:
    """L^-1 r for the unit lower factor of `ldl`."""
    y = r
    for i in range(NL):
        for k in range(NL):
            if k < i:
                y[i] -= F[i, k] * y[k]
    return y


@func
def ldl_solve(F: laymat, r: layvec) -> layvec:
    """H^-1 r from the LDL^T factors F of H (one layer: r / H)."""
    x = ldl_forward(F, r)
    for i in range(NL):
        x[i] = x[i] / F[i, i]
    for ii in range(NL):
        for k in range(NL):
            if k > NL - 1 - ii:
                x[NL - 1 - ii] -= F[k, NL - 1 - ii] * x[k]
    return x


@func
def admissible(a: vec3, b: vec3, A: vec3, B: vec3, phi: layvec, lp: layprm, sq: nd2) -> int:
    """1 if g(z) = a - 2 z b is positive definite and the law finite at every thickness point of
    every layer (F5, F4.1)."""
    geo = layer_geometry(phi, lp)
    ok = 1
    for l in range(NL):
        t = lp[l, PRM_TD]
        pl = layer_params(lp, l)
        for k in range(sq.shape[1]):
            g = a - 2.0 * (geo[l, LG_ZC] + geo[l, LG_TSW] * sq[0, k]) * b
            if g[0] <= 0.0 or g[0] * g[1] - g[2] * g[2] <= 0.0:
                ok = 0
            elif law_domain(g, A - 2.0 * (geo[l, LG_ZETA] + t * sq[0, k]) * B, phi[l], pl) <= 0.0:
                ok = 0
    return ok


@func
def solve_phi(a: vec3, b: vec3, A: vec3, B: vec3, mu: f64, phi0: layvec, lp: layprm, sq: nd2) -> solvec:
    """Returns (phi_0..phi_{L-1}, iterations, 1 if an admissible root was found else 0)."""
    lo = layvec()
    hi = layvec()
    phi = layvec()
    for m in range(NL):
        hi[m] = 1.0
        phi[m] = min(max(phi0[m], 1e-8), 1.0 - 1e-15)
    done = 0
    it = 0
    while it < MAX_ITER and done == 0:
        it += 1
        newton = layvec()            # 1 where the Newton value was taken
        conv = layvec()              # 1 where it was taken and the step was at round-off
        coup = laymat()              # |H_mn / H_mm| (m != n): how far the root of layer m moves with phi_n
        old = phi
        if admissible(a, b, A, B, phi, lp, sq) == 1:
            P = integrate(a, b, A, B, phi, lp, sq)
            r = layvec()
            H = laymat()
            for m in range(NL):
                Td = lp[m, PRM_TD]
                Omega = lp[m, PRM_OMEGA]
                c1 = -Td / (Omega * phi[m] * phi[m])
                c2 = 2.0 * Td / (Omega * phi[m] * phi[m] * phi[m])
                r[m] = P[GRAD, Q_PHI + m] - mu * c1
                for n in range(NL):
                    H[m, n] = P[HESS + Q_PHI + m, Q_PHI + n]
                H[m, m] = P[HESS + Q_PHI + m, Q_PHI + m] - mu * c2
            F = ldl(H)
            pd = ldl_positive(F)
            d = layvec()
            if pd == 1:
                d = ldl_solve(F, -r)
            for m in range(NL):
                # the sign of layer m's residual with the other layers at their Newton values
                # (H positive definite; else at their present values): one layer, omega_phi
                rho = r[m]
                for n in range(NL):
                    if n != m:
                        if pd == 1:
                            rho += H[m, n] * d[n]
                        if H[m, m] != 0.0:
                            coup[m, n] = abs(H[m, n] / H[m, m])
                if rho > 0.0:
                    hi[m] = phi[m]
                else:
                    lo[m] = phi[m]
            if pd == 1:
                for m in range(NL):
                    new = phi[m] + d[m]
                    if abs(new - phi[m]) <= PHI_RTOL * phi[m]:
                        # a step at round-off is converged even where it does not land strictly
                        # inside the bracket: at a root, phi itself just became a bracket end
                        # and a step below half an ulp rounds to it
                        conv[m] = 1.0
                        phi[m] = new
                        newton[m] = 1.0
                    elif new > lo[m] and new < hi[m]:
                        phi[m] = new
                        newton[m] = 1.0
        else:
            for m in range(NL):
                lo[m] = phi[m]
        for m in range(NL):
            if newton[m] == 0.0:
                phi[m] = 0.5 * (lo[m] + hi[m])
        # a layer's bracket was found at the other layers' old phi: widen it by (twice) the first-
        # order shift of its root, sum_n |H_mn / H_mm| |dphi_n| (nothing for one layer or flat states)
        for m in range(NL):
            shift = 0.0
            for n in range(NL):
                if n != m:
                    shift += 2.0 * coup[m, n] * abs(phi[n] - old[n])
            if shift > 0.0:
                lo[m] = max(lo[m] - shift, 0.0)
                hi[m] = min(hi[m] + shift, 1.0)
        finished = 1
        beyond = 0
        for m in range(NL):
            if newton[m] == 0.0:
                if hi[m] - lo[m] <= PHI_RTOL * phi[m]:
                    if hi[m] >= 1.0:
                        beyond = 1   # no admissible phi with omega_phi > 0: no root
                else:
                    finished = 0
            elif conv[m] == 0.0:
                finished = 0
        if finished == 1:
            done = 1
            if beyond == 1:
                done = 2
    out = solvec()
    for m in range(NL):
        out[m] = phi[m]
    out[NL] = f64(it)
    if done == 1:
        out[NL + 1] = 1.0
    return out


@func
def integrate_frame(pf: framemat, phi: layvec, lp: layprm, sq: nd2) -> qmat:
    """integrate() at a point frame (element.point_frame: current and dry metric and curvature)."""
    return integrate(pf_vec(pf, PF_A), pf_vec(pf, PF_B), pf_vec(pf, PF_AH), pf_vec(pf, PF_BH), phi, lp, sq)


@func
def solve_phi_frame(pf: framemat, mu: f64, phi0: layvec, lp: layprm, sq: nd2) -> solvec:
    """solve_phi() at a point frame."""
    return solve_phi(pf_vec(pf, PF_A), pf_vec(pf, PF_B), pf_vec(pf, PF_AH), pf_vec(pf, PF_BH), mu, phi0, lp, sq)


@func
def point_params(prm: nd2, n: int) -> layprm:
    """Row n of a (N, NL * NPRM) parameter table as the layers' parameter rows."""
    p = layprm()
    for l in range(NL):
        for k in range(NPRM):
            p[l, k] = prm[n, l * NPRM + k]
    return p


@func
def state_phi(q: nd2, n: int) -> layvec:
    """The layers' phi of point state n (column ST_PHI, then NST + l - 1 for layers l >= 1)."""
    phi = layvec()
    phi[0] = q[n, ST_PHI]
    for l in range(NL):
        if l > 0:
            phi[l] = q[n, NST + l - 1]
    return phi


@kernel
def point_derivatives(q: nd2, prm: nd2, sq: nd2, out: nd3):
    """Packed derivatives of the thickness-integrated Psi at point states q (N, NST + NL - 1)."""
    for n in grid(q.shape[0]):
        P = integrate(vec3(q[n, ST_A], q[n, ST_A + 1], q[n, ST_A + 2]), vec3(q[n, ST_B], q[n, ST_B + 1], q[n, ST_B + 2]),
                      vec3(q[n, ST_AH], q[n, ST_AH + 1], q[n, ST_AH + 2]),
                      vec3(q[n, ST_BH], q[n, ST_BH + 1], q[n, ST_BH + 2]), state_phi(q, n), point_params(prm, n), sq)
        for i in range(HESS + Q_PHI + NL):
            for j in range(Q_PHI + NL):
                out[n, i, j] = P[i, j]


@kernel
def point_phi(q: nd2, prm: nd2, sq: nd2, out: nd2):
    """Local phi solve at point states q (N, NST + NL - 1): (phi_0..phi_{L-1}, iterations,
    converged) per row."""
    for n in grid(q.shape[0]):
        r = solve_phi(vec3(q[n, ST_A], q[n, ST_A + 1], q[n, ST_A + 2]), vec3(q[n, ST_B], q[n, ST_B + 1], q[n, ST_B + 2]),
                      vec3(q[n, ST_AH], q[n, ST_AH + 1], q[n, ST_AH + 2]),
                      vec3(q[n, ST_BH], q[n, ST_BH + 1], q[n, ST_BH + 2]), q[n, ST_MU], state_phi(q, n),
                      point_params(prm, n), sq)
        for i in range(NL + 2):
            out[n, i] = r[i]
