"""The gelshell CLI end to end (issue 5): run writes a results file and its figures, export writes
VTU/XDMF, info lists backends and versions, a sweep runs variants in worker processes with the
same results as a direct run, a run that gives up exits 1 with its finished steps saved, and
and inverse runs on a scenario file with bad design variables refused (exit 2)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gelkernels.cli import main
from gelkernels.io.results import Results

from .scenario_util import ROOT, SMALL, load_dict, write

ENV = {**os.environ, "PYTHONPATH": str(ROOT), "GELSHELL_TAICHI_LOG": "error"}


def _gelshell(*args, cwd):
    return subprocess.run([sys.executable, "-m", "gelkernels.cli", *map(str, args)], env=ENV, cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    d = load_dict(SMALL)
    d["time"].update(t_end=200.0, output_times=[100.0, 200.0])
    return write(d, tmp_path_factory.mktemp("cli") / "short.toml")


def test_run_export_info_end_to_end(short, tmp_path):
    r = _gelshell("run", short, "--backend", "warp", "--device", "cpu", "--results", tmp_path / "run" / "s.h5",
                  cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    res = tmp_path / "run" / "s.h5"
    figs = [tmp_path / "run" / "s.profiles.png", tmp_path / "run" / "s.shape.png"]
    assert res.exists() and all(f.stat().st_size > 10_000 for f in figs)
    assert "completed" in r.stdout
    assert "small_sheet: " in r.stderr and "s/s, dt=" in r.stderr          # the progress bar over time
    with Results(res) as h:
        assert h.completed and h.info["backend"] == "warp" and h.info["device"] == "cpu"
        assert h.times.tolist() == [100.0, 200.0] and h.scenario["name"] == "small_sheet"
        assert h.info["units"]["length"] == "mm" and h.info["versions"]["h5py"]
    r = _gelshell("export", res, "--out", tmp_path / "vtk", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(tmp_path / "vtk")) == ["s_000.vtu", "s_001.vtu", "s_series.h5", "s_series.xdmf"]
    assert main(["figures", str(res), "--out", str(tmp_path / "figs"), "--kinds", "shape,force_displacement",
                 "--quiet"]) == 0
    assert sorted(os.listdir(tmp_path / "figs")) == ["s.force_displacement.png", "s.shape.png"]
    assert main(["check", str(short), "--quiet"]) == 0
    assert main(["--help"]) == 0 and main(["run"]) == 2          # argparse usage error
    r = _gelshell("info", cwd=tmp_path)
    assert r.returncode == 0
    info = json.loads(r.stdout)
    assert {"taichi:cpu", "warp:cpu"} <= set(info["backends"]) and info["versions"]["numpy"]
    r = _gelshell("export", tmp_path / "missing.h5", cwd=tmp_path)
    assert r.returncode == 2 and "missing.h5" in r.stderr


def test_sweep_shares_the_cores():
    """A sweep's own pool of N workers runs a variant on cores // N threads (at least 1), a
    variant's own [backend] threads as they are, one worker on all cores (None)."""
    import os

    from gelkernels.scenario.sweep import worker_threads

    cores = len(os.sched_getaffinity(0))
    assert worker_threads(1) is None and worker_threads(2, 4) == 4 and worker_threads(1, 3) == 3
    assert worker_threads(2) == max(1, cores // 2) and worker_threads(10 * cores) == 1


def test_sweep_matches_direct_runs(short, tmp_path):
    """Two workers (each on its share of the cores) give the direct run's result bit for bit."""
    r = _gelshell("sweep", short, "--set", "material.chi=0.1,0.3", "--workers", "2", "--backend", "warp:cpu",
                  "--out", tmp_path / "sw", "--quiet", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    index = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert [v["overrides"] for v in index["variants"]] == [{"material.chi": 0.1}, {"material.chi": 0.3}]
    assert all(v["completed"] for v in index["variants"])
    direct = tmp_path / "direct.h5"
    assert main(["run", str(short), "--backend", "warp:cpu", "--results", str(direct), "--quiet",
                 "--no-figures"]) == 0
    with Results(tmp_path / "sw" / "small_sheet_000.h5") as a, Results(tmp_path / "sw" / "small_sheet_001.h5") as b, \
            Results(direct) as c:
        assert a.scenario["material"]["chi"] == 0.1 and b.scenario["material"]["chi"] == 0.3
        assert np.array_equal(a.phi(-1), c.phi(-1)) and np.array_equal(a.x(-1), c.x(-1))   # worker = direct
        assert not np.allclose(a.phi(-1), b.phi(-1), rtol=1e-6)                           # chi matters
    r = _gelshell("sweep", short, "--set", "material.chi=0.1,0.8", "--out", tmp_path / "bad", cwd=tmp_path)
    assert r.returncode == 2 and "material.chi" in r.stderr and not (tmp_path / "bad").exists()


def test_run_that_gives_up_exits_1_and_keeps_its_steps(tmp_path, capsys):
    d = load_dict(SMALL)
    d["time"].update(t_end=600.0, output_times=[100.0, 600.0], dt0=2.0, dt_max=600.0, dt_min=1.0)
    d["solver"] = {"newton_max_iter": 2}      # the first steps converge in 2 iterations, later ones need 3
    res = tmp_path / "g.h5"
    rc = main(["run", str(write(d, tmp_path / "g.toml")), "--backend", "warp:cpu", "--results", str(res),
               "--quiet", "--no-figures"])
    assert rc == 1
    out, err = capsys.readouterr()
    assert "run did not complete: gave up at t = " in err
    assert out == "" and "it/s" not in err and "s/s" not in err            # --quiet: no messages, no bars
    with Results(res) as r:
        assert not r.completed and "dt below dt_min" in r.message
        assert r.n_steps == 3                                   # the finished steps are kept
        cp = r.checkpoint()
        assert cp.t == r.steps()["t"][-1] > 0 and np.all(np.isfinite(cp.z)) and np.all(np.isfinite(cp.phi_n))


INVERSE = ["--var", "gel.mu0=-2.2e5:-4e5:-1e5", "--synthetic", "gel.mu0=-2e5", "--fixed", "gel.t_d=30",
           "--times", "0.05", "--dt0", "2", "--grow", "1.5", "--dt-max", "60", "--noise", "0.5"]


def test_inverse_on_a_scenario_recovers_mu0(tmp_path):
    """gelshell inverse SCENARIO: the environment mu0 (F10, a scenario path) from synthetic data
    with 0.5 % noise, start 10 % off, prior = start: within 1 % and within 3 sigma."""
    out = tmp_path / "inv.json"
    assert main(["inverse", str(SMALL), *INVERSE, "--out", str(out), "--quiet"]) == 0
    rep = json.loads(out.read_text())["identifiability"]["gel.mu0"]
    assert abs(rep["value"] / -2e5 - 1) < 0.01
    assert abs(rep["value"] + 2e5) < 3 * rep["sigma"]


@pytest.mark.parametrize("var, field", [("gel.mu9=-1:-2:0", "gel.mu9"), ("gel.t_d=100:-5:200", "gel.t_d")])
def test_inverse_refuses_bad_design_variables(var, field, tmp_path, capsys):
    """An unknown scenario path or bounds outside the schema's range: exit 2 naming the field."""
    args = ["inverse", str(SMALL), "--var", var, "--synthetic", f"{field}=1", "--out", str(tmp_path / "x.json")]
    assert main(args) == 2
    assert field in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


INVERSE_FILE = ROOT / "examples" / "scenarios" / "inverse_mu0.toml"


def test_inverse_from_the_scenario_file_equals_the_api(tmp_path):
    """gelshell inverse SCENARIO takes the whole inverse problem from [inverse] (design
    variable, synthetic data with noise, times, grid, beta, executor) and gives what the Python
    API gives for the same problem, bitwise (two iterations; F10)."""
    from gelkernels.inverse import DesignVariable, ForwardProblem, invert, synthetic

    out = tmp_path / "inv.json"
    assert main(["inverse", str(INVERSE_FILE), "--max-iter", "2", "--out", str(out), "--quiet"]) in (0, 1)
    cli = json.loads(out.read_text())
    p = ForwardProblem("scenario", output_times=(180.0,), options={"scenario": str(INVERSE_FILE)}, backend="warp:cpu",
                       dt0=2.0, grow=1.5, dt_max=60.0)
    meas = synthetic(p, {"gel.mu0": -2.0e5}, 0.5, 0, ("u", "mu"))[0]
    r = invert(p, [DesignVariable("gel.mu0", -2.2e5, -4.0e5, -1.0e5)], meas, beta=0.0, fields=("u", "mu"),
               max_iter=2, executor="serial", target={"gel.mu0": -2.0e5})
    assert cli["values"] == r.values and cli["iterations"] == r.iterations == 2
    assert cli["L"] == [h["L"] for h in r.history]


def test_inverse_options_replace_the_files_values():
    """What the command line gives wins over [inverse]; the rest comes from the file (times in
    s, the L-curve's log-spaced range), then from the driver's defaults; without any design
    variable the run is refused naming --var."""
    from gelkernels.cli import _parser
    from gelkernels.inverse.cli import DEFAULTS, scenario_arguments
    from gelkernels.scenario import load_scenario, with_overrides

    inv = load_scenario(INVERSE_FILE).inverse
    a = scenario_arguments(_parser().parse_args(["lcurve", str(INVERSE_FILE), "--noise", "1.0"]), inv)
    assert a.noise == 1.0 and a.seed == 0 and a.output_times == (180.0,) and (a.dt0, a.grow, a.dt_max) == (2.0, 1.5, 60.0)
    assert a.synthetic == [("gel.mu0", -2.0e5)] and a.measurements is None
    assert [v.path for v in a.var] == ["gel.mu0"] and a.var[0].start == -2.2e5
    assert np.allclose(a.betas, [1e-5, 1e-4, 1e-3, 1e-2, 1e-1], rtol=1e-14) and a.tol == DEFAULTS["tol"]
    a = scenario_arguments(_parser().parse_args(["inverse", str(INVERSE_FILE), "--times", "0.1", "--var",
                                                 "gel.t_d=30:10:50", "--synthetic", "gel.t_d=35"]), inv)
    assert a.output_times is None and a.times == [0.1] and [v.path for v in a.var] == ["gel.t_d"]
    assert a.synthetic == [("gel.t_d", 35)]
    bare = with_overrides(INVERSE_FILE, {"inverse": None})
    with pytest.raises(ValueError, match="--var: no design variable"):
        scenario_arguments(_parser().parse_args(["inverse", str(INVERSE_FILE)]), bare.inverse)


@pytest.mark.parametrize("key, value, field", [
    ("variables", [{"path": "gel.t_d", "start": 100.0, "lower": -5.0, "upper": 200.0}], "inverse.variables.0.lower"),
    ("measurements", {"synthetic": {"gel.phi0": 1.5}}, "synthetic value gel.phi0"),
])
def test_inverse_file_bounds_checked_against_the_schema(key, value, field, tmp_path, capsys):
    """[inverse] bounds and true values outside the schema's range of their path: exit 2 with
    one line naming the field, before any solve or file is written."""
    d = load_dict(INVERSE_FILE)
    d["inverse"][key] = value
    f = write(d, tmp_path / "inv.toml")
    assert main(["inverse", str(f), "--out", str(tmp_path / "x.json"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert field in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()


@pytest.mark.parametrize("case", ["seed_9_4", "seed_9_5"])
def test_shipped_disk_scenarios_run_as_the_examples(case, backend, tmp_path):
    """seed_9_4.toml and seed_9_5.toml (coarse meshes, outputs every 5 min) run by the entry
    point of gelshell run (scenario.run) give the example scripts' run (examples/seed_9_4_disk.py,
    seed_9_5_composite.py: the same file through their builders and seed_disks.run_disk) to
    1e-12: control points and mu at every output, the monitored centre displacement and edge
    reaction."""
    sys.path.insert(0, str(ROOT / "examples"))
    import seed_9_4_disk
    import seed_9_5_composite
    from seed_disks import run_disk

    from gelkernels.scenario import run, with_overrides

    scn, m = (seed_9_4_disk.build(backend, None, 4.0, n=4) if case == "seed_9_4"
              else seed_9_5_composite.build(backend, None, n_u=2, n_v=(1, 1, 1)))
    scn = with_overrides(scn, {"time.output_times": [300.0 * k for k in range(1, 13)]})
    got = run(scn, backend=backend, results=tmp_path / "r.h5", quiet=True)
    assert got.completed and got.figures == [str(tmp_path / "r.force_displacement.png")]
    out, res = run_disk(m, scn, "t", [], str(tmp_path), figures=False)
    n = m.n_cp
    with Results(got.results) as r:
        assert list(r.times) == res.times and r.n_patches == len(m.surfaces)
        for i, z in enumerate(res.states):
            x = np.asarray(r.f["outputs/x"][i])[:n]
            assert np.abs(x - z[:n, :3]).max() <= 1e-12 * np.abs(z[:n, :3]).max()
            assert np.abs(r.mu(i)[:n] - z[:n, 3]).max() <= 1e-12 * np.abs(z[:n, 3]).max()
        u, F = r.monitor()
        assert all(np.array_equal(s.P, t.P) for s, t in zip(r.surfaces(), m.surfaces))
    fd = out["force_displacement"]
    assert np.allclose(u, fd["u_A_mm"], rtol=1e-12, atol=0) and np.allclose(F, fd["F_B_N"], rtol=1e-12, atol=0)
