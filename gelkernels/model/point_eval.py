"""Point-law evaluation on arrays of point states, on any backend (FORMULATION F4, F5).

A point state row is (a11, a22, a12, b11, b22, b12, A11, A22, A12, B11, B22, B12, phi, mu) with
the dry reference data (A, B) = (A_hat, B_hat); a laminate's row carries the polymer fraction of
layer 0 in the phi column and those of layers 1..L-1 after mu (FORMULATION F4.1).  Used by tests and output; the element kernels
call the same functions inside.
"""
import numpy as np

from ..kernels import kernel_set
from ..kernels.layout import HESS, NQS, NST
from .materials import point_parameters


def _layers(material):
    return getattr(material, "n_layers", 1)


def _run(backend, material, section, states, which, shape, params=None):
    states = np.ascontiguousarray(states, dtype=np.float64)
    L = _layers(material)
    if states.ndim != 2 or states.shape[1] != NST + L - 1:
        raise ValueError(f"states must have shape (N, {NST + L - 1}), got {states.shape}")
    n = states.shape[0]
    params = point_parameters(material, section, (n,)) if params is None else np.asarray(params, dtype=float)
    out = backend.zeros((n,) + shape)
    kernel_set(backend, material.law, L).launch(which, q=backend.array(states), prm=backend.array(params),
                                             sq=backend.array(section.thickness_rule()), out=out)
    return backend.numpy(out)


def point_derivatives(backend, material, section, states, params=None):
    """Packed derivatives (N, 1 + NQS + L, NQS + L) of the thickness-integrated Psi in
    (a, b, phi_0..phi_{L-1}) at given phi (F4, F4.1); `params` (N, L * NPRM) overrides the
    material's uniform parameter table."""
    nq = NQS + _layers(material)
    return _run(backend, material, section, states, "point_derivatives", (HESS + nq, nq), params)


def local_phi(backend, material, section, states, params=None):
    """phi solving omega_phi = 0 at the given mu (column ST_MU), warm-started at the phi columns
    (F5, F5.1).  Returns (phi, iterations, converged) arrays; phi is (N,) for one layer, (N, L)
    for a laminate."""
    L = _layers(material)
    r = _run(backend, material, section, states, "point_phi", (L + 2,), params)
    phi = r[:, 0] if L == 1 else r[:, :L]
    return phi, r[:, L].astype(int), r[:, L + 1] > 0.5
