"""B-spline, Bernstein and rational (NURBS) surface basis functions, vectorised over points.

* :func:`bspline_basis_ders` -- The NURBS Book algorithm A2.3 run on many parameters at once:
  values and derivatives up to order ``k`` of the ``p + 1`` non-zero B-splines, array
  ``(n_pts, k + 1, p + 1)``; entry ``[:, j, r]`` is the j-th derivative of ``N_{span-p+r}``.
* :func:`bernstein_basis` -- Bernstein polynomials on ``[0, 1]`` with derivatives (same layout).
* :func:`surface_basis` -- rational basis ``R_a = w_a N_a / W`` of a tensor-product NURBS
  surface with first and second parametric derivatives (quotient rule), local ordering
  ``a = iu_local * (q + 1) + iv_local`` and global index ``(span_u - p + iu_local) * nv +
  (span_v - q + iv_local)``. This is the shape-function part of FORMULATION F2.
"""
from __future__ import annotations

from dataclasses import dataclass
from math import comb

import numpy as np

from .knots import find_span

__all__ = [
    "bspline_basis_ders",
    "bspline_basis",
    "bernstein_basis",
    "SurfaceBasis",
    "surface_basis",
    "local_indices",
]


def bspline_basis_ders(U, p: int, u, k: int = 0, span=None):
    """Non-zero B-spline basis functions and their derivatives (NURBS Book A2.3, vectorised).

    Parameters
    ----------
    U : knot vector (open, validated elsewhere).
    p : degree.
    u : parameter values, any shape (flattened).
    k : highest derivative order (derivatives above ``p`` are zero).
    span : optional span indices (same size as ``u``); default ``find_span(U, p, u)``. Passing
        the span lets a caller evaluate a polynomial piece at its own element boundary.

    Returns
    -------
    span : int64 (n_pts,)
    ders : float64 (n_pts, k + 1, p + 1); ``ders[:, j, r] = d^j N_{span-p+r} / du^j``.
    """
    U = np.asarray(U, dtype=float)
    p = int(p)
    k = int(k)
    u = np.asarray(u, dtype=float).ravel()
    if span is None:
        span = find_span(U, p, u)
    else:
        span = np.asarray(span, dtype=np.int64).ravel()
    npt = u.size
    ndu = np.zeros((npt, p + 1, p + 1))
    ndu[:, 0, 0] = 1.0
    left = np.zeros((npt, p + 1))
    right = np.zeros((npt, p + 1))
    for j in range(1, p + 1):
        left[:, j] = u - U[span + 1 - j]
        right[:, j] = U[span + j] - u
        saved = np.zeros(npt)
        for r in range(j):
            ndu[:, j, r] = right[:, r + 1] + left[:, j - r]  # knot differences
            temp = ndu[:, r, j - 1] / ndu[:, j, r]
            ndu[:, r, j] = saved + right[:, r + 1] * temp  # basis functions
            saved = left[:, j - r] * temp
        ndu[:, j, j] = saved
    ders = np.zeros((npt, k + 1, p + 1))
    ders[:, 0, :] = ndu[:, :, p]
    kk = min(k, p)
    if kk > 0:
        for r in range(p + 1):
            s1, s2 = 0, 1
            a = np.zeros((npt, 2, kk + 1))
            a[:, 0, 0] = 1.0
            for kd in range(1, kk + 1):
                d = np.zeros(npt)
                rk = r - kd
                pk = p - kd
                if r >= kd:
                    a[:, s2, 0] = a[:, s1, 0] / ndu[:, pk + 1, rk]
                    d = a[:, s2, 0] * ndu[:, rk, pk]
                j1 = 1 if rk >= -1 else -rk
                j2 = kd - 1 if r - 1 <= pk else p - r
                for j in range(j1, j2 + 1):
                    a[:, s2, j] = (a[:, s1, j] - a[:, s1, j - 1]) / ndu[:, pk + 1, rk + j]
                    d = d + a[:, s2, j] * ndu[:, rk + j, pk]
                if r <= pk:
                    a[:, s2, kd] = -a[:, s1, kd - 1] / ndu[:, pk + 1, r]
                    d = d + a[:, s2, kd] * ndu[:, r, pk]
                ders[:, kd, r] = d
                s1, s2 = s2, s1
        fac = float(p)
        for kd in range(1, kk + 1):
            ders[:, kd, :] *= fac
            fac *= p - kd
    return span, ders


def bspline_basis(U, p: int, u, span=None):
    """Values of the ``p + 1`` non-zero B-splines: ``(span (n,), N (n, p+1))``."""
    span, d = bspline_basis_ders(U, p, u, 0, span)
    return span, d[:, 0, :]


def bernstein_basis(p: int, t, k: int = 0) -> np.ndarray:
    """Bernstein polynomials ``B_{i,p}(t) = C(p,i) t^i (1-t)^(p-i)`` on ``[0, 1]``.

    Returns ``(n_pts, k + 1, p + 1)`` with derivatives w.r.t. ``t`` up to order ``k``
    (via ``B'_{i,p} = p (B_{i-1,p-1} - B_{i,p-1})``).
    """
    p = int(p)
    t = np.asarray(t, dtype=float).ravel()
    out = np.zeros((t.size, k + 1, p + 1))

    def _bern(deg):
        i = np.arange(deg + 1)
        c = np.array([comb(deg, j) for j in i], dtype=float)
        return c * t[:, None] ** i * (1.0 - t[:, None]) ** (deg - i)

    for kd in range(min(k, p) + 1):
        b = _bern(p - kd)  # (n, p-kd+1)
        # kd-th derivative: p!/(p-kd)! * sum_j (-1)^(kd-j) C(kd,j) B_{i-j, p-kd}
        fac = 1.0
        for m in range(kd):
            fac *= p - m
        acc = np.zeros((t.size, p + 1))
        for j in range(kd + 1):
            sgn = (-1.0) ** (kd - j) * comb(kd, j)
            acc[:, j : j + p - kd + 1] += sgn * b
        out[:, kd, :] = fac * acc
    return out


@dataclass
class SurfaceBasis:
    """Rational surface basis at a set of points (output of :func:`surface_basis`).

    span_u, span_v : int64 (n,) knot spans; conn : int64 (n, nen) global control-point indices
    ``iu * nv + iv``; R (n, nen); dR (n, nen, 2) = (d/du, d/dv) or None; ddR (n, nen, 3) =
    (d2/du2, d2/dv2, d2/dudv) or None. Local index ``a = iu_local * (q+1) + iv_local``.
    """

    span_u: np.ndarray
    span_v: np.ndarray
    conn: np.ndarray
    R: np.ndarray
    dR: np.ndarray | None
    ddR: np.ndarray | None


def local_indices(span_u, span_v, p: int, q: int, nv: int) -> np.ndarray:
    """Global flat control-point indices ``(n, (p+1)(q+1))`` of the functions alive on spans."""
    su = np.asarray(span_u, dtype=np.int64).reshape(-1, 1, 1)
    sv = np.asarray(span_v, dtype=np.int64).reshape(-1, 1, 1)
    iu = su - p + np.arange(p + 1).reshape(1, -1, 1)
    iv = sv - q + np.arange(q + 1).reshape(1, 1, -1)
    return (iu * nv + iv).reshape(su.shape[0], -1)


def surface_basis(U, V, p: int, q: int, W, u, v, nderiv: int = 2, span_u=None, span_v=None):
    """Rational basis of a NURBS surface and its parametric derivatives (FORMULATION F2).

    ``R_a = w_a N_a / W`` with ``W = sum_b w_b N_b``; with ``A_a = w_a N_a`` the quotient rule
    gives ``R_,i = (A_,i - R W_,i) / W`` and
    ``R_,ij = (A_,ij - R_,i W_,j - R_,j W_,i - R W_,ij) / W``.

    Parameters: knot vectors ``U, V``; degrees ``p, q``; weights ``W`` of shape ``(nu, nv)``;
    parameter arrays ``u, v`` (broadcast together, flattened); ``nderiv`` in {0, 1, 2};
    optional spans (see :func:`bspline_basis_ders`).

    Returns :class:`SurfaceBasis`.
    """
    W = np.asarray(W, dtype=float)
    nu, nv = W.shape
    u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
    if span_u is not None:
        span_u = np.broadcast_to(np.asarray(span_u), u.shape).ravel()
    if span_v is not None:
        span_v = np.broadcast_to(np.asarray(span_v), v.shape).ravel()
    u = u.ravel()
    v = v.ravel()
    nd = int(nderiv)
    if nd not in (0, 1, 2):
        raise ValueError(f"surface_basis: nderiv must be 0, 1 or 2, got {nderiv}")
    su, Nu = bspline_basis_ders(U, p, u, nd, span_u)  # (n, nd+1, p+1)
    sv, Nv = bspline_basis_ders(V, q, v, nd, span_v)
    conn = local_indices(su, sv, p, q, nv)
    n = u.size
    nen = (p + 1) * (q + 1)
    w = W.ravel()[conn]  # (n, nen)

    def tp(i, j):
        return (Nu[:, i, :, None] * Nv[:, j, None, :]).reshape(n, nen) * w

    A = tp(0, 0)
    Wt = A.sum(axis=1, keepdims=True)
    R = A / Wt
    dR = ddR = None
    if nd >= 1:
        Au, Av = tp(1, 0), tp(0, 1)
        Wu = Au.sum(axis=1, keepdims=True)
        Wv = Av.sum(axis=1, keepdims=True)
        Ru = (Au - R * Wu) / Wt
        Rv = (Av - R * Wv) / Wt
        dR = np.stack([Ru, Rv], axis=-1)
        if nd >= 2:
            Auu, Avv, Auv = tp(2, 0), tp(0, 2), tp(1, 1)
            Wuu = Auu.sum(axis=1, keepdims=True)
            Wvv = Avv.sum(axis=1, keepdims=True)
            Wuv = Auv.sum(axis=1, keepdims=True)
            Ruu = (Auu - 2.0 * Ru * Wu - R * Wuu) / Wt
            Rvv = (Avv - 2.0 * Rv * Wv - R * Wvv) / Wt
            Ruv = (Auv - Ru * Wv - Rv * Wu - R * Wuv) / Wt
            ddR = np.stack([Ruu, Rvv, Ruv], axis=-1)
    return SurfaceBasis(span_u=su, span_v=sv, conn=conn, R=R, dR=dR, ddR=ddR)
