"""Tensor-product NURBS surface with exact refinement (knot insertion, degree elevation).

Control points ``P`` have shape ``(nu, nv, 3)``, weights ``W`` shape ``(nu, nv)``; the flat
control-point index is ``idx = iu * nv + iv`` (C order of ``P[:, :, 0]``). Elements are the
non-empty spans, numbered ``e = eu * n_elem_v + ev``.

All refinement works on homogeneous control points ``(w x, w y, w z, w)`` through curve-level
linear maps (:func:`knot_insertion_matrix`, :func:`degree_elevation_matrix`), so the geometry
and its parametrisation are unchanged up to round-off. The matrices are also the exact
prolongation operators between the coarse and fine spline spaces.
"""
from __future__ import annotations

import math
from math import comb

import numpy as np

from .basis import surface_basis
from .knots import find_span, multiplicities, nonempty_spans, unique_spans, validate_knots

__all__ = [
    "NurbsSurface",
    "knot_insertion_matrix",
    "degree_elevation_matrix",
    "bezier_elevation_matrix",
    "split_counts",
]


# --------------------------------------------------------------------------- curve operators
def knot_insertion_matrix(U, p: int, X):
    """Boehm knot insertion (NURBS Book eq. 5.15, the operator A5.4 applies) as a matrix.

    Inserts the values ``X`` (any order; repeated values insert repeatedly) into ``U``.
    Returns ``(Unew, T)`` with ``T`` of shape ``(n_new, n_old)`` such that the homogeneous
    control points transform as ``Pw_new = T @ Pw_old`` and the old basis satisfies
    ``N_old = T.T @ N_new`` (so the curve is unchanged). Raises ``ValueError`` for values
    outside the open interval ``(U[0], U[-1])`` or if a knot would exceed multiplicity ``p``.
    """
    U = np.asarray(U, dtype=float).copy()
    p = int(p)
    X = np.sort(np.atleast_1d(np.asarray(X, dtype=float)).ravel())
    n0 = U.size - p - 1
    T = np.eye(n0)
    if X.size == 0:
        return U, T
    if X[0] <= U[0] or X[-1] >= U[-1]:
        raise ValueError(
            f"knot insertion: values must lie strictly inside ({U[0]}, {U[-1]}), "
            f"got range [{X[0]}, {X[-1]}]"
        )
    vals, cnt = np.unique(X, return_counts=True)
    for x, c in zip(vals, cnt):
        m = int(np.sum(U == x))
        if m + c > p:
            raise ValueError(
                f"knot insertion: knot {x!r} would reach multiplicity {m + c} > p = {p}"
            )
    for x in X:
        k = int(find_span(U, p, x))
        ncur = U.size - p - 1
        alpha = np.zeros(ncur + 1)
        alpha[: k - p + 1] = 1.0
        i = np.arange(k - p + 1, k + 1)
        alpha[i] = (x - U[i]) / (U[i + p] - U[i])
        Tn = np.zeros((ncur + 1, T.shape[1]))
        Tn[:ncur] += alpha[:ncur, None] * T
        Tn[1:] += (1.0 - alpha[1:, None]) * T
        T = Tn
        U = np.insert(U, k + 1, x)
    return U, T


def bezier_elevation_matrix(p: int, t: int) -> np.ndarray:
    """Degree elevation ``p -> p + t`` of one Bezier segment: ``Q = E @ P``, ``E`` (p+t+1, p+1).

    ``E[i, j] = C(p, j) C(t, i - j) / C(p + t, i)`` (NURBS Book eq. 5.36).
    """
    E = np.zeros((p + t + 1, p + 1))
    for i in range(p + t + 1):
        for j in range(max(0, i - t), min(p, i) + 1):
            E[i, j] = comb(p, j) * comb(t, i - j) / comb(p + t, i)
    return E


def degree_elevation_matrix(U, p: int, t: int = 1):
    """Exact degree elevation ``p -> p + t`` of a spline curve, as a matrix.

    Method: (1) Bezier decomposition by knot insertion, (2) Bezier degree elevation of each
    segment, (3) knot removal back to the original continuity, done as the (consistent,
    full-column-rank) least-squares inverse of the knot-insertion matrix of the target space.
    Every interior knot's multiplicity grows by ``t`` (continuity is preserved).

    Returns ``(Unew, M)`` with ``Pw_new = M @ Pw_old``. Raises ``RuntimeError`` if the removal
    step is not exact (it always is in exact arithmetic).
    """
    U = np.asarray(U, dtype=float)
    p = int(p)
    t = int(t)
    if t < 0:
        raise ValueError(f"degree elevation: t must be >= 0, got {t}")
    n0 = U.size - p - 1
    if t == 0:
        return U.copy(), np.eye(n0)
    vals, mult = multiplicities(U)
    inner, minner = vals[1:-1], mult[1:-1]
    add = np.repeat(inner, p - minner)
    Ub, T1 = knot_insertion_matrix(U, p, add)  # Bezier form, degree p
    ne = vals.size - 1
    E1 = bezier_elevation_matrix(p, t)
    pt = p + t
    E = np.zeros((ne * pt + 1, ne * p + 1))
    for e in range(ne):
        E[e * pt : e * pt + pt + 1, e * p : e * p + p + 1] = E1
    Unew = np.concatenate(
        [np.full(pt + 1, vals[0]), np.repeat(inner, minner + t), np.full(pt + 1, vals[-1])]
    )
    Ub2, T2 = knot_insertion_matrix(Unew, pt, add)
    B = E @ T1
    M, *_ = np.linalg.lstsq(T2, B, rcond=None)
    res = np.abs(T2 @ M - B).max()
    if res > 1e-10 * max(1.0, np.abs(B).max()):
        raise RuntimeError(f"degree elevation: knot removal not exact (residual {res:.3e})")
    # Clean round-off: entries are tiny only where exactly zero in theory.
    M[np.abs(M) < 1e-15] = 0.0
    return Unew, M


def split_counts(breaks, n_target: int) -> np.ndarray:
    """How many equal sub-spans each existing span gets so that the total is ``n_target``.

    Rule: if ``n_target`` is a multiple of the current number of spans ``m``, every span is
    split into ``n_target // m`` equal parts (uniform spans stay uniform). Otherwise, starting
    from one part per span, one more part is repeatedly given to the span whose parts are
    currently the longest (ties, judged to 12 significant digits, go to the earlier span);
    this minimises the largest element. Requires ``n_target >= m`` (no coarsening).
    """
    breaks = np.asarray(breaks, dtype=float)
    h = np.diff(breaks)
    m = h.size
    n_target = int(n_target)
    if n_target < m:
        raise ValueError(
            f"refine: requested {n_target} elements but the surface already has {m} in this "
            "direction (refinement cannot coarsen)"
        )
    if n_target % m == 0:
        return np.full(m, n_target // m, dtype=np.int64)
    k = np.ones(m, dtype=np.int64)
    L = h.sum()
    for _ in range(n_target - m):
        size = np.round(h / k / L, 12)
        k[int(np.argmax(size))] += 1
    return k


# --------------------------------------------------------------------------- surface
class NurbsSurface:
    """Tensor-product NURBS surface (the shell mid-surface of FORMULATION F2).

    Attributes: ``p, q`` degrees in u, v; ``U, V`` open knot vectors; ``P`` control points
    ``(nu, nv, 3)``; ``W`` weights ``(nu, nv)``. Flat index ``idx = iu * nv + iv``.

    Refinement methods (:meth:`insert_knots`, :meth:`elevate_degree`, :meth:`refine`) modify
    the surface IN PLACE and return ``self`` (use :meth:`copy` first to keep the original).
    """

    def __init__(self, p: int, q: int, U, V, P, W=None, validate: bool = True):
        """Build from degrees, knot vectors, control points ``(nu, nv, 3)`` (or ``(nu, nv, 2)``,
        padded with z = 0) and weights ``(nu, nv)`` (default all ones)."""
        self.p = int(p)
        self.q = int(q)
        self.U = np.array(U, dtype=float)
        self.V = np.array(V, dtype=float)
        P = np.array(P, dtype=float)
        if P.ndim == 3 and P.shape[2] == 2:
            P = np.concatenate([P, np.zeros(P.shape[:2] + (1,))], axis=2)
        self.P = P
        self.W = np.ones(P.shape[:2]) if W is None else np.array(W, dtype=float)
        if validate:
            self.validate()

    # ------------------------------------------------------------------ basic properties
    @property
    def nu(self) -> int:
        """Number of control points in u."""
        return self.P.shape[0]

    @property
    def nv(self) -> int:
        """Number of control points in v."""
        return self.P.shape[1]

    @property
    def n_ctrl(self) -> int:
        """Total number of control points ``nu * nv``."""
        return self.nu * self.nv

    @property
    def n_elements(self) -> tuple[int, int]:
        """Number of non-empty spans ``(n_elem_u, n_elem_v)``."""
        return (int(nonempty_spans(self.U).size), int(nonempty_spans(self.V).size))

    @property
    def domain(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Parameter domain ``((U[0], U[-1]), (V[0], V[-1]))``."""
        return ((float(self.U[0]), float(self.U[-1])), (float(self.V[0]), float(self.V[-1])))

    def flat_control_points(self) -> np.ndarray:
        """Control points as ``(nu * nv, 3)`` in flat-index order (a copy)."""
        return self.P.reshape(-1, 3).copy()

    def flat_weights(self) -> np.ndarray:
        """Weights as ``(nu * nv,)`` in flat-index order (a copy)."""
        return self.W.ravel().copy()

    def homogeneous(self) -> np.ndarray:
        """Homogeneous control points ``(nu, nv, 4)`` = ``(w x, w y, w z, w)``."""
        return np.concatenate([self.P * self.W[..., None], self.W[..., None]], axis=2)

    def _set_homogeneous(self, Pw: np.ndarray) -> None:
        W = Pw[..., 3]
        self.P = Pw[..., :3] / W[..., None]
        self.W = W

    def copy(self) -> "NurbsSurface":
        """Deep copy."""
        return NurbsSurface(self.p, self.q, self.U, self.V, self.P, self.W, validate=False)

    def __repr__(self) -> str:
        return (
            f"NurbsSurface(p={self.p}, q={self.q}, ctrl={self.nu}x{self.nv}, "
            f"elements={self.n_elements[0]}x{self.n_elements[1]})"
        )

    # ------------------------------------------------------------------ validation
    def validate(self) -> "NurbsSurface":
        """Check knots, shapes, finiteness and positive weights; raise ``ValueError`` naming
        the field (``U``, ``V``, ``P``, ``W``, ``p``, ``q``). Returns ``self``."""
        for name, deg in (("p", self.p), ("q", self.q)):
            if deg < 1:
                raise ValueError(f"{name}: degree must be >= 1, got {deg}")
        validate_knots(self.U, self.p, name="U")
        validate_knots(self.V, self.q, name="V")
        if self.P.ndim != 3 or self.P.shape[2] != 3:
            raise ValueError(f"P: control points must have shape (nu, nv, 3), got {self.P.shape}")
        nu = self.U.size - self.p - 1
        nv = self.V.size - self.q - 1
        if self.P.shape[:2] != (nu, nv):
            raise ValueError(
                f"P: shape {self.P.shape[:2]} does not match the knot vectors "
                f"(need ({nu}, {nv}) = (len(U)-p-1, len(V)-q-1))"
            )
        if self.W.shape != (nu, nv):
            raise ValueError(f"W: shape {self.W.shape}, need ({nu}, {nv})")
        if not np.all(np.isfinite(self.P)):
            raise ValueError("P: contains non-finite values")
        if not np.all(np.isfinite(self.W)):
            raise ValueError("W: contains non-finite values")
        if np.any(self.W <= 0):
            raise ValueError(f"W: weights must be > 0 (min {self.W.min()!r})")
        return self

    # ------------------------------------------------------------------ elements
    def elements(self) -> np.ndarray:
        """Span index pairs ``(E, 2)`` (int64) of the non-empty elements, ``e = eu*Ev + ev``."""
        su = nonempty_spans(self.U)
        sv = nonempty_spans(self.V)
        return np.stack(np.meshgrid(su, sv, indexing="ij"), axis=-1).reshape(-1, 2)

    def element_bounds(self) -> np.ndarray:
        """Parameter bounds ``(E, 2, 2)``: ``[e, 0] = (u0, u1)``, ``[e, 1] = (v0, v1)``."""
        ij = self.elements()
        bu = np.stack([self.U[ij[:, 0]], self.U[ij[:, 0] + 1]], axis=-1)
        bv = np.stack([self.V[ij[:, 1]], self.V[ij[:, 1] + 1]], axis=-1)
        return np.stack([bu, bv], axis=1)

    # ------------------------------------------------------------------ evaluation
    def basis(self, u, v, nderiv: int = 0, span_u=None, span_v=None):
        """Rational basis at ``(u, v)``: :class:`gelkernels.nurbs.basis.SurfaceBasis`."""
        return surface_basis(self.U, self.V, self.p, self.q, self.W, u, v, nderiv, span_u, span_v)

    def evaluate(self, u, v, nderiv: int = 0):
        """Surface point and exact parametric derivatives (FORMULATION F2: x = sum_A R_A x_A,
        a_alpha = x_,alpha, x_,alpha beta).

        ``u, v`` are broadcast and flattened to ``n`` points. Returns ``S`` ``(n, 3)`` for
        ``nderiv=0``; ``(S, S_u, S_v)`` for 1; ``(S, S_u, S_v, S_uu, S_vv, S_uv)`` for 2.
        """
        b = self.basis(u, v, nderiv)
        Pf = self.P.reshape(-1, 3)
        Pl = Pf[b.conn]  # (n, nen, 3)
        S = np.einsum("na,nai->ni", b.R, Pl)
        if nderiv == 0:
            return S
        # Derivative weights sum to zero: summing against P - S (element-local offsets)
        # removes the round-off of the large common part (error ~ eps * L / h, not / h^2).
        Pl = Pl - S[:, None, :]
        Su = np.einsum("na,nai->ni", b.dR[..., 0], Pl)
        Sv = np.einsum("na,nai->ni", b.dR[..., 1], Pl)
        if nderiv == 1:
            return S, Su, Sv
        Suu = np.einsum("na,nai->ni", b.ddR[..., 0], Pl)
        Svv = np.einsum("na,nai->ni", b.ddR[..., 1], Pl)
        Suv = np.einsum("na,nai->ni", b.ddR[..., 2], Pl)
        return S, Su, Sv, Suu, Svv, Suv

    # ------------------------------------------------------------------ rigid motions
    def translate(self, offset) -> "NurbsSurface":
        """Translate by the 3-vector ``offset`` (F2: a NURBS is affine-invariant, so moving the
        control points moves the surface exactly). In place; returns ``self``."""
        d = np.asarray(offset, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise ValueError(f"offset: need a finite 3-vector, got {offset!r}")
        self.P = self.P + d
        return self

    def rotate(self, axis, angle_deg: float, centre=(0.0, 0.0, 0.0)) -> "NurbsSurface":
        """Rotate by ``angle_deg`` (right-handed) about the line through ``centre`` along
        ``axis`` ('x', 'y', 'z' or a non-zero 3-vector); exact (F2, affine invariance).
        In place; returns ``self``."""
        n = _unit(axis, "axis")
        a = math.radians(float(angle_deg))
        if not math.isfinite(a):
            raise ValueError(f"angle_deg: need a finite angle, got {angle_deg!r}")
        K = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
        Q = np.eye(3) + math.sin(a) * K + (1.0 - math.cos(a)) * (K @ K)      # Rodrigues
        c = _point(centre, "centre")
        self.P = (self.P - c) @ Q.T + c
        return self

    def mirror(self, normal, point=(0.0, 0.0, 0.0)) -> "NurbsSurface":
        """Reflect in the plane through ``point`` with normal ``normal`` ('x', 'y', 'z' or a
        non-zero 3-vector); exact (F2). A reflection reverses the orientation: the normal
        a_1 x a_2 (the side a follower pressure acts on, F6) turns to the other side; follow with
        :meth:`reverse` to keep it. In place; returns ``self``."""
        n = _unit(normal, "normal")
        c = _point(point, "point")
        d = (self.P - c) @ n
        self.P = self.P - 2.0 * d[..., None] * n
        return self

    def reverse(self, direction) -> "NurbsSurface":
        """Reverse the parameter ``direction`` ('u'/0 or 'v'/1): the same surface with
        u -> U[0] + U[-1] - u, so sides u0 and u1 swap and the normal a_1 x a_2 turns over (F2).
        In place; returns ``self``."""
        d = self._dir(direction)
        if d == 0:
            self.U = self.U[0] + self.U[-1] - self.U[::-1]
            self.P, self.W = self.P[::-1].copy(), self.W[::-1].copy()
        else:
            self.V = self.V[0] + self.V[-1] - self.V[::-1]
            self.P, self.W = self.P[:, ::-1].copy(), self.W[:, ::-1].copy()
        return self

    # ------------------------------------------------------------------ refinement
    @staticmethod
    def _dir(direction) -> int:
        if direction in (0, "u", "U"):
            return 0
        if direction in (1, "v", "V"):
            return 1
        raise ValueError(f"direction must be 0/'u' or 1/'v', got {direction!r}")

    def _apply(self, d: int, M: np.ndarray) -> None:
        Pw = self.homogeneous()
        if d == 0:
            Pw = np.einsum("ij,jkl->ikl", M, Pw)
        else:
            Pw = np.einsum("kj,ijl->ikl", M, Pw)
        self._set_homogeneous(Pw)

    def insert_knots(self, direction, values) -> "NurbsSurface":
        """Insert knots ``values`` in ``direction`` ('u'/0 or 'v'/1), exactly (Boehm / A5.4 in
        homogeneous coordinates). In place; returns ``self``."""
        d = self._dir(direction)
        if d == 0:
            self.U, T = knot_insertion_matrix(self.U, self.p, values)
        else:
            self.V, T = knot_insertion_matrix(self.V, self.q, values)
        self._apply(d, T)
        return self

    def elevate_degree(self, direction, t: int = 1) -> "NurbsSurface":
        """Raise the degree in ``direction`` by ``t`` keeping geometry and parametrisation
        exactly (continuity at existing knots is kept: multiplicities grow by ``t``).
        In place; returns ``self``."""
        d = self._dir(direction)
        if d == 0:
            self.U, M = degree_elevation_matrix(self.U, self.p, t)
            self.p += int(t)
        else:
            self.V, M = degree_elevation_matrix(self.V, self.q, t)
            self.q += int(t)
        self._apply(d, M)
        return self

    def refine(self, n_u: int, n_v: int) -> "NurbsSurface":
        """Uniform h-refinement to ``n_u x n_v`` elements (simple knots, C^{p-1} at new knots).

        Each existing span is split into equal sub-spans; the counts per span follow
        :func:`split_counts`: a multiple of the current count splits every span alike
        (uniform spans stay uniform), otherwise extra parts go greedily to the spans whose
        parts are longest. ``None`` keeps the current count in that direction.
        In place; returns ``self``.
        """
        for d, (n_t, Uk) in enumerate(((n_u, self.U), (n_v, self.V))):
            br = unique_spans(Uk)
            if n_t is None:
                continue
            k = split_counts(br, n_t)
            new = [
                br[s] + (br[s + 1] - br[s]) * np.arange(1, k[s]) / k[s] for s in range(br.size - 1)
            ]
            new = np.concatenate(new) if new else np.zeros(0)
            if new.size:
                self.insert_knots(d, new)
        return self


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _unit(axis, name):
    """Unit 3-vector of 'x', 'y', 'z' or a non-zero finite 3-vector; ValueError naming `name`."""
    if isinstance(axis, str) and axis not in _AXES:
        raise ValueError(f"{name}: need 'x', 'y', 'z' or a non-zero 3-vector, got {axis!r}")
    v = np.asarray(_AXES[axis] if isinstance(axis, str) else axis, dtype=float)
    nrm = float(np.linalg.norm(v)) if v.shape == (3,) else 0.0
    if not (math.isfinite(nrm) and nrm > 0):
        raise ValueError(f"{name}: need 'x', 'y', 'z' or a non-zero finite 3-vector, got {axis!r}")
    return v / nrm


def _point(p, name):
    """Finite 3-vector; ValueError naming `name`."""
    v = np.asarray(p, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: need a finite 3-vector, got {p!r}")
    return v
