"""State types shared by the model, the solvers and the results files (docs/architecture.md,
"Layers" and "Model protocol"): the layout of a model's state, the step-loop state of a
transient run, one accepted step as a callback sees it, and the error a model raises when a
point-wise local solve fails.

They live in the model layer because the assembler raises LocalSolveError and the transient
stepper (solvers/) and the results files (gelkernels/io/) both read and write TransientState.
"""
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateLayout:
    """The layout of a model's state (docs/architecture.md, "Model protocol"): `n_nodes` rows
    (control points, then any Lagrange multipliers) of `block` dofs (3: x, y, z; 4: and mu),
    flattened row by row into the full dof vector, and the shape of the quadrature-point
    history (E, G), or None for a model without one."""

    n_nodes: int
    block: int
    history_shape: tuple = None

    @property
    def shape(self):
        """Shape of the state array (n_nodes, block)."""
        return (self.n_nodes, self.block)


class LocalSolveError(RuntimeError):
    """The per-point phi solve (F5) found no admissible root."""


@dataclass
class TransientState:
    """Everything the step loop depends on between two steps (F8): time t [s], state z
    (n_cp, 4), quadrature-point phi history phi_n (E, G), the controller's next step dt [s],
    the index of the next output time, the number of accepted and failed steps so far and the
    time-integrated boundary influx [mol].  The error-controlled BDF2 program (F8.1,
    docs/time_integration.md) also needs the past: past_phi (k, E, G), the phi of the k <= 2
    steps before phi_n, newest first; past_dt, the last k accepted step sizes [s], newest
    first; step_influx, the influx of the last accepted step [mol].  Backward Euler leaves
    them empty.  rates (k, n_cp, 4) and rate_dt: the Newton predictor's past
    (solvers/transient.py), (z_j - z_j-1) / h_j of the k <= 2 last accepted steps and their
    sizes h_j [s], newest first (None: start from z)."""

    t: float
    z: np.ndarray
    phi_n: np.ndarray
    dt: float
    k_out: int = 0
    n_steps: int = 0
    failed_steps: int = 0
    influx: float = 0.0
    past_phi: np.ndarray = None
    past_dt: tuple = ()
    step_influx: float = 0.0
    rates: np.ndarray = None
    rate_dt: tuple = ()


@dataclass
class StepRecord:
    """One accepted step as `on_step` sees it: the step size used, its Newton log, whether t is
    an output time (then `reactions` holds the full residual at the constrained dofs) and the
    loop state after the step (`state`, enough to restart from)."""

    step: float
    newton: object
    output: bool
    reactions: np.ndarray
    state: TransientState
