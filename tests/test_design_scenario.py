"""Design runs from scenario files (issue 13 "gelshell design SCENARIO", docs/scenarios.md
"Design runs"): the shipped design_dome.toml and design_saddle.toml build the models of
gelkernels.design.problems.dome()/saddle(); a coarse dome run from the CLI equals the Python
builder + optimize to 1e-10 (design vector and objective history); --resume after two
iterations reaches the uninterrupted run's result; bad design inputs are refused with exit 2
and a one-line message naming the field before any file is written."""
import json
import re

import h5py
import numpy as np
import pytest

from gelkernels.cli import main
from gelkernels.design import build_design
from gelkernels.design.optimize import optimize, read_record
from gelkernels.design.problems import bilayer_curl, dome, saddle
from gelkernels.nurbs.element_data import element_basis
from gelkernels.scenario import build_surface, load_scenario
from gelkernels.scenario.build import side_elements

from .scenario_util import EXAMPLES

COARSE = dict(n_u=8, n_v=4, n_coeffs=12)
_REF = {}


def _coarse_text(max_iter=3):
    """design_dome.toml on the coarse mesh of tests/test_design_shapes.py, rtol = 0."""
    t = (EXAMPLES / "design_dome.toml").read_text()
    t = t.replace("elements = [16, 8]", "elements = [8, 4]").replace("n_coefficients = 100", "n_coefficients = 12")
    t = re.sub(r"\ncoefficients = \[.*\]", "\ncoefficients = [" + ", ".join(map(repr, np.linspace(0.15, 0.4, 12).tolist()))
               + "]", t)
    return t.replace("max_iter = 60", f"max_iter = {max_iter}\nrtol = 0.0")


def _reference(backend):
    """The Python builder + optimize, 3 iterations (cached per backend)."""
    if backend not in _REF:
        _REF[backend] = optimize(dome(backend=backend, **COARSE).design, max_iter=3, rtol=0.0)
    return _REF[backend]


def _same(rec, ref, tol=1e-10):
    c, _, history, _, _ = read_record(rec)
    assert np.abs(c - ref.c).max() <= tol * np.abs(ref.c).max()
    assert [h["iteration"] for h in history] == [h["iteration"] for h in ref.history]
    for key in ("value", "shape_value", "regularization"):
        a, b = np.array([h[key] for h in history]), np.array([h[key] for h in ref.history])
        assert np.abs(a - b).max() <= tol * np.abs(b).max(), key


def test_shipped_design_scenarios_build_the_builders_models(backend):
    """Same design vector, bounds, constraints and residual (with the pressure program) as
    problems.dome() and problems.saddle(rho=25)."""
    for name, ref in (("design_dome", dome(backend=backend)), ("design_saddle", saddle(rho=25.0, backend=backend))):
        a, b = ref.design, build_design(str(EXAMPLES / f"{name}.toml"), backend=backend).design
        assert np.array_equal(a.vector(), b.vector()) and np.array_equal(a.lower, b.lower)
        assert np.array_equal(a.upper, b.upper), name
        ma, mb = a.model, b.model
        assert np.array_equal(ma.disc.X, mb.disc.X) and ma.reduced.n == mb.reduced.n, name
        da, db = ma.constraints.prescribed(), mb.constraints.prescribed()
        assert all(np.array_equal(u, v) for u, v in zip(da, db)), name
        z, _ = ma.initial_state()
        for t in (0.0, 2 * ma.t_d, 5 * ma.t_d):
            assert np.array_equal(ma.residual(z, t, False)[0], mb.residual(z, t, False)[0]), (name, t)
        assert np.array_equal(a.table(a.vector()), b.table(b.vector()))
        for n in a.regularization:
            c = a.vector()
            assert a.regularization[n].value(c) == b.regularization[n].value(c)


def test_side_element_rows_are_the_saddle_builders():
    """[[loads.pressure]] sides/rows pick the element rows that problems.saddle loads."""
    surf = build_surface(load_scenario(str(EXAMPLES / "design_saddle.toml")))
    b = element_basis(surf)
    P = np.asarray(surf.P).reshape(-1, 3)
    centres = np.einsum("ega,eai->ei", b.R, P[b.conn]) / b.R.shape[1]
    a, n = 10.0, 13
    assert np.array_equal(side_elements(surf, ["u0", "u1"]), np.nonzero(np.abs(centres[:, 0]) > a * (1 - 2 / n))[0])
    assert np.array_equal(side_elements(surf, ["v0", "v1"]), np.nonzero(np.abs(centres[:, 1]) > a * (1 - 2 / n))[0])


def test_cli_design_equals_the_python_builder(backend, tmp_path, monkeypatch, capsys):
    """gelshell design on the coarse dome: record, summary and figure written, exit 1 (3
    iterations, not converged), design vector and history equal to dome() + optimize (1e-10);
    a second run is refused without --overwrite (exit 2) and replaced with it."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "coarse.toml").write_text(_coarse_text())
    assert main(["design", "coarse.toml", "--backend", backend, "--quiet"]) == 1
    assert "did not converge: stopped after 3 iterations" in capsys.readouterr().err
    rec = tmp_path / "out" / "design_dome.h5"
    _same(rec, _reference(backend))
    summary = json.loads((tmp_path / "out" / "design_dome.json").read_text())
    assert summary["iterations"] == 3 and not summary["converged"] and summary["n_coefficients"] == 12
    assert summary["rms"] < summary["rms_start"] and summary["backend"] == backend.split(":")[0]
    assert (tmp_path / "out" / "design_dome.png").stat().st_size > 10_000
    with h5py.File(rec, "r") as f:
        assert json.loads(f.attrs["scenario"])["design"]["field"]["kind"] == "radial"
    stamp = rec.stat().st_mtime_ns
    assert main(["design", "coarse.toml", "--backend", backend, "--quiet"]) == 2
    assert "exists; continue it with --resume or replace it with --overwrite" in capsys.readouterr().err
    assert rec.stat().st_mtime_ns == stamp
    assert main(["design", "coarse.toml", "--backend", backend, "--quiet", "--overwrite"]) == 1
    _same(rec, _reference(backend))


def test_resume_reaches_the_uninterrupted_result(backend, tmp_path, monkeypatch):
    """Two iterations, then --resume to the scenario's three: the uninterrupted result (1e-10);
    a resumed converged record is left as it is (exit 0)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "coarse.toml").write_text(_coarse_text())
    assert main(["design", "coarse.toml", "--backend", backend, "--quiet", "--max-iter", "2"]) == 1
    assert len(read_record(tmp_path / "out" / "design_dome.h5")[2]) == 3
    assert main(["design", "coarse.toml", "--backend", backend, "--quiet", "--resume"]) == 1
    _same(tmp_path / "out" / "design_dome.h5", _reference(backend))
    (tmp_path / "loose.toml").write_text(_coarse_text(max_iter=8).replace("rtol = 0.0", "rtol = 0.9"))
    assert main(["design", "loose.toml", "--backend", backend, "--quiet", "--results", "out/loose.h5"]) == 0
    stamp = (tmp_path / "out" / "loose.h5").stat().st_mtime_ns
    assert main(["design", "loose.toml", "--backend", backend, "--quiet", "--results", "out/loose.h5",
                 "--resume"]) == 0
    assert (tmp_path / "out" / "loose.h5").stat().st_mtime_ns == stamp


def _mutate(old, new):
    return lambda t: t.replace(old, new) if old in t else pytest.fail(f"{old!r} not in the scenario")


BAD = [
    ("bounds_below_range", _mutate("bounds = [0.05, 0.6]", "bounds = [-0.1, 0.6]"), "design.field.bounds.0",
     "outside the admissible range of shear_modulus ((0, inf) MPa)"),
    ("chi_bounds", lambda t: t.replace('parameter = "shear_modulus"', 'parameter = "chi"')
     .replace("bounds = [0.05, 0.6]", "bounds = [0.1, 0.6]"), "design.field.bounds.1", "[0, 0.5]"),
    ("coefficient_count", lambda t: re.sub(r"\ncoefficients = \[(.*), [^,\n]*\]", r"\ncoefficients = [\1]", t),
     "design.field.coefficients", "needs 12 coefficients"),
    ("outside_bounds", _mutate("bounds = [0.05, 0.6]", "bounds = [0.2, 0.6]"), "design.field.coefficients",
     "outside the bounds [0.2, 0.6] MPa"),
    ("unknown_target", _mutate('kind = "sphere"', 'kind = "cone"'), "design.target.kind", "'sphere'"),
    ("spline_on_disk", _mutate('kind = "radial"', 'kind = "spline"'), "design.field.knots_u", "n_coefficients"),
    ("target_file", lambda t: t.replace('kind = "sphere"\ncentre = [0.0, 0.0, -25.0]\nradius = 25.0',
                                        'kind = "nurbs"\npath = "nowhere.h5"'), "design.target.path", "cannot read"),
]


def test_target_that_does_not_cover_the_sheet_is_refused(backend, tmp_path, monkeypatch, capsys):
    """A bounded saddle and a small point cloud do not cover the flat disk: exit 2 naming
    design.target, before any file is written."""
    monkeypatch.chdir(tmp_path)
    xy = np.stack(np.meshgrid(np.linspace(-2, 2, 9), np.linspace(-2, 2, 9)), -1).reshape(-1, 2)
    np.savetxt(tmp_path / "cloud.csv", np.column_stack([xy, np.zeros(len(xy))]), delimiter=",", header="x,y,z")
    sphere = 'kind = "sphere"\ncentre = [0.0, 0.0, -25.0]\nradius = 25.0'
    for target in ('kind = "saddle"\nrho = 25.0\ndomain = [[-1.0, 1.0], [-1.0, 1.0]]',
                   'kind = "points"\npath = "cloud.csv"'):
        (tmp_path / "bad.toml").write_text(_coarse_text().replace(sphere, target))
        assert main(["design", "bad.toml", "--backend", backend, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert "design.target: target surface does not cover the sheet" in err and len(err.splitlines()) == 1, err
        assert not (tmp_path / "out").exists()


def _coarse_bilayer_text(max_iter=3):
    """design_bilayer.toml on 7 x 1 elements (the builder's BC nodes there), rtol = 0."""
    t = (EXAMPLES / "design_bilayer.toml").read_text()
    t = t.replace("elements = [21, 1]", "elements = [7, 1]").replace("nodes = [34]", "nodes = [13]")
    t = t.replace("nodes = [37]", "nodes = [10]").replace("nodes = [35]", "nodes = [12]")
    return t.replace("max_iter = 60", f"max_iter = {max_iter}\nrtol = 0.0")


def test_bilayer_scenario_is_the_builders_design(laminate_backend, tmp_path, monkeypatch):
    """design_bilayer.toml (a [[material.layers]] laminate, the design field layers.1.shear_modulus)
    builds problems.bilayer_curl(): same laminate, design vector, bounds, constraints, residual,
    material table and penalty; on 7 x 1 elements `gelshell design` gives the builder + optimize's
    design vector and objective history to 1e-12 (3 iterations)."""
    a = bilayer_curl(backend=laminate_backend).design
    b = build_design(str(EXAMPLES / "design_bilayer.toml"), backend=laminate_backend).design
    assert a.model.material == b.model.material and b.model.material.n_layers == 2
    assert np.array_equal(a.vector(), b.vector()) and np.array_equal(a.lower, b.lower)
    assert np.array_equal(a.upper, b.upper) and a.names == b.names == ["layers.1.shear_modulus"]
    ma, mb = a.model, b.model
    assert np.array_equal(ma.disc.X, mb.disc.X) and ma.reduced.n == mb.reduced.n
    assert all(np.array_equal(u, v) for u, v in zip(ma.constraints.prescribed(), mb.constraints.prescribed()))
    z, _ = ma.initial_state()
    assert np.array_equal(ma.residual(z, 2 * ma.t_d, False)[0], mb.residual(z, 2 * ma.t_d, False)[0])
    c = a.vector() * (1.0 + 0.01 * np.arange(c_n := a.vector().size) / c_n)
    assert np.array_equal(a.table(c), b.table(c))
    assert a.regularization[a.names[0]].value(c) == b.regularization[b.names[0]].value(c)
    ref = optimize(bilayer_curl(nx=7, backend=laminate_backend).design, max_iter=3, rtol=0.0)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "coarse.toml").write_text(_coarse_bilayer_text())
    assert main(["design", "coarse.toml", "--backend", laminate_backend, "--quiet"]) == 1
    _same(tmp_path / "out" / "design_bilayer.h5", ref, tol=1e-12)


BAD_LAYERS = [
    ("fractions", _mutate("fraction = 0.5\nshear_modulus", "fraction = 0.4\nshear_modulus"), "material.layers",
     "the fractions must sum to 1"),
    ("layer_chi", _mutate("fraction = 0.5\nshear_modulus = 0.105", "fraction = 0.5\nshear_modulus = 0.105\nchi = 0.7"),
     "material.layers.1", "0.5"),
    ("layer_G", _mutate("shear_modulus = 0.105", "shear_modulus = -0.1"), "material.layers.1.shear_modulus", "greater than 0"),
    ("design_layer", _mutate('parameter = "layers.1.shear_modulus"', 'parameter = "layers.2.shear_modulus"'),
     "design.field.parameter", "layer 2 does not exist (layers 0..1)"),
    ("field_layer", lambda t: t.replace("[design]", '[fields."layers.3.chi"]\nkind = "constant"\nvalue = 0.2\n\n[design]'),
     "fields.layers.3.chi", "layer 3 does not exist (layers 0..1)"),
    ("field_range", lambda t: t.replace("[design]", '[fields.layers.0.chi]\nkind = "constant"\nvalue = 0.7\n\n[design]'),
     "fields.layers.0.chi", "allowed range [0, 0.5]"),
    ("no_laminate", lambda t: re.sub(r"\[\[material\.layers\]\][^\[]*", "", t), "design.field.parameter",
     "needs a gel material with [[material.layers]]"),
]


CASES = [(c, _coarse_text) for c in BAD] + [(c, _coarse_bilayer_text) for c in BAD_LAYERS]


@pytest.mark.parametrize("case, text", CASES, ids=[c[0] for c, _ in CASES])
def test_bad_design_inputs_are_refused(case, text, tmp_path, monkeypatch, capsys):
    """Bad design inputs, bad laminates and layer fields (the coarse dome's and bilayer's
    scenarios, mutated): exit 2 with a one-line message naming the field and the allowed range,
    before any file is written."""
    _, mutate, field, allowed = case
    monkeypatch.chdir(tmp_path)
    (tmp_path / "bad.toml").write_text(mutate(text()))
    assert main(["design", "bad.toml", "--backend", "warp", "--quiet"]) == 2
    err = capsys.readouterr().err
    line = next((x for x in err.splitlines() if f"{field}:" in x), "")
    assert allowed in line, err
    assert not (tmp_path / "out").exists()
