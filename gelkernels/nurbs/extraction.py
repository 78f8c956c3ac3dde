"""Bezier extraction operators (Borden, Scott, Evans, Hughes 2011).

For element ``e`` (a non-empty span with index ``i``) the ``p + 1`` non-zero B-splines
``N_e = [N_{i-p}, ..., N_i]`` satisfy ``N_e(u) = C_e @ B(t)``, where ``B`` are the degree-``p``
Bernstein polynomials in the local coordinate ``t = (u - U[i]) / (U[i+1] - U[i])`` on [0, 1].

``C_e`` is computed from the knot-insertion matrix ``T`` of the Bezier decomposition (insert
every interior knot up to multiplicity ``p``): with Bezier control points ``Q = T P`` one has
``N_{i-p+a} = sum_j T[e p + j, i - p + a] B_j``, i.e. ``C_e[a, j] = T[e p + j, i - p + a]``.
This is the same operator as Borden et al.'s Algorithm 1, obtained from the identical Boehm
recursion.

Rational basis from extraction: ``R_e = diag(w_e) C_e B / (w_e . C_e B)``.
"""
from __future__ import annotations

import numpy as np

from .knots import multiplicities, nonempty_spans
from .surface import knot_insertion_matrix

__all__ = ["bezier_extraction_1d", "bezier_extraction_2d", "surface_extraction"]


def bezier_extraction_1d(U, p: int):
    """Element extraction operators of a knot vector.

    Returns ``(C, spans)``: ``C`` float64 ``(n_elem, p+1, p+1)`` with ``N_e = C[e] @ B`` and
    ``spans`` int64 ``(n_elem,)`` the span index of each element.
    """
    U = np.asarray(U, dtype=float)
    p = int(p)
    vals, mult = multiplicities(U)
    add = np.repeat(vals[1:-1], p - mult[1:-1])
    _, T = knot_insertion_matrix(U, p, add)
    spans = nonempty_spans(U)
    ne = spans.size
    C = np.empty((ne, p + 1, p + 1))
    rows = np.arange(ne)[:, None] * p + np.arange(p + 1)[None, :]  # (ne, p+1) Bezier rows j
    cols = spans[:, None] - p + np.arange(p + 1)[None, :]  # (ne, p+1) local functions a
    # C[e, a, j] = T[rows[e, j], cols[e, a]]
    C[:] = T[rows[:, None, :], cols[:, :, None]]
    return C, spans


def bezier_extraction_2d(Cu: np.ndarray, Cv: np.ndarray) -> np.ndarray:
    """Tensor-product element operators ``(Eu*Ev, nen, nen)``, ``e = eu * Ev + ev``.

    ``C_e = kron(Cu[eu], Cv[ev])`` so that with local ordering ``a = iu*(q+1) + iv`` for both
    the B-splines and the Bernstein products ``B_{ju}(s) B_{jv}(t)`` (index ``ju*(q+1)+jv``),
    ``N_e = C_e @ B_e``.
    """
    Eu, p1, _ = Cu.shape
    Ev, q1, _ = Cv.shape
    C = np.einsum("iab,jcd->ijacbd", Cu, Cv)
    return C.reshape(Eu * Ev, p1 * q1, p1 * q1)


def surface_extraction(surf):
    """Extraction operators of a :class:`~gelkernels.nurbs.surface.NurbsSurface`.

    Returns ``(C, Cu, Cv)``: element operators ``(E, nen, nen)`` (same element order as
    ``surf.elements()``) and the per-direction ones.
    """
    Cu, _ = bezier_extraction_1d(surf.U, surf.p)
    Cv, _ = bezier_extraction_1d(surf.V, surf.q)
    return bezier_extraction_2d(Cu, Cv), Cu, Cv
