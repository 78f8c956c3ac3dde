"""The end of a `gelshell` process (cli.console, cli._fast_exit): os._exit after the atexit
handlers, the backends' release and flushed output, only where nothing is left to write; Taichi's
offline cache is written on the way (docs/performance.md, "The end of a process")."""
import os
import subprocess
import sys
import textwrap

import pytest

from .scenario_util import ROOT

ENV = {**os.environ, "PYTHONPATH": str(ROOT), "GELSHELL_TAICHI_LOG": "error"}


def _python(code, tmp_path, name="script.py", **env):
    script = tmp_path / name                   # a file: Taichi reads a kernel's source from it
    script.write_text(textwrap.dedent(code))
    return subprocess.run([sys.executable, str(script)], env={**ENV, **env}, cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)


def test_fast_exit_flushes_runs_atexit_and_keeps_the_code(tmp_path):
    r = _python(f"""
        import atexit, sys
        from gelkernels.cli import _fast_exit
        atexit.register(lambda: open({str(tmp_path / 'atexit')!r}, 'w').write('ran'))
        print('partial line', end='')
        sys.stderr.write('to stderr')
        _fast_exit(3)
        print('after the fast exit')
        """, tmp_path)
    assert r.returncode == 3, r.stderr
    assert r.stdout == "partial line" and r.stderr == "to stderr"
    assert (tmp_path / "atexit").read_text() == "ran"


@pytest.mark.parametrize("what", ["open HDF5 file", "other thread"])
def test_fast_exit_returns_where_something_is_left(tmp_path, what):
    hold = {"open HDF5 file": f"import h5py; f = h5py.File({str(tmp_path / 'open.h5')!r}, 'w')",
            "other thread": "import threading; e = threading.Event(); "
                            "t = threading.Thread(target=e.wait); t.start(); threading.Timer(1.0, e.set).start()"}[what]
    r = _python(f"""
        {hold}
        from gelkernels.cli import _fast_exit
        _fast_exit(3)
        print('returned')
        """, tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == "returned", r.stderr


_TAICHI = """
    from gelkernels.backends import get_backend
    import taichi as ti
    get_backend('taichi:cpu', threads=1)

    @ti.kernel
    def twice(a: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        for i in a:
            a[i] = 2.0 * a[i]

    import numpy as np
    a = np.arange(4.0)
    twice(a)
    assert a[3] == 6.0
    {end}
    """


def test_fast_exit_writes_taichis_offline_cache(tmp_path):
    """The release in _fast_exit finalises Taichi's program, which writes its offline cache; an
    os._exit without it leaves the cache folder empty (the reference that the test can fail)."""
    cache, bare = tmp_path / "cache", tmp_path / "bare"
    cache.mkdir(), bare.mkdir()
    r = _python(_TAICHI.format(end="from gelkernels.cli import _fast_exit; _fast_exit(0)"), tmp_path,
                name="fast.py", TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    assert r.returncode == 0, r.stderr
    r = _python(_TAICHI.format(end="import os; os._exit(0)"), tmp_path, name="bare.py",
                TI_OFFLINE_CACHE_FILE_PATH=str(bare))
    assert r.returncode == 0, r.stderr
    written = [p for p in cache.rglob("*") if p.is_file()]
    assert any(p.suffix == ".tic" for p in written), written
    assert not [p for p in bare.rglob("*") if p.is_file()]
