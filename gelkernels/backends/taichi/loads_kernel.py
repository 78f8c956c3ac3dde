"""Surface loads (FORMULATION F6), Taichi: follower pressure on the current surface with its
load stiffness, and a dead body force per unit initial area.

Adds -F_ext to the residual and -dF_ext/du to the tangent (R = F_int - F_ext).
Positive pressure acts along n = a_1 x a_2 / |a_1 x a_2|.
"""
import taichi as ti

from .shell_kernel import dof_slot, skew, surface_geometry
from .types import f64, nd1, nd2, nd3, nd4, ni1, ni2, ni3, vec3


@ti.kernel
def assemble_surface_loads(x: nd2, conn: ni2, Rb: nd3, dR: nd4, ddR: nd4, wq: nd2, ref: nd3,
                           pressure: f64, fx: f64, fy: f64, fz: f64, want_K: int,
                           rowptr: ni1, kpos: ni3, R: nd1, K: nd1):
    for e, g in ti.ndrange(conn.shape[0], wq.shape[1]):
        geo = surface_geometry(x, conn, dR, ddR, e, g)
        a1 = vec3(geo[0, 0], geo[0, 1], geo[0, 2])
        a2 = vec3(geo[1, 0], geo[1, 1], geo[1, 2])
        a3 = a1.cross(a2)
        f = pressure * a3 + ref[e, g, 6] * vec3(fx, fy, fz)
        nen = conn.shape[1]
        for a in range(nen):
            Na = Rb[e, g, a]
            for i in ti.static(range(3)):
                ti.atomic_add(R[3 * conn[e, a] + i], -wq[e, g] * Na * f[i])
            if want_K != 0 and pressure != 0.0:
                for b in range(nen):
                    vb = dR[e, g, b, 1] * a1 - dR[e, g, b, 0] * a2
                    Kab = -wq[e, g] * pressure * Na * skew(vb)
                    for i in ti.static(range(3)):
                        s0 = dof_slot(rowptr, kpos, conn, e, a, b, i, 3)
                        for j in ti.static(range(3)):
                            ti.atomic_add(K[s0 + j], Kab[i, j])
