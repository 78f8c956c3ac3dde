"""ParaView itself opens the export (issue 16, item 8): pvpython reads the XDMF time series and
the last VTU with ParaView's readers; the times, phi, mu and the displacement at the last time
equal the HDF5 results (the surface evaluated from the stored control points, and the exported
phi within the range of the stored quadrature values).  `slow`; skipped without pvpython
(Debian: apt-get install paraview python3-paraview, about 270 packages, so not in .ci/run)."""
import json
import shutil
import subprocess

import meshio
import numpy as np
import pytest

from gelkernels.io.export import Sampler, export_results, sample_grid
from gelkernels.io.results import Results
from gelkernels.scenario import run, with_overrides

from .scenario_util import ROOT, SMALL, load_dict

PVPYTHON = shutil.which("pvpython")
pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(PVPYTHON is None, reason="pvpython not found (Debian: apt-get install paraview "
                                                          "python3-paraview)")]


def test_paraview_reads_the_export_as_the_results_say(tmp_path):
    scn = with_overrides(load_dict(SMALL), {"time.t_end": 300.0, "time.output_times": [100.0, 300.0],
                                            "output.samples": [11, 9]})
    out = run(scn, backend="warp:cpu", results=tmp_path / "sheet.h5", quiet=True, figures=False)
    assert out.completed
    paths = export_results(out.results, tmp_path / "vtk", samples=(11, 9))
    xdmf = next(p for p in paths if p.endswith(".xdmf"))
    last_vtu = sorted(p for p in paths if p.endswith(".vtu"))[-1]
    r = subprocess.run([PVPYTHON, str(ROOT / "tests" / "paraview_read.py"), xdmf, last_vtu, str(tmp_path / "pv.json")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    pv = json.loads((tmp_path / "pv.json").read_text())
    u, v, _ = sample_grid((11, 9))
    with Results(out.results) as res:
        assert pv["times"] == pytest.approx(list(res.times), rel=1e-15)
        X0 = res.surface().evaluate(u, v)
        X1 = res.surface(-1).evaluate(u, v)
        phi_q, mu = res.phi(-1), Sampler(res, (11, 9)).Bs @ res.mu(-1)
    for seen, points in ((pv["xdmf_last"], X0), (pv["vtu"], X1)):      # XDMF: initial points; VTU: deformed
        assert np.abs(np.array(seen["points"]) - points).max() <= 1e-12 * np.abs(X1).max()
        assert np.abs(np.array(seen["displacement"]) - (X1 - X0)).max() <= 1e-12 * np.abs(X1).max()
        phi = np.array(seen["phi"])
        assert phi_q.min() <= phi.min() and phi.max() <= phi_q.max()
        assert np.abs(np.array(seen["mu"]) - mu).max() <= 1e-12 * np.abs(mu).max()
        assert np.allclose(np.array(seen["J"]) * phi, 1.0, rtol=1e-14)
    assert np.array_equal(pv["xdmf_last"]["phi"], meshio.read(last_vtu).point_data["phi"])
