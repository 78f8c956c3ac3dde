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


# ------------------------------------------------------------------ item 2, 4, 6: restart and killed files
@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """The small sheet on warp:cpu, SIGKILLed after >= 10 of its 151 steps."""
    from .test_restart import _kill_after

    d = tmp_path_factory.mktemp("killed")
    _kill_after([sys.executable, "-m", "gelkernels.cli", "run", str(SMALL), "--backend", "warp", "--quiet",
                 "--no-figures", "--results", str(d / "cut.h5")], d / "cut.h5", 10, d)
    return d / "cut.h5"


def test_killed_file_info_state_and_plain_h5py(killed, tmp_path):
    """`gelshell info` on a killed run's file: interrupted at step k, its backend and commit;
    afterwards plain h5py opens the file (the writer's open-for-write flags are cleared)."""
    import shutil

    import h5py

    f = tmp_path / "cut.h5"
    shutil.copy(killed, f)
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(f, "r")
    r = _gelshell("info", f, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["state"] == "interrupted" and s["steps"] >= 10 and s["last"] > 0 and "--restart" in s["next"]
    assert s["backend"] == "warp" and s["device"] == "cpu" and s["checksums"] == "ok"
    assert s["commit"] is None or len(s["commit"].split("-")[0]) == 40
    with h5py.File(f, "r") as h:                    # any HDF5 reader now
        assert h["steps/t"].shape[0] >= s["steps"]


def test_restart_reads_the_backend_from_the_file(killed, tmp_path):
    """README: `gelshell run S --backend warp`, killed, then `gelshell run S --restart` continues on
    warp (the scenario's default would be taichi); asking for another backend is refused with what
    to do; a --restart of the completed file says so and runs nothing."""
    import shutil

    from gelkernels.io.results import Results

    f = tmp_path / "cut.h5"
    shutil.copy(killed, f)
    r = _gelshell("run", SMALL, "--results", f, "--restart", "--backend", "taichi", "--no-figures", cwd=tmp_path)
    assert r.returncode == 2 and "was computed on warp:cpu" in r.stderr and "leave out --backend" in r.stderr
    r = _gelshell("run", SMALL, "--results", f, "--restart", "--no-figures", "--quiet", cwd=tmp_path,
                  modules=tmp_path / "m")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "m").read_text() == "warp"
    with Results(f) as h:
        assert h.completed and h.info["backend"] == "warp" and h.n_steps == 151
        n = h.n_steps
    r = _gelshell("run", SMALL, "--results", f, "--restart", cwd=tmp_path, modules=tmp_path / "m")
    assert r.returncode == 0 and f"is already complete ({n} steps): nothing to restart" in r.stdout, r.stderr
    assert (tmp_path / "m").read_text() == ""             # nothing was built


def test_scordelis_lo_prints_the_monitored_value_beside_its_reference(tmp_path):
    r = _gelshell("run", ROOT / "examples" / "scenarios" / "scordelis_lo.toml", "--results", tmp_path / "sl.h5",
                  "--no-figures", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("monitor:"))
    value = float(line.split(" = ")[2].split()[0])
    assert "(reference -3.006e-05 mm, " in line and abs(value / -3.006e-5 - 1) < 0.01


# ------------------------------------------------------------------ item 6: help, version, defaults
def _subparsers():
    from gelkernels.cli import _parser

    ap = _parser()
    sub = next(a for a in ap._actions if a.dest == "command")
    return ap, sub.choices


def test_every_option_has_help_and_no_meaningless_default():
    ap, subs = _subparsers()
    assert set(subs) == {"run", "design", "sweep", "export", "figures", "check", "info", "inverse", "lcurve", "probe"}
    for name, p in subs.items():
        for act in p._actions:
            if act.dest == "help":
                continue
            assert act.help and act.help.strip(), f"gelshell {name} {act.option_strings or act.dest}: no help"
        text = p.format_help()
        if name in ("export", "figures", "check", "info"):
            assert "--backend" not in text or name == "info"
            assert "default: scenario" not in text and "scenario's [backend]" not in text


def test_version(capsys):
    from gelkernels.cli import main

    assert main(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("gelshell 0.") and "(commit " in out


def test_inverse_summary_defaults_under_the_output_directory(tmp_path, monkeypatch):
    """`gelshell inverse S` writes its summary to <output.directory>/<name>_inverse.json (before:
    no summary unless --out)."""
    import gelkernels.inverse.cli as icli
    from gelkernels.cli import main

    seen = {}
    monkeypatch.setattr(icli, "cli_inverse", lambda a: seen.setdefault("out", a.out) and 0)
    monkeypatch.setattr(icli, "cli_lcurve", lambda a: seen.setdefault("lc", a.out) and 0)
    monkeypatch.chdir(tmp_path)
    for cmd in ("inverse", "lcurve"):
        assert main([cmd, str(SMALL), "--var", "material.chi=0.2:0.1:0.3", "--synthetic", "material.chi=0.25"]) == 0
    assert seen == {"out": os.path.join("out", "small_sheet_inverse.json"),
                    "lc": os.path.join("out", "small_sheet_lcurve.json")}


def test_eta_does_not_count_the_first_step(monkeypatch):
    """The progress bar's clock starts after the first step of a call (compilation, loading a
    restart): a slow first step of a restarted run does not enter the rate or the ETA."""
    import io
    import time
    from types import SimpleNamespace

    from gelkernels.io.progress import StepBar

    def rec(t):
        return SimpleNamespace(state=SimpleNamespace(t=t), step=10.0, newton=SimpleNamespace(iterations=3))

    with StepBar(1000.0, "x", start_t=500.0, quiet=False) as bar:
        bar.bar.fp = io.StringIO()
        time.sleep(0.3)                        # the restarted first step: slow
        bar(rec(600.0))
        d = bar.bar.format_dict
        assert d["n"] == d["initial"] == 600.0 and d["elapsed"] < 0.1
        bar(rec(700.0))
        assert bar.bar.format_dict["elapsed"] < 0.2 and bar.bar.n == 700.0
