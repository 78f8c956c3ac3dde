"""Inverse analysis (FORMULATION F10): identify the stimulus behind a target shape.

Design variables (design.py) are dotted paths into a forward problem (problems.py); synthetic
or measured data (measurements.py); the objective of Eq. 104 minimised by MMA (mma.py) with
finite-difference gradients whose n + 1 solves run as one batch (batch.py), serial, in a process
pool, on a dask cluster or any concurrent.futures executor; the residual L-curve for beta
(lcurve.py); resumable per-iteration records and the identifiability report (identify.py).
"""
from .batch import BatchResult, MemberFailure, register_runner, run_batch, sweep
from .cli import add_inverse_arguments, add_lcurve_arguments, cli_inverse, cli_lcurve
from .design import DesignSpace, DesignVariable
from .disk_problems import build_seed_9_4, build_seed_9_5
from .identify import InverseError, InverseResult, Objective, identifiability, invert
from .lcurve import LCurveResult, choose_knee, lcurve
from .measurements import Measurements, synthetic
from .mma import MMA, MMAState, mma_minimize
from .problems import (
                       BUILDERS,
                       ForwardProblem,
                       ForwardSolveError,
                       Observation,
                       build_seed_9_1,
                       build_seed_9_2,
                       build_seed_9_3,
                       register_builder,
)

__all__ = [
                       "BUILDERS",
                       "MMA",
                       "BatchResult",
                       "DesignSpace",
                       "DesignVariable",
                       "ForwardProblem",
                       "ForwardSolveError",
                       "InverseError",
                       "InverseResult",
                       "LCurveResult",
                       "MMAState",
                       "Measurements",
                       "MemberFailure",
                       "Objective",
                       "Observation",
                       "add_inverse_arguments",
                       "add_lcurve_arguments",
                       "build_seed_9_1",
                       "build_seed_9_2",
                       "build_seed_9_3",
                       "build_seed_9_4",
                       "build_seed_9_5",
                       "choose_knee",
                       "cli_inverse",
                       "cli_lcurve",
                       "identifiability",
                       "invert",
                       "lcurve",
                       "mma_minimize",
                       "register_builder",
                       "register_runner",
                       "run_batch",
                       "sweep",
                       "synthetic",
]
