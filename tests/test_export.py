"""Export and figures from a results file (issue 5): meshio reads the VTU files and the XDMF
series back with the expected point data and sizes, the values are consistent (J = 1/phi,
mu = mu_bar(t) on the solvent edge, VTU points = XDMF points + displacement, thickness of the
unswollen state = T), and the figure functions write their files."""
import math

import meshio
import numpy as np
import pytest

from gelkernels.io.export import export_results
from gelkernels.io.figures import force_displacement, make_figures, plot_history, plot_lcurve
from gelkernels.io.results import Results
from gelkernels.scenario import run, with_overrides

from .scenario_util import SMALL, load_dict


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("export")
    scn = with_overrides(load_dict(SMALL), {"time.t_end": 200.0, "time.output_times": [4.0, 100.0, 200.0],
                                            "output.samples": [9, 7]})
    out = run(scn, backend="warp:cpu", results=d / "sheet.h5", quiet=True, figures=False)
    assert out.completed
    return out.results


def test_vtu_and_xdmf_read_back(results, tmp_path):
    paths = export_results(results, tmp_path / "vtk", samples=(9, 7))
    vtus = sorted(p for p in paths if p.endswith(".vtu"))
    assert len(vtus) == 3
    names = {"displacement", "phi", "mu", "J", "thickness", "G", "chi", "dry_thickness"}
    with Results(results) as r:
        times = r.times
        T = r.mesh()[1]["thickness"]
    from gelkernels.model.materials import Gel

    gel = Gel(0.1, 0.1, diffusivity=0.05)
    mu_i = gel.mu_free(0.999)
    xd = meshio.xdmf.TimeSeriesReader(next(p for p in paths if p.endswith(".xdmf")))
    pts0, cells0 = xd.read_points_cells()
    assert pts0.shape == (63, 3) and cells0[0].type == "quad" and cells0[0].data.shape == (48, 4)
    assert xd.num_steps == 3
    for k, p in enumerate(vtus):
        m = meshio.read(p)
        assert m.points.shape == (63, 3) and m.cells[0].type == "quad" and m.cells[0].data.shape == (48, 4)
        assert set(m.point_data) == names
        for n in names - {"displacement"}:
            assert m.point_data[n].shape == (63,)
        assert m.point_data["displacement"].shape == (63, 3)
        phi = m.point_data["phi"]
        assert np.all((phi > 0) & (phi <= 1.0 + 1e-9))
        assert np.allclose(m.point_data["J"] * phi, 1.0, rtol=1e-14)
        edge = np.isclose(pts0[:, 0], 4.0)                 # the solvent side u = 1 (x = Lx)
        mu_bar = mu_i * math.exp(-times[k] / 300.0)
        assert np.allclose(m.point_data["mu"][edge], mu_bar, rtol=1e-12)
        t, pd, _ = xd.read_data(k)
        assert t == pytest.approx(times[k])
        for n in names:
            assert np.array_equal(pd[n], m.point_data[n])
        assert np.allclose(m.points, pts0 + pd["displacement"], atol=1e-12)
    first = meshio.read(vtus[0])            # 4 s: nearly the initial state, thickness ~ T
    assert np.allclose(first.point_data["thickness"], T, rtol=2e-3)
    last = meshio.read(vtus[-1])            # swollen near the solvent edge: thicker where phi is lower
    th, ph = last.point_data["thickness"], last.point_data["phi"]
    assert th.max() > 1.004 * T and np.corrcoef(th, ph)[0, 1] < -0.9


def test_exported_phi_stays_within_the_quadrature_values(results, tmp_path):
    """The exported phi (and J = 1/phi) of every output lies within the range of the stored
    quadrature-point values, also in the layer at the solvent edge (the consistent L2 projection
    overshot there; issue 16, item 7), on a fine sample grid."""
    paths = export_results(results, tmp_path / "vtk", samples=(61, 41), formats=("vtu",))
    with Results(results) as r:
        for i, p in enumerate(sorted(paths)):
            q = r.phi(i)
            phi = meshio.read(p).point_data["phi"]
            assert q.min() <= phi.min() and phi.max() <= q.max(), (i, phi.min(), q.min(), phi.max(), q.max())
        assert np.ptp(r.phi(-1)) > 0.01                   # the last output does have a layer (old: 8e-4 below)


def test_figures_from_results_and_arrays(results, tmp_path):
    paths = make_figures(results, tmp_path, ["profiles", "shape", "force_displacement"])
    assert [p.rsplit("_", 1)[-1] for p in paths] == ["profiles.png", "shape.png", "displacement.png"]
    for p in paths:
        assert (tmp_path / p).stat().st_size > 10_000
    with Results(results) as r:
        d, f, t = force_displacement(r)
        assert d.shape == f.shape == t.shape == (3,) and np.all(np.isfinite(d)) and np.all(np.isfinite(f))
    p = plot_lcurve([1.0, 0.5, 0.3, 0.29], [0.01, 0.05, 0.3, 2.0], [10.0, 1.0, 0.1, 0.01], 2, tmp_path / "lc.png")
    assert (tmp_path / "lc.png").stat().st_size > 5_000 and p == tmp_path / "lc.png"
    plot_history({"objective": [1.0, 0.1, 0.01, 0.009], "mu_i": [[-1.0, 2.0], [-1.1, 2.1], [-1.2, 2.2], [-1.2, 2.2]]},
                 tmp_path / "hist.png")
    assert (tmp_path / "hist.png").stat().st_size > 5_000
    with pytest.raises(ValueError, match="chosen index"):
        plot_lcurve([1.0, 0.5], [0.1, 0.2], [1.0, 0.1], 5, tmp_path / "x.png")
    with pytest.raises(ValueError, match="finite and > 0"):
        plot_lcurve([1.0, float("nan")], [0.1, 0.2], [1.0, 0.1], 0, tmp_path / "x.png")
