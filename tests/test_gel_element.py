"""Coupled (x, mu) gel element (FORMULATION F5-F7): the four tangent blocks against central
differences on random swollen, bent states; backend agreement; discrete solvent balance."""
import numpy as np

from gelkernels.model.assembly import GelAssembler
from gelkernels.backends import get_backend
from gelkernels.model.discretization import discretize
from gelkernels.model.materials import Gel, Section
from gelkernels.nurbs.geometry import cylindrical_panel
from gelkernels.model.sparsity import build_block_pattern

from .gel_fd import assert_coupled_tangent_matches_fd

GEL = Gel(0.1, 0.1)
DT = 10.0


def _setup(spec):
    sec = Section(1.0, 5, lambda0=0.999 ** (-1 / 3), phi=0.999)
    d = discretize(cylindrical_panel(10.0, 8.0, 40.0, n_u=3, n_v=2))
    pat = build_block_pattern(d.conn, d.n_nodes, block=4)
    asm = GelAssembler(d, GEL, sec, get_backend(spec), pat)
    rng = np.random.default_rng(0)
    x = d.X * 1.3 + 0.05 * rng.standard_normal(d.X.shape)
    mu = GEL.mu_free(0.3) + 1e5 * rng.standard_normal(d.n_nodes)
    asm.set_history(np.full(d.wq.shape, 0.35))
    return d, pat, asm, x, mu


def test_coupled_tangent_blocks_match_fd(backend):
    d, pat, asm, x, mu = _setup(backend)
    asm.assemble(x, mu, DT, False)
    assert 0.1 < asm.phi.min() and asm.phi.max() < 0.5
    assert_coupled_tangent_matches_fd(asm, pat, x, mu, DT)


def test_coupled_backends_agree():
    out = []
    for spec in ("taichi:cpu", "warp:cpu"):
        d, pat, asm, x, mu = _setup(spec)
        R, K = asm.assemble(x, mu, DT, True)
        out.append((R, K, asm.phi))
    (R1, K1, p1), (R2, K2, p2) = out
    for a, b in ((R1[0::4], R2[0::4]), (R1[3::4], R2[3::4]), (K1, K2), (p1, p2)):
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max()


def test_discrete_solvent_balance(backend):
    """Sum over nodes of the (time-integrated) mu-residuals is the storage change: diffusion
    only moves solvent."""
    d, pat, asm, x, mu = _setup(backend)
    R, _ = asm.assemble(x, mu, DT, False)
    phi = asm.phi
    Td = 1.0 / 0.999 ** (-1 / 3)
    C = Td * (1 / phi - 1) / GEL.omega
    Cn = Td * (1 / 0.35 - 1) / GEL.omega
    w = d.wq * d.ref[..., 6] * 0.999 ** (2 / 3)
    storage = np.sum(w * (C - Cn) / DT)
    assert abs(R[3::4].sum() - storage * DT) <= 1e-12 * np.abs(R[3::4]).sum()
