"""Material point laws as the Python side sees them (FORMULATION F4).

A material names the kernel point law it runs (`law`, a key of gelkernels.kernels.LAWS) and
writes its parameters into the slots of the per-quadrature-point table the kernels read
(`fill`, layout PRM_* of gelkernels/kernels/layout.py).  Parameters are checked here, before
any compilation.
"""
import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..kernels.layout import NPRM, PRM_AUX, PRM_CHI, PRM_DIFF, PRM_MOD, PRM_OMEGA, PRM_RT, PRM_TD
from ..units import R_GAS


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

    def fill(self, table):
        """Write E and nu into a parameter table (..., NPRM)."""
        table[..., PRM_MOD] = self.youngs_modulus
        table[..., PRM_AUX] = self.poisson_ratio


@dataclass(frozen=True)
class NeoHookean:
    """Incompressible neo-Hookean network measured from the dry state (F4).

    shear_modulus G > 0 [MPa] of the dry network."""

    shear_modulus: float
    law = "neo_hookean"

    def __post_init__(self):
        _positive("shear_modulus", self.shear_modulus)

    def fill(self, table):
        """Write G into a parameter table (..., NPRM)."""
        table[..., PRM_MOD] = self.shear_modulus


@dataclass(frozen=True)
class Gent:
    """Incompressible Gent network measured from the dry state (F4 with finite extensibility):
    psi = -(G J_m / 2) ln(1 - (I1 - 3)/J_m) + G ln phi.

    shear_modulus G > 0 [MPa], extensibility J_m > 0 (the limit of I1 - 3; J_m -> infinity
    gives the neo-Hookean law)."""

    shear_modulus: float
    jm: float
    law = "gent"

    def __post_init__(self):
        _positive("shear_modulus", self.shear_modulus)
        _positive("jm", self.jm)

    def fill(self, table):
        """Write G and J_m into a parameter table (..., NPRM)."""
        table[..., PRM_MOD] = self.shear_modulus
        table[..., PRM_AUX] = self.jm


@dataclass(frozen=True)
class MooneyRivlin:
    """Incompressible Mooney-Rivlin network measured from the dry state (F4):
    psi = C10 (I1 - 3) + C01 (I2 - 3) + 2 (C10 + 2 C01) ln phi.

    c10 > 0 and c01 >= 0 [MPa]; the small-strain shear modulus is G = 2 (c10 + c01)."""

    c10: float
    c01: float = 0.0
    law = "mooney_rivlin"

    def __post_init__(self):
        _positive("c10", self.c10)
        if not (isinstance(self.c01, numbers.Real) and math.isfinite(self.c01) and self.c01 >= 0):
            raise ValueError(f"c01 must be a finite number >= 0, got {self.c01!r}")

    @property
    def shear_modulus(self):
        """Small-strain shear modulus 2 (C10 + C01) [MPa]."""
        return 2.0 * (self.c10 + self.c01)

    def fill(self, table):
        """Write G = 2 (C10 + C01) and r = C01/(C10 + C01) into a parameter table (..., NPRM)."""
        table[..., PRM_MOD] = self.shear_modulus
        table[..., PRM_AUX] = self.c01 / (self.c10 + self.c01)


@dataclass(frozen=True)
class Gel:
    """Swelling gel (F4): incompressible dry network plus Flory-Huggins mixing.

    shear_modulus G > 0 [MPa] of the dry network, chi in [0, 1/2] (larger only with
    allow_chi_above_half), temperature > 0 [K], solvent molar volume omega > 0 [mm^3/mol],
    diffusivity > 0 [mm^2/s] (transport, F7).  network: 'neo_hookean' (F4, the default),
    'gent' (finite extensibility jm > 0: the network stiffens as I1 - 3 approaches jm) or
    'mooney_rivlin' (c01_fraction = C01/(C10 + C01) in [0, 1), G = 2 (C10 + C01))."""

    shear_modulus: float
    chi: float = 0.1
    temperature: float = 298.0
    omega: float = 1.0e5
    diffusivity: float = 5.0e-3
    allow_chi_above_half: bool = False
    network: str = "neo_hookean"
    jm: float | None = None
    c01_fraction: float | None = None

    def __post_init__(self):
        for name in ("shear_modulus", "temperature", "omega", "diffusivity"):
            _positive(name, getattr(self, name))
        chi = self.chi
        top = math.inf if self.allow_chi_above_half else 0.5
        if not (isinstance(chi, numbers.Real) and 0.0 <= chi <= top):
            raise ValueError(f"chi must lie in [0, {top}] (set allow_chi_above_half to exceed 1/2), "
                             f"got {chi!r}")
        if self.network not in _GEL_NETWORKS:
            raise ValueError(f"network must be one of {tuple(_GEL_NETWORKS)}, got {self.network!r}")
        if (self.jm is not None) != (self.network == "gent"):
            raise ValueError("jm (> 0) is given for, and only for, network = 'gent'")
        if self.jm is not None:
            _positive("jm", self.jm)
        if self.c01_fraction is not None and self.network != "mooney_rivlin":
            raise ValueError("c01_fraction is given only for network = 'mooney_rivlin'")
        r = self.c01_fraction
        if self.network == "mooney_rivlin" and not (isinstance(r, numbers.Real) and 0.0 <= r < 1.0):
            raise ValueError(f"c01_fraction must lie in [0, 1) for network = 'mooney_rivlin', got {r!r}")

    @property
    def law(self):
        """The kernel point law (gelkernels.kernels.LAWS) of this network."""
        return _GEL_NETWORKS[self.network]

    @property
    def RT(self):
        """R theta [N mm/mol]."""
        return R_GAS * self.temperature

    def fill(self, table):
        """Write G, the network parameter, chi, R theta, Omega and D into a parameter table (..., NPRM)."""
        table[..., PRM_MOD] = self.shear_modulus
        table[..., PRM_AUX] = {"neo_hookean": 0.0, "gent": self.jm, "mooney_rivlin": self.c01_fraction}[self.network]
        table[..., PRM_CHI] = self.chi
        table[..., PRM_RT] = self.RT
        table[..., PRM_OMEGA] = self.omega
        table[..., PRM_DIFF] = self.diffusivity

    def mu_free(self, phi):
        """mu_loc of a flat, stress-free isotropically swollen state (F5), N mm/mol:
        R theta [ln(1 - phi) + phi + chi phi^2] + Omega dpsi_net/dJ at lam = phi^(-1/3), with
        dpsi_net/dJ = G f: f = 1/lam - lam^-3 (neo-Hookean), 1/(lam u) - lam^-3 with
        u = 1 - 3 (lam^2 - 1)/jm (Gent), (1 - r)(1/lam - lam^-3) + 2 r (lam - lam^-3) with
        r = C01/(C10 + C01) (Mooney-Rivlin: 2 C10 = G (1 - r), 4 C01 = 2 G r)."""
        lam = phi ** (-1.0 / 3.0)
        if self.network == "gent":
            f = 1.0 / (lam * (1.0 - 3.0 * (lam * lam - 1.0) / self.jm)) - lam ** -3
        elif self.network == "mooney_rivlin":
            r = self.c01_fraction
            f = (1.0 - r) * (1 / lam - lam ** -3) + 2.0 * r * (lam - lam ** -3)
        else:
            f = 1 / lam - lam ** -3
        return self.RT * (math.log(1 - phi) + phi + self.chi * phi ** 2) + self.omega * self.shear_modulus * f


_GEL_NETWORKS = {"neo_hookean": "gel", "gent": "gel_gent", "mooney_rivlin": "gel_mooney_rivlin"}

#: the tolerance of the layers' fractions summing to 1
FRACTION_RTOL = 1e-12


@dataclass(frozen=True)
class Layer:
    """One layer of a laminate (FORMULATION F4.1): its fraction of the dry thickness T_d (> 0)
    and its gel (materials.Gel: its own G, network parameter, chi, Omega, D)."""

    fraction: float
    material: Gel


@dataclass(frozen=True)
class Laminate:
    """A gel sheet of layers through the thickness (FORMULATION F4.1), bottom (the side of
    -n) to top: each layer a `Layer` (its fraction of the dry thickness and its Gel), uniform
    polymer fraction within a layer, every layer in local equilibrium with the one mu.  The
    layers share the network law and the temperature (R theta); fractions are > 0 and sum to 1.
    One layer of fraction 1 is exactly its Gel."""

    layers: tuple

    def __post_init__(self):
        from ..kernels import MAX_LAYERS

        layers = tuple(self.layers)
        object.__setattr__(self, "layers", layers)
        if not 1 <= len(layers) <= MAX_LAYERS:
            raise ValueError(f"layers: {len(layers)} layers, allowed 1..{MAX_LAYERS}")
        for i, layer in enumerate(layers):
            if not isinstance(layer, Layer) or not isinstance(layer.material, Gel):
                raise ValueError(f"layers[{i}]: must be a Layer(fraction, Gel(...)), got {layer!r}")
            f = layer.fraction
            if not (isinstance(f, numbers.Real) and math.isfinite(f) and 0.0 < f <= 1.0):
                raise ValueError(f"layers[{i}].fraction must lie in (0, 1], got {f!r}")
            if layer.material.network != layers[0].material.network:
                raise ValueError(f"layers[{i}].material.network must be {layers[0].material.network!r} "
                                 f"(the layers share one network law), got {layer.material.network!r}")
            if layer.material.temperature != layers[0].material.temperature:
                raise ValueError(f"layers[{i}].material.temperature must be {layers[0].material.temperature!r} "
                                 f"(the layers share R theta), got {layer.material.temperature!r}")
        total = math.fsum(layer.fraction for layer in layers)
        if abs(total - 1.0) > FRACTION_RTOL:
            raise ValueError(f"layers: the fractions must sum to 1 (within {FRACTION_RTOL:g}), got {total!r}")

    @property
    def n_layers(self):
        """Number of layers L."""
        return len(self.layers)

    @property
    def fractions(self):
        """The layers' fractions of the dry thickness, bottom to top."""
        return tuple(float(layer.fraction) for layer in self.layers)

    @property
    def law(self):
        """The kernel point law of the layers' network."""
        return self.layers[0].material.law

    @property
    def RT(self):
        """R theta [N mm/mol] (common)."""
        return self.layers[0].material.RT

    @property
    def shear_modulus(self):
        """The thickness-weighted mean of the layers' G [MPa] (a scale, e.g. of round-off floors)."""
        return math.fsum(layer.fraction * layer.material.shear_modulus for layer in self.layers)

    @property
    def omega(self):
        """1 / sum_l f_l / Omega_l [mm^3/mol]: the solvent scale of the laminate (C = T_d (1/phi - 1)/omega
        when every layer has the same phi)."""
        return 1.0 / math.fsum(layer.fraction / layer.material.omega for layer in self.layers)

    def fill(self, table):
        """Write each layer's parameters into its slots of a table (..., L * NPRM)."""
        for l, layer in enumerate(self.layers):
            layer.material.fill(table[..., l * NPRM:(l + 1) * NPRM])

    def mu_free(self, phi):
        """sum_l f_l mu_free,l(phi) [N mm/mol]: the thickness-weighted free-swelling chemical
        potential of the layers at one phi (defines the initial mu_i of a laminate at phi0, F8,
        F5.1)."""
        return math.fsum(layer.fraction * layer.material.mu_free(phi) for layer in self.layers)


def n_layers(material):
    """Layers through the thickness of a material (1 unless a Laminate)."""
    return getattr(material, "n_layers", 1)


def layer_fractions(material):
    """The layers' fractions of the dry thickness ((1.0,) unless a Laminate)."""
    return getattr(material, "fractions", (1.0,))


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


def point_parameters(material, section, shape):
    """The per-quadrature-point parameter table (shape + (L * NPRM,)) of a uniform material and
    section (F4, F4.1): the kernels' layout l * NPRM + PRM_*, layer l's dry thickness
    f_l T_d in its PRM_TD (one layer: T_d)."""
    fr = layer_fractions(material)
    table = np.zeros(tuple(shape) + (len(fr) * NPRM,))
    material.fill(table)
    for l, f in enumerate(fr):
        table[..., l * NPRM + PRM_TD] = f * section.dry_thickness
    return table


#: material parameters that may vary over the sheet (fields.FIELD_PARAMETERS) -> kernel slot
FIELD_SLOTS = {"shear_modulus": PRM_MOD, "chi": PRM_CHI, "dry_thickness": PRM_TD, "omega": PRM_OMEGA,
               "diffusivity": PRM_DIFF}


def field_columns(name, n_layers):
    """(parameter, columns of the (E, G, L * NPRM) table) that the field `name` sets (F4.1): a
    parameter name ('shear_modulus', ...) sets it in every layer (the laminate's dry thickness:
    every layer's, in proportion), 'layers.<l>.<parameter>' in layer l only (not the dry
    thickness, whose layers keep their fractions)."""
    parts = name.split(".")
    if len(parts) == 3 and parts[0] == "layers":
        if not (parts[1].isdigit() and int(parts[1]) < n_layers):
            raise ValueError(f"fields.{name}: layer {parts[1]} does not exist (layers 0..{n_layers - 1})")
        if parts[2] not in FIELD_SLOTS or parts[2] == "dry_thickness":
            known = ", ".join(k for k in FIELD_SLOTS if k != "dry_thickness")
            raise ValueError(f"fields.{name}: not a layer field parameter (known: {known})")
        return parts[2], [int(parts[1]) * NPRM + FIELD_SLOTS[parts[2]]]
    if name not in FIELD_SLOTS:
        from .fields import FIELD_PARAMETERS

        raise ValueError(f"fields.{name}: not a field parameter (known: {', '.join(FIELD_PARAMETERS)}, "
                         "or layers.<l>.<parameter> for one layer of a laminate)")
    return name, [l * NPRM + FIELD_SLOTS[name] for l in range(n_layers)]


def field_parameters(table, fields, points):
    """A copy of the parameter table (E, G, L * NPRM) with the columns of `fields` (field name ->
    fields.Field; names as in field_columns) replaced by the fields' values at the quadrature
    points `points` (F4, F4.1, issue 13); a dry-thickness field keeps the layers' fractions of
    the table.  Every field is validated against its parameter's admissible range first (one-line
    error naming the field), before anything is evaluated."""
    from .fields import validate_field

    n_layers = np.shape(table)[-1] // NPRM
    cols = {}
    for name, field in fields.items():
        param, cols[name] = field_columns(name, n_layers)
        validate_field(f"fields.{name}", field)
    out = np.array(table, dtype=float)
    td = out[..., PRM_TD::NPRM]
    fractions = td / td.sum(axis=-1, keepdims=True)
    for name, field in fields.items():
        if hasattr(field, "knots_u") and np.isnan(points.uv).any():
            raise ValueError(f"fields.{name}: a SplineField lives on one patch's parameter domain; this "
                             "multi-patch model takes constant, per-element or radial fields")
        try:
            values = field.evaluate(points)
        except ValueError as exc:      # e.g. a per-element table of the wrong length
            raise ValueError(f"fields.{name}: {str(exc).split(': ', 1)[-1]}") from None
        if values.shape != out.shape[:2]:
            raise ValueError(f"fields.{name}: {values.shape} values for {out.shape[:2]} quadrature points")
        for c in cols[name]:
            out[..., c] = values * fractions[..., c // NPRM] if name == "dry_thickness" else values
    return out
