"""phi, J and mu at any surface point of a stored gel output (issue 15, item 4; io/probe.py):
at the quadrature points the local solve reproduces the stored phi; at other points it equals
the element kernel's own phi at the quadrature points of a finer rule (an independent path:
the geometry, mu and the local solve inside assemble_gel) and lies within the stored range;
`gelshell probe` prints the same numbers; bad points and outputs are one-line errors."""
import json

import numpy as np
import pytest

from gelkernels.cli import main
from gelkernels.io.results import Results
from gelkernels.nurbs.element_data import element_basis
from gelkernels.scenario import build_model, material_fields, run, with_overrides

from .scenario_util import SMALL, load_dict


@pytest.fixture(scope="module")
def sheet(tmp_path_factory):
    """The small sheet after 120 s of swelling from its solvent edge (outputs at 4 and 120 s), its
    shear modulus a quadratic spline field (varying inside every element)."""
    d = tmp_path_factory.mktemp("probe")
    knots = [0.0, 0.0, 0.0, 1.0, 1.0, 1.0]
    field = {"kind": "spline", "knots_u": knots, "knots_v": knots,
             "coefficients": [[0.08, 0.1, 0.12], [0.1, 0.14, 0.1], [0.12, 0.1, 0.08]]}
    scn = with_overrides(load_dict(SMALL), {"time.t_end": 120.0, "time.output_times": [4.0, 120.0],
                                            "fields": {"shear_modulus": field}})
    out = run(scn, backend="warp:cpu", results=d / "sheet.h5", quiet=True, figures=False)
    assert out.completed
    return scn, out.results


def test_quadrature_points_reproduce_the_stored_phi(sheet, backend):
    scn, path = sheet
    fields = material_fields(scn)
    with Results(path) as r:
        uv = r.mesh()[0]["uv"].reshape(-1, 2)
        with pytest.raises(ValueError, match="^fields: the material varies inside element 0 .*material_fields"):
            r.point_values(uv, 0, backend=backend)
        for i in (0, 1):
            got = r.point_values(uv, i, backend=backend, fields=fields)
            stored = r.phi(i).reshape(-1)
            assert np.abs(got["phi"] / stored - 1).max() <= 1e-10
            assert np.array_equal(got["J"], 1.0 / got["phi"])
        assert np.ptp(stored) > 1e-3            # a swelling front, not a uniform state


def test_other_points_match_the_element_kernel_on_a_finer_rule(sheet, backend):
    scn, path = sheet
    fine = with_overrides(scn, {"mesh.ngauss": [4, 4]})
    m = build_model(fine, backend=backend)
    with Results(path) as r:
        z = np.column_stack([r.x(-1), r.mu(-1)])
        m.begin_step(1.0, np.full(m.state_layout.history_shape, float(r.phi(-1).mean())))
        m.residual(z, float(r.times[-1]), want_K=False)
        uv = element_basis(m.surface, (4, 4)).uv.reshape(-1, 2)
        got = r.point_values(uv, -1, backend=backend, fields=material_fields(scn))
        kernel = m.history().reshape(-1)
        assert np.abs(got["phi"] / kernel - 1).max() <= 1e-10
        stored = r.phi(-1)
        inner = (uv > r.mesh()[0]["uv"].reshape(-1, 2).min(0)).all(1) & (uv < r.mesh()[0]["uv"].reshape(-1, 2).max(0)).all(1)
        assert inner.sum() > 100
        assert stored.min() <= got["phi"][inner].min() and got["phi"][inner].max() <= stored.max()
        R = m.surface.basis(uv[:, 0], uv[:, 1]).R
        conn = m.surface.basis(uv[:, 0], uv[:, 1]).conn
        assert np.allclose(got["mu"], np.einsum("na,na->n", R, r.mu(-1)[conn]), rtol=1e-13, atol=1e-9)
        assert np.allclose(got["displacement"], got["x"] - got["X"]) and np.abs(got["displacement"]).max() > 0


def test_gelshell_probe_prints_the_point_values(sheet, capsys):
    _, path = sheet
    rc = main(["probe", str(path), "--at", "0.5,0.5", "--at", "1,0.25", "--time", "120", "--json", "--quiet"])
    assert rc == 0
    rows = json.loads(capsys.readouterr().out)["points"]
    with Results(path) as r:
        want = r.point_values([[0.5, 0.5], [1.0, 0.25]], -1, fields=material_fields(r.scenario))
    assert [p["uv"] for p in rows] == [[0.5, 0.5], [1.0, 0.25]]
    assert np.allclose([p["phi"] for p in rows], want["phi"], rtol=1e-14)
    assert np.allclose([p["J"] for p in rows], want["J"], rtol=1e-14)


@pytest.mark.parametrize("args, text", [
    (["--at", "1.5,0.5"], "uv: point 0 (1.5, 0.5) lies outside the parameter domain (allowed: 0 <= u <= 1"),
    (["--at", "0.5"], "--at: expected U,V"),
    (["--at", "0.5,0.5", "--time", "7"], "--time: 7 s is not a stored output (allowed: 4, 120)"),
    (["--at", "0.5,0.5", "--output", "5"], "output: 5 does not exist (allowed: -2 <= output < 2"),
])
def test_gelshell_probe_refuses_bad_input_in_one_line(sheet, capsys, args, text):
    _, path = sheet
    rc = main(["probe", str(path), *args, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and text in err and len(err.strip().splitlines()) == 1, err
