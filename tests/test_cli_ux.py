"""A newcomer's first hour (issue 16, items 2-7): quiet means quiet, a backend is imported only
when it is used, a restart reads its backend from the results file, a file left by a killed run
opens and `gelshell info` tells its state, help on every option, --version."""
import json
import os
import subprocess
import sys

import pytest

from .scenario_util import ROOT, SMALL, load_dict, write

ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
ENV.pop("GELSHELL_QUIET", None)
ENV.pop("GELSHELL_TAICHI_LOG", None)


def _gelshell(*args, cwd, modules=None):
    """Run gelshell in a fresh interpreter; with `modules` (a path) it also writes there which of
    the kernel frameworks the command imported."""
    code = "import sys; from gelkernels.cli import main; rc = main(sys.argv[1:])\n"
    if modules:
        code += (f"open({str(modules)!r}, 'w').write(' '.join(m for m in ('taichi', 'warp') if m in sys.modules))\n")
    code += "sys.exit(rc)"
    return subprocess.run([sys.executable, "-c", code, *map(str, args)], env=ENV, cwd=cwd, capture_output=True,
                          text=True, timeout=600)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """The small sheet for 20 s: a few steps, two outputs."""
    d = load_dict(SMALL)
    d["time"].update(t_end=20.0, output_times=[10.0, 20.0], dt0=5.0, dt_max=5.0)
    return write(d, tmp_path_factory.mktemp("ux") / "tiny.toml")


@pytest.fixture(scope="module")
def tiny_run(tiny, tmp_path_factory):
    """A completed quiet taichi run of `tiny`: (completed process, results path, frameworks imported)."""
    d = tmp_path_factory.mktemp("tiny_run")
    r = _gelshell("run", tiny, "--backend", "taichi", "--results", d / "t.h5", "--quiet", cwd=d,
                  modules=d / "modules")
    return r, d / "t.h5", (d / "modules").read_text().split()


def test_quiet_run_prints_nothing_and_never_imports_warp(tiny_run):
    r, res, modules = tiny_run
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and r.stderr == ""                # no Taichi banner, no progress bar, no summary
    assert modules == ["taichi"] and res.exists()


@pytest.mark.parametrize("cmd", [["check", "{tiny}"], ["info"], ["info", "{res}"], ["export", "{res}", "--out", "x"],
                                 ["figures", "{res}", "--out", "f"]])
def test_commands_without_a_backend_import_neither_framework(cmd, tiny, tiny_run, tmp_path):
    res = tiny_run[1]
    r = _gelshell(*(c.format(tiny=tiny, res=res) for c in cmd), "--quiet", cwd=tmp_path, modules=tmp_path / "m")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "m").read_text() == "" and r.stderr == ""
    assert "Warp" not in r.stdout + r.stderr and "[Taichi]" not in r.stdout


@pytest.mark.parametrize("backend", ["taichi", "warp"])
def test_framework_banners_go_through_logging(backend, tmp_path):
    """Initialising a backend: its banner (Taichi) is a log line on stderr, never on stdout, and
    gone with --quiet; Warp's missing-CUDA-driver note on a CPU run is not shown at all."""
    loud = _gelshell("info", "--backend", backend, cwd=tmp_path)
    quiet = _gelshell("info", "--backend", backend, "--quiet", cwd=tmp_path)
    for r in (loud, quiet):
        assert r.returncode == 0, r.stderr
        assert json.loads(r.stdout)["initialised"]["backend"] == backend       # stdout is the JSON only
    assert quiet.stderr == ""
    assert "Could not find or load the NVIDIA CUDA driver" not in loud.stderr
    if backend == "taichi":
        assert "gelkernels.backends.taichi: [Taichi] version" in loud.stderr
        assert "gelkernels.backends.taichi: [Taichi] Starting on arch=" in loud.stderr
