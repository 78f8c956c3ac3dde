"""Backend initialisation is process-global (docs/architecture.md, "Backends"): Taichi is
initialised once, so a later request for another thread count or device must raise, naming
what is initialised and what was asked, instead of silently running with the first one.
Each case runs in a fresh interpreter (the pytest process has Taichi initialised already)."""
import os
import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("taichi")

ENV = {**os.environ, "GELSHELL_TAICHI_LOG": "error"}


def _run(code):
    r = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=ENV, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return r.stdout


def test_conflicting_threads_raise_and_none_means_initialised():
    out = _run("""
        from gelkernels.backends import get_backend
        b = get_backend("taichi:cpu", threads=1)
        assert get_backend("taichi:cpu") is b                 # None: whatever is initialised
        assert get_backend("taichi:cpu", threads=1) is b      # the same count again
        try:
            get_backend("taichi:cpu", threads=2)
        except RuntimeError as exc:
            print(exc)
        else:
            raise SystemExit("threads=2 after threads=1 did not raise")
    """)
    assert "already initialised on 'cpu' with 1 threads" in out and "threads=2 was asked" in out


def test_default_init_uses_all_cores_and_conflicts_with_another_count():
    out = _run("""
        import taichi as ti
        from gelkernels.backends import get_backend
        get_backend("taichi:cpu")
        n = ti.lang.impl.current_cfg().cpu_max_num_threads     # all cores
        get_backend("taichi:cpu", threads=n)                  # all cores, stated explicitly
        try:
            get_backend("taichi:cpu", threads=n + 1)
        except RuntimeError as exc:
            print("RESULT", n, exc)
        else:
            raise SystemExit("another thread count did not raise")
    """)
    n = out.split("RESULT", 1)[1].split()[0]
    assert f"with {n} threads" in out and f"threads={int(n) + 1} was asked" in out


def test_another_device_raises():
    out = _run("""
        from gelkernels.backends import get_backend
        get_backend("taichi:cpu")
        try:
            get_backend("taichi:cuda")
        except RuntimeError as exc:
            print(exc)
        else:
            raise SystemExit("cuda after cpu did not raise")
    """)
    assert "already initialised on 'cpu'" in out and "'cuda'" in out


def test_taichi_source_lookups_keep_class_kernels():
    """The shortcuts of Taichi's source lookups (backends/taichi/backend.py
    _shortcut_source_lookups): a translated function's source is read once and is what inspect
    gives; a kernel defined in a data-oriented class (not a module body) still becomes a method."""
    import inspect

    import numpy as np
    import taichi as ti
    from taichi.lang import kernel_impl as ki

    from gelkernels.backends import get_backend
    from gelkernels.kernels import kernel_set

    b = get_backend("taichi:cpu")
    ks = kernel_set(b, "gel", 1)
    fn = ks._ns["node_variation"].__wrapped__
    first = ki.getsourcelines(fn)
    assert ki.getsourcelines(fn) is first and first == inspect.getsourcelines(fn)
    assert getattr(ki._inside_class, "shortcut", False)

    @ti.data_oriented
    class Doubler:
        @ti.kernel
        def run(self, a: ti.types.ndarray(dtype=ti.f64, ndim=1)):
            for i in a:
                a[i] = 2.0 * a[i]

    a = np.arange(4.0)
    Doubler().run(a)
    assert np.array_equal(a, [0.0, 2.0, 4.0, 6.0])


def test_recorded_launch_cache_is_bounded():
    """A caller that passes new arrays at every call records anew each time; its cache starts
    over when full instead of keeping every record's arrays alive."""
    from gelkernels.backends import RECORDED_LAUNCHES, recorded

    cache, made = {}, []
    for k in range(RECORDED_LAUNCHES + 5):
        rec = recorded(cache, ("kernel", k), lambda: made.append(1) or object())
        assert cache[("kernel", k)] is rec
    assert len(made) == RECORDED_LAUNCHES + 5 and len(cache) == 5
    assert recorded(cache, ("kernel", RECORDED_LAUNCHES + 4), lambda: 1 / 0) is rec
