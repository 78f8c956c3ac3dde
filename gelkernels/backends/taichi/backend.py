"""Taichi backend: device arrays and launches; `dialect` tells gelkernels.kernels how to spell the
neutral kernel source for Taichi."""
import os

import numpy as np
import taichi as ti

from ..banner import framework_output
from .dialect import DIALECT

_STATE = {"arch": None, "threads": None}


def _init(device, threads):
    """Initialise Taichi once per process on `device` with `threads` CPU threads (None or 0: all
    cores on the first call, and whatever is initialised on later calls).  Taichi cannot be
    re-initialised, so a later call asking for another device or another thread count raises
    instead of silently running with the first one (docs/architecture.md, "Backends")."""
    arch = {"cpu": ti.cpu, "cuda": ti.cuda}[device]
    if threads is not None and (int(threads) != threads or threads < 0):
        raise ValueError(f"threads must be an integer >= 1, or None/0 for all cores, got {threads!r}")
    if _STATE["arch"] is not None:
        have = _STATE["threads"]
        if _STATE["arch"] != device:
            raise RuntimeError(f"taichi is already initialised on {_STATE['arch']!r} in this process; "
                               f"it cannot switch to {device!r} (start a new process)")
        if device == "cpu" and threads and int(threads) != have:
            raise RuntimeError(f"taichi is already initialised on 'cpu' with {have} threads in this "
                               f"process; threads={int(threads)} was asked for.  Taichi cannot be "
                               "re-initialised: pass threads=None to use the initialised threads, or "
                               "start a new process")
        return
    kw = {}
    if device == "cpu" and threads:
        kw["cpu_max_num_threads"] = int(threads)
    with framework_output("taichi"):       # "[Taichi] Starting on arch=...": logged, not printed
        ti.init(arch=arch, default_fp=ti.f64, default_ip=ti.i32, offline_cache=True,
                log_level=os.environ.get("GELSHELL_TAICHI_LOG", "warn"), **kw)
    if device == "cuda" and ti.lang.impl.current_cfg().arch != ti.cuda:
        raise RuntimeError("taichi: no CUDA device available")
    _STATE["arch"] = device
    _STATE["threads"] = int(ti.lang.impl.current_cfg().cpu_max_num_threads) if device == "cpu" else None


class TaichiBackend:
    """Float64 Taichi kernels on `device` ('cpu' uses all cores unless `threads` is given)."""

    name = "taichi"
    dialect = DIALECT

    def __init__(self, device="cpu", threads=None):
        _init(device, threads)
        self.device = device
        self.version = ti.__version__ if isinstance(ti.__version__, str) else ".".join(map(str, ti.__version__))

    def array(self, a):
        a = np.ascontiguousarray(a)
        dtype = ti.i32 if a.dtype.kind in "iu" else ti.f64
        arr = ti.ndarray(dtype=dtype, shape=a.shape)
        arr.from_numpy(a.astype(np.int32 if dtype == ti.i32 else np.float64))
        return arr

    def zeros(self, shape):
        arr = ti.ndarray(dtype=ti.f64, shape=shape if isinstance(shape, tuple) else (shape,))
        arr.fill(0.0)
        return arr

    def assign(self, arr, a):
        arr.from_numpy(np.ascontiguousarray(a, dtype=np.float64))

    def clear(self, arr):
        arr.fill(0.0)

    def numpy(self, arr):
        return arr.to_numpy()

    def launch(self, kernel, dim, args):
        kernel(*args)

    def synchronize(self):
        ti.sync()
