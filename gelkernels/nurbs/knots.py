"""Open (clamped) knot vectors: construction, validation, span search.

Conventions (see docs/nurbs.md):

* A knot vector ``U`` of degree ``p`` has ``n + p + 1`` entries for ``n`` basis functions,
  its first and last ``p + 1`` knots are equal (open / clamped) and every interior knot has
  multiplicity ``<= p`` (so the basis is at least C0 inside the patch).
* Span index ``i`` means ``U[i] <= u < U[i+1]``; the functions that do not vanish there are
  ``N_{i-p}, ..., N_i``. ``u == U[-1]`` is assigned to the last non-empty span.
* Elements are the non-empty knot spans, numbered left to right.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "open_uniform",
    "validate_knots",
    "find_span",
    "unique_spans",
    "nonempty_spans",
    "multiplicities",
    "continuity",
    "n_basis",
]


def open_uniform(n_elem: int, p: int, lo: float = 0.0, hi: float = 1.0) -> np.ndarray:
    """Open uniform knot vector with ``n_elem`` equal spans on ``[lo, hi]`` and degree ``p``.

    Interior knots are simple (multiplicity 1, C^{p-1} continuity). Returns a float64 array of
    length ``n_elem + 2 p + 1``.
    """
    n_elem = int(n_elem)
    p = int(p)
    if n_elem < 1:
        raise ValueError(f"open_uniform: n_elem must be >= 1, got {n_elem}")
    if p < 0:
        raise ValueError(f"open_uniform: degree p must be >= 0, got {p}")
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ValueError(f"open_uniform: need finite lo < hi, got lo={lo}, hi={hi}")
    inner = np.linspace(lo, hi, n_elem + 1)[1:-1]
    return np.concatenate([np.full(p + 1, float(lo)), inner, np.full(p + 1, float(hi))])


def n_basis(U, p: int) -> int:
    """Number of B-spline basis functions ``len(U) - p - 1``."""
    return len(U) - int(p) - 1


def validate_knots(U, p: int, name: str = "knot vector") -> np.ndarray:
    """Check that ``U`` is a valid open knot vector of degree ``p``; return it as float64.

    Raises ``ValueError`` naming the problem: degree, dimension, length, non-finite entries,
    decreasing entries, empty parameter range, first/last multiplicity != p+1, interior
    multiplicity > p. ``name`` is used in the message (e.g. ``"U"``).
    """
    if int(p) != p or p < 0:
        raise ValueError(f"{name}: degree must be a non-negative integer, got {p!r}")
    p = int(p)
    U = np.asarray(U, dtype=float)
    if U.ndim != 1:
        raise ValueError(f"{name}: must be one-dimensional, got shape {U.shape}")
    if U.size < 2 * (p + 1):
        raise ValueError(
            f"{name}: length {U.size} too short for degree {p} (need at least {2 * (p + 1)})"
        )
    if not np.all(np.isfinite(U)):
        raise ValueError(f"{name}: contains non-finite values")
    d = np.diff(U)
    if np.any(d < 0):
        k = int(np.argmax(d < 0))
        raise ValueError(
            f"{name}: not non-decreasing (U[{k}]={U[k]!r} > U[{k + 1}]={U[k + 1]!r})"
        )
    if not U[-1] > U[0]:
        raise ValueError(f"{name}: empty parameter range (U[0] == U[-1] = {U[0]!r})")
    m0 = int(np.sum(U == U[0]))
    m1 = int(np.sum(U == U[-1]))
    if m0 != p + 1:
        raise ValueError(
            f"{name}: first knot multiplicity is {m0}, must be p+1 = {p + 1} (open/clamped)"
        )
    if m1 != p + 1:
        raise ValueError(
            f"{name}: last knot multiplicity is {m1}, must be p+1 = {p + 1} (open/clamped)"
        )
    vals, mult = multiplicities(U)
    if vals.size > 2:
        inner = mult[1:-1]
        if np.any(inner > p):
            k = int(np.argmax(inner > p)) + 1
            raise ValueError(
                f"{name}: interior knot {vals[k]!r} has multiplicity {mult[k]} > p = {p} "
                "(basis would be discontinuous)"
            )
    return U


def multiplicities(U):
    """Distinct knot values and their multiplicities: ``(values, mult)``."""
    U = np.asarray(U, dtype=float)
    vals, mult = np.unique(U, return_counts=True)
    return vals, mult


def unique_spans(U) -> np.ndarray:
    """Element boundaries: the distinct knot values (length ``n_elem + 1``), increasing."""
    return np.unique(np.asarray(U, dtype=float))


def nonempty_spans(U, p: int | None = None) -> np.ndarray:
    """Span indices ``i`` with ``U[i] < U[i+1]`` (one per element), increasing, int64.

    ``p`` is accepted for symmetry with the other functions and unused.
    """
    U = np.asarray(U, dtype=float)
    return np.nonzero(np.diff(U) > 0)[0]


def continuity(U, p: int) -> np.ndarray:
    """Parametric continuity ``p - multiplicity`` at each distinct interior knot.

    Returned array is aligned with ``unique_spans(U)[1:-1]`` (empty for a single element).
    E.g. 1 means C1 there, 0 means C0 (kink allowed: not admissible inside a Kirchhoff-Love
    patch, FORMULATION F2).
    """
    _, mult = multiplicities(U)
    return int(p) - mult[1:-1]


def find_span(U, p: int, u, tol: float = 1e-12) -> np.ndarray:
    """Knot span index of each parameter value (vectorised; NURBS Book A2.1 semantics).

    Returns int64 array ``i`` (same shape as ``u``) with ``U[i] <= u < U[i+1]`` and
    ``p <= i <= n-1`` (``n`` = number of basis functions); ``u == U[-1]`` maps to the last
    non-empty span. Values outside ``[U[0], U[-1]]`` by more than ``tol * (U[-1]-U[0])`` raise
    ``ValueError``; smaller excursions are clamped.
    """
    U = np.asarray(U, dtype=float)
    p = int(p)
    u = np.asarray(u, dtype=float)
    n = U.size - p - 1
    lo, hi = U[0], U[-1]
    slack = tol * (hi - lo)
    if u.size and (np.nanmin(u) < lo - slack or np.nanmax(u) > hi + slack or np.any(np.isnan(u))):
        raise ValueError(
            f"find_span: parameter outside [{lo}, {hi}] (min {np.nanmin(u)}, max {np.nanmax(u)})"
        )
    uc = np.clip(u, lo, hi)
    span = np.searchsorted(U, uc, side="right") - 1
    return np.clip(span, p, n - 1).astype(np.int64)
