"""Gauss-Legendre rules on [-1, 1] and [0, 1] and their tensor products.

Tensor-product ordering: point ``g = gu * n_v + gv`` (u index slow), matching the local
basis ordering of the element data.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["gauss_legendre", "gauss_legendre_01", "tensor_rule", "tensor_rule_01"]


@lru_cache(maxsize=64)
def _leggauss(n: int):
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = False
    w.flags.writeable = False
    return x, w


def gauss_legendre(n: int):
    """``n``-point Gauss-Legendre rule on [-1, 1]: ``(x, w)`` (exact for degree 2n-1)."""
    n = int(n)
    if n < 1:
        raise ValueError(f"gauss_legendre: need n >= 1, got {n}")
    x, w = _leggauss(n)
    return x.copy(), w.copy()


def gauss_legendre_01(n: int):
    """``n``-point Gauss-Legendre rule on [0, 1]: ``(x, w)``, ``sum(w) = 1``."""
    x, w = gauss_legendre(n)
    return 0.5 * (x + 1.0), 0.5 * w


def _tensor(xu, wu, xv, wv):
    X = np.stack(np.meshgrid(xu, xv, indexing="ij"), axis=-1).reshape(-1, 2)
    Wt = np.outer(wu, wv).ravel()
    return X, Wt


def tensor_rule(n_u: int, n_v: int | None = None):
    """Tensor Gauss rule on [-1, 1]^2: points ``(n_u*n_v, 2)``, weights ``(n_u*n_v,)``."""
    n_v = n_u if n_v is None else n_v
    return _tensor(*gauss_legendre(n_u), *gauss_legendre(n_v))


def tensor_rule_01(n_u: int, n_v: int | None = None):
    """Tensor Gauss rule on [0, 1]^2: points ``(n_u*n_v, 2)``, weights summing to 1."""
    n_v = n_u if n_v is None else n_v
    return _tensor(*gauss_legendre_01(n_u), *gauss_legendre_01(n_v))
