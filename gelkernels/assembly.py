"""Backend-independent assembly driver: device arrays built once, kernels launched per call.

The element kernels (gelkernels/backends/*/shell_kernel.py, loads_kernel.py) add into one
residual vector and one CSR data array over the fixed pattern (DESIGN: data path).
"""
import numpy as np


class ShellAssembler:
    """Uploads a PatchDiscretization once and assembles R and K for given control points."""

    def __init__(self, disc, material, section, backend):
        self.disc, self.material, self.section, self.backend = disc, material, section, backend
        b = backend
        E, G = disc.wq.shape
        self.dim = (E, G)
        self._static = dict(
            conn=b.array(disc.conn), R=b.array(disc.R), dR=b.array(disc.dR), ddR=b.array(disc.ddR),
            wq=b.array(disc.wq), ref=b.array(disc.ref),
            phi=b.array(np.full((E, G), float(section.phi))),
            prm=b.array(material.params()), sq=b.array(section.thickness_rule()),
            rowptr=b.array(disc.pattern.rowptr), kpos=b.array(disc.pattern.kpos))
        self._x = b.array(disc.X)
        self._Rv = b.zeros(disc.ndof)
        self._Kv = b.zeros(disc.pattern.nnz)
        self._shell = b.shell_kernel(material.law)
        self._loads = b.loads_kernel()

    def assemble(self, x, pressure=0.0, body_force=(0.0, 0.0, 0.0), want_K=True):
        """Residual R = F_int - F_ext (full, unconstrained) and tangent CSR data (or None).

        x: (n_cp, 3) current control points; pressure: follower pressure along a_1 x a_2
        [MPa]; body_force: dead force per unit initial area [N/mm^2]."""
        b, s = self.backend, self._static
        b.assign(self._x, np.asarray(x, dtype=np.float64).reshape(-1, 3))
        b.clear(self._Rv)
        if want_K:
            b.clear(self._Kv)
        wk = 1 if want_K else 0
        b.launch(self._shell, self.dim,
                 [self._x, s["conn"], s["dR"], s["ddR"], s["wq"], s["ref"], s["phi"], s["prm"], s["sq"],
                  float(self.section.dry_thickness), float(self.section.lambda0), wk,
                  s["rowptr"], s["kpos"], self._Rv, self._Kv])
        f = np.asarray(body_force, dtype=float)
        if pressure != 0.0 or np.any(f != 0.0):
            b.launch(self._loads, self.dim,
                     [self._x, s["conn"], s["R"], s["dR"], s["ddR"], s["wq"], s["ref"],
                      float(pressure), float(f[0]), float(f[1]), float(f[2]), wk,
                      s["rowptr"], s["kpos"], self._Rv, self._Kv])
        R = b.numpy(self._Rv)
        K = b.numpy(self._Kv) if want_K else None
        return R, K
