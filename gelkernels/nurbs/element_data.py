"""Element and edge basis tables: THE interface the kernels consume (plain numpy, built once).

Conventions:

* flat control-point index ``A = iu * nv + iv``; local index ``a = iu_local * (q+1) + iv_local``;
* elements ``e = eu * n_elem_v + ev`` over the non-empty spans (``elem_ij`` = span indices);
* quadrature point ``g = gu * ngauss_v + gv``; ``wq`` = Gauss weight x parametric element area
  (so ``sum f wq ~ integral f du dv``; multiply by the surface Jacobian ``|a_1 x a_2|`` for area);
* derivative slots: ``dR[..., 0] = d/du``, ``dR[..., 1] = d/dv``;
  ``ddR[..., 0] = d2/du2``, ``ddR[..., 1] = d2/dv2``, ``ddR[..., 2] = d2/dudv``.

The mid-surface geometry built from these tables is FORMULATION F2 (see
:func:`midsurface_geometry`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .basis import surface_basis
from .knots import nonempty_spans
from .quadrature import gauss_legendre_01

__all__ = [
    "ElementBasis",
    "EdgeBasis",
    "MidsurfaceGeometry",
    "element_basis",
    "edge_basis",
    "side_dofs",
    "corner_index",
    "midsurface_geometry",
    "SIDES",
    "CORNERS",
]

SIDES = ("u0", "u1", "v0", "v1")
CORNERS = ("u0v0", "u1v0", "u0v1", "u1v1")


@dataclass
class ElementBasis:
    """Rational basis tables at the element quadrature points.

    conn (E, nen) int32; R (E, G, nen); dR (E, G, nen, 2); ddR (E, G, nen, 3); wq (E, G);
    uv (E, G, 2); elem_ij (E, 2) int32; ngauss (ngauss_u, ngauss_v); degrees (p, q);
    shape (nu, nv) of the control net.
    """

    conn: np.ndarray
    R: np.ndarray
    dR: np.ndarray
    ddR: np.ndarray
    wq: np.ndarray
    uv: np.ndarray
    elem_ij: np.ndarray
    ngauss: tuple
    degrees: tuple
    shape: tuple

    @property
    def n_elem(self) -> int:
        """Number of elements E."""
        return self.conn.shape[0]

    @property
    def nen(self) -> int:
        """Basis functions per element (p+1)(q+1)."""
        return self.conn.shape[1]

    @property
    def n_gauss(self) -> int:
        """Quadrature points per element G."""
        return self.wq.shape[1]


@dataclass
class EdgeBasis:
    """Basis tables at quadrature points on one patch side.

    conn (Ee, nen) int32 (all functions of the adjacent surface element); R (Ee, G1, nen);
    dR (Ee, G1, nen, 2) both parametric derivatives; ddR (Ee, G1, nen, 3); wq (Ee, G1) = Gauss
    weight x parametric span length along the edge; uv (Ee, G1, 2); elem_ij (Ee, 2) int32;
    tangent_dir: 0 if the edge runs along u (sides v0, v1), 1 if along v (u0, u1);
    outward_sign: -1 for u0/v0, +1 for u1/v1 (sign of the outward parametric normal along the
    other direction); side: the side name.
    """

    conn: np.ndarray
    R: np.ndarray
    dR: np.ndarray
    ddR: np.ndarray
    wq: np.ndarray
    uv: np.ndarray
    elem_ij: np.ndarray
    tangent_dir: int
    outward_sign: int
    side: str

    @property
    def n_elem(self) -> int:
        """Number of edge elements Ee."""
        return self.conn.shape[0]


def _ngauss_pair(surf, ngauss):
    if ngauss is None:
        return (surf.p + 1, surf.q + 1)
    if np.isscalar(ngauss):
        return (int(ngauss), int(ngauss))
    gu, gv = ngauss
    return (int(gu), int(gv))


def element_basis(surf, ngauss=None) -> ElementBasis:
    """Rational basis values and first/second parametric derivatives at Gauss points of every
    element (all elements and points in one vectorised evaluation).

    ``ngauss``: None -> ``(p+1, q+1)``; an int -> same in both directions; or a pair.
    """
    gu, gv = _ngauss_pair(surf, ngauss)
    xu, wu = gauss_legendre_01(gu)
    xv, wv = gauss_legendre_01(gv)
    su = nonempty_spans(surf.U)
    sv = nonempty_spans(surf.V)
    Eu, Ev = su.size, sv.size
    E, G = Eu * Ev, gu * gv
    SU = np.repeat(su, Ev)  # (E,)
    SV = np.tile(sv, Eu)
    u0, hu = surf.U[SU], surf.U[SU + 1] - surf.U[SU]
    v0, hv = surf.V[SV], surf.V[SV + 1] - surf.V[SV]
    uq = u0[:, None, None] + hu[:, None, None] * xu[None, :, None]  # (E, gu, 1)
    vq = v0[:, None, None] + hv[:, None, None] * xv[None, None, :]  # (E, 1, gv)
    uq, vq = np.broadcast_arrays(uq, vq)
    uq = uq.reshape(E, G)
    vq = vq.reshape(E, G)
    spu = np.broadcast_to(SU[:, None], (E, G))
    spv = np.broadcast_to(SV[:, None], (E, G))
    b = surface_basis(surf.U, surf.V, surf.p, surf.q, surf.W, uq, vq, 2, spu, spv)
    nen = (surf.p + 1) * (surf.q + 1)
    conn = b.conn.reshape(E, G, nen)[:, 0, :].astype(np.int32)
    wq = (hu * hv)[:, None] * np.outer(wu, wv).ravel()[None, :]
    return ElementBasis(
        conn=np.ascontiguousarray(conn),
        R=b.R.reshape(E, G, nen),
        dR=b.dR.reshape(E, G, nen, 2),
        ddR=b.ddR.reshape(E, G, nen, 3),
        wq=wq,
        uv=np.stack([uq, vq], axis=-1),
        elem_ij=np.stack([SU, SV], axis=-1).astype(np.int32),
        ngauss=(gu, gv),
        degrees=(surf.p, surf.q),
        shape=(surf.nu, surf.nv),
    )


def _check_side(side):
    if side not in SIDES:
        raise ValueError(f"side must be one of {SIDES}, got {side!r}")


def edge_basis(surf, side: str, ngauss=None) -> EdgeBasis:
    """Basis tables on a patch side: ``"u0"`` (u = U[0]), ``"u1"`` (u = U[-1]), ``"v0"``,
    ``"v1"``. Edge elements are the spans along the edge in increasing parameter order;
    ``ngauss`` (int) defaults to (degree along the edge) + 1."""
    _check_side(side)
    along_v = side[0] == "u"  # u fixed -> edge runs along v
    su_all = nonempty_spans(surf.U)
    sv_all = nonempty_spans(surf.V)
    if along_v:
        deg, K, spans = surf.q, surf.V, sv_all
        fixed_span = su_all[0] if side == "u0" else su_all[-1]
        fixed_val = surf.U[0] if side == "u0" else surf.U[-1]
    else:
        deg, K, spans = surf.p, surf.U, su_all
        fixed_span = sv_all[0] if side == "v0" else sv_all[-1]
        fixed_val = surf.V[0] if side == "v0" else surf.V[-1]
    g1 = deg + 1 if ngauss is None else int(ngauss)
    x, w = gauss_legendre_01(g1)
    Ee = spans.size
    t0, h = K[spans], K[spans + 1] - K[spans]
    tq = t0[:, None] + h[:, None] * x[None, :]  # (Ee, g1)
    fq = np.full_like(tq, fixed_val)
    sp_t = np.broadcast_to(spans[:, None], tq.shape)
    sp_f = np.full(tq.shape, fixed_span)
    if along_v:
        uq, vq, spu, spv = fq, tq, sp_f, sp_t
        ij = np.stack([np.full(Ee, fixed_span), spans], axis=-1)
    else:
        uq, vq, spu, spv = tq, fq, sp_t, sp_f
        ij = np.stack([spans, np.full(Ee, fixed_span)], axis=-1)
    b = surface_basis(surf.U, surf.V, surf.p, surf.q, surf.W, uq, vq, 2, spu, spv)
    nen = (surf.p + 1) * (surf.q + 1)
    return EdgeBasis(
        conn=np.ascontiguousarray(b.conn.reshape(Ee, g1, nen)[:, 0, :].astype(np.int32)),
        R=b.R.reshape(Ee, g1, nen),
        dR=b.dR.reshape(Ee, g1, nen, 2),
        ddR=b.ddR.reshape(Ee, g1, nen, 3),
        wq=h[:, None] * w[None, :],
        uv=np.stack([uq, vq], axis=-1),
        elem_ij=ij.astype(np.int32),
        tangent_dir=1 if along_v else 0,
        outward_sign=-1 if side[1] == "0" else 1,
        side=side,
    )


def side_dofs(surf, side: str, layer: int = 0) -> np.ndarray:
    """Flat control-point indices of the ``layer``-th control-point row from ``side``
    (0 = on the edge, 1 = first interior row, ...), ordered along the edge (increasing
    parameter). int64."""
    _check_side(side)
    nu, nv = surf.nu, surf.nv
    layer = int(layer)
    n_across = nu if side[0] == "u" else nv
    if not 0 <= layer < n_across:
        raise ValueError(
            f"side_dofs: layer {layer} out of range for side {side!r} (0..{n_across - 1})"
        )
    if side == "u0":
        return layer * nv + np.arange(nv)
    if side == "u1":
        return (nu - 1 - layer) * nv + np.arange(nv)
    if side == "v0":
        return np.arange(nu) * nv + layer
    return np.arange(nu) * nv + (nv - 1 - layer)


def corner_index(surf, corner) -> int:
    """Flat index of a corner control point; ``corner`` in ``"u0v0", "u1v0", "u0v1", "u1v1"``
    or a pair ``(0|1, 0|1)`` (end in u, end in v)."""
    if isinstance(corner, str):
        if corner not in CORNERS:
            raise ValueError(
                f"corner must be one of {CORNERS} or a (0|1, 0|1) pair, got {corner!r}"
            )
        cu, cv = int(corner[1]), int(corner[3])
    else:
        cu, cv = (int(c) for c in corner)
        if cu not in (0, 1) or cv not in (0, 1):
            raise ValueError(f"corner pair entries must be 0 or 1, got {corner!r}")
    iu = 0 if cu == 0 else surf.nu - 1
    iv = 0 if cv == 0 else surf.nv - 1
    return int(iu * surf.nv + iv)


@dataclass
class MidsurfaceGeometry:
    """Mid-surface quantities at quadrature points (FORMULATION F2), all (E, G, ...):

    x (3); a1, a2 (3) covariant base vectors x_,1 and x_,2 (1 = u, 2 = v);
    a_ab (3) = (a_11, a_22, a_12); n (3) unit normal a1 x a2 / |a1 x a2|; jac = |a1 x a2|;
    ddx (3, 3) = (x_,11, x_,22, x_,12); b_ab (3) = (b_11, b_22, b_12) = x_,ab . n.
    """

    x: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    a_ab: np.ndarray
    n: np.ndarray
    jac: np.ndarray
    ddx: np.ndarray
    b_ab: np.ndarray


def midsurface_geometry(x_ctrl, basis) -> MidsurfaceGeometry:
    """Mid-surface geometry of FORMULATION F2 from control points and basis tables.

    ``x_ctrl``: flat control points ``(n_ctrl, 3)`` (current x_A or initial X_A) or a
    :class:`NurbsSurface` (its ``P``); ``basis``: :class:`ElementBasis` or :class:`EdgeBasis`.
    x = sum R_A x_A, a_a = x_,a, a_ab = a_a . a_b, n = a_1 x a_2 / |a_1 x a_2|,
    b_ab = x_,ab . n. A reference implementation for tests and post-processing (the
    backends compute the same thing inside their kernels).
    """
    if hasattr(x_ctrl, "P"):
        x_ctrl = x_ctrl.P.reshape(-1, 3)
    xc = np.asarray(x_ctrl, dtype=float)[basis.conn]  # (E, nen, 3)
    x = np.einsum("ega,eai->egi", basis.R, xc)
    # derivative weights sum to zero: use element-local offsets to limit round-off
    xl = xc - xc[:, :1, :]
    a = np.einsum("egar,eai->egri", basis.dR, xl)  # (E, G, 2, 3)
    ddx = np.einsum("egar,eai->egri", basis.ddR, xl)  # (E, G, 3, 3)
    a1, a2 = a[..., 0, :], a[..., 1, :]
    c = np.cross(a1, a2)
    jac = np.linalg.norm(c, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = c / jac[..., None]
    a_ab = np.stack(
        [np.sum(a1 * a1, -1), np.sum(a2 * a2, -1), np.sum(a1 * a2, -1)], axis=-1
    )
    b_ab = np.einsum("egri,egi->egr", ddx, n)
    return MidsurfaceGeometry(x=x, a1=a1, a2=a2, a_ab=a_ab, n=n, jac=jac, ddx=ddx, b_ab=b_ab)
