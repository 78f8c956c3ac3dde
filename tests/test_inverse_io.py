"""Measured data from files and the command-line front (FORMULATION F10)."""
import json

import numpy as np
import pytest

from gelkernels.inverse import ForwardProblem, Measurements, synthetic
from gelkernels.inverse.cli import main


@pytest.mark.parametrize("sample", [None, ("cp", [3, 5, 7]), ("uv", [(0.5, 0.5), (1.0, 0.25)])])
def test_csv_and_hdf5_round_trip(tmp_path, sample):
    rng = np.random.default_rng(0)
    n = 16 if sample is None else len(sample[1])
    m = Measurements([600.0, 1200.0], rng.normal(size=(2, n, 3)), rng.normal(size=(2, n)), sample, 1.0)
    m.to_csv(tmp_path / "m.csv")
    m.to_hdf5(tmp_path / "m.h5")
    for back in (Measurements.from_csv(tmp_path / "m.csv", 1.0), Measurements.from_hdf5(tmp_path / "m.h5")):
        assert np.array_equal(back.u, m.u) and np.array_equal(back.mu, m.mu) and np.array_equal(back.times, m.times)
        if sample is not None:
            assert back.sample == m.sample
        assert back.noise_halfwidth == 1.0


def test_bad_measurement_files_are_refused(tmp_path):
    (tmp_path / "bad.csv").write_text("t,x,ux\n1,2,3\n")
    with pytest.raises(ValueError, match="CSV columns must be"):
        Measurements.from_csv(tmp_path / "bad.csv")
    with pytest.raises(ValueError, match="NaN"):
        Measurements([1.0], np.full((1, 2, 3), np.nan))


def test_cli_inverse_from_a_measurement_file(tmp_path, capsys):
    """Measured data at sampled surface points in a CSV file -> `inverse` recovers mu0 (9.1
    geometry, 2 x 4 elements, 10 min)."""
    p = ForwardProblem("seed_9_1", output_times=(600.0,), options={"n1": 2, "n2": 4},
                       sample=("uv", [(u, v) for u in (0.25, 0.5, 0.75, 1.0) for v in (0.2, 0.5, 0.8)]))
    meas, _ = synthetic(p, {"model.mu0": -2.0e5}, 0.5, seed=1)
    meas.to_csv(tmp_path / "meas.csv")
    out = tmp_path / "inv.json"
    rc = main(["inverse", "--problem", "seed_9_1", "--option", "n1=2", "--option", "n2=4", "--times", str(600 / 3600),
               "--var", "model.mu0=-2.2e5:-4e5:-1e5", "--measurements", str(tmp_path / "meas.csv"),
               "--results", str(tmp_path / "inv.h5"), "--out", str(out)])
    assert rc == 0
    data = json.loads(out.read_text())
    assert abs(data["values"]["model.mu0"] / -2.0e5 - 1) < 0.01
    assert "+-" in capsys.readouterr().out
