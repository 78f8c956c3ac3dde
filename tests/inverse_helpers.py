"""A cheap analytic stand-in for gelkernels.inverse.ForwardProblem (same protocol: evaluate,
path_range, key, with_sample, sample, output_times), importable by spawned workers."""
import math
import os
from dataclasses import dataclass, replace

import numpy as np

from gelkernels.inverse.problems import ForwardSolveError, Observation

X = np.linspace(0.05, 1.0, 20)


@dataclass(frozen=True)
class AnalyticProblem:
    """u_j = (a x_j, b x_j^2 (1 + c x_j), a b exp(-x_j)) and mu_j = a + eps b x_j at 20 points
    x_j (a, b correlated through u_z and mu only); `fail_above` raises ForwardSolveError for a > fail_above (a solve that does not
    converge), `die_at` kills the worker process when a == die_at (a dead worker)."""

    c: float = 0.0
    eps: float = 1.0
    fail_above: float = math.inf
    die_at: float = math.nan
    sample: tuple = None
    output_times: tuple = (1.0,)

    def path_range(self, path):
        if path not in ("a", "b"):
            raise ValueError(f"unknown design-variable path {path!r}; known: ['a', 'b']")
        return (-math.inf, math.inf, False, False)

    def key(self):
        return repr(self)

    def with_sample(self, sample):
        return replace(self, sample=sample)

    def evaluate(self, values):
        a, b = values.get("a", 1.0), values.get("b", 1.0)
        if a == self.die_at:
            os._exit(3)
        if a > self.fail_above:
            raise ForwardSolveError(f"forward solve at {values} did not finish: test failure")
        u = np.stack([a * X, b * X ** 2 * (1 + self.c * X), a * b * np.exp(-X)], axis=1)
        mu = a + self.eps * b * X
        return Observation(np.array([1.0]), u[None], mu[None], {})


def analytic_measurements(problem, values, noise=0.5, seed=0, fields=("u", "mu")):
    from gelkernels.inverse import synthetic
    return synthetic(problem, values, noise, seed, fields)[0]
