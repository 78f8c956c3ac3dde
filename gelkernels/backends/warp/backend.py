"""Warp backend: device arrays and launches; `dialect` tells gelkernels.kernels how to spell the
neutral kernel source for Warp."""
import threading
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from .. import cpu_cores, recorded
from ..banner import framework_output
from .dialect import DIALECT

#: what Warp's native library says on every machine without a CUDA driver (DEBUG when the CPU is asked for)
NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"


_POOL = {"pool": None, "workers": 0}
_POOL_LOCK = threading.Lock()


def _pool(workers):
    """A process-wide thread pool with at least `workers` threads (grown, never shrunk)."""
    with _POOL_LOCK:
        if _POOL["workers"] < workers:
            if _POOL["pool"] is not None:
                _POOL["pool"].shutdown(wait=True)
            _POOL["pool"] = ThreadPoolExecutor(workers, thread_name_prefix="warp-cpu")
            _POOL["workers"] = workers
        return _POOL["pool"]


def host_threads(device, threads):
    """Host threads of a Warp backend: on the CPU `threads`, else the process's CPU affinity
    (all cores it may run on); 1 on CUDA (the card runs the threads)."""
    if not device.startswith("cpu"):
        return 1
    if threads is not None and (int(threads) != threads or threads < 0):
        raise ValueError(f"threads must be an integer >= 1, or None/0 for all cores, got {threads!r}")
    return int(threads) if threads else cpu_cores()


class WarpBackend:
    """Float64 Warp kernels on `device` ('cpu' or 'cuda' / 'cuda:N').  Warp runs a CPU launch on
    one thread; `host_threads` (`threads`, default all cores) launches run at once where a
    schedule cuts its colours into parts (model/assembly.py Schedule, docs/performance.md,
    "CPU threads")."""

    name = "warp"
    dialect = DIALECT

    def __init__(self, device="cpu", threads=None):
        wp.config.quiet = True
        if hasattr(wp, "LOG_WARNING"):      # newer Warp logs by level and ignores `quiet`
            wp.config.log_level = wp.LOG_WARNING
        with framework_output("warp", debug=(NO_DRIVER,) if device == "cpu" else ()):
            wp.init()
        if device.startswith("cuda") and not wp.is_cuda_available():
            raise RuntimeError("warp: no CUDA device available")
        self.device = device
        self.host_threads = host_threads(device, threads)
        self._wdev = wp.get_device("cuda:0" if device == "cuda" else device)
        self.version = wp.config.version

    def array(self, a):
        a = np.ascontiguousarray(a)
        if a.dtype.kind in "iu":
            return wp.array(a.astype(np.int32), dtype=wp.int32, device=self._wdev)
        return wp.array(a.astype(np.float64), dtype=wp.float64, device=self._wdev)

    def zeros(self, shape):
        return wp.zeros(shape, dtype=wp.float64, device=self._wdev)

    def assign(self, arr, a):
        arr.assign(np.ascontiguousarray(a, dtype=np.float64))

    def clear(self, arr):
        arr.zero_()

    def numpy(self, arr):
        out = arr.numpy()          # a host copy of a CUDA array; on the CPU a view of the buffer
        return out if self._wdev.is_cuda else out.copy()

    def device_view(self, arr):
        """A CuPy array over the memory of a CUDA array, without a copy (through
        __cuda_array_interface__), after the launches in flight have finished
        (solvers/cudss.py).  None on the CPU."""
        if not self._wdev.is_cuda:
            return None
        import cupy

        wp.synchronize_device(self._wdev)
        return cupy.asarray(arr)

    def launch(self, kernel, dim, args, cache=None):
        """Launch `kernel` over `dim` with `args`.  With a `cache` dict (owned by the caller, an
        assembler: docs/performance.md, issue 17 item 4) the launch is recorded once per kernel,
        grid and set of array arguments (wp.launch(record_cmd=True), which keeps those arrays
        alive) and replayed with the scalar arguments set anew: Warp's argument packing took
        about 0.2 ms of Python per launch, 0.5 s of a seed 9.1 run."""
        if cache is None:
            wp.launch(kernel, dim=dim, inputs=args, device=self._wdev)
            return
        self._command(kernel, dim, args, cache).launch()

    def launch_concurrent(self, kernel, runs, cache=None):
        """Launch `kernel` once per (dim, args) of `runs` at the same time, the first on this
        thread and the others on pool threads (Warp's CPU launch releases the GIL while it runs);
        returns when all have finished.  The runs must not write one entry (KernelSet.launch_parts).
        The launches are recorded (the first records load the module) and their scalars set on
        this thread; without a cache they run one after the other."""
        if len(runs) == 1 or cache is None:
            for dim, args in runs:
                self.launch(kernel, dim, args, cache)
            return
        cmds = [self._command(kernel, dim, args, cache) for dim, args in runs]
        futures = [_pool(len(cmds) - 1).submit(cmd.launch) for cmd in cmds[1:]]
        cmds[0].launch()
        for f in futures:
            f.result()

    def _command(self, kernel, dim, args, cache):
        """The launch of `kernel` over `dim` recorded in `cache` for its array arguments (recorded
        on first use), with the scalar arguments of `args` set where they differ from the values
        it holds (most of an assembly's scalars, lam0 and the schedule's, never change; Warp packs
        a scalar through ctypes at every set)."""
        cmd = recorded(cache, _launch_key(kernel, dim, args), lambda: _RecordedLaunch(kernel, dim, args, self._wdev))
        cmd.set_scalars(args)
        return cmd.cmd

    def synchronize(self):
        wp.synchronize_device(self._wdev)

    def release(self):
        """Shut the host-thread pool down (backends.release_backends; Warp's caches are on disk)."""
        with _POOL_LOCK:
            if _POOL["pool"] is not None:
                _POOL["pool"].shutdown(wait=True)
            _POOL["pool"], _POOL["workers"] = None, 0


class _RecordedLaunch:
    """A recorded Warp launch (wp.launch(record_cmd=True)) and the scalar arguments it holds (the
    counterpart of the Taichi backend's _RecordedLaunch)."""

    def __init__(self, kernel, dim, args, device):
        self.cmd = wp.launch(kernel, dim=dim, inputs=args, device=device, record_cmd=True)
        self.scalars = {i: a for i, a in enumerate(args) if not isinstance(a, wp.array)}

    def set_scalars(self, args):
        """Set the scalar arguments of `args` that differ from the held ones (equal in value and type)."""
        held = self.scalars
        for i, old in held.items():
            a = args[i]
            if a != old or type(a) is not type(old):
                self.cmd.set_param_at_index(i, a)
                held[i] = a


def _launch_key(kernel, dim, args):
    """The key of a recorded launch: kernel, grid and the identity of its array arguments."""
    return id(kernel), tuple(dim), tuple(id(a) if isinstance(a, wp.array) else None for a in args)
