"""Per-quadrature-point solve for phi given mu (FORMULATION F5), Warp.

phi is the root of omega_phi = Psi_phi - mu C'(phi) = 0, C(phi) = T_d (1/phi - 1)/Omega, found
by safeguarded Newton inside a bracket [lo, hi] that only shrinks, to |dphi| <= 2e-15 phi
(F5 asks 1e-13; near the dry state 1 - phi ~ 1e-3 carries the signal, hence tighter).  A trial phi at which the
metric g(s) = a - 2 T~(phi) s b is not positive definite at a thickness Gauss point is
inadmissible and counts as "phi too small".  Also: point kernels that evaluate the packed
derivatives and the local solve on arrays of point states (tests, output).
"""
import warp as wp

from .types import f64, nd1, nd2, nd3, vec3, vec4

PHI_RTOL = wp.constant(f64(2e-15))
MAX_ITER = wp.constant(200)


@wp.func
def admissible(a: vec3, b: vec3, phi: f64, Td: f64, sq: nd2) -> int:
    """1 if g(s) = a - 2 T~ s b is positive definite at every thickness Gauss point."""
    Tsw = Td * wp.pow(phi, f64(-1.0) / f64(3.0))
    ok = int(1)
    for k in range(sq.shape[1]):
        g = a - f64(2.0) * Tsw * sq[0, k] * b
        if g[0] <= f64(0.0) or g[0] * g[1] - g[2] * g[2] <= f64(0.0):
            ok = 0
    return ok


def make_local_solve(integrate):
    """Close the local phi solve over one thickness-integrated law."""

    @wp.func
    def solve_phi(a: vec3, b: vec3, A: vec3, B: vec3, mu: f64, phi0: f64, Td: f64, Omega: f64,
                  prm: vec4, sq: nd2) -> vec3:
        """Returns (phi, iterations, 1 if an admissible root was found else 0)."""
        lo = f64(0.0)
        hi = f64(1.0)
        phi = wp.min(wp.max(phi0, f64(1e-8)), f64(1.0) - f64(1e-15))
        done = int(0)
        it = int(0)
        while it < MAX_ITER and done == 0:
            it += 1
            step_ok = int(0)
            if admissible(a, b, phi, Td, sq) == 1:
                P = integrate(a, b, A, B, phi, Td, prm, sq)
                c1 = -Td / (Omega * phi * phi)
                c2 = f64(2.0) * Td / (Omega * phi * phi * phi)
                r = P[0, 6] - mu * c1
                drr = P[7, 6] - mu * c2
                if r > f64(0.0):
                    hi = phi
                else:
                    lo = phi
                if drr > f64(0.0):
                    new = phi - r / drr
                    if new > lo and new < hi:
                        if wp.abs(new - phi) <= PHI_RTOL * phi:
                            done = 1
                        phi = new
                        step_ok = 1
            else:
                lo = phi
            if done == 0 and step_ok == 0:
                phi = f64(0.5) * (lo + hi)
                if hi - lo <= PHI_RTOL * phi:
                    done = 1
                    if hi >= f64(1.0):
                        done = 2   # no admissible phi with omega_phi > 0: no root
        ok = f64(0.0)
        if done == 1:
            ok = f64(1.0)
        return vec3(phi, f64(it), ok)

    return solve_phi


def make_point_kernels(integrate, solve_phi):
    """Kernels over arrays of point states q (N, 14) = (a, b, A_hat, B_hat, phi, mu)."""

    @wp.kernel(module="unique")
    def point_derivatives(q: nd2, prm: nd1, sq: nd2, Td: f64, out: nd3):
        n = wp.tid()
        P = integrate(vec3(q[n, 0], q[n, 1], q[n, 2]), vec3(q[n, 3], q[n, 4], q[n, 5]),
                      vec3(q[n, 6], q[n, 7], q[n, 8]), vec3(q[n, 9], q[n, 10], q[n, 11]),
                      q[n, 12], Td, vec4(prm[0], prm[1], prm[2], prm[3]), sq)
        for i in range(8):
            for j in range(7):
                out[n, i, j] = P[i, j]

    @wp.kernel(module="unique")
    def point_phi(q: nd2, prm: nd1, sq: nd2, Td: f64, out: nd2):
        n = wp.tid()
        r = solve_phi(vec3(q[n, 0], q[n, 1], q[n, 2]), vec3(q[n, 3], q[n, 4], q[n, 5]),
                      vec3(q[n, 6], q[n, 7], q[n, 8]), vec3(q[n, 9], q[n, 10], q[n, 11]),
                      q[n, 13], q[n, 12], Td, prm[3], vec4(prm[0], prm[1], prm[2], prm[3]), sq)
        for i in range(3):
            out[n, i] = r[i]

    return point_derivatives, point_phi
