"""Material fields in scenario files (issue 13, docs/scenarios.md "Material fields"): constant
[fields] tables reproduce the plain scenario to 1e-12; a spline field reaches the kernels, the
results file's material table, the exported point data (G, chi, dry_thickness) and the
pattern figure; bad fields are refused naming the field and the allowed range before anything
is built or written; file paths are relative to the scenario file."""
import meshio
import numpy as np
import pytest

from gelkernels.cli import main
from gelkernels.io.results import Results
from gelkernels.model.fields import SplineField
from gelkernels.scenario import ScenarioError, build_model, load_scenario, run

from .scenario_util import EXAMPLES, SMALL, load_dict, write

KNOTS = [0.0, 0.0, 0.0, 0.5, 1.0, 1.0, 1.0]
G_SPLINE = {"kind": "spline", "degree_u": 2, "degree_v": 2, "knots_u": KNOTS, "knots_v": KNOTS,
            "coefficients": np.linspace(0.08, 0.2, 16).reshape(4, 4).tolist()}


def _short(fields=None):
    d = load_dict(SMALL)
    d["time"].update(t_end=20.0, output_times=[10.0, 20.0])
    if fields:
        d["fields"] = fields
    return d


@pytest.fixture
def no_backend(monkeypatch):
    """Fail the test if anything initialises a backend."""
    import gelkernels.model.shell

    def forbidden(*a, **k):
        raise AssertionError("a backend was initialised before validation finished")

    monkeypatch.setattr(gelkernels.model.shell, "get_backend", forbidden)


def test_constant_fields_reproduce_the_plain_scenario(backend, tmp_path):
    """All five parameters as constant [fields] tables with the plain values: every output's x,
    mu and phi to 1e-12 (relative), and the same stored material table."""
    plain = load_scenario(write(_short(), tmp_path / "plain.toml"))
    m = build_model(plain, backend=backend)
    mat = plain.material
    const = {"shear_modulus": mat.shear_modulus, "chi": mat.chi, "dry_thickness": m.section.dry_thickness,
             "omega": mat.omega, "diffusivity": mat.diffusivity}
    fields = load_scenario(write(_short({k: {"kind": "constant", "value": v} for k, v in const.items()}),
                                 tmp_path / "fields.toml"))
    a = run(plain, backend=backend, results=tmp_path / "a.h5", quiet=True, figures=False)
    b = run(fields, backend=backend, results=tmp_path / "b.h5", quiet=True, figures=False)
    assert a.completed and b.completed
    with Results(a.results) as ra, Results(b.results) as rb:
        assert ra.n_outputs == rb.n_outputs == 2
        for i in range(2):
            for get in (ra.x, ra.mu, ra.phi):
                u, v = get(i), getattr(rb, get.__name__)(i)
                assert np.abs(u - v).max() <= 1e-12 * np.abs(u).max()
        ta, tb = ra.material(), rb.material()
        assert all(np.array_equal(ta[k], tb[k]) for k in ta)
        assert rb.scenario["fields"]["chi"] == {"kind": "constant", "value": mat.chi}


def test_spline_field_in_results_export_and_figures(backend, tmp_path):
    """A spline G field: the results file stores it per quadrature point as the kernels got it,
    the export carries G (exact here: the field lies in the mesh's spline space), chi and
    dry_thickness, and `gelshell figures` draws the pattern."""
    scn = load_scenario(write(_short({"shear_modulus": G_SPLINE}), tmp_path / "g.toml"))
    out = run(scn, backend=backend, results=tmp_path / "g.h5", quiet=True)
    assert out.completed and any(p.endswith("g.fields.png") for p in out.figures)
    m = build_model(scn, backend=backend)
    f = SplineField(2, 2, KNOTS, KNOTS, G_SPLINE["coefficients"])
    with Results(out.results) as r:
        G = r.material()["modulus"]
        assert np.array_equal(G, m.material_table[..., 0])
        assert np.abs(G - f.evaluate(m.quadrature_points())).max() <= 1e-14
        assert np.ptp(r.material()["chi"]) == 0.0
    assert main(["export", out.results, "--out", str(tmp_path / "vtk"), "--samples", "5", "5", "--quiet"]) == 0
    vtu = meshio.read(tmp_path / "vtk" / "g_001.vtu")
    u, v = np.meshgrid(np.linspace(0, 1, 5), np.linspace(0, 1, 5), indexing="ij")
    expect = f.basis_matrix(u.ravel(), v.ravel()) @ f.coefficients
    assert np.abs(vtu.point_data["G"] - expect).max() <= 1e-12
    assert np.allclose(vtu.point_data["chi"], scn.material.chi, rtol=0, atol=1e-13)
    assert np.allclose(vtu.point_data["dry_thickness"], m.section.dry_thickness, rtol=1e-13)
    figs = tmp_path / "figs"
    assert main(["figures", out.results, "--out", str(figs), "--kinds", "fields", "--quiet"]) == 0
    assert (figs / "g.fields.png").stat().st_size > 10_000


BAD = [
    ("negative_G", {"shear_modulus": {"kind": "constant", "value": -0.1}}, "fields.shear_modulus",
     "allowed range (0, inf) MPa"),
    ("chi_too_few_values", {"chi": {"kind": "element", "values": [0.1] * 15}}, "fields.chi", "needs 16 values"),
    ("chi_above_half", {"chi": {**G_SPLINE, "coefficients": [0.1] * 15 + [0.7]}}, "fields.chi",
     "allowed range [0, 0.5]"),
    ("spline_count", {"chi": {**G_SPLINE, "coefficients": [0.1] * 12}}, "fields.chi", "needs 16 coefficients"),
    ("knots_not_covering", {"dry_thickness": {**G_SPLINE, "knots_u": [0.0, 0.0, 0.0, 0.25, 0.5, 0.5, 0.5]}},
     "fields.dry_thickness", "cover [0, 0.5]"),
    ("radial_count", {"omega": {"kind": "radial", "degree": 2, "knots": [0.0, 0.0, 0.0, 10.0, 10.0, 10.0],
                                "coefficients": [1e5] * 4}}, "fields.omega", "needs 3 coefficients"),
    ("radial_short", {"omega": {"kind": "radial", "degree": 2, "knots": [0.0, 0.0, 0.0, 2.0, 2.0, 2.0],
                                "coefficients": [1e5] * 3}}, "fields.omega", "cover [0, 2] mm"),
    ("missing_file", {"diffusivity": {"kind": "file", "path": "nowhere.csv"}}, "fields.diffusivity.path",
     "cannot read"),
    ("unknown_kind", {"chi": {"kind": "gaussian", "value": 0.1}}, "fields.chi.kind", "'constant'"),
]


@pytest.mark.parametrize("case", BAD, ids=[c[0] for c in BAD])
def test_bad_fields_are_refused_before_anything_is_built(case, tmp_path, capsys, no_backend):
    _, fields, field, allowed = case
    p = write(_short(fields), tmp_path / "bad.toml")
    with pytest.raises(ScenarioError) as err:
        load_scenario(str(p))
    line = next(m for f, m in err.value.errors if f == field)
    assert allowed in line and "\n" not in line, str(err.value)
    rc = main(["run", str(p), "--results", str(tmp_path / "out" / "r.h5"), "--quiet"])
    assert rc == 2 and f"{field}:" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_shell_fields_and_file_paths(tmp_path, no_backend):
    """A shell scenario takes only the parameters its law has; a file field's path is relative
    to the scenario file (per-element CSV), whatever the working folder."""
    d = load_dict(EXAMPLES / "scordelis_lo.toml")
    d["fields"] = {"chi": {"kind": "constant", "value": 0.1}}
    with pytest.raises(ScenarioError, match="fields.chi: a 'svk' material has no such parameter"):
        load_scenario(str(write(d, tmp_path / "shell.toml")))
    sub = tmp_path / "case"
    sub.mkdir()
    np.savetxt(sub / "g.csv", np.linspace(0.05, 0.2, 16), delimiter=",", header="G [MPa] per element")
    scn = load_scenario(str(write(_short({"shear_modulus": {"kind": "file", "path": "g.csv"}}), sub / "s.toml")))
    assert scn.fields.shear_modulus.path == str(sub / "g.csv")
