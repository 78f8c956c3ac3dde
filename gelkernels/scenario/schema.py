"""Scenario files: the schema (pydantic) and its validation (FORMULATION F1, F8).

A scenario is a TOML file (or the same structure as a dict) describing geometry, mesh,
material, section, boundary conditions, loads, the time or load program, the solver, the
backend and the outputs of one run.  Every number is in the internal unit system
(F1: mm, N, s, mol, K; MPa, N mm/mol, mm^3/mol, mm^2/s), which the file states with
``units = "mm-N-s-mol-K"``; each field's unit is in its description (docs/scenarios.md).

Validation happens up front, before any backend is touched: unknown keys, missing fields,
wrong types (no coercion of strings to numbers), NaN/inf, out-of-range values and
inconsistent combinations raise :class:`ScenarioError`, whose message names every offending
field with its allowed range.  Parsing uses ``tomllib`` and pydantic only: nothing in a
scenario is ever executed.
"""
from __future__ import annotations

import copy
import math
import os
try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
import typing
from typing import Annotated, Literal, Optional, Union

import annotated_types as at
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError, field_validator, model_validator

from . import limits
from gelkernels.model.materials import Gel
from solvers.continuation import FALLBACKS, ContinuationOptions
from solvers.newton import NewtonOptions
from solvers.transient import PREDICTORS, RTOL_TIME, TransientOptions

_TIME = TransientOptions()        # the solver's defaults of the time program
_ARC = ContinuationOptions(1.0)   # the path following's defaults ([continuation])


Side = Literal["u0", "u1", "v0", "v1"]
Axis = Literal["x", "y", "z"]
Components = Annotated[str, Field(pattern=r"^(x|y|z|xy|yx|xz|zx|yz|zy|xyz|xzy|yxz|yzx|zxy|zyx)$",
                                  description="displacement components, distinct letters from 'xyz'")]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3, description="3-vector")]


class ScenarioError(ValueError):
    """A scenario failed validation.  `errors` is a list of (field, message) pairs; str() lists
    them one per line, each naming the field (dotted path) and the allowed range."""

    def __init__(self, errors, source=None):
        self.errors = list(errors)
        self.source = source
        head = f"invalid scenario{f' {source}' if source else ''}:"
        super().__init__("\n".join([head] + [f"  {f}: {m}" for f, m in self.errors]))


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


# --------------------------------------------------------------------------- geometry
class _GeometryBase(_Model):
    pass


class Rectangle(_GeometryBase):
    """Flat rectangle [0, Lx] x [0, Ly] in the x-y plane (u along x, v along y)."""

    type: Literal["rectangle"]
    Lx: float = Field(gt=0, description="side along u [mm]")
    Ly: float = Field(gt=0, description="side along v [mm]")
    origin: Vec3 = Field(default=[0.0, 0.0, 0.0], description="corner u = v = 0 [mm]")


class ArchedStrip(_GeometryBase):
    """Circular-arc strip in the x-z plane (u along the arc), width along y."""

    type: Literal["arched_strip"]
    span: float = Field(gt=0, description="distance between the supports [mm]")
    rise: float = Field(gt=0, description="midspan height [mm]")
    width: float = Field(gt=0, description="width along y [mm]")


class CylindricalPanel(_GeometryBase):
    """Cylindrical panel, axis along y, apex at z = radius (the Scordelis-Lo roof)."""

    type: Literal["cylindrical_panel"]
    radius: float = Field(gt=0, description="radius [mm]")
    length: float = Field(gt=0, description="length along the axis [mm]")
    half_angle_deg: float = Field(gt=0, le=180, description="half opening angle [deg]")
    centre_angle_deg: float = Field(default=0.0, ge=-360, le=360, description=(
        "angle of the panel's middle from the vertical [deg] (0: symmetric about the apex)"))


class NurbsPatch(_GeometryBase):
    """A NURBS patch given by its degrees, open knot vectors, control net and weights."""

    type: Literal["nurbs"]
    degree: Annotated[list[Annotated[int, Field(ge=2, le=8)]], Field(min_length=2, max_length=2)] = Field(
        description="degrees [p, q] (>= 2: Kirchhoff-Love needs C1, F2)")
    knots_u: list[float] = Field(description="open knot vector in u (first/last p+1 equal, "
                                             "non-decreasing, interior multiplicity <= p-1)")
    knots_v: list[float] = Field(description="open knot vector in v (as knots_u, with q)")
    control_points: list[list[Vec3]] = Field(description="control net [nu][nv][3] [mm]")
    weights: Optional[list[list[Annotated[float, Field(gt=0)]]]] = Field(
        default=None, description="weights [nu][nv] > 0 (default all 1)")


class Disk(_GeometryBase):
    """Flat full disk in the x-y plane centred at the origin: one patch with a collapsed centre
    (u circumferential, v radial; nurbs.geometry.disk_collapsed_centre), built as a one-patch
    MultiPatchGelModel (MultiPatchModel for a shell) whose centre row and seam are merged nodes
    (docs/multipatch.md)."""

    type: Literal["disk"]
    radius: float = Field(gt=0, description="radius R [mm]")


# --------------------------------------------------------------------------- multi-patch sheets (issue 16)
class PatchEntry(NurbsPatch):
    """One patch of a multi-patch sheet: a NURBS patch as [geometry] type = "nurbs", with its
    own element counts (degree-elevated to mesh.degree like a single patch)."""

    elements: Optional[Annotated[list[Annotated[int, Field(ge=1, le=4096)]], Field(min_length=2, max_length=2)]] = Field(
        default=None, description="elements [n_u, n_v] of this patch, each 1..4096 (default mesh.elements)")


class Patches(_GeometryBase):
    """Several NURBS patches joined at shared edges (gelkernels/model/multipatch.py,
    docs/multipatch.md): coincident control points are merged (C0) and the C1 rows across every
    interface and every C0 line inside a patch are coupled by Lagrange multipliers (or a
    penalty).  Sides of boundary conditions and loads name their patch (`patch = k`)."""

    type: Literal["patches"]
    patches: Annotated[list[PatchEntry], Field(min_length=1, max_length=limits.MAX_PATCHES)] = Field(
        description=f"the patches, 1..{limits.MAX_PATCHES}; patch k is the k-th entry")
    coupling: Literal["lagrange", "penalty"] = Field(default="lagrange", description=(
        "lagrange: exact C1 rows by multipliers; penalty: penalty x (modulus x thickness) x C^T C"))
    penalty: float = Field(default=1.0e4, gt=0, description="penalty factor [-] (coupling = 'penalty')")
    merge_tol: float = Field(default=1.0e-9, gt=0, description="distance [mm] below which control points merge")


MULTI_PATCH = ("disk", "patches")      # geometry types built as multi-patch models



# ---- benchmark geometries and rigid motions (issue 15, item 4; gelkernels/nurbs/geometry.py) ----
_Pair = Annotated[list[float], Field(min_length=2, max_length=2)]


class SphereZone(_GeometryBase):
    """Zone of the sphere centred at the origin: longitude (from +x toward +y) and latitude (from
    the equator toward +z) ranges in degrees; u = longitude, v = latitude; a latitude range
    ending below 90 leaves a hole at the pole (nurbs.geometry.sphere_zone)."""

    type: Literal["sphere_zone"]
    radius: float = Field(gt=0, description="radius [mm]")
    lon_deg: _Pair = Field(default=[0.0, 90.0], description="[lon0, lon1] [deg], 0 < lon1 - lon0 <= 360")
    lat_deg: _Pair = Field(default=[0.0, 90.0], description="[lat0, lat1] [deg], -90 <= lat0 < lat1 <= 90")


class SphereOctant(_GeometryBase):
    """Sphere octant x, y, z >= 0 (nurbs.geometry.sphere_octant; pole row collapsed)."""

    type: Literal["sphere_octant"]
    radius: float = Field(gt=0, description="radius [mm]")


class SphericalCap(_GeometryBase):
    """Spherical cap around the +z pole, full circle in u (seam at u = 0 / 1, to be tied),
    rim at v = 0, pole at v = 1 (nurbs.geometry.spherical_cap)."""

    type: Literal["spherical_cap"]
    radius: float = Field(gt=0, description="radius [mm]")
    cap_angle_deg: float = Field(gt=0, le=180, description="polar half-angle [deg] (90: hemisphere)")


class Hemisphere(_GeometryBase):
    """Upper hemisphere: the spherical cap of 90 deg (nurbs.geometry.hemisphere)."""

    type: Literal["hemisphere"]
    radius: float = Field(gt=0, description="radius [mm]")


class Annulus(_GeometryBase):
    """Flat annulus or annular sector in the x-y plane: u circumferential from +x over angle_deg
    (360: seam at u = 0 / 1, a slit unless tied), v radial (nurbs.geometry.annulus)."""

    type: Literal["annulus"]
    r_in: float = Field(ge=0, description="inner radius [mm], < r_out")
    r_out: float = Field(gt=0, description="outer radius [mm]")
    angle_deg: float = Field(default=360.0, gt=0, le=360, description="opening angle [deg]")


class Translate(_Model):
    """Move the surface by `offset`."""

    kind: Literal["translate"]
    offset: Vec3 = Field(description="translation [mm]")


class Rotate(_Model):
    """Rotate the surface by `angle_deg` (right-handed) about the line through `centre` along `axis`."""

    kind: Literal["rotate"]
    axis: Union[Axis, Vec3] = Field(description="'x', 'y', 'z' or a non-zero 3-vector")
    angle_deg: float = Field(description="angle [deg]")
    centre: Vec3 = Field(default=[0.0, 0.0, 0.0], description="a point of the axis [mm]")


class Mirror(_Model):
    """Reflect the surface in the plane through `point` with normal `normal` (turns the normal
    over; follow with kind = 'reverse' to keep it)."""

    kind: Literal["mirror"]
    normal: Union[Axis, Vec3] = Field(description="'x', 'y', 'z' or a non-zero 3-vector")
    point: Vec3 = Field(default=[0.0, 0.0, 0.0], description="a point of the plane [mm]")


class Reverse(_Model):
    """Reverse a parameter direction (sides u0/u1 or v0/v1 swap, the normal turns over)."""

    kind: Literal["reverse"]
    direction: Literal["u", "v"]


TransformSpec = Annotated[Union[Translate, Rotate, Mirror, Reverse], Field(discriminator="kind")]


Geometry = Annotated[Union[Rectangle, ArchedStrip, CylindricalPanel, NurbsPatch, Disk, Patches, SphereZone,
                           SphereOctant, SphericalCap, Hemisphere, Annulus], Field(discriminator="type")]


class Mesh(_Model):
    """Discretisation: the patch is degree-elevated to `degree` and h-refined to `elements`."""

    degree: Annotated[list[Annotated[int, Field(ge=2, le=8)]], Field(min_length=2, max_length=2)] = Field(
        default=[2, 2], description="spline degrees [p, q], 2..8 (C1 inside the patch, F2)")
    elements: Annotated[list[Annotated[int, Field(ge=1, le=4096)]], Field(min_length=2, max_length=2)] = Field(
        description="elements [n_u, n_v], each 1..4096")
    ngauss: Optional[Annotated[list[Annotated[int, Field(ge=1, le=12)]], Field(min_length=2, max_length=2)]] = Field(
        default=None, description="Gauss points per element [g_u, g_v], 1..12 (default p+1, q+1)")


# --------------------------------------------------------------------------- materials
class GelMaterial(_Model):
    """Swelling gel (F4): dry neo-Hookean network + Flory-Huggins mixing, transport (F7)."""

    model: Literal["gel"]
    shear_modulus: float = Field(gt=0, description="dry-network shear modulus G [MPa]")
    allow_chi_above_half: bool = Field(default=False, description="accept chi > 1/2 (F5: mu_loc "
                                                                  "may then lose monotonicity)")
    chi: float = Field(default=0.1, description="Flory-Huggins parameter [-], 0 <= chi <= 0.5 "
                                                "unless allow_chi_above_half")
    temperature: float = Field(default=298.0, gt=0, description="temperature theta [K]")
    omega: float = Field(default=1.0e5, gt=0, description="solvent molar volume Omega [mm^3/mol]")
    diffusivity: float = Field(default=5.0e-3, gt=0, description="solvent diffusivity D [mm^2/s]")
    layers: Optional[Annotated[list[LayerSpec], Field(min_length=1)]] = Field(default=None, description=(
        "a laminate through the thickness, bottom (-n side) to top: [[material.layers]] tables with a fraction "
        "and their own gel parameters (FORMULATION F4.1)"))

    @field_validator("chi")
    @classmethod
    def _chi_in_range(cls, v, info):
        """The range of chi is decided by gelkernels.model.materials.Gel alone (F5)."""
        above = info.data.get("allow_chi_above_half", False)
        try:
            Gel(1.0, chi=v, allow_chi_above_half=above)
        except ValueError as exc:
            raise ValueError(f"chi = {v!r} (allowed: 0 <= chi{'' if above else ' <= 0.5'}; set "
                             f"material.allow_chi_above_half = true to exceed 1/2; materials.Gel: {exc})")
        return v


class LayerSpec(_Model):
    """One layer of a laminate through the thickness (FORMULATION F4.1; model.materials.Layer): its
    share of the dry thickness and its own gel parameters; a parameter it does not give is the
    [material] one.  The layers share the temperature and allow_chi_above_half."""

    fraction: float = Field(gt=0, le=1, description="share of the dry thickness, 0 < fraction <= 1; the "
                                                     "layers' fractions sum to 1")
    shear_modulus: Optional[float] = Field(default=None, gt=0, description="dry-network shear modulus G [MPa]")
    chi: Optional[float] = Field(default=None, description="Flory-Huggins parameter [-], 0 <= chi <= 0.5 "
                                                           "unless material.allow_chi_above_half")
    omega: Optional[float] = Field(default=None, gt=0, description="solvent molar volume Omega [mm^3/mol]")
    diffusivity: Optional[float] = Field(default=None, gt=0, description="solvent diffusivity D [mm^2/s]")


class SVKMaterial(_Model):
    """St. Venant-Kirchhoff plane-stress law (shell benchmarks)."""

    model: Literal["svk"]
    youngs_modulus: float = Field(gt=0, description="Young's modulus E [MPa]")
    poisson_ratio: float = Field(default=0.0, gt=-1, lt=0.5, description="Poisson ratio nu [-]")


class NeoHookeanMaterial(_Model):
    """Incompressible neo-Hookean network (F4, fixed phi)."""

    model: Literal["neo_hookean"]
    shear_modulus: float = Field(gt=0, description="shear modulus G [MPa]")


ShellMaterial = Annotated[Union[SVKMaterial, NeoHookeanMaterial], Field(discriminator="model")]


# --------------------------------------------------------------------------- material fields
FieldParameter = Literal["shear_modulus", "chi", "dry_thickness", "omega", "diffusivity"]
_Degree = Annotated[int, Field(ge=1, le=8)]
_Floats = Annotated[list[float], Field(min_length=1)]


class ConstantFieldSpec(_Model):
    """One value everywhere (fields.ConstantField), in the parameter's unit."""

    kind: Literal["constant"]
    value: float = Field(description="the value, in the parameter's unit (MPa, -, mm, mm^3/mol, mm^2/s)")


class ElementFieldSpec(_Model):
    """One value per element, e = eu * E_v + ev (fields.ElementField)."""

    kind: Literal["element"]
    values: _Floats = Field(description="one value per element of the mesh, element order eu * E_v + ev")


class SplineFieldSpec(_Model):
    """Tensor-product B-spline on the patch's parameter domain with its own open knot vectors
    (fields.SplineField); coefficients row-major iu * n_v + iv, flat or [n_u][n_v]."""

    kind: Literal["spline"]
    degree_u: _Degree = 2
    degree_v: _Degree = 2
    knots_u: _Floats = Field(description="open knot vector in u, covering the patch's parameter domain")
    knots_v: _Floats = Field(description="open knot vector in v, covering the patch's parameter domain")
    coefficients: Union[_Floats, Annotated[list[_Floats], Field(min_length=1)]] = Field(
        description="n_u * n_v coefficients, flat (row-major) or as [n_u][n_v]")


class RadialFieldSpec(_Model):
    """1D B-spline in the radius r = |X - centre| of the flat initial sheet (fields.RadialField)."""

    kind: Literal["radial"]
    degree: _Degree = 2
    knots: _Floats = Field(description="open knot vector in r [mm], covering the radii of the sheet")
    coefficients: _Floats = Field(description="len(knots) - degree - 1 coefficients")
    centre: Annotated[list[float], Field(min_length=2, max_length=3)] = Field(
        default=[0.0, 0.0], description="centre (x, y) or (x, y, z) [mm]")


class FileFieldSpec(_Model):
    """A field read by fields.field_from_file: CSV (per element, or spline/radial coefficients
    with the knots and degrees given here) or HDF5 (datasets name the kind); `path` relative to
    the scenario file."""

    kind: Literal["file"]
    path: str = Field(min_length=1, description="CSV or HDF5 (.h5/.hdf5) file, relative to the scenario file")
    group: Optional[str] = Field(default=None, description="HDF5 group holding the datasets (default the root)")
    degree_u: Optional[_Degree] = None
    degree_v: Optional[_Degree] = None
    knots_u: Optional[_Floats] = None
    knots_v: Optional[_Floats] = None
    degree: Optional[_Degree] = None
    knots: Optional[_Floats] = None
    centre: Annotated[list[float], Field(min_length=2, max_length=3)] = [0.0, 0.0]


FieldSpec = Annotated[Union[ConstantFieldSpec, ElementFieldSpec, SplineFieldSpec, RadialFieldSpec, FileFieldSpec],
                      Field(discriminator="kind")]


class FieldsTable(_Model):
    """Material parameters that vary over the sheet (docs/design.md, "Material fields"): one
    optional field per parameter, applied by ShellModel.set_material_fields; a parameter
    without a field keeps the [material] (or [section]) value."""

    shear_modulus: Optional[FieldSpec] = Field(default=None, description="G [MPa], > 0")
    chi: Optional[FieldSpec] = Field(default=None, description="Flory-Huggins chi [-], 0..0.5")
    dry_thickness: Optional[FieldSpec] = Field(default=None, description="dry thickness T_d [mm], > 0")
    omega: Optional[FieldSpec] = Field(default=None, description="solvent molar volume [mm^3/mol], > 0")
    diffusivity: Optional[FieldSpec] = Field(default=None, description="solvent diffusivity [mm^2/s], > 0")

    layers: Optional[dict[Annotated[str, Field(pattern=r"^[0-9]+$")], "LayerFieldsTable"]] = Field(
        default=None, description=("fields of one layer of a laminate: [fields.layers.<l>.<parameter>] "
                                   "(or [fields.\"layers.<l>.<parameter>\"]) tables, l = 0 the bottom layer"))

    @model_validator(mode="before")
    @classmethod
    def _dotted_layer_names(cls, data):
        """[fields."layers.<l>.<parameter>"] is [fields.layers.<l>.<parameter>]."""
        if not isinstance(data, dict) or not any(isinstance(k, str) and k.startswith("layers.") for k in data):
            return data
        out = {k: v for k, v in data.items() if not (isinstance(k, str) and k.startswith("layers."))}
        given = out.get("layers", {})
        layers = {k: dict(v) if isinstance(v, dict) else v for k, v in given.items()} if isinstance(given, dict) \
            else given
        for k, v in data.items():
            if isinstance(k, str) and k.startswith("layers."):
                parts = k.split(".")
                if len(parts) != 3 or not isinstance(layers, dict):
                    raise ValueError(f"{k!r} (allowed: 'layers.<l>.<parameter>')")
                layers.setdefault(parts[1], {})[parts[2]] = v
        out["layers"] = layers
        return out

    def given(self):
        """{field name: field spec} of the fields the file gives (a layer's as 'layers.<l>.<parameter>',
        materials.field_columns)."""
        out = {k: v for k, v in ((k, getattr(self, k)) for k in type(self).model_fields if k != "layers")
               if v is not None}
        for l, table in sorted((self.layers or {}).items(), key=lambda kv: int(kv[0])):
            out.update({f"layers.{int(l)}.{k}": v for k, v in table.given().items()})
        return out


class LayerFieldsTable(_Model):
    """The fields of one layer of a laminate (F4.1); the dry thickness is the laminate's
    ([fields.dry_thickness]: the layers keep their fractions)."""

    shear_modulus: Optional[FieldSpec] = Field(default=None, description="G [MPa], > 0")
    chi: Optional[FieldSpec] = Field(default=None, description="Flory-Huggins chi [-], 0..0.5")
    omega: Optional[FieldSpec] = Field(default=None, description="solvent molar volume [mm^3/mol], > 0")
    diffusivity: Optional[FieldSpec] = Field(default=None, description="solvent diffusivity [mm^2/s], > 0")

    def given(self):
        """{parameter name: field spec} of the fields the layer's table gives."""
        return {k: v for k, v in ((k, getattr(self, k)) for k in type(self).model_fields) if v is not None}


FieldsTable.model_rebuild()


class SectionSpec(_Model):
    """Shell section: thickness of the initial configuration and thickness quadrature (F4)."""

    thickness: float = Field(gt=0, description="thickness T of the initial configuration [mm]")
    n_thickness: Optional[int] = Field(default=None, ge=2, le=16, description=(
        "Gauss points through the thickness, 2..16 (default 5 for gels, 3 for shells)"))


class GelSettings(_Model):
    """Initial state and environment of the gel (F3, F8)."""

    phi0: float = Field(default=0.999, gt=0, lt=1, description="initial polymer fraction phi0 [-]")
    mu0: float = Field(default=0.0, description="solvent chemical potential of the environment "
                                                "[N mm/mol] (1 J/mol = 1e3 N mm/mol)")
    t_d: float = Field(default=300.0, gt=0, description="decay time of mu_bar(t) [s]")
    mu_i: Optional[float] = Field(default=None, lt=0, description=(
        "initial/dry-state chemical potential [N mm/mol]; when given it fixes the initial state "
        "in place of phi0, which is then the root of mu_loc(phi0) = mu_i (F3, F8, F10)"))
    dimensions: Literal["initial", "dry"] = Field(default="initial", description=(
        "'initial': geometry and thickness are those of the initial (phi0-swollen) state; 'dry': "
        "they are dry sizes, scaled by lambda0 = phi0^(-1/3)"))


# --------------------------------------------------------------------------- boundary conditions
class _OnPatch(_Model):
    """A condition on a side of one patch: `patch` names it on a multi-patch geometry."""

    patch: Optional[int] = Field(default=None, ge=0, description=(
        "patch of the side (geometry.type = 'patches'; default 0)"))


class Fix(_OnPatch):
    """Fix (or prescribe) components of the `layer`-th control-point row of a side (F8)."""

    type: Literal["fix"]
    side: Side
    components: Components = "xyz"
    layer: int = Field(default=0, ge=0, description="control-point row from the side, 0 = on it")
    value: Union[float, Annotated[list[float], Field(min_length=1, max_length=3)]] = Field(
        default=0.0, description="prescribed displacement [mm] (scalar or one per component; "
                                 "scaled by the load factor in shell_static)")


class FixNodes(_Model):
    """Fix (or prescribe) components of listed control points (flat index iu * nv + iv)."""

    type: Literal["fix_nodes"]
    nodes: Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)]
    components: Components = "xyz"
    value: Union[float, Annotated[list[float], Field(min_length=1, max_length=3)]] = Field(
        default=0.0, description="prescribed displacement [mm]")


class Clamp(_OnPatch):
    """Clamped side: first two control-point rows fixed."""

    type: Literal["clamp"]
    side: Side


class Symmetry(_OnPatch):
    """Symmetry plane with normal `normal` through a side (zero slope across it)."""

    type: Literal["symmetry"]
    side: Side
    normal: Axis


class RigidDiaphragm(_OnPatch):
    """Rigid diaphragm: in-plane components of the side fixed, `normal` component free."""

    type: Literal["rigid_diaphragm"]
    side: Side
    normal: Axis


class SolventContact(_OnPatch):
    """Side in contact with the solvent: mu = mu_bar(t) on its control points (F8)."""

    type: Literal["solvent_contact"]
    side: Side


class PoleConstraint(_OnPatch):
    """Tie the `normal` component of the first ring of control points around a collapsed side
    (a disk's centre) to the centre node: the tangent plane at the pole stays normal to that
    axis (seed 9.4; docs/multipatch.md); disk geometry only."""

    type: Literal["pole_constraint"]
    side: Side = "v0"
    normal: Axis = "z"


class FixPole(_OnPatch):
    """Fix components of a collapsed side's centre node (`centre`) and of its first ring
    (`ring`); `no_spin` also fixes y of the ring node on the +x axis, so the sheet cannot turn
    about z; disk geometry only."""

    type: Literal["fix_pole"]
    side: Side = "v0"
    centre: Optional[Components] = Field(default=None, description="components of the centre node")
    ring: Optional[Components] = Field(default=None, description="components of every first-ring node")
    no_spin: bool = Field(default=False, description="fix y of the first-ring node with the largest x")


class History(_Model):
    """A function of the program time given at points: linear between them, held constant
    outside them (a pressure factor, ShellModel.add_pressure; a prescribed displacement [mm],
    GelModel.prescribe)."""

    times: Annotated[list[float], Field(min_length=1, max_length=limits.MAX_OUTPUTS)] = Field(
        description="strictly increasing times [s] (gel) or load factors (static)")
    values: Annotated[list[float], Field(min_length=1, max_length=limits.MAX_OUTPUTS)] = Field(
        description="the value at each time (a pressure factor [-], a displacement [mm])")


# --------------------------------------------------------------------------- prescribed histories (issue 16)
class Prescribe(_OnPatch):
    """Prescribe components of control points as a function of time (F8; GelModel.prescribe;
    their reactions are the support forces): the `layer`-th row of `side` (of `patch`), listed
    `nodes`, or the centre node and first ring of a collapsed side `pole` (a disk's centre;
    seed 9.4); exactly one of the three; gel_transient only."""

    type: Literal["prescribe"]
    side: Optional[Side] = None
    layer: int = Field(default=0, ge=0, description="control-point row from the side, 0 = on it")
    nodes: Optional[Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)]] = Field(
        default=None, description="control points (flat index iu * nv + iv; single-patch geometry)")
    pole: Optional[Side] = Field(default=None, description="a collapsed side: its centre node and first ring")
    components: Components = "z"
    history: History = Field(description="the displacement [mm] of every component over time [s]")


# ---- selections without node lists (issue 15, item 4) ----
class FixAll(_Model):
    """Fix (or prescribe) components of every control point."""

    type: Literal["fix_all"]
    components: Components = "xyz"
    value: Union[float, Annotated[list[float], Field(min_length=1, max_length=3)]] = Field(
        default=0.0, description="prescribed displacement [mm]")


class FixBoundary(_Model):
    """Fix (or prescribe) components of every control point on the four sides of the patch."""

    type: Literal["fix_boundary"]
    components: Components = "xyz"
    value: Union[float, Annotated[list[float], Field(min_length=1, max_length=3)]] = Field(
        default=0.0, description="prescribed displacement [mm]")


GelBC = Annotated[Union[Fix, FixNodes, Clamp, Symmetry, RigidDiaphragm, SolventContact, PoleConstraint, FixPole,
                        Prescribe, FixAll, FixBoundary],
                  Field(discriminator="type")]
ShellBC = Annotated[Union[Fix, FixNodes, Clamp, Symmetry, RigidDiaphragm, PoleConstraint, FixPole, FixAll, FixBoundary],
                    Field(discriminator="type")]
DesignBC = Annotated[Union[Fix, FixNodes, Clamp, Symmetry, RigidDiaphragm, PoleConstraint, FixPole, FixAll,
                           FixBoundary], Field(discriminator="type")]


# --------------------------------------------------------------------------- loads
class PointForce(_Model):
    """Dead force at a control point (`node`) or at any surface point (`at`, parameters (u, v):
    consistent nodal forces, ShellModel.add_point_force_at) (F6); give one of the two."""

    node: Optional[int] = Field(default=None, ge=0, description="control point (flat index iu * nv + iv)")
    at: Optional[Annotated[list[Annotated[float, Field(ge=0, le=1)]], Field(min_length=2, max_length=2)]] = Field(
        default=None, description="surface point (u, v) in [0, 1]^2")
    force: Vec3 = Field(description="dead force [N]")


class EdgeForceSpec(_Model):
    """Dead traction on a side (F6)."""

    side: Side
    force: Vec3 = Field(description="dead traction per unit initial length [N/mm]")


class EdgeMomentSpec(_Model):
    """Distributed moment about a fixed axis on a side (F6)."""

    side: Side
    axis: Vec3 = Field(description="fixed axis (non-zero 3-vector)")
    moment: float = Field(description="moment per unit initial length [N mm/mm]")


class PressureSpec(_Model):
    """Follower pressure on the current surface with its load stiffness (F6), on all elements
    or on the `rows` element rows next to each of `sides`, times an optional history."""

    value: float = Field(description="pressure [MPa] along a_1 x a_2")
    sides: Optional[Annotated[list[Side], Field(min_length=1, max_length=4)]] = Field(
        default=None, description="load only the element rows along these sides (default every element)")
    rows: int = Field(default=1, ge=1, description="element rows from each side")
    patches: Optional[Annotated[list[Annotated[int, Field(ge=0)]], Field(min_length=1)]] = Field(
        default=None, description="load only the elements of these patches (geometry.type = 'patches')")
    history: Optional[History] = Field(default=None, description="factor of the pressure over time "
                                                                "(default constant)")


class _Loads(_Model):
    point_force: list[PointForce] = Field(default=[])
    edge_force: list[EdgeForceSpec] = Field(default=[])
    edge_moment: list[EdgeMomentSpec] = Field(default=[])


class GelLoads(_Loads):
    """Mechanical loads on a gel (F6): constant point forces, edge tractions and moments;
    follower pressures ([[loads.pressure]]), optionally on element rows and with a history."""

    pressure: list[PressureSpec] = Field(default=[])


class ShellLoads(_Loads):
    """Loads of a static shell, all scaled by the load factor (F6)."""

    pressure: float = Field(default=0.0, description="follower pressure [MPa]")
    body_force: Vec3 = Field(default=[0.0, 0.0, 0.0], description="dead force per unit initial area [N/mm^2]")


# --------------------------------------------------------------------------- programs
class TimeProgram(_Model):
    """Time program (solvers/transient.py): backward Euler with the Newton-driven adaptive dt
    (F8, the default), or with rtol_time error-controlled BDF2 (F8.1)."""

    t_end: float = Field(gt=0, description="end time [s]")
    output_times: Optional[Annotated[list[Annotated[float, Field(gt=0)]],
                                     Field(min_length=1, max_length=limits.MAX_OUTPUTS)]] = Field(
        default=None, description=f"output times [s], increasing, in (0, t_end] (default [t_end]), at most "
                                  f"{limits.MAX_OUTPUTS}")
    dt0: float = Field(default=_TIME.dt0, gt=0, description="first step [s]")
    dt_min: float = Field(default=_TIME.dt_min, gt=0, description="smallest step before giving up [s]")
    dt_max: Optional[float] = Field(default=_TIME.dt_max, gt=0, description="largest step [s] (default t_end)")
    grow: float = Field(default=_TIME.grow, gt=1, le=10, description="step growth factor after easy steps")
    easy_iterations: int = Field(default=_TIME.easy_iterations, ge=1, le=100,
                                 description="Newton iterations of an easy step")
    rtol_time: Optional[float] = Field(
        default=_TIME.rtol_time, ge=RTOL_TIME[0], le=RTOL_TIME[1],
        description="tolerance of the relative phi error of the run: error-controlled BDF2 (F8.1; "
                    "default: backward Euler with the adaptive program above)")


class LoadSteps(_Model):
    """Load factors of an incremental static solution (solvers/static.py)."""

    load_factors: Annotated[list[Annotated[float, Field(gt=0)]],
                            Field(min_length=1, max_length=limits.MAX_OUTPUTS)] = Field(
        default=[1.0], description=f"increasing load factors > 0, at most {limits.MAX_OUTPUTS}")
    max_cuts: int = Field(default=8, ge=0, le=30, description="halvings of a failed step")


class Continuation(_Model):
    """Arc-length continuation through limit points in place of load steps (solvers/continuation.py,
    docs/continuation.md); an unset key keeps ContinuationOptions' default (read from there)."""

    arc_length: float = Field(gt=0, description="initial arc length Delta l (norm of the path dofs, solvers/continuation.py)")
    lf_max: float = Field(gt=0, description="stop once the load factor passes this value")
    constraint: Literal["cylindrical", "riks"] = _ARC.constraint
    psi: float = Field(default=_ARC.psi, ge=0, description="load-term weight of the constraint")
    target_iterations: int = Field(default=_ARC.target_iterations, ge=1, le=50)
    max_steps: int = Field(default=_ARC.max_steps, ge=1, le=100000)
    dl_min: Optional[float] = Field(default=None, gt=0, description=(
        "smallest arc length before the fallbacks (default arc_length/1024); dl_min <= arc_length"))
    dl_max: Optional[float] = Field(default=None, gt=0, description=(
        "largest arc length (default 16 arc_length); dl_max >= arc_length"))
    grow_max: float = Field(default=_ARC.grow_max, gt=1, le=100, description="largest change of Delta l per step")
    max_iter: int = Field(default=_ARC.max_iter, ge=1, le=200, description="corrector iterations per step")
    rtol: float = Field(default=_ARC.rtol, gt=0, lt=1, description="corrector residual tolerance")
    utol: float = Field(default=_ARC.utol, gt=0, lt=1, description="corrector increment tolerance at round-off")
    predictor: Literal["increment", "work"] = _ARC.predictor
    max_turn_deg: float = Field(default=_ARC.max_turn_deg, gt=0, le=180, description=(
        "largest angle between consecutive arc increments [deg] (180: no check)"))
    fallbacks: list[Literal[FALLBACKS]] = Field(default=list(_ARC.fallbacks), max_length=len(FALLBACKS), description=(
        "controls tried in order once Delta l < dl_min; [] gives up there"))

    def options(self):
        """The ContinuationOptions of this table (solvers/continuation.py)."""
        return ContinuationOptions(self.arc_length, self.constraint, dl_min=self.dl_min, dl_max=self.dl_max,
                                   psi=self.psi, target_iterations=self.target_iterations, grow_max=self.grow_max,
                                   max_iter=self.max_iter, max_steps=self.max_steps, rtol=self.rtol, utol=self.utol,
                                   predictor=self.predictor, max_turn_deg=self.max_turn_deg,
                                   fallbacks=tuple(self.fallbacks))


class SolverSettings(_Model):
    """Linear solver and Newton tolerances (solvers/linear.py, solvers/newton.py)."""

    linear: Literal["direct", "amg", "cudss", "auto"] = Field(default="direct", description=(
        "direct (SuperLU, host), amg (pyamg + Krylov, host), cudss (cuDSS on the GPU: needs CuPy, "
        "nvmath-python and nvidia-cudss; solvers/cudss.py) or auto (cudss where it can run, else "
        "direct with a one-line notice)"))
    newton_rtol: Optional[float] = Field(default=None, gt=0, lt=1, description=(
        f"relative residual tolerance per field (default {_TIME.newton.rtol:g} transient, "
        f"{NewtonOptions.rtol:g} static)"))
    newton_max_iter: Optional[int] = Field(default=None, ge=1, le=200, description=(
        f"Newton iterations per solve (default {NewtonOptions.max_iter})"))
    line_search: bool = False
    predictor: Literal[tuple(PREDICTORS)] = Field(default=_TIME.predictor, description=(
        "Newton's start of each transient step: the last state (constant), or the linear or quadratic "
        "extrapolation of the last steps (about a quarter fewer Newton iterations on seed 9.1; it can "
        "reach another equilibrium where several are near, e.g. a flat sheet that may buckle; "
        "solvers/transient.py)"))


class BackendSettings(_Model):
    """Kernel backend; the CLI's --backend/--device override it."""

    name: Optional[Literal["taichi", "warp"]] = Field(default=None, description=(
        "taichi or warp (default: $GELSHELL_BACKEND, else taichi)"))
    device: Optional[Annotated[str, Field(pattern=r"^(cpu|cuda(:[0-9]+)?)$")]] = Field(
        default=None, description="cpu, cuda or cuda:N")
    threads: Optional[int] = Field(default=None, ge=1, le=1024, description=(
        "CPU threads (Taichi's threads, Warp's host threads over a colour's parts; the default "
        "assembly is bitwise the same for any count)"))


class Profile(_Model):
    """Parameter line of the profile figure: along u (or v) at the other parameter `at`."""

    along: Literal["u", "v"] = "u"
    at: float = Field(default=0.5, ge=0, le=1, description="the other parameter of the line, in [0, 1]")
    patch: Optional[int] = Field(default=None, ge=0, description="patch of the line (multi-patch; default 0)")


class SupportRows(_OnPatch):
    """Control-point rows 0..layers-1 of a side (of `patch`): a support whose reaction is monitored."""

    side: Side
    layers: int = Field(default=1, ge=1, le=8, description="rows from the side, 1..8 (2 for a clamped side)")


class Monitor(_Model):
    """What a run monitors per output (the force-displacement figure, results /monitor): the
    `component` of the displacement at a parameter point of a patch, and of the support
    reaction summed over `supports` (default: over every constrained dof)."""

    point: Annotated[list[Annotated[float, Field(ge=0, le=1)]], Field(min_length=2, max_length=2)] = Field(
        default=[0.5, 0.5], description="parameter point (u, v) in [0, 1]^2 of the displacement")
    component: Axis = "z"
    patch: Optional[int] = Field(default=None, ge=0, description="patch of the point (multi-patch; default 0)")
    supports: Optional[Annotated[list[SupportRows], Field(min_length=1)]] = Field(
        default=None, description="the supports whose reaction is summed (default every constrained dof)")
    reference: Optional[float] = Field(default=None, description=(
        "expected displacement [mm] of the monitor point in `component` at the last output; gelshell run "
        "prints the computed value beside it"))


FigureKind = Literal["profiles", "shape", "force_displacement", "fields"]


class Output(_Model):
    """Where results go and what is drawn/exported from them."""

    directory: str = Field(default="out", min_length=1, description=(
        "output folder: relative to the working folder and inside it, or an explicit absolute path"))
    results: Optional[Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}\.h5$")]] = Field(
        default=None, description="results file name (default <name>.h5): letters, digits, '_ . + -', not "
                                  "starting with '.' or '-'")
    figures: Optional[list[FigureKind]] = Field(default=None, description=(
        "figures written after a run (default: gel profiles, shape, fields; shell shape, force_displacement, "
        "fields; fields: the material pattern, drawn when a field varies)"))
    export: bool = Field(default=False, description="write VTU/XDMF after the run")
    samples: Annotated[list[Annotated[int, Field(ge=2, le=1001)]], Field(min_length=2, max_length=2)] = Field(
        default=[21, 21], description="surface samples [n_u, n_v] for export and shape figures")
    field: Optional[Literal["phi", "mu", "J", "thickness", "displacement"]] = Field(
        default=None, description="colour of the shape figure (default phi for gels)")
    profile: Profile = Field(default_factory=Profile)
    monitor: Monitor = Field(default_factory=Monitor)

    @field_validator("directory")
    @classmethod
    def _safe_directory(cls, v):
        return limits.check_output_directory(v)


_NAME = Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.+-]{0,99}$", description=(
    "run name (file names): 1..100 letters, digits, '_ . + -', not starting with '.' or '-'"))]


class _ScenarioBase(_Model):
    name: _NAME
    description: str = Field(default="", max_length=limits.MAX_DESCRIPTION, description=(
        f"free text, at most {limits.MAX_DESCRIPTION} characters"))
    units: Literal["mm-N-s-mol-K"] = Field(description="the unit system of every number in the file (F1)")
    geometry: Geometry
    transform: list[TransformSpec] = Field(default=[], description=(
        "rigid motions applied to the geometry in file order ([[transform]]: translate, rotate, mirror, reverse)"))
    mesh: Mesh
    section: SectionSpec
    solver: SolverSettings = Field(default_factory=SolverSettings)
    backend: BackendSettings = Field(default_factory=BackendSettings)
    output: Output = Field(default_factory=Output)
    fields: FieldsTable = Field(default_factory=FieldsTable, description=(
        "material fields: [fields.<parameter>] tables (docs/scenarios.md)"))

    def to_dict(self):
        """Plain JSON-compatible dict (the form stored in results files)."""
        return self.model_dump(mode="json")

    @property
    def results_name(self):
        """File name of the results: [output].results or <name>.h5."""
        return self.output.results or f"{self.name}.h5"


class _GelSheet(_ScenarioBase):
    """The tables of a gel sheet (F3-F8) shared by transient and design scenarios."""

    material: GelMaterial
    gel: GelSettings = Field(default_factory=GelSettings)
    loads: GelLoads = Field(default_factory=GelLoads)


# --------------------------------------------------------------------------- inverse problems (issue 16)
class InverseVariable(_Model):
    """A design variable of the inverse problem (F10; inverse.design.DesignVariable): a dotted
    path naming a number of this scenario, its start, bounds, scale and prior."""

    path: str = Field(min_length=1, max_length=200, description="dotted scenario path, e.g. gel.mu0 or bc.0.value")
    start: float = Field(description="start value, inside [lower, upper]")
    lower: float = Field(description="lower bound (inside the schema's range of the path)")
    upper: float = Field(description="upper bound, > lower")
    scale: Optional[float] = Field(default=None, gt=0, description="scale of the variable (default |start|)")
    prior: Optional[float] = Field(default=None, description="prior gamma0 of the regularisation (default the start)")


class InverseMeasurements(_Model):
    """The data: synthetic (the scenario at `synthetic` true values, with noise) or a CSV or
    HDF5 file (inverse.measurements.Measurements; path relative to the scenario file)."""

    synthetic: Optional[dict[str, float]] = Field(default=None, description=(
        "true values {path: value} of the synthetic data (F10: u_meas = u (1 + noise eta))"))
    file: Optional[str] = Field(default=None, min_length=1, description="CSV or HDF5 (.h5/.hdf5) measurements")
    noise: Optional[float] = Field(default=None, ge=0, le=100, description=(
        "half-width a of eta ~ U[-a, a] [percent] (default 0.5)"))
    seed: Optional[int] = Field(default=None, ge=0, description="seed of the synthetic noise (default 0)")


class BetaRange(_Model):
    """n values of beta spaced logarithmically from lo to hi."""

    lo: float = Field(gt=0, description="smallest beta")
    hi: float = Field(gt=0, description="largest beta, > lo")
    n: int = Field(ge=2, le=1000, description="number of betas, 2..1000")


class InverseLCurve(_Model):
    """The betas of `gelshell lcurve` (F10: residual L-curve, knee by maximum curvature)."""

    betas: Optional[Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=2, max_length=1000)]] = Field(
        default=None, description="the betas, > 0")
    range: Optional[BetaRange] = Field(default=None, description="instead of betas: a log-spaced range")


class InverseSettings(_Model):
    """The inverse problem of this scenario (F10; docs/inverse.md): design variables, data,
    measurement times, the planned time grid, objective and optimiser settings, batch
    executor, beta or the L-curve's betas.  `gelshell inverse/lcurve SCENARIO` read it; an
    option given on the command line replaces the file's value, an unset one keeps the
    driver's default.  `gelshell run` ignores the table."""

    variables: Annotated[list[InverseVariable], Field(min_length=1, max_length=1000)] = Field(
        description="[[inverse.variables]]: the design variables")
    measurements: InverseMeasurements
    times: Annotated[list[Annotated[float, Field(gt=0)]], Field(min_length=1, max_length=limits.MAX_OUTPUTS)] = Field(
        description="measurement times [s], increasing")
    fields: Optional[Annotated[list[Literal["u", "mu"]], Field(min_length=1, max_length=2)]] = Field(
        default=None, description="measured fields (default u and mu)")
    components: Optional[Components] = Field(default=None, description="measured displacement components (default xyz)")
    gradient: Optional[Literal["fd", "adjoint"]] = None
    fd: Optional[Literal["forward", "central"]] = None
    fd_step: Optional[float] = Field(default=None, gt=0, lt=1, description="relative finite-difference step (default 0.01)")
    tol: Optional[float] = Field(default=None, gt=0, lt=1, description="stop when |L_i - L_i-1| / L_0 <= tol (default 1e-3)")
    max_iter: Optional[int] = Field(default=None, ge=1, le=100000, description="iterations at most (default 30)")
    beta: Optional[float] = Field(default=None, ge=0, description="Tikhonov weight of `gelshell inverse` (default 0)")
    lcurve: Optional[InverseLCurve] = Field(default=None, description="the betas of `gelshell lcurve`")
    executor: Optional[Literal["serial", "process", "stacked"]] = Field(
        default=None, description="how the forward solves of a batch run (default serial)")
    workers: Optional[int] = Field(default=None, ge=1, le=1024, description="worker processes, 1..1024")
    dt0: Optional[float] = Field(default=None, gt=0, description="first step of the planned grid [s]")
    grow: Optional[float] = Field(default=None, ge=1, le=10, description="growth of the step after every step, 1..10")
    dt_max: Optional[float] = Field(default=None, gt=0, description="largest step of the planned grid [s]")


def _inverse_problems(s):
    """The [inverse] table against the scenario: every path names a number of it, bounds in
    order with the start between them, one source of data, times increasing, the L-curve's
    betas; (field, message) pairs (the bounds against the schema's ranges are checked by
    gelkernels/inverse/cli.py, which applies them)."""
    inv = s.inverse
    if inv is None:
        return []
    errs = []
    data = s.to_dict()

    def names_a_number(path, label):
        cur = data
        for key in path.split("."):
            if isinstance(cur, list) and key.isdigit() and int(key) < len(cur):
                cur = cur[int(key)]
            elif isinstance(cur, dict) and key in cur and key != "inverse":
                cur = cur[key]
            else:
                errs.append((label, f"{path!r} does not name a value of this scenario (allowed: a dotted path to a "
                                    "number, e.g. gel.mu0, material.chi, bc.0.value)"))
                return
        if isinstance(cur, bool) or not isinstance(cur, (int, float)) and cur is not None:
            errs.append((label, f"{path!r} names a {type(cur).__name__} (allowed: a path to a number)"))

    for k, v in enumerate(inv.variables):
        names_a_number(v.path, f"inverse.variables.{k}.path")
        if not v.lower < v.upper:
            errs.append((f"inverse.variables.{k}.upper", f"{v.upper!r} (allowed: upper > lower = {v.lower!r})"))
        elif not v.lower <= v.start <= v.upper:
            errs.append((f"inverse.variables.{k}.start", f"{v.start!r} (allowed: lower <= start <= upper, "
                                                         f"[{v.lower!r}, {v.upper!r}])"))
    paths = [v.path for v in inv.variables]
    if len(set(paths)) != len(paths):
        errs.append(("inverse.variables", "a path appears twice (allowed: each path once)"))
    me = inv.measurements
    if (me.synthetic is None) == (me.file is None):
        errs.append(("inverse.measurements", "give synthetic or file (allowed: exactly one of the two)"))
    for path in me.synthetic or {}:
        names_a_number(path, f"inverse.measurements.synthetic.{path}")
    if me.file is not None and not me.file.endswith((".csv", ".h5", ".hdf5")):
        errs.append(("inverse.measurements.file", f"{me.file!r} (allowed: a .csv, .h5 or .hdf5 file)"))
    elif me.file is not None and not os.path.isfile(me.file):
        errs.append(("inverse.measurements.file", f"{me.file!r} does not exist (allowed: a file, relative to the "
                                                   "scenario file)"))
    if any(b <= a for a, b in zip(inv.times, inv.times[1:])):
        errs.append(("inverse.times", "allowed: strictly increasing times [s]"))
    if inv.dt0 is not None and inv.dt_max is not None and inv.dt_max < inv.dt0:
        errs.append(("inverse.dt_max", f"{inv.dt_max!r} s is below dt0 (allowed: dt_max >= dt0 = {inv.dt0!r} s)"))
    lc = inv.lcurve
    if lc is not None:
        if (lc.betas is None) == (lc.range is None):
            errs.append(("inverse.lcurve", "give betas or range (allowed: exactly one of the two)"))
        elif lc.range is not None and not lc.range.lo < lc.range.hi:
            errs.append(("inverse.lcurve.range.hi", f"{lc.range.hi!r} (allowed: hi > lo = {lc.range.lo!r})"))
    return errs


class GelScenario(_GelSheet):
    """A transient swelling gel (GelModel + solve_transient; F3-F8)."""

    kind: Literal["gel_transient"]
    bc: list[GelBC] = Field(default=[])
    time: TimeProgram
    inverse: Optional[InverseSettings] = Field(default=None, description=(
        "the inverse problem of `gelshell inverse/lcurve` (docs/scenarios.md, \"Inverse problems\")"))


class ShellScenario(_ScenarioBase):
    """A static Kirchhoff-Love shell (ShellModel + solve_static; F2, F4, F6)."""

    kind: Literal["shell_static"]
    material: ShellMaterial
    bc: list[ShellBC] = Field(default=[])
    loads: ShellLoads = Field(default_factory=ShellLoads)
    load_steps: LoadSteps = Field(default_factory=LoadSteps)
    continuation: Optional[Continuation] = Field(default=None, description=(
        "arc-length continuation to lf_max instead of the load steps (through limit points)"))
    analysis: Literal["nonlinear", "linear"] = Field(default="nonlinear", description=(
        "nonlinear: the load steps or the continuation; linear: one solve of the tangent at the initial state "
        "at the last load factor (solvers.static.solve_linear)"))


# --------------------------------------------------------------------------- design runs


class DesignField(_Model):
    """The design field (docs/design.md, "Shape design"): the parameter that varies, the field
    kind and its space (knots, or a number of coefficients on uniform open knots), the
    initial coefficients (or one initial constant) and the bounds of every coefficient."""

    parameter: Union[FieldParameter, Annotated[str, Field(pattern=r"^layers\.[0-9]+\.(shear_modulus|chi|omega|diffusivity)$")]] = \
        Field(default="shear_modulus", description=("the material parameter designed (in every layer), or "
                                                    "'layers.<l>.<parameter>' for one layer of a laminate"))
    kind: Literal["radial", "spline", "element"] = Field(description=(
        "radial: B-spline in r (disks); spline: tensor-product B-spline on the parameter domain; element: "
        "one value per element"))
    degree: _Degree = Field(default=2, description="degree of a radial field")
    degree_u: _Degree = Field(default=2, description="degree in u of a spline field")
    degree_v: _Degree = Field(default=2, description="degree in v of a spline field")
    knots: Optional[_Floats] = Field(default=None, description="open knot vector in r [mm] (radial)")
    knots_u: Optional[_Floats] = Field(default=None, description="open knot vector in u (spline)")
    knots_v: Optional[_Floats] = Field(default=None, description="open knot vector in v (spline)")
    n_coefficients: Optional[Union[Annotated[int, Field(ge=2, le=100000)],
                                   Annotated[list[Annotated[int, Field(ge=2, le=10000)]],
                                             Field(min_length=2, max_length=2)]]] = Field(
        default=None, description=("instead of knots: radial, n coefficients on uniform open knots over [0, r_max]; "
                                   "spline, [n_u, n_v] on uniform open knots over the parameter domain"))
    r_max: Optional[float] = Field(default=None, gt=0, description=(
        "end of the uniform radial knots [mm] (default: the disk's radius)"))
    centre: Annotated[list[float], Field(min_length=2, max_length=3)] = Field(
        default=[0.0, 0.0], description="centre of a radial field [mm]")
    coefficients: Optional[_Floats] = Field(default=None, description=(
        "initial coefficients (flat; spline row-major iu * n_v + iv)"))
    initial: Optional[float] = Field(default=None, description="instead of coefficients: one initial value")
    bounds: Annotated[list[float], Field(min_length=2, max_length=2)] = Field(
        description="[lo, hi] of every coefficient, inside the parameter's admissible range")
    smoothness: float = Field(default=0.0, ge=0, description=(
        "weight of the H1 smoothness penalty of the field (regularization.smoothness)"))


class SphereTargetSpec(_Model):
    """A sphere (or spherical cap) with centre and radius (targets.SphereTarget)."""

    kind: Literal["sphere"]
    centre: Vec3 = Field(description="centre [mm]")
    radius: float = Field(gt=0, description="radius of curvature [mm]")


class SaddleTargetSpec(_Model):
    """The saddle z = (x^2 - y^2) / (2 rho) (targets.saddle)."""

    kind: Literal["saddle"]
    rho: float = Field(gt=0, description="principal radius of curvature [mm]")
    domain: Optional[Annotated[list[Annotated[list[float], Field(min_length=2, max_length=2)]],
                               Field(min_length=2, max_length=2)]] = Field(
        default=None, description="[[x0, x1], [y0, y1]] [mm] that bounds the surface (default unbounded)")


class NurbsTargetSpec(_Model):
    """A NURBS surface from an HDF5 (.h5/.hdf5) or .npz file with datasets degree [p, q],
    knots_u, knots_v, control_points [nu][nv][3] mm and optional weights (targets.NurbsTarget)."""

    kind: Literal["nurbs"]
    path: str = Field(min_length=1, description="HDF5 or .npz file, relative to the scenario file")
    group: Optional[str] = Field(default=None, description="HDF5 group of the datasets (default the root)")


class PointsTargetSpec(_Model):
    """A point cloud from a CSV file of x, y, z rows [mm] (targets.PointCloudTarget)."""

    kind: Literal["points"]
    path: str = Field(min_length=1, description="CSV file (x, y, z per row), relative to the scenario file")


TargetSpec = Annotated[Union[SphereTargetSpec, SaddleTargetSpec, NurbsTargetSpec, PointsTargetSpec],
                       Field(discriminator="kind")]


class OptimizerSettings(_Model):
    """MMA settings of the design run (design/optimize.py); an unset setting keeps optimize's
    own default (one source of defaults)."""

    max_iter: Optional[int] = Field(default=None, ge=0, le=100000, description="design iterations at most")
    rtol: Optional[float] = Field(default=None, ge=0, lt=1, description="stop when |J_k - J_k-1| <= rtol J_0")
    xtol: Optional[float] = Field(default=None, ge=0, lt=1, description=(
        "stop when the step is below xtol of the bounds' widths"))
    move: Optional[float] = Field(default=None, gt=0, le=1, description="MMA move limit (fraction of the bounds' widths)")
    asyinit: Optional[float] = Field(default=None, gt=0, le=1, description=(
        "MMA initial asymptote distance (fraction of the bounds' widths)"))

    def given(self):
        """The settings the file gives, as keyword arguments of design.optimize.optimize."""
        return {k: v for k, v in self.model_dump().items() if v is not None}


class DesignSettings(_Model):
    """What is designed, towards which shape, and how (docs/design.md)."""

    field: DesignField
    target: TargetSpec
    align: Literal["none", "rigid"] = Field(default="none", description=(
        "rigid: factor rigid motions out of the distance; none: the BCs fix them"))
    check_coverage: bool = Field(default=True, description="refuse a target that does not cover the flat sheet")
    optimizer: OptimizerSettings = Field(default_factory=OptimizerSettings)


class DesignScenario(_GelSheet):
    """Shape design of a gel sheet in its bath (design.shape.ShapeDesign + design.optimize.optimize;
    every mu dof in contact with the bath at gel.mu0)."""

    kind: Literal["gel_design"]
    bc: list[DesignBC] = Field(default=[])
    design: DesignSettings


Scenario = Union[GelScenario, ShellScenario, DesignScenario]
SCENARIO_TYPES = typing.get_args(Scenario)
_ADAPTER = TypeAdapter(Annotated[Scenario, Field(discriminator="kind")])


# --------------------------------------------------------------------------- error messages
def _union_members(ann):
    """Models of a (possibly Annotated/Optional) union annotation, keyed by their tag value."""
    out = {}
    for m in typing.get_args(ann):
        if isinstance(m, type) and issubclass(m, BaseModel):
            for f in ("type", "model", "kind"):
                if f in m.model_fields:
                    out[typing.get_args(m.model_fields[f].annotation)[0]] = m
    return out


def _strip(ann):
    """Remove Annotated/Optional wrappers: (core annotation, metadata list)."""
    meta = []
    while True:
        origin = typing.get_origin(ann)
        if origin is Annotated:
            args = typing.get_args(ann)
            meta.extend(args[1:])
            ann = args[0]
            continue
        if origin is Union:
            args = [a for a in typing.get_args(ann) if a is not type(None)]
            if len(args) == 1:
                ann = args[0]
                continue
        return ann, meta


def _range_text(name, meta):
    lo = hi = None
    for m in meta:
        for c in getattr(m, "metadata", [m]):
            if isinstance(c, at.Gt):
                lo = f"{c.gt} < "
            elif isinstance(c, at.Ge):
                lo = f"{c.ge} <= "
            elif isinstance(c, at.Lt):
                hi = f" < {c.lt}"
            elif isinstance(c, at.Le):
                hi = f" <= {c.le}"
    if lo is None and hi is None:
        return ""
    return f"{lo or ''}{name}{hi or ''}"


def _describe(loc):
    """(dotted field path, extra text: allowed range / description / allowed keys) of an error
    location, walking the schema (union tags in the location are skipped)."""
    path, ann, info = [], Annotated[Scenario, Field(discriminator="kind")], None
    for part in loc:
        core, meta = _strip(ann)
        members = _union_members(core) if typing.get_origin(core) is Union else {}
        if members and isinstance(part, str) and part in members:
            ann, info = members[part], None
            continue
        if typing.get_origin(core) is Union and isinstance(part, str):
            continue        # a branch label of a union of plain types ('float', 'list[float]')
        if isinstance(part, int):
            path.append(str(part))
            args = typing.get_args(core)
            ann, info = (args[0] if args else None), None
            continue
        path.append(str(part))
        if isinstance(core, type) and issubclass(core, BaseModel) and part in core.model_fields:
            info = core.model_fields[part]
            ann = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
        else:
            allowed = sorted(core.model_fields) if isinstance(core, type) and issubclass(core, BaseModel) else []
            return ".".join(path), (f"allowed keys here: {', '.join(allowed)}" if allowed else "")
    extra = []
    core, meta = _strip(ann) if ann is not None else (None, [])
    name = path[-1] if path and not path[-1].isdigit() else "value"
    if info is not None:
        rng = _range_text(name, list(info.metadata) + meta)
        if rng:
            extra.append(f"allowed: {rng}")
        if info.description:
            extra.append(info.description)
        elif isinstance(core, type) and issubclass(core, BaseModel) and core.__doc__:
            extra.append(core.__doc__.strip().splitlines()[0])
    elif meta:
        rng = _range_text(name, meta)
        if rng:
            extra.append(f"allowed: {rng}")
    if typing.get_origin(core) is Literal:
        extra.append("allowed: " + ", ".join(repr(a) for a in typing.get_args(core)))
    return ".".join(path) or "(top level)", "; ".join(extra)


def _format(exc: ValidationError):
    out = []
    for e in exc.errors(include_url=False):
        field, extra = _describe(e["loc"])
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "value_error":          # our validators state the value and the range
            out.append((field, msg, ""))
            continue
        if e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            tag = str(e.get("ctx", {}).get("discriminator", "type")).strip("'")
            field = tag if field == "(top level)" else f"{field}.{tag}"
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        if "input" in e and e["type"] not in ("missing", "extra_forbidden") and not isinstance(e["input"], dict):
            msg += f" (got {e['input']!r})"
        out.append((field, msg, extra))
    merged = {}
    for field, msg, extra in out:            # the branches of a union report on one field
        if field in merged:
            merged[field] = (merged[field][0] + f"; or {msg}", merged[field][1] or extra)
        else:
            merged[field] = (msg, extra)
    return [(f, f"{m}{'; ' + e if e else ''}") for f, (m, e) in merged.items()]


# --------------------------------------------------------------------------- cross-field checks
def _check_knots(U, p, name, errs):
    from gelkernels.nurbs.knots import multiplicities, validate_knots

    try:
        validate_knots(U, p, name="knot vector")
    except ValueError as exc:
        errs.append((name, f"{exc} (allowed: an open knot vector: non-decreasing, first and last "
                           f"p+1 = {p + 1} knots equal, interior multiplicity <= p-1 = {p - 1})"))
        return False
    _, mult = multiplicities(U)
    if mult.size > 2 and np.any(mult[1:-1] > p - 1):
        errs.append((name, f"an interior knot has multiplicity {int(mult[1:-1].max())} (allowed: <= "
                           f"p-1 = {p - 1}; Kirchhoff-Love needs C1 inside a patch, F2)"))
        return False
    return True


def _patch_net_problems(g, mesh_degree, label):
    """Knot vectors, control net and weights of a NURBS patch `g` (at dotted path `label`)
    against each other and the mesh degree; (field, message) pairs."""
    errs = []
    p, q = g.degree
    ok = _check_knots(g.knots_u, p, f"{label}.knots_u", errs)
    ok &= _check_knots(g.knots_v, q, f"{label}.knots_v", errs)
    if ok:
        nu, nv = len(g.knots_u) - p - 1, len(g.knots_v) - q - 1
        shape = (len(g.control_points), {len(r) for r in g.control_points})
        if shape != (nu, {nv}):
            errs.append((f"{label}.control_points", f"net is {shape[0]} x {sorted(shape[1])}, allowed: "
                                                    f"{nu} x {nv} (len(knots) - degree - 1)"))
        if g.weights is not None and (len(g.weights), {len(r) for r in g.weights}) != (nu, {nv}):
            errs.append((f"{label}.weights", f"allowed: a {nu} x {nv} array of weights > 0"))
    for k, (dm, dg) in enumerate(zip(mesh_degree, g.degree)):
        if dm < dg:
            errs.append((f"mesh.degree.{k}", f"{dm} is below the patch degree {dg} (allowed: >= {dg})"))
    return errs


def _history_problems(h, label):
    """A History table: one value per time, strictly increasing times; (field, message) pairs."""
    if h is None or (len(h.times) == len(h.values) and all(b > a for a, b in zip(h.times, h.times[1:]))):
        return []
    return [(label, f"{len(h.times)} times and {len(h.values)} values (allowed: strictly increasing times, one "
                    "value each)")]


# --------------------------------------------------------------------------- multi-patch checks (issue 16)
def _multi_patch_problems(s):
    """The patch indices, node lists, targets and loads of a scenario against its geometry
    (single patch, disk or 'patches'; docs/scenarios.md, "Multi-patch sheets"); (field,
    message) pairs.  Collapsed sides are checked against the control net later."""
    errs = []
    g = s.geometry
    n_patches = len(g.patches) if isinstance(g, Patches) else 1
    multi = g.type in MULTI_PATCH
    what = "a disk" if g.type == "disk" else "a multi-patch sheet"
    if isinstance(g, Patches):
        for k, pt in enumerate(g.patches):
            errs += _patch_net_problems(pt, s.mesh.degree, f"geometry.patches.{k}")
        if isinstance(s, DesignScenario):
            errs.append(("geometry.type", "'patches' is not available in gel_design scenarios (allowed there: "
                                          "'rectangle', 'arched_strip', 'cylindrical_panel', 'nurbs', 'disk')"))

    def patch_index(k, label):
        if k is None:
            return
        if not isinstance(g, Patches):
            errs.append((label, f"{k} on a single-patch geometry (allowed: only with geometry.type = 'patches')"))
        elif k >= n_patches:
            errs.append((label, f"patch {k} does not exist (allowed: 0..{n_patches - 1})"))

    for k, b in enumerate(s.bc):
        patch_index(getattr(b, "patch", None), f"bc.{k}.patch")
        if isinstance(b, (FixNodes, FixAll, FixBoundary)) and multi:
            errs.append((f"bc.{k}.type", f"{b.type!r} on {what} (its nodes are merged at shared points; allowed: "
                                         "fix, clamp, symmetry, pole_constraint, fix_pole, prescribe with side or pole)"))
        if isinstance(b, Prescribe):
            given = [key for key in ("side", "nodes", "pole") if getattr(b, key) is not None]
            if len(given) != 1:
                errs.append((f"bc.{k}", f"a prescribe target: {', '.join(given) or 'none'} given (allowed: exactly one "
                                        "of side, nodes, pole)"))
            elif b.nodes is not None and multi:
                errs.append((f"bc.{k}.nodes", f"node numbers on {what} (they are merged; allowed: side or pole)"))
            errs += _history_problems(b.history, f"bc.{k}.history")
    if multi:
        for key in ("point_force", "edge_force", "edge_moment"):
            if getattr(s.loads, key):
                errs.append((f"loads.{key}", f"not available on {what} (a multi-patch model; allowed: "
                                             "[[loads.pressure]])"))
    for k, pr in enumerate(s.loads.pressure if isinstance(s.loads, GelLoads) else []):
        if pr.patches is not None:
            for j, q in enumerate(pr.patches):
                patch_index(q, f"loads.pressure.{k}.patches.{j}")
        if pr.sides is not None and isinstance(g, Patches):
            errs.append((f"loads.pressure.{k}.sides", "element rows along sides on several patches (allowed here: "
                                                      "patches = [...])"))
    patch_index(s.output.profile.patch, "output.profile.patch")
    mon = s.output.monitor
    patch_index(mon.patch, "output.monitor.patch")
    for j, sup in enumerate(mon.supports or []):
        patch_index(sup.patch, f"output.monitor.supports.{j}.patch")
    return errs


def _collapsed_side_problems(s, surfs):
    """pole_constraint, fix_pole and prescribe pole targets name a side whose control points
    coincide (a collapsed side: a disk's centre); (field, message) pairs."""
    from gelkernels.nurbs.element_data import side_dofs

    errs = []
    for k, b in enumerate(s.bc):
        side = b.side if isinstance(b, (PoleConstraint, FixPole)) else getattr(b, "pole", None) if isinstance(
            b, Prescribe) else None
        if side is None:
            continue
        sf = surfs[b.patch or 0]
        P = np.asarray(sf.P, dtype=float).reshape(-1, 3)[np.asarray(side_dofs(sf, side, 0))]
        if np.ptp(P, axis=0).max() > 1e-9 * max(np.abs(sf.P).max(), 1.0):
            key = "pole" if isinstance(b, Prescribe) else "side"
            errs.append((f"bc.{k}.{key}", f"side {side} of patch {b.patch or 0} is not collapsed to one point "
                                          "(allowed: a collapsed side, e.g. v0 of a disk)"))
    return errs


def _continuation_problems(c):
    """[continuation]: dl_min <= arc_length <= dl_max, distinct fallbacks (ContinuationOptions'
    own checks, named by field before anything runs)."""
    errs = []
    if c.dl_min is not None and c.dl_min > c.arc_length:
        errs.append(("continuation.dl_min", f"{c.dl_min!r} exceeds arc_length (allowed: 0 < dl_min <= arc_length = "
                                            f"{c.arc_length!r})"))
    if c.dl_max is not None and c.dl_max < c.arc_length:
        errs.append(("continuation.dl_max", f"{c.dl_max!r} is below arc_length (allowed: dl_max >= arc_length = "
                                            f"{c.arc_length!r})"))
    if len(set(c.fallbacks)) != len(c.fallbacks):
        errs.append(("continuation.fallbacks", f"{c.fallbacks!r} repeats a control (allowed: distinct entries of "
                                               f"{list(FALLBACKS)})"))
    return errs


def _cross_checks(s):
    """Checks that involve several fields; returns (field, message) pairs."""
    errs = []
    g = s.geometry
    if isinstance(g, NurbsPatch):
        errs += _patch_net_problems(g, s.mesh.degree, "geometry")
    if s.solver.predictor != "constant" and not isinstance(s, GelScenario):
        errs.append(("solver.predictor", f"{s.solver.predictor!r} applies to gel_transient runs only "
                                         "(allowed here: 'constant')"))
    if isinstance(s, GelScenario):
        tp = s.time
        outs = tp.output_times or [tp.t_end]
        if any(b <= a for a, b in zip(outs, outs[1:])):
            errs.append(("time.output_times", "allowed: strictly increasing times"))
        if outs[-1] > tp.t_end:
            errs.append(("time.output_times", f"last output {outs[-1]!r} s after t_end (allowed: 0 < t <= "
                                              f"t_end = {tp.t_end!r} s)"))
        if tp.dt_min > tp.dt0:
            errs.append(("time.dt_min", f"{tp.dt_min!r} s exceeds dt0 (allowed: 0 < dt_min <= dt0 = {tp.dt0!r} s)"))
        if tp.dt_max is not None and tp.dt_max < tp.dt0:
            errs.append(("time.dt_max", f"{tp.dt_max!r} s is below dt0 (allowed: dt_max >= dt0 = {tp.dt0!r} s)"))
    elif isinstance(s, ShellScenario):
        lfs = s.load_steps.load_factors
        if any(b <= a for a, b in zip(lfs, lfs[1:])):
            errs.append(("load_steps.load_factors", "allowed: strictly increasing load factors > 0"))
        if s.analysis == "linear" and s.continuation is not None:
            errs.append(("analysis", "'linear' with a [continuation] table (allowed: one of them)"))
        if s.continuation is not None:
            errs += _continuation_problems(s.continuation)
    if getattr(s.material, "layers", None):
        errs += _layer_problems(s.material)
    if isinstance(s, DesignScenario):
        for key in ("newton_rtol", "newton_max_iter"):
            if getattr(s.solver, key) is not None:
                errs.append((f"solver.{key}", "not used by gel_design (the steady states use the design module's "
                                              "own Newton settings; allowed here: solver.linear)"))
        if s.solver.line_search:
            errs.append(("solver.line_search", "not used by gel_design (allowed here: solver.linear)"))
    errs += _multi_patch_problems(s)
    if isinstance(s, GelScenario):
        errs += _inverse_problems(s)
    for k, pr in enumerate(s.loads.pressure if isinstance(s.loads, GelLoads) else []):
        errs += _history_problems(pr.history, f"loads.pressure.{k}.history")
    errs += _benchmark_problems(s)
    for k, b in enumerate(s.bc):
        if isinstance(b, (Fix, FixNodes, FixAll, FixBoundary)) and isinstance(b.value, list) \
                and len(b.value) != len(b.components):
            errs.append((f"bc.{k}.value", f"{len(b.value)} values for components {b.components!r} (allowed: "
                                          f"a scalar or {len(b.components)} values)"))
    for k, m in enumerate(s.loads.edge_moment):
        if not any(m.axis):
            errs.append((f"loads.edge_moment.{k}.axis", "allowed: a non-zero 3-vector"))
    errs += limits.size_problems(s)
    if errs:
        return errs
    # checks against the control net (numpy geometry only; no backend)
    from .surface import build_surfaces

    try:
        surfs = build_surfaces(s)
    except ValueError as exc:
        return [("geometry", str(exc))]
    surf = surfs[0]
    n_cp = surf.n_ctrl
    for k, b in enumerate(s.bc):
        nodes = b.nodes if isinstance(b, (FixNodes, Prescribe)) and b.nodes is not None else None
        if nodes is not None and max(nodes) >= n_cp:
            errs.append((f"bc.{k}.nodes", f"node {max(nodes)} does not exist (allowed: 0..{n_cp - 1})"))
        if isinstance(b, (Fix, Prescribe)) and b.side is not None:
            sf = surfs[b.patch or 0]
            across = sf.nu if b.side[0] == "u" else sf.nv
            if b.layer >= across:
                errs.append((f"bc.{k}.layer", f"{b.layer} (allowed: 0..{across - 1} rows from side {b.side})"))
    errs += _collapsed_side_problems(s, surfs)
    for k, f in enumerate(s.loads.point_force):
        if f.node is not None and f.node >= n_cp:
            errs.append((f"loads.point_force.{k}.node", f"node {f.node} does not exist (allowed: 0..{n_cp - 1})"))
    grid = surf.n_elements
    for k, pr in enumerate(s.loads.pressure if isinstance(s.loads, GelLoads) else []):
        across = [grid[0] if side[0] == "u" else grid[1] for side in pr.sides or []]
        if across and pr.rows > min(across):
            errs.append((f"loads.pressure.{k}.rows", f"{pr.rows} (allowed: 1..{min(across)} element rows)"))
    return errs + _field_problems(s, surfs)


def _benchmark_problems(s):
    """Checks of the issue-15 additions: a point force at a node or at (u, v), not both; an
    annulus with r_in < r_out; rotation axes and mirror normals non-zero."""
    errs = []
    for k, f in enumerate(s.loads.point_force):
        if (f.node is None) == (f.at is None):
            errs.append((f"loads.point_force.{k}", "give node (a control point) or at ([u, v] in [0, 1]^2), not both"))
    g = s.geometry
    if isinstance(g, Annulus) and not g.r_in < g.r_out:
        errs.append(("geometry.r_in", f"{g.r_in!r} (allowed: 0 <= r_in < r_out = {g.r_out!r})"))
    for k, t in enumerate(s.transform):
        v = getattr(t, "axis", None) if isinstance(t, Rotate) else getattr(t, "normal", None)
        if isinstance(v, list) and not any(v):
            errs.append((f"transform.{k}.{'axis' if isinstance(t, Rotate) else 'normal'}",
                         "allowed: 'x', 'y', 'z' or a non-zero 3-vector"))
    return errs


def _layer_problems(mt):
    """The [[material.layers]] of a gel material: every layer's Gel (its chi in range) and the
    laminate (fractions summing to 1, at most MAX_LAYERS layers: materials.Laminate); (field,
    message) pairs."""
    from gelkernels.model.materials import Laminate, Layer

    from .surface import layer_gel

    errs, layers = [], []
    for k, ly in enumerate(mt.layers):
        try:
            layers.append(Layer(ly.fraction, layer_gel(mt, ly)))
        except ValueError as exc:
            errs.append((f"material.layers.{k}", str(exc).splitlines()[0]))
    if not errs:
        try:
            Laminate(tuple(layers))
        except ValueError as exc:
            errs.append(("material.layers", str(exc).splitlines()[0].removeprefix("layers: ")))
    return errs


def _label_free(exc, label):
    """The message of a fields.py error without its leading 'label: '."""
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    return text[len(label) + 2:] if text.startswith(label + ": ") else text


def _layer_field_problem(name, mt, n_layers):
    """Why the field 'layers.<l>.<parameter>' does not fit the material (a gel laminate with layer
    l; materials.field_columns), or None."""
    from gelkernels.model.materials import field_columns

    if mt.model != "gel" or not getattr(mt, "layers", None):
        return "a layer field needs a gel material with [[material.layers]] (allowed: the plain parameter names)"
    try:
        field_columns(name, n_layers)
    except ValueError as exc:
        return _label_free(exc, f"fields.{name}")
    return None


def _field_problems(s, surfs):
    """The [fields] tables and the design field against their parameters' admissible ranges
    (fields.validate_field) and against the mesh of the patches `surfs` (element counts, knots
    covering the parameter domain or the radii); (field, message) pairs (docs/scenarios.md,
    "Material fields")."""
    from gelkernels.model.fields import FIELD_PARAMETERS, ConstantField, validate_field

    from .surface import build_field, design_field, sheet_quadrature_points

    errs, points = [], []
    disk = s.geometry.type in MULTI_PATCH
    surf = surfs[0]

    def at_points(f):
        if not points:
            points.append(sheet_quadrature_points(surfs, tuple(s.mesh.ngauss) if s.mesh.ngauss else None))
        f.evaluate(points[0])

    allowed = set(FIELD_PARAMETERS)
    if s.material.model != "gel":
        allowed = {"dry_thickness"} | ({"shear_modulus"} if s.material.model == "neo_hookean" else set())
    n_layers = len(s.material.layers) if getattr(s.material, "layers", None) else 1
    for name, spec in s.fields.given().items():
        label = f"fields.{name}"
        if name.startswith("layers."):
            problem = _layer_field_problem(name, s.material, n_layers)
            if problem:
                errs.append((label, problem))
                continue
        elif name not in allowed:
            errs.append((label, f"a {s.material.model!r} material has no such parameter (allowed: "
                                f"{', '.join(sorted(allowed))})"))
            continue
        try:
            f = build_field(spec, label)
            if disk and hasattr(f, "knots_u"):
                raise ValueError(f"{label}: a multi-patch sheet (a disk's polar-singular parameter domain, or "
                                 "several patches) has no one parameter domain (allowed kinds: constant, element, "
                                 "radial, file)")
            validate_field(label, f)
            if spec.kind != "constant":
                at_points(f)
        except (ValueError, KeyError) as exc:
            errs.append((label, _label_free(exc, label)))
        except OSError as exc:
            errs.append((f"{label}.path", f"cannot read {spec.path}: {exc.strerror or exc}"))
    if not isinstance(s, DesignScenario):
        return errs
    d = s.design.field
    if d.parameter.startswith("layers."):
        problem = _layer_field_problem(d.parameter, s.material, n_layers)
        if problem:
            errs.append(("design.field.parameter", problem))
            return errs
    if d.parameter in s.fields.given():
        errs.append(("design.field.parameter", f"{d.parameter!r} also has a [fields.{d.parameter}] table (allowed: "
                                               "one of the two)"))
    lo, hi = d.bounds
    rng = FIELD_PARAMETERS[d.parameter.rsplit(".", 1)[-1]]
    for k, v in enumerate(d.bounds):
        try:
            validate_field(d.parameter, ConstantField(v))
        except ValueError as exc:
            errs.append((f"design.field.bounds.{k}", f"{v!r} is outside the admissible range of {d.parameter} "
                                                     f"({_label_free(exc, d.parameter).split('allowed range ')[-1]})"))
    if not lo < hi:
        errs.append(("design.field.bounds", f"[{lo!r}, {hi!r}] (allowed: lo < hi, inside {d.parameter}'s range)"))
    try:
        f = design_field(s, surf)
        if disk and d.kind == "spline":
            raise ValueError("design.field.kind: a disk's parameter domain is polar-singular (allowed: 'radial', "
                             "'element')")
        at_points(f)
    except ValueError as exc:
        text = str(exc)
        key, _, msg = text.partition(": ")
        errs.append((key, msg) if key.startswith("design.field") else ("design.field", _label_free(exc, "design.field")))
        return errs
    c = f.coefficients
    out = np.nonzero((c < lo) | (c > hi))[0]
    if out.size and lo < hi:
        errs.append(("design.field.coefficients", f"coefficient {int(out[0])} is {c[out[0]]:.6g}, outside the bounds "
                                                  f"[{lo:g}, {hi:g}] {rng.unit}".rstrip()))
    return errs


# --------------------------------------------------------------------------- entry points
def parse_scenario(data, source=None):
    """Validate a scenario dict (the TOML structure); return a GelScenario or ShellScenario or
    raise ScenarioError naming every bad field and its allowed range."""
    if not isinstance(data, dict):
        raise ScenarioError([("(top level)", f"a table of settings is required, got {type(data).__name__}")], source)
    try:
        scn = _ADAPTER.validate_python(data)
    except ValidationError as exc:
        raise ScenarioError(_format(exc), source) from None
    except RecursionError:
        raise ScenarioError([("(top level)", f"nesting too deep (allowed: at most {limits.MAX_NESTING} levels)")],
                            source) from None
    errs = _cross_checks(scn)
    if errs:
        raise ScenarioError(errs, source)
    return scn


def load_scenario(path_or_text):
    """Read and validate a scenario: a path to a TOML file, TOML text, a dict, or an already
    validated scenario (returned as is).  Uses tomllib only (no code is executed)."""
    if isinstance(path_or_text, SCENARIO_TYPES):
        return path_or_text
    if isinstance(path_or_text, dict):
        return parse_scenario(path_or_text)
    text, source = str(path_or_text), None
    if "\n" not in text and (text.endswith(".toml") or "=" not in text):
        source = text
        try:
            with open(text, "rb") as f:
                raw = f.read()
        except OSError as exc:
            raise ScenarioError([("(file)", f"cannot read {text}: {exc.strerror}")], source) from None
        if len(raw) > limits.MAX_FILE_BYTES:
            raise ScenarioError([("(file)", f"{len(raw):,} bytes (allowed: at most {limits.MAX_FILE_BYTES:,})")], source)
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ScenarioError([("(file)", "not UTF-8 text")], source) from None
    depth = limits.nesting_depth(text)
    if depth > limits.MAX_NESTING:
        raise ScenarioError([("(syntax)", f"TOML nesting {depth} levels deep (allowed: at most {limits.MAX_NESTING})")],
                            source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([("(syntax)", f"TOML: {exc}")], source) from None
    except RecursionError:
        raise ScenarioError([("(syntax)", f"TOML nesting too deep (allowed: at most {limits.MAX_NESTING} levels)")],
                            source) from None
    if source is not None:
        _resolve_paths(data, os.path.dirname(os.path.abspath(source)))
    return parse_scenario(data, source)


def _resolve_paths(data, base):
    """Make the relative file paths of [fields.*] (kind = "file"), [design.target] and
    [inverse.measurements] relative to the scenario file's folder `base` (docs/scenarios.md),
    in place."""
    tables = list((data.get("fields") or {}).values()) if isinstance(data.get("fields"), dict) else []
    design = data.get("design")
    if isinstance(design, dict):
        tables.append(design.get("target"))
    for t in tables:
        if isinstance(t, dict) and isinstance(t.get("path"), str) and t["path"] and not os.path.isabs(t["path"]):
            t["path"] = os.path.join(base, t["path"])
    me = (data.get("inverse") or {}).get("measurements") if isinstance(data.get("inverse"), dict) else None
    if isinstance(me, dict) and isinstance(me.get("file"), str) and me["file"] and not os.path.isabs(me["file"]):
        me["file"] = os.path.join(base, me["file"])


def _set_path(d, path, value):
    keys = path.split(".")
    cur = d
    for i, k in enumerate(keys):
        last = i == len(keys) - 1
        if isinstance(cur, list):
            if not k.isdigit() or int(k) >= len(cur):
                raise ScenarioError([(path, f"index {k!r} is not an entry of the list at "
                                            f"{'.'.join(keys[:i]) or '(top level)'} (allowed: 0..{len(cur) - 1})")])
            k = int(k)
        elif not isinstance(cur, dict):
            raise ScenarioError([(path, f"{'.'.join(keys[:i])} is a value, not a table")])
        if last:
            cur[k] = value
        else:
            if isinstance(cur, dict) and k not in cur:
                cur[k] = {}
            cur = cur[k]


def with_overrides(scenario, overrides):
    """A new validated scenario with dotted-path overrides applied, e.g.
    ``with_overrides(d, {"material.chi": 0.2, "bc.0.value": 0.1})`` (list entries by index).

    `scenario` is a dict, TOML path/text or validated scenario; it is not modified.  The result
    is re-validated in full, so an override outside the allowed range raises ScenarioError
    naming the field (the inverse driver perturbs design variables this way, F10)."""
    if isinstance(scenario, SCENARIO_TYPES):
        base = scenario.to_dict()
    elif isinstance(scenario, dict):
        base = copy.deepcopy(scenario)
    else:
        base = load_scenario(scenario).to_dict()
    for path, value in overrides.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise ScenarioError([(path, f"{value!r} is not a finite number")])
        _set_path(base, path, copy.deepcopy(value))
    return parse_scenario(base)
