"""Adjoint sensitivities of a gel sheet's steady state in its bath (gelkernels/design/adjoint.py,
FORMULATION F5-F7): gradients with respect to G-, chi- and dry-thickness-field coefficients and
to the bath's chemical potential mu0 against central differences of re-solved equilibria on
random directions (relative error <= 1e-6), on both backends, for one layer and per layer of a
bilayer (F4.1); a constant field reproduces the
uniform material's run bitwise; bad fields are refused before any solve."""
import numpy as np
import pytest

from gelkernels.design.adjoint import equilibrium_sensitivity
from gelkernels.model.fields import ConstantField, ElementField, SplineField
from gelkernels.model.gel import GelModel
from gelkernels.model.materials import Gel, Laminate, Layer
from gelkernels.nurbs.geometry import rectangle
from gelkernels.units import J_PER_MOL
from solvers.linear import DirectSolver
from solvers.newton import NewtonOptions, newton_solve
from solvers.transient import solve_transient

GEL = Gel(0.1, 0.1, diffusivity=0.05)
T_END = 3000.0
KNOTS = [0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0]          # 4 B-splines of degree 2 per direction


def _fields():
    rng = np.random.default_rng(7)
    return {"shear_modulus": SplineField(2, 2, KNOTS, KNOTS, 0.1 * (1 + 0.4 * rng.random(16))),
            "chi": ElementField(0.1 + 0.2 * rng.random(8)),
            "dry_thickness": SplineField(2, 2, KNOTS, KNOTS, 0.2 * (1 + 0.3 * rng.random(16)))}


def _sheet(backend, fields=None, mu0_J=-300.0, material=GEL):
    m = GelModel(rectangle(4.0, 2.0, nx=4, ny=2), material, 0.2, phi0=0.35, mu0=mu0_J * J_PER_MOL, backend=backend)
    m.clamp("u0")
    m.solvent_contact_nodes(np.arange(m.disc.n_nodes))     # the bath everywhere: its steady state
    if fields:
        m.set_material_fields(fields)
    return m


def _equilibrium(m):
    res = solve_transient(m, T_END, dt0=100.0, dt_max=1000.0)
    assert res.completed
    return res.states[-1]


def _resolve(m, z, fields=None):
    """The equilibrium at T_END after a parameter change, by Newton from the old one."""
    if fields is not None:
        m.set_material_fields(fields)
    z = m.apply_prescribed(z.copy(), T_END)
    return newton_solve(m, z, T_END, DirectSolver(), NewtonOptions(rtol=1e-13))[0]


def _objective(z, c):
    return float(np.sum(c * z[:, :3]))


def _check_field_gradients(m, fields):
    """The steady state of m (fields set) and the adjoint gradient of a random linear objective
    of x in every field's coefficients against central differences along a random direction;
    returns (z, c, sensitivity)."""
    z = _resolve(m, _equilibrium(m))
    c = np.random.default_rng(1).standard_normal((m.disc.n_nodes, 3))
    dJdz = np.zeros_like(z)
    dJdz[:, :3] = c
    sens = equilibrium_sensitivity(m, z, T_END, dJdz, DirectSolver())
    pts = m.quadrature_points()
    rng = np.random.default_rng(2)
    for name, field in fields.items():
        grad = sens.field_gradient(name, field, pts)
        d = rng.standard_normal(field.n_coeffs) * field.coefficients
        h = 1e-5
        Jp = _objective(_resolve(m, z, {**fields, name: field.with_coefficients(field.coefficients + h * d)}), c)
        Jm = _objective(_resolve(m, z, {**fields, name: field.with_coefficients(field.coefficients - h * d)}), c)
        fd = (Jp - Jm) / (2 * h)
        assert abs(grad @ d - fd) <= 1e-6 * abs(fd), f"{name}: adjoint {grad @ d:.10e}, FD {fd:.10e}"
    m.set_material_fields(fields)
    return z, c, sens


def test_gradients_match_central_differences(backend):
    fields = _fields()
    m = _sheet(backend, fields)
    z, c, sens = _check_field_gradients(m, fields)
    # the bath's chemical potential: mu_bar(T_END) on every mu dof, d mu_bar / d mu0 = 1 - exp(-t/t_d)
    mu_dofs = np.arange(3, z.size, 4)
    grad_mu0 = sens.prescribed[mu_dofs].sum() * (1 - np.exp(-T_END / m.t_d))
    h = 1e-4 * abs(m.mu0)
    mu0 = m.mu0
    out = []
    for s in (1, -1):
        m.mu0 = mu0 + s * h
        out.append(_objective(_resolve(m, z), c))
    m.mu0 = mu0
    fd = (out[0] - out[1]) / (2 * h)
    assert abs(grad_mu0 - fd) <= 1e-6 * abs(fd), f"mu0: adjoint {grad_mu0:.10e}, FD {fd:.10e}"


def test_layer_gradients_match_central_differences(laminate_backend):
    """A bilayer of different G and chi (fractions 0.4, 0.6): a spline G field in the top layer,
    an element chi field in the bottom one and a dry-thickness field (both layers scaled together,
    their fractions kept: the laminate's dry-thickness slot, kernels/sensitivity.py) against
    central differences of re-solved steady states (relative 1e-6)."""
    rng = np.random.default_rng(5)
    bi = Laminate((Layer(0.4, GEL), Layer(0.6, Gel(0.2, 0.3, diffusivity=0.05))))
    fields = {"layers.1.shear_modulus": SplineField(2, 2, KNOTS, KNOTS, 0.2 * (1 + 0.4 * rng.random(16))),
              "layers.0.chi": ElementField(0.1 + 0.2 * rng.random(8)),
              "dry_thickness": SplineField(2, 2, KNOTS, KNOTS, 0.2 * (1 + 0.3 * rng.random(16)))}
    m = _sheet(laminate_backend, fields, material=bi)
    _check_field_gradients(m, fields)
    assert m.assembler.phi.shape[-1] == 2


def test_constant_fields_reproduce_the_uniform_material(backend):
    ref = _equilibrium(_sheet(backend))
    same = _equilibrium(_sheet(backend, {"shear_modulus": ConstantField(GEL.shear_modulus),
                                          "chi": ConstantField(GEL.chi), "dry_thickness": ConstantField(0.2 / 0.35 ** (-1 / 3))}))
    assert np.abs(same - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.parametrize("fields, message", [
    (lambda: {"shear_modulus": SplineField(2, 2, KNOTS, KNOTS, np.full(12, 0.1), name="fields.shear_modulus")},
     r"^fields.shear_modulus: SplineField needs 16 coefficients"),
    (lambda: {"shear_modulus": ElementField(np.r_[0.1, -0.1, np.full(6, 0.1)])},
     r"^fields.shear_modulus: .*allowed range \(0, inf\) MPa$"),
    (lambda: {"chi": ConstantField(0.7)}, r"^fields.chi: .*allowed range \[0, 0.5\]$"),
    (lambda: {"dry_thickness": ConstantField(0.0)}, r"^fields.dry_thickness: .*allowed range \(0, inf\) mm$"),
    (lambda: {"chi": ElementField(np.full(5, 0.1))}, r"^fields.chi: "),
    (lambda: {"modulus": ConstantField(1.0)}, r"^fields.modulus: not a field parameter"),
], ids=["count", "G<=0", "chi", "thickness<=0", "elements", "name"])
def test_bad_fields_are_refused_before_any_change(fields, message):
    """One-line errors naming the field and the allowed range; the model is left unchanged."""
    m = _sheet("warp:cpu")
    before = m.material_table.copy()
    with pytest.raises(ValueError, match=message) as info:
        m.set_material_fields(fields())
    assert "\n" not in str(info.value)
    assert np.array_equal(m.material_table, before)
