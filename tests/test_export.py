"""Export and figures from a results file (issue 5): meshio reads the VTU files and the XDMF
series back with the expected point data and sizes, the values are consistent (J = 1/phi,
mu = mu_bar(t) on the solvent edge, VTU points = XDMF points + displacement, thickness of the
unswollen state = T), and the figure functions write their files."""
import math
import os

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
    overshot there by 8e-4; issue 16, item 7), on a fine sample grid; a sample's convex
    combination of point values may round a few ulps beyond them (4 ulps of phi allowed)."""
    paths = export_results(results, tmp_path / "vtk", samples=(61, 41), formats=("vtu",))
    with Results(results) as r:
        for i, p in enumerate(sorted(paths)):
            q = r.phi(i)
            phi = meshio.read(p).point_data["phi"]
            ulps = 4 * np.finfo(float).eps * np.abs(q).max()
            assert q.min() - ulps <= phi.min() and phi.max() <= q.max() + ulps, (i, phi.min(), q.min(), phi.max(),
                                                                               q.max())
        assert np.ptp(r.phi(-1)) > 0.01                   # the last output does have a layer (old: 8e-4 below)


def test_figures_from_results_and_arrays(results, tmp_path):
    paths = make_figures(results, tmp_path, ["profiles", "shape", "force_displacement"])
    assert [os.path.basename(p) for p in paths] == ["sheet.profiles.png", "sheet.shape.png",
                                                    "sheet.force_displacement.png"]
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


# ------------------------------------------------------------------ figures a reader can use (issue 16, item 5)
@pytest.fixture
def drawn(monkeypatch):
    """The matplotlib figures the figure functions save, in order (through savefig or
    figures.save_tight)."""
    from matplotlib.figure import Figure

    from gelkernels.io import figures

    figs = []
    save, tight = Figure.savefig, figures.save_tight

    def keep(self, *a, **k):
        figs.append(self)
        return save(self, *a, **k)

    def keep_tight(fig, *a, **k):
        figs.append(fig)
        return tight(fig, *a, **k)

    monkeypatch.setattr(Figure, "savefig", keep)
    monkeypatch.setattr(figures, "save_tight", keep_tight)
    return figs


def test_save_tight_crops_to_the_drawing_in_one_draw(tmp_path):
    """save_tight: the PNG holds every pixel the figure draws (as many non-background pixels as
    the uncropped render), a background border of the pad, the dpi asked for, and about the size
    of savefig(bbox_inches="tight") (within 10%), from one draw."""
    import matplotlib.image as mimage

    from gelkernels.io.figures import _plt, save_tight

    plt = _plt()
    fig = plt.figure(figsize=(6, 3))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot([0, 1], [0, 1], [0, 1])
    fig.add_subplot(1, 2, 2).plot([0, 1], [1, 0])
    fig.suptitle("a title")
    draws = []
    fig.canvas.mpl_connect("draw_event", draws.append)
    save_tight(fig, tmp_path / "t.png", dpi=80)
    assert len(draws) == 1
    full = np.array(fig.canvas.buffer_rgba())            # a copy: savefig draws into the buffer again
    fig.savefig(tmp_path / "ref.png", dpi=80, bbox_inches="tight")
    plt.close(fig)
    img = (mimage.imread(tmp_path / "t.png") * 255).round().astype(np.int16)
    ref = mimage.imread(tmp_path / "ref.png")
    white = np.array([255, 255, 255, 255])
    assert np.count_nonzero(np.any(img != white, axis=2)) == np.count_nonzero(np.any(full != white, axis=2))
    pad = 8                                              # 0.1 inch at 80 dpi
    for edge in (img[:pad - 1], img[-pad + 1:], img[:, :pad - 1], img[:, -pad + 1:]):
        assert np.all(edge == white)
    assert abs(img.shape[0] / ref.shape[0] - 1) < 0.1 and abs(img.shape[1] / ref.shape[1] - 1) < 0.1
    from PIL import Image

    assert np.allclose(Image.open(tmp_path / "t.png").info["dpi"], (80, 80), atol=0.01)


def _panels(fig):
    return [a for a in fig.axes if a.name == "3d"]


def test_shape_panels_every_output_one_equal_scale_in_mm(results, tmp_path, drawn):
    from gelkernels.io.figures import plot_shape

    plot_shape(results, tmp_path / "s.png")
    panels = _panels(drawn[-1])
    with Results(results) as r:
        assert len(panels) == r.n_outputs == 3                       # every output time is drawn
    lims = [(a.get_xlim(), a.get_ylim(), a.get_zlim()) for a in panels]
    assert all(np.allclose(lm, lims[0]) for lm in lims)               # one length scale for all panels
    for a in panels:
        ext = np.array([hi - lo for lo, hi in (a.get_xlim(), a.get_ylim(), a.get_zlim())])
        box = np.asarray(a.get_box_aspect())
        assert np.allclose(box / box[0], ext / ext[0], rtol=1e-9)    # equal aspect ratio
        assert (a.get_xlabel(), a.get_ylabel(), a.get_zlabel()) == ("x [mm]", "y [mm]", "z [mm]")
        assert ext[0] == pytest.approx(4.0, rel=0.1)                   # the sheet fills its box (mm, no margin)


def test_small_displacements_are_magnified_and_said_so():
    from gelkernels.io.figures import magnification

    X = np.array([[0.0, 0.0, 0.0], [50.0, 30.0, 10.0]])
    assert magnification(X, [np.full((2, 3), 3e-5)]) == 100000.0          # Scordelis-Lo at load factor 1e-4
    assert magnification(X, [np.full((2, 3), 2.0)]) == 1.0                # a swelling sheet: as it is


def test_profiles_against_position_in_mm(results, tmp_path, drawn):
    from gelkernels.io.figures import plot_profiles

    plot_profiles(results, tmp_path / "p.png")
    ax = drawn[-1].axes[0]
    assert "[mm]" in ax.get_xlabel() and "parameter" not in ax.get_xlabel()
    with Results(results) as r:
        assert len(ax.get_lines()) == r.n_outputs                       # every output time
    x = np.concatenate([ln.get_xdata() for ln in ax.get_lines()])
    assert 3.5 < x.max() <= 4.0 and x.min() >= 0.0                      # along the 4 mm sheet, not u in [0, 1]


def test_one_point_force_displacement_is_skipped(tmp_path, caplog):
    import logging
    from types import SimpleNamespace

    from gelkernels.io.figures import plot_force_displacement

    with caplog.at_level(logging.INFO, logger="gelkernels.io.figures"):
        assert plot_force_displacement(SimpleNamespace(n_outputs=1, name="roof"), tmp_path / "fd.png") is None
    assert not (tmp_path / "fd.png").exists() and "skipped: 1 output (a curve needs two)" in caplog.text


def test_history_ticks_are_integers(tmp_path, drawn):
    plot_history({"objective": [1.0, 0.5, 0.2], "x": [1.0, 1.5, 1.7]}, tmp_path / "h.png")
    ticks = drawn[-1].axes[-1].get_xticks()
    assert len(ticks) >= 2 and np.all(ticks == np.round(ticks))


def test_run_figures_never_take_an_example_figure_name():
    """gelshell run writes <results stem>.<kind>.png; the examples write <name>_profiles.png,
    <name>_shapes.png, <name>_force_displacement.png: the names differ for every kind."""
    from gelkernels.io.figures import _KINDS, figure_path

    ours = {os.path.basename(figure_path("out/seed_9_1.h5", "out", k)) for k in _KINDS}
    assert ours == {f"seed_9_1.{k}.png" for k in _KINDS}
    assert not ours & {f"seed_9_1_{k}.png" for k in ("profiles", "shapes", "shape", "force_displacement", "fields")}


def test_laminate_export_per_layer_and_identical_layers_equal_one(tmp_path):
    """A laminate's export (F4.1): phi_0, phi_1 per layer within each layer's stored range, the
    laminate's J = sum_l f_l / phi_l and phi = 1/J; a laminate of two identical layers exports
    the single layer's phi, J and thickness (to 1e-10) and its G per layer."""
    base = with_overrides(load_dict(SMALL), {"time.t_end": 200.0, "time.output_times": [200.0],
                                             "output.samples": [7, 5]})
    two = base.to_dict()
    two["material"]["layers"] = [{"fraction": 0.4}, {"fraction": 0.6, "shear_modulus": 0.3}]
    same = base.to_dict()
    same["material"]["layers"] = [{"fraction": 0.4}, {"fraction": 0.6}]
    got = {}
    for name, scn in (("one", base), ("two", two), ("same", same)):
        out = run(scn, backend="warp:cpu", results=tmp_path / f"{name}.h5", quiet=True, figures=False)
        assert out.completed
        vtu = export_results(out.results, tmp_path / name, formats=("vtu",))[-1]
        with Results(out.results) as r:
            got[name] = (meshio.read(vtu).point_data, r.phi(-1))
    pd, q = got["two"]
    assert q.shape[-1] == 2 and np.abs(q[..., 0] - q[..., 1]).max() > 1e-7     # the layers differ (early, little swollen)
    for l in range(2):
        assert q[..., l].min() - 1e-15 <= pd[f"phi_{l}"].min() and pd[f"phi_{l}"].max() <= q[..., l].max() + 1e-15
    np.testing.assert_allclose(pd["J"], 0.4 / pd["phi_0"] + 0.6 / pd["phi_1"], rtol=1e-12)
    np.testing.assert_allclose(pd["phi"], 1.0 / pd["J"], rtol=1e-12)
    np.testing.assert_allclose(pd["G_1"], 0.3, rtol=1e-12)
    one, same = got["one"][0], got["same"][0]
    for key in ("phi", "J", "thickness", "displacement"):
        np.testing.assert_allclose(same[key], one[key], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(same["G_0"], one["G"], rtol=1e-12)
