"""Material point laws as the Python side sees them (FORMULATION F4).

A material names the kernel point law it runs (`law`) and packs its parameters into the
4-vector the kernels take.  Parameters are checked here, before any compilation.
"""
import math
import numbers
from dataclasses import dataclass

import numpy as np


def _positive(name, value):
    if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class SaintVenantKirchhoff:
    """St. Venant-Kirchhoff plane-stress law psi = 1/2 E:C:E (classical shell benchmarks).

    youngs_modulus E > 0 [MPa], poisson_ratio nu in (-1, 0.5)."""

    youngs_modulus: float
    poisson_ratio: float = 0.0
    law = "svk"

    def __post_init__(self):
        _positive("youngs_modulus", self.youngs_modulus)
        nu = self.poisson_ratio
        if not (isinstance(nu, numbers.Real) and -1.0 < nu < 0.5):
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {nu!r}")

    def params(self):
        return np.array([self.youngs_modulus, self.poisson_ratio, 0.0, 0.0])


@dataclass(frozen=True)
class NeoHookean:
    """Incompressible neo-Hookean network measured from the dry state (F4).

    shear_modulus G > 0 [MPa] of the dry network."""

    shear_modulus: float
    law = "neo_hookean"

    def __post_init__(self):
        _positive("shear_modulus", self.shear_modulus)

    def params(self):
        return np.array([self.shear_modulus, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class Section:
    """Shell section: thickness T [mm] of the initial configuration, number of thickness Gauss
    points (F4: >= 3; 5 recommended at large curvature), initial swelling stretch lambda0 and a
    uniform, fixed polymer fraction phi (1 for a plain elastic shell)."""

    thickness: float
    n_thickness: int = 3
    lambda0: float = 1.0
    phi: float = 1.0

    def __post_init__(self):
        _positive("thickness", self.thickness)
        _positive("lambda0", self.lambda0)
        if not (isinstance(self.n_thickness, numbers.Integral) and 2 <= self.n_thickness <= 16):
            raise ValueError(f"n_thickness must be an integer in 2..16, got {self.n_thickness!r}")
        if not (isinstance(self.phi, numbers.Real) and 0.0 < self.phi <= 1.0):
            raise ValueError(f"phi must lie in (0, 1], got {self.phi!r}")

    def thickness_rule(self):
        """(2, n) array: Gauss points s in [-1/2, 1/2] and weights summing to 1."""
        s, w = np.polynomial.legendre.leggauss(self.n_thickness)
        return np.ascontiguousarray(np.stack([0.5 * s, 0.5 * w]))

    @property
    def dry_thickness(self):
        return self.thickness / self.lambda0
