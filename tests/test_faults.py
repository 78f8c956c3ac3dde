"""Fault injection (issue 14): results you can trust under full disks, shared files, damaged
files, dead workers and hostile input.  One test per finding of the issue; each asserts the exit
code, the message, and that no earlier result changed (the earlier file's SHA-256 before and
after).  CPU only (warp:cpu); the sweep with a killed worker is `slow`."""
import copy
import dataclasses
import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from gelkernels.cli import main
from gelkernels.io.integrity import open_results
from gelkernels.io.results import PAGE, Results

from .inverse_helpers import AnalyticProblem, analytic_measurements
from .scenario_util import EXAMPLES, ROOT, SMALL, load_dict, to_toml, write
from .test_restart import _kill_after

ENV = {**os.environ, "PYTHONPATH": str(ROOT), "GELSHELL_TAICHI_LOG": "error"}
BASE = ["--backend", "warp:cpu", "--quiet", "--no-figures"]
FAST = 60            # seconds: any refusal or damaged-file read must end well within this


def _cli(*args, cwd, timeout=300):
    return subprocess.run([sys.executable, "-m", "gelkernels.cli", *map(str, args)], env=ENV, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def _sha(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def _same_results(a_path, b_path):
    """Final state, outputs, step log and Newton rows bitwise equal."""
    with Results(a_path) as a, Results(b_path) as b:
        assert b.completed and b.n_steps == a.n_steps and np.array_equal(a.times, b.times)
        for i in range(a.n_outputs):
            for f in ("x", "mu", "phi", "reactions"):
                assert np.array_equal(getattr(a, f)(i), getattr(b, f)(i)), f
        sa, sb = a.steps(), b.steps()
        for k in ("t", "dt", "dt_next", "newton_iterations", "failed_steps", "influx"):
            assert np.array_equal(sa[k], sb[k]), k
        assert np.array_equal(a.newton()[0], b.newton()[0])
        ca, cb = a.checkpoint(), b.checkpoint()
        assert np.array_equal(ca.z, cb.z) and np.array_equal(ca.phi_n, cb.phi_n)


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    """An uninterrupted run of the small sheet (151 steps) and a copy killed after >= 30 steps."""
    d = tmp_path_factory.mktemp("ref")
    r = _cli("run", SMALL, "--results", d / "ref.h5", *BASE, cwd=d)
    assert r.returncode == 0, r.stderr
    _kill_after([sys.executable, "-m", "gelkernels.cli", "run", str(SMALL), "--results", str(d / "cut.h5"), *BASE],
                d / "cut.h5", 30, d)
    with Results(d / "cut.h5") as c:
        assert not c.completed and c.n_steps >= 30
    return d


# ------------------------------------------------------------------ 1. full file system
def _mount_tmpfs(path, size):
    path.mkdir(exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    return r.returncode == 0


def test_full_disk_stops_at_once_keeps_steps_and_restarts_bitwise(ref, tmp_path):
    """A results file system with 100 kB (the full run's file has 123 kB in pages, with the
    material table):
    the run stops at the first failed write with exit 3 and one line; the file holds the steps
    it finished (equal to the uninterrupted run's), is not marked complete and passes its
    checksums; after space is freed --restart ends bitwise in the uninterrupted run's final
    state."""
    fs = tmp_path / "fs"
    if not _mount_tmpfs(fs, "100k"):
        pytest.skip("cannot mount a tmpfs here (test_full_disk_injected_enospc covers the logic)")
    try:
        res = fs / "r.h5"
        r = _cli("run", SMALL, "--results", res, *BASE, cwd=tmp_path)
        assert r.returncode == 3, r.stderr
        err = [ln for ln in r.stderr.splitlines() if "CUDA" not in ln]
        assert len(err) == 1 and "No space left on device" in err[0] and "--restart" in err[0], r.stderr
        assert "Segmentation" not in r.stderr and "Traceback" not in r.stderr
        with Results(res) as c, Results(ref / "ref.h5") as a:
            c.verify()
            n = c.n_steps
            assert not c.completed and 0 < n < a.n_steps
            assert np.array_equal(c.steps()["t"], a.steps()["t"][:n])
        assert os.listdir(fs) == ["r.h5"]                   # no temporary or lock file left
        r = _cli("run", SMALL, "--results", res, "--restart", *BASE, cwd=tmp_path)
        assert r.returncode == 3                            # still full: refused again, file intact
        with Results(res) as c:
            c.verify()
            assert c.n_steps == n
        subprocess.run(["mount", "-o", "remount,size=4m", str(fs)], check=True)
        r = _cli("run", SMALL, "--results", res, "--restart", *BASE, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        _same_results(ref / "ref.h5", res)
    finally:
        subprocess.run(["umount", str(fs)], capture_output=True)


@pytest.mark.parametrize("where", ["dataset-write", "file-flush"])
def test_full_disk_injected_enospc(ref, tmp_path, monkeypatch, capsys, where):
    """The same at the h5py layer (no tmpfs needed): ENOSPC after 200 dataset writes (h5py
    raises OSError, from Dataset.__setitem__ or from the low-level write the step log uses,
    results._put) or after 30 file flushes (h5py raises RuntimeError, which a tmpfs of 104 kB
    hit: the run then crashed at exit) stops the run with exit 3 and one line; the restart
    without the fault is bitwise."""
    import errno

    import h5py

    from gelkernels.io import results as results_module

    res = tmp_path / "r.h5"
    cls, name, limit = (h5py.Dataset, "__setitem__", 200) if where == "dataset-write" else (h5py.File, "flush", 30)
    real, real_put, count = getattr(cls, name), results_module._put, [0]

    def counted(f, *args):
        """Call f, failing as h5py does on a full disk after `limit` counted calls."""
        count[0] += 1
        if count[0] > limit and where == "dataset-write":
            raise OSError(errno.ENOSPC, "Can't write data (file write failed: errno = 28, error message = "
                                        "'No space left on device')")
        if count[0] > limit:
            raise RuntimeError("Unable to synchronously flush file (file write failed: time = now, filename = "
                               "'r.h5', file descriptor = 4, errno = 28, error message = 'No space left on device', "
                               "buf = 0x1, total write size = 346, bytes this sub-write = 346, offset = 102400)")
        return f(*args)

    def full(self, *args):
        """The h5py call, counted."""
        return counted(real, self, *args)

    def put(*args):
        """results._put (the same HDF5 write as Dataset.__setitem__ underneath), counted."""
        return counted(real_put, *args)

    monkeypatch.setattr(cls, name, full)
    if where == "dataset-write":
        monkeypatch.setattr(results_module, "_put", put)
    assert main(["run", str(SMALL), "--results", str(res), *BASE]) == 3
    err = [ln for ln in capsys.readouterr().err.strip().splitlines() if "CUDA" not in ln]
    assert len(err) == 1 and "No space left on device" in err[0] and "finished steps kept" in err[0], err
    monkeypatch.setattr(cls, name, real)
    monkeypatch.setattr(results_module, "_put", real_put)
    with Results(res) as c:
        c.verify()
        assert not c.completed and 5 < c.n_steps < 151
    assert main(["run", str(SMALL), "--results", str(res), "--restart", *BASE]) == 0
    _same_results(ref / "ref.h5", res)


# ------------------------------------------------------------------ 2. two runs on one file
def test_second_run_on_a_results_file_is_refused(ref, tmp_path):
    """While a run writes r.h5, a second run (--overwrite or --restart) is refused with exit 2
    naming the holder's pid and host, and the first ends complete with a file that passes its
    checksums; a lock left by a dead process is taken over with a warning."""
    d = load_dict(SMALL)
    d["time"]["dt_max"] = 2.0                       # ~300 steps: long enough to be caught running
    scen = write(d, tmp_path / "long.toml")
    res = tmp_path / "r.h5"
    first = subprocess.Popen([sys.executable, "-m", "gelkernels.cli", "run", str(scen), "--results", str(res), *BASE],
                             env=ENV, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    from gelkernels.io.lock import is_locked

    t0 = time.monotonic()
    while not is_locked(res) and first.poll() is None and time.monotonic() - t0 < 120:
        time.sleep(0.02)
    assert first.poll() is None, "the first run ended before the test could catch it"
    host = socket.gethostname()
    for flag in ("--overwrite", "--restart"):
        r = _cli("run", scen, "--results", res, flag, *BASE, cwd=tmp_path)
        assert r.returncode == 2, r.stderr
        assert f"pid {first.pid} on host {host}" in r.stderr and "in use by another run" in r.stderr
    assert first.wait(timeout=300) == 0, first.stderr.read()
    with Results(res) as a:
        a.verify()
        assert a.completed and a.n_steps > 250
    digest = _sha(res)
    (tmp_path / "r.h5.lock").write_text("999999999 " + host + "\n")        # a dead holder
    r = _cli("run", scen, "--results", res, "--restart", "--backend", "warp:cpu", "--no-figures", cwd=tmp_path)
    assert r.returncode == 0 and "stale lock" in r.stderr and "pid 999999999" in r.stderr, r.stderr
    assert _sha(res) == digest and not (tmp_path / "r.h5.lock").exists()


# ------------------------------------------------------------------ 3. damaged (truncated) files
@pytest.mark.parametrize("which", ["complete", "killed"])
def test_truncated_file_fails_fast_everywhere(ref, tmp_path, which):
    """Truncated to half (a complete file, and one a killed SWMR writer left flagged open):
    --restart, export, figures and info each exit 2 within seconds with one message; nothing
    hangs (an SWMR reader used to retry a bad metadata block with growing sleeps)."""
    src = ref / ("ref.h5" if which == "complete" else "cut.h5")
    bad = tmp_path / "half.h5"
    shutil.copy(src, bad)
    os.truncate(bad, bad.stat().st_size // 2)
    digest = _sha(bad)
    for cmd in (["run", SMALL, "--results", bad, "--restart", *BASE], ["export", bad, "--out", tmp_path / "vtk"],
                ["figures", bad, "--out", tmp_path / "fig"], ["info", bad]):
        t0 = time.monotonic()
        r = _cli(*cmd, cwd=tmp_path, timeout=FAST)
        assert r.returncode == 2, (cmd, r.stderr)
        assert "damaged: truncated" in r.stderr and "Traceback" not in r.stderr, r.stderr
        assert time.monotonic() - t0 < 30
    assert _sha(bad) == digest and not (tmp_path / "vtk").exists() and not (tmp_path / "fig").exists()


# ------------------------------------------------------------------ 3b. writes torn by a kill
def _chunks(f):
    """(dataset name, dataset, byte offset, size) of every chunk of an open results file."""
    out = []

    def visit(name, ds):
        if isinstance(ds, h5py.Dataset) and ds.chunks:
            for i in range(ds.id.get_num_chunks()):
                c = ds.id.get_chunk_info(i)
                out.append((name, ds, c.byte_offset, c.size))

    f.visititems(visit)
    return out


@pytest.mark.parametrize("which", ["complete", "killed"])
def test_chunks_rewritten_in_place_lie_within_one_page(ref, which):
    """Linux checks for a fatal signal between the pages of a write(), so a SIGKILL can cut one
    at a page boundary.  The writer rewrites the partly filled last chunk of every appended
    dataset (and the status) in place, so each such chunk must fit and lie within one file page:
    in HDF5's default layout 16 of 29 straddled two, and a killed run's /steps once failed its
    checksum.  Every chunk no larger than a page lies within one."""
    f = open_results(ref / ("ref.h5" if which == "complete" else "cut.h5"))
    try:
        rewritten = 0
        for name, ds, off, size in _chunks(f):
            if (ds.maxshape[0] is None and ds.chunks[0] > 1) or name.startswith("status/"):
                assert size <= PAGE, (name, size)
                rewritten += 1
            if size <= PAGE:
                assert off // PAGE == (off + size - 1) // PAGE, (name, off, size)
    finally:
        f.close()
    assert rewritten >= 4 + 8 + 1 + 2


def test_status_digest_of_a_file_with_the_earlier_message_width(tmp_path, monkeypatch):
    """Files written before the paged layout hold a 4096-byte status message; their status
    digest still verifies (it is taken over the file's own width)."""
    import gelkernels.io.results as results

    monkeypatch.setattr(results, "_MSG", 4096)
    out = tmp_path / "old.h5"
    assert main(["run", str(SMALL), "--results", str(out), *BASE]) == 0
    monkeypatch.undo()
    with Results(out) as r:
        assert r.f["status/message"].dtype.itemsize == 4096 != results._MSG
        assert r.completed
        r.verify()


# ------------------------------------------------------------------ 4. flipped bits
def _flip(path, dataset, row):
    """Flip the lowest bit of the first byte of `dataset`'s chunk that holds `row`."""
    f = open_results(path)
    try:
        ds = f[dataset]
        info = ds.id.get_chunk_info_by_coord((row,) + (0,) * (ds.ndim - 1))
        off = info.byte_offset
    finally:
        f.close()
    with open(path, "r+b") as fh:
        fh.seek(off)
        b = fh.read(1)
        fh.seek(off)
        fh.write(bytes([b[0] ^ 1]))


@pytest.mark.parametrize("dataset", ["checkpoint/phi", "status/completed", "checkpoint/state"])
def test_flipped_bit_refuses_the_restart(ref, tmp_path, dataset):
    """One flipped bit in the checkpoint slot in use (phi, state) or in status/completed of a
    killed run's file: --restart exits 2 naming the dataset and leaves the file as it was (it
    used to continue to a wrong answer, or to call the run complete)."""
    bad = tmp_path / "cut.h5"
    shutil.copy(ref / "cut.h5", bad)
    with Results(bad) as c:
        row = c._slot() if dataset.startswith("checkpoint") else 0
    _flip(bad, dataset, row)
    digest = _sha(bad)
    r = _cli("run", SMALL, "--results", bad, "--restart", *BASE, cwd=tmp_path, timeout=FAST)
    assert r.returncode == 2, r.stderr
    assert f"{dataset} fails its checksum" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert _sha(bad) == digest


@pytest.mark.parametrize("torn", ["n_steps", "completed"])
def test_status_torn_by_a_kill_while_finishing_is_continued(ref, tmp_path, torn):
    """finish() writes the status's step count, message, flag and digest one after the other
    (each a single-page write): a kill between them leaves datasets that pass their checksums
    but not the digest.  Such a file (torn after the step count, or after the flag too) reads as
    stopped, not damaged: `info` says so and --restart ends bitwise in the uninterrupted run's
    state (before, the restart was refused as damaged and the finished steps were lost)."""
    import h5py

    from gelkernels.io.results import STATUS_TORN, _status_digest

    bad = tmp_path / "torn.h5"
    shutil.copy(ref / "ref.h5", bad)
    with h5py.File(bad, "r+") as f:          # the status before finish(): flag 0, no message, 0 steps
        width = f["status/message"].dtype.itemsize
        f["status/digest"][0] = _status_digest(0, b"", 0, width).encode()
        if torn == "n_steps":
            f["status/completed"][0] = 0
            f["status/message"][0] = b""
    with Results(bad) as c:
        c.verify()
        assert c.status_torn and not c.completed and c.message == STATUS_TORN
    r = _cli("info", bad, cwd=tmp_path, timeout=FAST)
    assert r.returncode == 0 and '"completed": false' in r.stdout and "--restart continues it" in r.stdout, r.stdout
    r = _cli("run", SMALL, "--results", bad, "--restart", *BASE, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    _same_results(ref / "ref.h5", bad)
    with Results(bad) as b:
        assert not b.status_torn


def test_flipped_bit_in_an_output_refuses_export(ref, tmp_path):
    """A flipped bit in outputs/x of a complete file: export and info exit 2 naming outputs/x."""
    bad = tmp_path / "ref.h5"
    shutil.copy(ref / "ref.h5", bad)
    _flip(bad, "outputs/x", 1)
    for cmd in (["export", bad, "--out", tmp_path / "vtk"], ["info", bad]):
        assert main([str(c) for c in cmd]) == 2
    assert not (tmp_path / "vtk").exists()


# ------------------------------------------------------------------ 5. bad input that writes
GEL = load_dict(SMALL)


def _mut(path, value):
    def f(d):
        """Set the dotted path in the scenario dict d."""
        cur = d
        keys = path.split(".")
        for k in keys[:-1]:
            cur = cur.setdefault(k, {})
        cur[keys[-1]] = value
        return d
    return f


# (id, scenario mutation or raw TOML or None (the plain scenario), extra CLI arguments, text expected in stderr)
BAD_INPUTS = [
    ("existing_results", None, [], "exists; continue it with --restart or replace it with --overwrite"),
    ("directory_escapes", _mut("output.directory", "../../x"), [], "output.directory: "),
    ("directory_newline", _mut("output.directory", "out\nevil"), [], "output.directory: "),
    ("directory_shell", _mut("output.directory", "out/$(id)"), [], "shell metacharacters"),
    ("directory_dash", _mut("output.directory", "-rf"), [], "component starting with '-'"),
    ("name_option", _mut("name", "--restart"), [], "name: String should match pattern"),
    ("name_newline", _mut("name", "a\nb"), [], "name: String should match pattern"),
    ("name_shell", _mut("name", "$(id)"), [], "name: String should match pattern"),
    ("results_dash", _mut("output.results", "-x.h5"), [], "output.results: String should match pattern"),
    ("description_huge", _mut("description", "x" * 200_000), [], "description: String should have at most"),
    ("outputs_200000", lambda d: _mut("time.output_times", [0.003 * (k + 1) for k in range(200_000)])(d), [],
     "time.output_times: List should have at most 10000"),
    ("steps_absurd", lambda d: _mut("time.dt_max", 1e-6)(_mut("time.dt_min", 1e-7)(_mut("time.dt0", 1e-6)(d))), [],
     "time.dt_max: t_end / dt_max asks for at least"),
    ("mesh_4096", _mut("mesh.elements", [4096, 4096]), [], "mesh.elements: 4096 x 4096 elements"),
    ("nesting_100000", 'kind = "gel_transient"\nx = ' + "[" * 100_000 + "]" * 100_000 + "\n", [],
     "nesting 100000 levels deep (allowed: at most 64)"),
    ("device_cuda", _mut("backend", {"device": "cuda"}), [], "backend.device: warp:cuda is not available"),
    ("threads_zero", None, ["--threads", "0"], "argument --threads: 0 (allowed: 1 <= threads <= 1024)"),
    ("threads_negative", None, ["--threads", "-4"], "argument --threads: -4 (allowed: 1 <= threads <= 1024)"),
    ("results_escapes", None, ["--results", "../../x.h5"], "--results: '../../x.h5' leaves the working folder"),
    ("results_shell", None, ["--results", "out/$(id).h5"], "--results: name"),
]
SWEEP_INPUTS = [
    ("workers_zero", ["--set", "material.chi=0.1,0.2", "--workers", "0"], "argument --workers: 0 (allowed"),
    ("set_trailing_key", ["--set", "material.chi=0.1]\nx=[1"], "newline or control character"),
    ("set_trailing_comment", ["--set", "material.chi=0.1] # x"], "not comma-separated TOML values"),
    ("set_trailing_text", ["--set", "material.chi=0.1 0.2"], "not comma-separated TOML values"),
    ("sweep_existing", ["--set", "material.chi=0.1", "--out", "out"], "variant results files exist"),
    ("sweep_out_escapes", ["--set", "material.chi=0.1", "--out", "../../sw"], "--out: '../../sw' leaves"),
]


@pytest.fixture
def earlier(ref, tmp_path, monkeypatch, no_backend):
    """A working folder holding an earlier complete results file out/small_sheet.h5; returns
    (folder, the file, a function that asserts nothing in the folder changed)."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    shutil.copy(ref / "ref.h5", tmp_path / "out" / "small_sheet.h5")
    shutil.copy(ref / "ref.h5", tmp_path / "out" / "small_sheet_000.h5")
    before = {p: _sha(p) for p in tmp_path.rglob("*") if p.is_file()}

    def unchanged():
        """Assert that no file in the folder was created or changed."""
        after = {p: _sha(p) for p in tmp_path.rglob("*") if p.is_file() and p.suffix != ".toml"}
        assert after == {p: h for p, h in before.items() if p.suffix != ".toml"}
        assert not (tmp_path.parent.parent / "x").exists() and not (tmp_path.parent.parent / "sw").exists()
    return tmp_path, unchanged


@pytest.fixture
def no_backend(monkeypatch):
    """Fail the test if anything initialises a backend (refusals come before)."""
    import gelkernels.model.shell

    def forbidden(*a, **k):
        """Stand-in for get_backend."""
        raise AssertionError("a backend was initialised before validation finished")

    monkeypatch.setattr(gelkernels.model.shell, "get_backend", forbidden)


@pytest.mark.parametrize("case", BAD_INPUTS, ids=[c[0] for c in BAD_INPUTS])
def test_bad_input_is_refused_before_anything_is_written(case, earlier, capsys):
    """Each bad input class: exit 2, the field (or option) and the allowed range named on one
    line, no traceback, no backend initialised, and no file in the folder created or changed."""
    _, mutate, extra, expected = case
    folder, unchanged = earlier
    text = mutate if isinstance(mutate, str) else to_toml(mutate(copy.deepcopy(GEL)) if mutate else GEL)
    (folder / "s.toml").write_text(text)
    t0 = time.monotonic()
    rc = main(["run", "s.toml", "--backend", "warp:cpu", "--quiet", *extra])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert expected in err and "Traceback" not in err and "_M_default_append" not in err, err
    assert time.monotonic() - t0 < 20
    unchanged()


@pytest.mark.parametrize("case", SWEEP_INPUTS, ids=[c[0] for c in SWEEP_INPUTS])
def test_bad_sweep_input_is_refused(case, earlier, capsys):
    """--workers, --set values with trailing text, existing variant files, --out outside the
    folder: exit 2 naming the option, nothing written."""
    _, args, expected = case
    folder, unchanged = earlier
    (folder / "s.toml").write_text(to_toml(GEL))
    rc = main(["sweep", "s.toml", "--backend", "warp:cpu", "--quiet", *args])
    err = capsys.readouterr().err
    assert rc == 2 and expected in err and "Traceback" not in err, err
    unchanged()


def test_read_only_output_folder(ref, tmp_path, capsys):
    """A read-only output folder (a read-only tmpfs: root ignores mode bits): exit 2 naming
    output.directory, no traceback."""
    ro = tmp_path / "ro"
    if not _mount_tmpfs(ro, "1m"):
        pytest.skip("cannot mount a tmpfs here")
    try:
        subprocess.run(["mount", "-o", "remount,ro", str(ro)], check=True)
        rc = main(["run", str(SMALL), "--results", str(ro / "out" / "r.h5"), *BASE])
        err = capsys.readouterr().err
        assert rc == 2 and "output.directory: folder" in err and "not writable" in err, err
        assert os.listdir(ro) == []
    finally:
        subprocess.run(["umount", str(ro)], capture_output=True)


def test_overwrite_keeps_the_earlier_file_until_the_run_starts(ref, tmp_path, monkeypatch, capsys):
    """--overwrite of a good file by a run that fails before its first step (an exception in
    the solver): the earlier file is byte for byte what it was, and no temporary file is left."""
    import solvers.transient

    res = tmp_path / "r.h5"
    shutil.copy(ref / "ref.h5", res)
    digest = _sha(res)

    def broken(*a, **k):
        """Stand-in for solve_transient that fails at once."""
        raise RuntimeError("solver exploded before the first step")

    monkeypatch.setattr(solvers.transient, "solve_transient", broken)
    with pytest.raises(RuntimeError, match="exploded"):
        main(["run", str(SMALL), "--results", str(res), "--overwrite", *BASE])
    assert _sha(res) == digest and sorted(os.listdir(tmp_path)) == ["r.h5"]


# ------------------------------------------------------------------ 6. dead workers
@dataclasses.dataclass(frozen=True)
class DieOnce(AnalyticProblem):
    """AnalyticProblem whose worker dies (os._exit) the first time it evaluates a == die_at."""

    marker: str = ""

    def evaluate(self, values):
        """AnalyticProblem.evaluate, after dying once at die_at."""
        if values.get("a") == self.die_at and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os._exit(3)
        return AnalyticProblem.evaluate(dataclasses.replace(self, die_at=float("nan")), values)


def test_killed_pool_worker_is_recovered_and_recorded(tmp_path):
    """A worker dies during a process-pool batch: the pool is rebuilt and the lost members
    re-run (same observations as serial), and each loss is recorded with its reason; in an
    inverse run it is in the result, the JSON summary and the HDF5 record."""
    from gelkernels.inverse import DesignVariable, invert, run_batch

    p = DieOnce(die_at=7.0, marker=str(tmp_path / "died"))
    members = [{"a": 1.0}, {"a": 7.0}, {"a": 1.2}]
    res = run_batch(p, members, executor="process", max_workers=2)
    serial = run_batch(AnalyticProblem(), members)
    assert res.ok and all(np.array_equal(a.u, b.u) for a, b in zip(res.observations, serial.observations))
    assert any(f.index == 1 and "BrokenProcessPool" in f.message for f in res.recovered), res.recovered
    # the same inside an inverse run: the gradient is complete (all members re-run), the loss recorded
    os.unlink(p.marker)
    meas = analytic_measurements(AnalyticProblem(), {"a": 1.02, "b": 1.0}, noise=0.0)
    start = 1.0 / 1.01         # the first perturbed member of 'a' is a = 1.0 ...
    design = [DesignVariable("a", start, 0.5, 3.0)]
    q = DieOnce(die_at=start + 0.01 * start, marker=p.marker)
    r = invert(q, design, meas, executor="process", max_workers=2, results=str(tmp_path / "inv.h5"), max_iter=5)
    assert any("recovered" in f and "BrokenProcessPool" in f for f in r.failures), r.failures
    assert not r.degraded and r.summary()["complete_gradients"] and r.summary()["failures"] == r.failures
    import h5py

    with h5py.File(tmp_path / "inv.h5", "r") as f:
        assert "BrokenProcessPool" in f["iterations/00000"].attrs["failures"]


def test_gradient_with_fewer_members_says_so():
    """A perturbed member that fails for good is replaced by a shrunk step: the result lists the
    iteration as degraded and the summary says the gradients are incomplete (exit code 4)."""
    from gelkernels.inverse import DesignVariable, invert

    meas = analytic_measurements(AnalyticProblem(), {"a": 1.45}, noise=0.0)
    r = invert(AnalyticProblem(fail_above=1.5), [DesignVariable("a", 1.49, 0.5, 3.0)], meas, max_iter=3)
    assert r.degraded and r.degraded[0] == 0 and not r.summary()["complete_gradients"]
    assert any("member 1" in f and "did not finish" in f for f in r.failures)


def test_inverse_start_failure_names_the_member():
    """A start whose base solve fails: the error names batch member 0 (the base point) and its
    own reason, not another member's."""
    from gelkernels.inverse import DesignVariable, InverseError, invert

    meas = analytic_measurements(AnalyticProblem(), {"a": 1.0}, noise=0.0)
    with pytest.raises(InverseError) as err:
        invert(AnalyticProblem(fail_above=1.5), [DesignVariable("a", 2.0, 0.5, 3.0)], meas)
    msg = str(err.value)
    assert "(the start)" in msg and "base point, member 0 {'a': 2.0}" in msg, msg


_ORPHAN = """
import sys, time
from gelkernels.workers import spawn_pool
pool = spawn_pool(2)
futs = [pool.submit(time.sleep, 120) for _ in range(2)]
time.sleep(1.0)
while len(pool._processes) < 2:
    time.sleep(0.1)
print(" ".join(str(p) for p in pool._processes), flush=True)
time.sleep(300)
"""


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_workers_do_not_outlive_a_killed_parent(tmp_path):
    """kill -9 of a process with a pool of busy workers: every worker ends within seconds."""
    parent = subprocess.Popen([sys.executable, "-c", _ORPHAN], env=ENV, cwd=tmp_path, stdout=subprocess.PIPE,
                              text=True)
    pids = [int(p) for p in parent.stdout.readline().split()]
    assert len(pids) == 2 and all(_alive(p) for p in pids)
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    t0 = time.monotonic()
    while any(_alive(p) for p in pids) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    assert not any(_alive(p) for p in pids), "a worker survived its parent"


def _children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    ppid = int(f.read().split(")")[-1].split()[1])
                with open(f"/proc/{d}/cmdline", "rb") as f:
                    cmd = f.read()
            except (OSError, ValueError):
                continue
            if ppid == pid and b"spawn_main" in cmd:
                out.append(int(d))
    return out


@pytest.mark.slow
def test_sweep_survives_a_killed_worker(tmp_path):
    """kill -9 of one sweep worker while it runs its variant: the lost variants are re-run on a
    fresh pool, every variant completes (exit 0), sweep.json records the loss with its reason."""
    d = load_dict(SMALL)
    d["time"]["dt_max"] = 2.0
    scen = write(d, tmp_path / "s.toml")
    sw = subprocess.Popen([sys.executable, "-m", "gelkernels.cli", "sweep", str(scen), "--set", "material.chi=0.1,0.2",
                           "--workers", "2", "--backend", "warp:cpu", "--out", str(tmp_path / "sw"), "--quiet"],
                          env=ENV, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while not list((tmp_path / "sw").glob("small_sheet_*.h5")) and time.monotonic() - t0 < 120:
        time.sleep(0.05)
    workers = _children(sw.pid)
    assert workers, "no sweep worker found"
    os.kill(workers[0], signal.SIGKILL)
    out, err = sw.communicate(timeout=300)
    assert sw.returncode == 0, err
    index = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert all(v["completed"] for v in index["variants"])
    assert any("BrokenProcessPool" in f for v in index["variants"] for f in v["failures"]), index


# ------------------------------------------------------------------ 7. round-off, static restart
def test_roundoff_floor_accepts_a_residual_at_its_scale(tmp_path):
    """Scordelis-Lo at a load factor of 1e-12: the residual is round-off from the first
    iteration on (|r| of the order of its own scale); the solve is accepted, with the
    displacement still linear in the load."""
    d = load_dict(EXAMPLES / "scordelis_lo.toml")
    d["load_steps"] = {"load_factors": [1e-12]}
    assert main(["run", str(write(d, tmp_path / "roof.toml")), "--results", str(tmp_path / "r.h5"), *BASE]) == 0
    with Results(tmp_path / "r.h5") as r:
        w = np.abs(r.x(-1) - r.mesh()[0]["X"]).max() / 1e-12
    assert 0.29 < w < 0.4


def test_failed_static_run_suggests_overwrite_not_restart(tmp_path, capsys):
    """A shell_static run that gives up tells the user to rerun with --overwrite (static runs are
    not restartable) and --restart says the same."""
    d = load_dict(EXAMPLES / "scordelis_lo.toml")
    d["solver"] = {"newton_max_iter": 1}
    d["load_steps"] = {"load_factors": [1.0], "max_cuts": 0}
    scen, res = str(write(d, tmp_path / "roof.toml")), str(tmp_path / "r.h5")
    assert main(["run", scen, "--results", res, *BASE]) == 1
    err = capsys.readouterr().err
    assert "--overwrite" in err and "not restartable" in err and "--restart" not in err, err
    assert main(["run", scen, "--results", res, "--restart", *BASE]) == 2
    err = capsys.readouterr().err
    assert "with --overwrite instead of --restart" in err, err
