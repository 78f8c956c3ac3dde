"""Checkpoints and restart (issue 5): solve_transient continued from a saved TransientState
reproduces the uninterrupted run bitwise, and a CLI run killed with SIGKILL and restarted with
--restart ends in the same final state as an uninterrupted run (bitwise, same backend/device;
taichi:cpu with 2 threads: the assembly is deterministic, docs/architecture.md), for backward
Euler and for the error-controlled BDF2 program (F8.1), whose checkpoint carries its past."""
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from gelkernels.io.integrity import ResultsIntegrityError
from gelkernels.io.results import Results
from gelkernels.scenario import build_model, load_scenario, transient_arguments
from solvers.transient import solve_transient

from .scenario_util import EXAMPLES, ROOT, SMALL, load_dict, write


def _bdf2_scenario(tmp_path):
    """The small sheet with [time] rtol_time: error-controlled BDF2 (F8.1); dt_max keeps > 100 steps;
    Newton from the quadratic extrapolation ([solver] predictor), whose past the checkpoint carries."""
    d = load_dict(SMALL)
    d["time"]["rtol_time"] = 1e-4
    d["solver"] = {"predictor": "quadratic"}
    return write(d, tmp_path / "small_bdf2.toml")


def _quadratic_scenario(tmp_path):
    """The small sheet with Newton from the quadratic extrapolation of the last steps."""
    d = load_dict(SMALL)
    d["solver"] = {"predictor": "quadratic"}
    return write(d, tmp_path / "small_quadratic.toml")


@pytest.mark.parametrize("bdf2, quadratic", [(False, False), (False, True), (True, True)],
                         ids=["backward-euler", "backward-euler-quadratic-start", "bdf2"])
def test_start_state_continues_bitwise(tmp_path, bdf2, quadratic):
    """warp:cpu (deterministic): stop after step 40, continue from its state -> same result."""
    scn = load_scenario(str(_bdf2_scenario(tmp_path) if bdf2 else _quadratic_scenario(tmp_path) if quadratic
                            else SMALL))
    m = build_model(scn, backend="warp:cpu")
    kw = transient_arguments(scn)
    states = []
    full = solve_transient(m, on_step=lambda rec: states.append(rec.state), **kw)
    assert full.completed and len(states) == len(full.step_log) > 60
    s = states[40]
    assert s.n_steps == 41 and 0 < s.k_out < len(kw["output_times"])
    assert (len(s.past_dt) == 2) == bdf2 and full.info["integrator"] == ("bdf2" if bdf2 else "backward_euler")
    assert len(s.rate_dt) == 2 and s.rates.shape == (2,) + s.z.shape
    rest = solve_transient(m, start=s, **kw)
    assert rest.completed
    assert rest.step_log == full.step_log[41:]
    assert rest.failed_steps == full.failed_steps and rest.influx == full.influx
    n = len(rest.states)
    for za, zb, pa, pb in zip(rest.states, full.states[-n:], rest.phi, full.phi[-n:]):
        assert np.array_equal(za, zb) and np.array_equal(pa, pb)


def _cli(*args):
    return [sys.executable, "-m", "gelkernels.cli", *args]


ENV = {**os.environ, "PYTHONPATH": str(ROOT), "GELSHELL_TAICHI_LOG": "error"}


def _steps(path):
    try:
        with Results(path) as r:
            return r.n_steps
    except (OSError, KeyError, ValueError, FileNotFoundError):
        return 0      # not created yet, or not yet in SWMR mode


def _kill_after(cmd, path, n_steps, cwd):
    """Start the CLI command, SIGKILL it once its results file holds n_steps finished steps."""
    p = subprocess.Popen(cmd, env=ENV, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while _steps(path) < n_steps and p.poll() is None and time.monotonic() - t0 < 240:
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert p.returncode == -signal.SIGKILL


def _chunk_bytes(path, name, coord):
    """(byte offset, size) in the file of the chunk of dataset `name` at `coord`."""
    with Results(path) as r:
        info = r.f[name].id.get_chunk_info_by_coord(coord)
    return info.byte_offset, info.size


def _scramble(path, offset, size):
    with open(path, "r+b") as fh:
        fh.seek(offset + size // 3)
        fh.write(bytes((7 + i) % 256 for i in range(size // 3)))


def _tear_spare_slot(cut, tmp_path):
    """A kill while the writer rewrote the spare checkpoint slot can leave that slot torn; the
    file is still verified and restartable (the slot in use is intact), while a torn slot in
    use is refused naming its dataset."""
    with Results(cut) as c:
        k = c._slot()
    bad = tmp_path / "torn_in_use.h5"
    shutil.copy(cut, bad)
    _scramble(cut, *_chunk_bytes(cut, "checkpoint/z", (1 - k, 0, 0)))
    with Results(cut) as c:
        c.verify()
        assert c._slot() == k
    _scramble(bad, *_chunk_bytes(bad, "checkpoint/z", (k, 0, 0)))
    with Results(bad) as b, pytest.raises(ResultsIntegrityError, match="checkpoint/z"):
        b.verify()


@pytest.mark.parametrize("spec, extra, bdf2", [("warp:cpu", [], False), ("taichi:cpu", ["--threads", "2"], False),
                                               ("warp:cpu", [], True)],
                         ids=["warp-cpu", "taichi-cpu-2threads-quadratic-start", "warp-cpu-bdf2"])
def test_killed_run_restarts_to_the_same_final_state(tmp_path, spec, extra, bdf2):
    scen = str(_bdf2_scenario(tmp_path) if bdf2 else _quadratic_scenario(tmp_path) if extra else SMALL)
    ref, cut = tmp_path / "ref.h5", tmp_path / "cut.h5"
    base = ["--backend", spec, *extra, "--quiet", "--no-figures"]
    r = subprocess.run(_cli("run", scen, "--results", str(ref), *base), env=ENV, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with Results(ref) as a:
        total = a.n_steps
    assert total > 100
    _kill_after(_cli("run", scen, "--results", str(cut), *base), cut, 30, tmp_path)
    with Results(cut) as c, Results(ref) as a:      # a killed SWMR writer leaves a readable file
        done = c.n_steps
        assert not c.completed and 30 <= done < total
        assert np.array_equal(c.steps()["t"], a.steps()["t"][:done])
    if not extra and not bdf2:
        _tear_spare_slot(cut, tmp_path)
    other = load_dict(scen)
    other["material"]["chi"] = 0.2
    r = subprocess.run(_cli("run", write(other, tmp_path / "other.toml"), "--results", str(cut), "--restart", *base),
                       env=ENV, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and "different scenario (differs in: material)" in r.stderr, r.stderr
    if extra:       # Taichi: the thread count is part of what makes the continuation bitwise
        r = subprocess.run(_cli("run", scen, "--results", str(cut), "--restart", "--backend", spec, "--threads", "1",
                                "--quiet"), env=ENV, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert r.returncode == 2 and "--threads" in r.stderr and "(threads 2)" in r.stderr, r.stderr
    r = subprocess.run(_cli("run", scen, "--results", str(cut), "--restart", *base), env=ENV, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    with Results(ref) as a, Results(cut) as b:
        assert b.completed and b.n_steps == total
        assert np.array_equal(a.times, b.times)
        for i in range(a.n_outputs):
            assert np.array_equal(a.x(i), b.x(i)) and np.array_equal(a.mu(i), b.mu(i))
            assert np.array_equal(a.phi(i), b.phi(i)) and np.array_equal(a.reactions(i), b.reactions(i))
        sa, sb = a.steps(), b.steps()
        for k in ("t", "dt", "dt_next", "newton_iterations", "failed_steps", "influx"):
            assert np.array_equal(sa[k], sb[k]), k
        assert np.array_equal(a.newton()[0], b.newton()[0])
        ca, cb = a.checkpoint(), b.checkpoint()
        assert np.array_equal(ca.z, cb.z) and np.array_equal(ca.phi_n, cb.phi_n) and ca.dt == cb.dt
        assert ca.past_dt == cb.past_dt and len(ca.past_dt) == (2 if bdf2 else 0)
        assert np.array_equal(ca.past_phi, cb.past_phi) and ca.step_influx == cb.step_influx
        assert np.array_equal(ca.rates, cb.rates) and ca.rate_dt == cb.rate_dt and len(ca.rate_dt) == 2
    # a completed file is left alone by --restart
    r = subprocess.run(_cli("run", scen, "--results", str(cut), "--restart", *base), env=ENV, cwd=tmp_path,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0
    with Results(cut) as b:
        assert b.n_steps == total and b.completed
    print(f"{spec}: killed after {done} of {total} steps")


def test_killed_static_run_keeps_its_finished_steps(tmp_path):
    """A shell_static run writes each converged load step as it is found: killed with SIGKILL
    after a few steps, its file holds exactly the states solve_static finds at those load
    factors (warp:cpu)."""
    from solvers.static import solve_static

    d = load_dict(EXAMPLES / "scordelis_lo.toml")
    d["load_steps"] = {"load_factors": [float(v) for v in np.linspace(2e-5, 8e-3, 400)]}
    scen = write(d, tmp_path / "roof.toml")
    cut = tmp_path / "cut.h5"
    _kill_after(_cli("run", str(scen), "--results", str(cut), "--backend", "warp:cpu", "--quiet", "--no-figures"),
                cut, 5, tmp_path)
    with Results(cut) as c:
        done = c.n_steps
        assert not c.completed and 5 <= done < 400
        lfs = c.steps()["load_factor"]
        assert c.n_outputs == done and np.array_equal(c.load_factors, lfs)
        xs = [c.x(k) for k in range(done)]
    assert np.array_equal(lfs, d["load_steps"]["load_factors"][:done])
    m = build_model(load_scenario(str(scen)), backend="warp:cpu")
    ref = solve_static(m, lfs)
    for x, xr in zip(xs, ref.states):
        assert np.abs(x - xr).max() <= 1e-12 * np.abs(xr).max()


def test_restart_reads_a_stored_scenario_without_newer_settings():
    """A results file written before a setting existed (e.g. [solver] predictor, results format 3)
    is compared with its defaults filled in: it continues; a real difference is still refused."""
    from types import SimpleNamespace

    from gelkernels.scenario.run import RestartError, _check_same_scenario

    scn = load_scenario(str(SMALL))
    stored = scn.to_dict()
    del stored["solver"]["predictor"]
    _check_same_scenario(SimpleNamespace(scenario=stored, path="old.h5"), scn)
    stored["material"]["chi"] = 0.3
    with pytest.raises(RestartError, match="differs in: material"):
        _check_same_scenario(SimpleNamespace(scenario=stored, path="old.h5"), scn)
