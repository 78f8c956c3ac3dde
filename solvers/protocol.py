"""What the solvers use of a model and of a linear solver (docs/architecture.md, "Model
protocol").  The solvers call nothing else: no assembler, constraint table or discretisation
of a model, no solver names.  Every model class (ShellModel, GelModel, MultiPatchModel,
MultiPatchGelModel, StackedGelModel) implements these protocols; tests/test_protocol.py checks
it.

One convention for the program parameter `t` of residual, apply_prescribed and
external_force: it is the program's time.  In a static (load-controlled) program that is the
load factor, a pseudo-time that brings the loads and prescribed displacements from 0 to their
full value at t = 1; in a transient program it is the time [s] at the end of the step.
"""
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class FreeDofMap(Protocol):
    """The map between the full dof vector (n_nodes x block, and the CSR data of the fixed
    pattern) and the free (reduced) dofs: `n` free dofs, `free_full`/`free_red` the full and
    reduced index of each free dof."""

    n: int
    free_full: np.ndarray
    free_red: np.ndarray

    def vector(self, full):
        """Reduced vector of a full one."""

    def matrix(self, full_data):
        """Reduced CSR matrix of the full tangent's CSR data."""

    def expand(self, reduced):
        """Full increment (zero at constrained dofs, ties copied) of a reduced one."""


@runtime_checkable
class SolverModel(Protocol):
    """A model as static load stepping, Newton and arc-length continuation use it."""

    @property
    def state_layout(self):
        """StateLayout (gelkernels.model.state): the state's shape (n_nodes, block) and the
        shape of the history (None for a history-free model)."""

    @property
    def reduced(self) -> FreeDofMap:
        """The free-dof map of the current constraints."""

    def initial_state(self):
        """(state at t = 0, history at t = 0 or None)."""

    def apply_prescribed(self, x, t):
        """Write the constrained dofs of state x at program time t into x; returns x."""

    def residual(self, x, t, want_K=True):
        """(full residual R, full tangent CSR data or None) at state x, program time t."""

    def external_force(self, t):
        """The state-independent external forces at t (full vector): the scale of the
        convergence test."""

    def reactions(self, R):
        """Support reactions: the full residual R at the constrained dofs, ties resolved (a
        tie group's summed residual at its fixed master), zero elsewhere."""

    def field_masks(self):
        """[(field name, mask over the reduced dofs, round-off floor of its residual)]."""

    def path_mask(self):
        """Mask over the reduced dofs that measure the path (arc-length norms): the
        displacements, not Lagrange multipliers."""

    def near_nullspace(self, x):
        """Near-nullspace of the reduced tangent at state x (reduced.n, k), for AMG."""

    def band_orderings(self):
        """Orders of the reduced unknowns (a tuple of permutations, possibly empty) that a
        banded factorisation may weigh (LinearSolver.set_orderings): the sweep along the mesh."""

    def info(self):
        """Backend, device, sizes (dict) for results and logs."""


@runtime_checkable
class TransientModel(SolverModel, Protocol):
    """A model with a time program and a quadrature-point history, as solve_transient uses it."""

    def begin_step(self, dt, history):
        """Start a step of size dt [s] from the converged history of the last step."""

    def history(self):
        """The history of the last residual evaluation (the converged one after a solve)."""

    def combine_histories(self, histories, weights):
        """The history whose storage (solvent content, F3) is the weighted sum of those of
        `histories` (weights summing to 1): the storage term of a multistep formula as the
        history of begin_step (F8.1)."""

    def influx(self, R):
        """Solvent [mol] that entered through the chemical-potential Dirichlet dofs during the
        step, from the step's full residual R (the time-integrated mu-rows, F7)."""


@runtime_checkable
class LinearSolver(Protocol):
    """A linear solver as the solvers use it: `name` (recorded in results), capabilities, and
    solve(K, b, near_nullspace=None) -> x (b one right-hand side, or several as columns when
    supports_multiple_rhs), and what the last solve learnt of the tangent's inertia
    (last_pivots: solvers.linear.PivotInfo, None for an iterative solver)."""

    name: str
    needs_near_nullspace: bool
    supports_multiple_rhs: bool
    last_pivots: object   # PivotInfo (det sign, negative pivots) of the last factorisation, or None
    # accepts_full_data: the solver reduces the full tangent values itself, where they are
    # (solvers/cudss.py: on the GPU, from values that may be a device array); newton_solve then
    # passes linear.matrix(model.reduced, K_full) to solve() instead of reduced.matrix(K_full)
    # (read with getattr, default False, so that a solver without it keeps working)
    accepts_full_data: bool
    # reuses_factorisation: resolve(b) solves with the last solve's factors (Newton's chord
    # steps, solvers/newton.py); False for an iterative solver (read with getattr, default False)
    reuses_factorisation: bool


    def matrix(self, reduced, full_data):
        """The reduced matrix that solve() takes, from the full tangent values (FreeDofMap:
        reduced.matrix(full_data) for a host solver)."""

    def solve(self, K, b, near_nullspace=None):
        """x with K x = b."""

    def resolve(self, b):
        """x with K x = b for the K of the last solve, from its factors (reuses_factorisation)."""

    def set_orderings(self, orders):
        """Orders of the unknowns the solver may weigh for its factorisations (the model's
        band_orderings; a solver with its own reordering ignores them)."""
