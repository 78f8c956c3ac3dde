"""Warp backend: device arrays and launches; `dialect` tells gelkernels.kernels how to spell the
neutral kernel source for Warp."""
import numpy as np
import warp as wp

from ..banner import framework_output
from .dialect import DIALECT

#: what Warp's native library says on every machine without a CUDA driver (DEBUG when the CPU is asked for)
NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"


class WarpBackend:
    """Float64 Warp kernels on `device` ('cpu' runs kernels on one thread, 'cuda' or 'cuda:N')."""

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

    def launch(self, kernel, dim, args):
        wp.launch(kernel, dim=dim, inputs=args, device=self._wdev)

    def synchronize(self):
        wp.synchronize_device(self._wdev)
