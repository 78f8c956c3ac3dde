"""Design variables of the inverse analysis (FORMULATION F10): named paths into a forward
problem, each with bounds s_l <= s <= s_u, a start, a scale and a prior.

The optimiser and the Tikhonov term work on the scaled variables gamma = s / scale; the prior
gamma0 is the START value unless the user gives one (F10: never the target).
"""
import math
import numbers
from dataclasses import dataclass

import numpy as np


def _finite(name, v):
    if not (isinstance(v, numbers.Real) and math.isfinite(v)):
        raise ValueError(f"{name} must be a finite number, got {v!r}")
    return float(v)


@dataclass(frozen=True)
class DesignVariable:
    """One design variable s_i (F10): `path` into the problem (e.g. 'model.mu0'), bounds
    `lower` < `upper`, `start` inside them, `scale` > 0 (default |start|, else the bound width)
    and `prior` (default: the start)."""

    path: str
    start: float
    lower: float
    upper: float
    scale: float = None
    prior: float = None

    def __post_init__(self):
        if not isinstance(self.path, str) or not self.path:
            raise ValueError(f"path must be a non-empty string, got {self.path!r}")
        lo = _finite(f"{self.path}: lower", self.lower)
        up = _finite(f"{self.path}: upper", self.upper)
        if not lo < up:
            raise ValueError(f"{self.path}: bounds inverted or empty, need lower < upper, got "
                             f"lower={lo!r}, upper={up!r}")
        s0 = _finite(f"{self.path}: start", self.start)
        if not lo <= s0 <= up:
            raise ValueError(f"{self.path}: start {s0!r} outside the bounds [{lo!r}, {up!r}]")
        scale = self.scale
        if scale is None:
            scale = abs(s0) if s0 != 0 else up - lo
        scale = _finite(f"{self.path}: scale", scale)
        if scale <= 0:
            raise ValueError(f"{self.path}: scale must be > 0, got {scale!r}")
        prior = s0 if self.prior is None else _finite(f"{self.path}: prior", self.prior)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "prior", prior)
        for name in ("lower", "upper", "start"):
            object.__setattr__(self, name, float(getattr(self, name)))


class DesignSpace:
    """An ordered set of design variables, checked against the problem's admissible ranges
    before any solve (F10)."""

    def __init__(self, variables, problem=None):
        self.variables = [v if isinstance(v, DesignVariable) else DesignVariable(**v) for v in variables]
        if not self.variables:
            raise ValueError("at least one design variable is needed")
        paths = [v.path for v in self.variables]
        if len(set(paths)) != len(paths):
            raise ValueError(f"design-variable paths repeat: {paths}")
        if problem is not None:
            for v in self.variables:
                lo, up = problem.path_range(v.path)[:2]
                closed = problem.path_range(v.path)[2:] or (False, False)
                ok_lo = lo <= v.lower if closed[0] else lo < v.lower
                ok_up = v.upper <= up if closed[1] else v.upper < up
                if not (ok_lo and ok_up):
                    br = ("[" if closed[0] else "(", "]" if closed[1] else ")")
                    raise ValueError(f"{v.path}: bounds [{v.lower!r}, {v.upper!r}] must lie inside the "
                                     f"admissible range {br[0]}{lo!r}, {up!r}{br[1]}")

    @property
    def paths(self):
        return [v.path for v in self.variables]

    @property
    def n(self):
        return len(self.variables)

    def _a(self, name):
        return np.array([getattr(v, name) for v in self.variables], dtype=float)

    @property
    def scale(self):
        return self._a("scale")

    @property
    def lower(self):
        return self._a("lower")

    @property
    def upper(self):
        return self._a("upper")

    @property
    def start(self):
        return self._a("start")

    @property
    def prior(self):
        return self._a("prior")

    def gamma(self, s):
        """Scaled variables gamma = s / scale."""
        return np.asarray(s, dtype=float) / self.scale

    def values(self, s):
        """{path: value} of a design vector s (unscaled)."""
        return {p: float(x) for p, x in zip(self.paths, np.asarray(s, dtype=float))}

    def spec(self):
        """Plain-data description (for results files)."""
        return [dict(path=v.path, start=v.start, lower=v.lower, upper=v.upper, scale=v.scale,
                     prior=v.prior) for v in self.variables]
