"""Taichi backend: device arrays and launches; `dialect` tells gelkernels.kernels how to spell the
neutral kernel source for Taichi."""
import os
import sys

import numpy as np
import taichi as ti

from .. import recorded
from ..banner import framework_output
from .dialect import DIALECT

_STATE = {"arch": None, "threads": None}

#: Taichi compile options (docs/performance.md, "Kernel compilation of laminates"): Taichi's own
#: control-flow optimisation (store-to-load forwarding and dead-store elimination over the whole
#: kernel, quadratic in its size) was two thirds of the first compilation of the gel and
#: sensitivity kernels; without it LLVM does that work, the kernels compile 3-5 times faster and
#: run at most a few per cent slower.  GELSHELL_TAICHI_CFG_OPTIMIZATION=1 turns it back on.
COMPILE_OPTIONS = {"cfg_optimization": os.environ.get("GELSHELL_TAICHI_CFG_OPTIMIZATION", "0") == "1"}

#: CPU threads (docs/performance.md, "CPU threads"): Taichi 1.7 cuts a parallel loop into one
#: chunk per thread of at least 512 items (its multithreaded range-for pass) or, without that
#: pass, into tasks of at least 512 items ("adaptive" block size), so a loop of fewer than 513
#: items, such as one colour's elements, ran on one thread: seed 9.1's assembly took as long on
#: 2 threads as on 1.  Without both, a loop's tasks have the block size of its loop_config: one
#: item for a @kernel (an element's or a point's work, dialect.item_grid), DEFAULT_CPU_BLOCK
#: items for the light kernels (gather.py) and Taichi's own (fill).
DEFAULT_CPU_BLOCK = 512
CPU_THREADING = {"make_cpu_multithreading_loop": False, "cpu_block_dim_adaptive": False,
                 "default_cpu_block_dim": DEFAULT_CPU_BLOCK}


def _short_position_info():
    """Give the nodes of the translated kernel modules a one-line source location (docs/performance.md,
    issue 17 item 4).

    Taichi 1.7 builds every kernel's front-end IR from the Python AST in each process, also when
    the compiled kernel then comes from the offline cache, and formats for every node it visits a
    source excerpt with a caret line, wrapped by textwrap: the string each IR statement carries as
    its debug information, shown only by Taichi's debug mode.  For the seed 9.1 kernel that was a
    quarter of its 1.3 s front end (30 900 nodes: a device function's nodes are visited once per
    call site and unrolled iteration).  For a node of a translated module (kernels/lang.py) the
    location is now 'File "...", line N, in f:' and the source line, as Taichi itself writes it
    for Python 3.7, kept per node position; the caret excerpt is still made where Taichi reports
    a compilation error (while an exception is being handled), and for any other code.  Left
    alone when Taichi's internals differ from what this expects."""
    try:
        from taichi.lang.ast import ast_transformer_utils as tu
        original = tu.ASTTransformerContext.get_pos_info
    except (ImportError, AttributeError):
        return
    if getattr(original, "short", False):
        return
    cache = {}

    def get_pos_info(self, node):
        try:
            if not self.file.endswith(TRANSLATED) or sys.exc_info()[1] is not None:
                return original(self, node)
            key = (self.file, node.lineno + self.lineno_offset, self.func.func.__name__)
            msg = cache.get(key)
            if msg is None:
                msg = cache[key] = (f'File "{self.file}", line {key[1]}, in {key[2]}:\n'
                                    f"{self.src[node.lineno - 1]}\n")
            return msg
        except Exception:                  # anything unexpected: Taichi's own path
            return original(self, node)

    get_pos_info.short = True
    tu.ASTTransformerContext.get_pos_info = get_pos_info


#: the file names of the translated kernel modules end so (kernels/lang.py run_module)
TRANSLATED = f" [{DIALECT.name}]"


def _shortcut_source_lookups():
    """Answer two of Taichi's source lookups for the translated kernel modules from what is
    known (docs/performance.md, "CPU threads"; Taichi's own path for any other code).

    At every decoration Taichi asks whether the function is defined in a class by reading the
    calling frame's source line (inspect.getframeinfo, which looks for the frame's module by
    scanning every module in sys.modules, ~1800 here, for a file the translated modules do not
    have; 205 decorations, 0.45 s in cProfile): a function decorated in a module's body (the
    translated modules', Taichi's own lazily imported ones) is not in a class.  At every call site of a device function its front end
    reads the function's source again (inspect.getsourcelines, the same scan): a translated
    function's source is fixed for the process, so the first answer is kept.  Left alone when
    Taichi's internals differ from what this expects."""
    try:
        from taichi.lang import kernel_impl as ki
        inside, lines, sfile = ki._inside_class, ki.getsourcelines, ki.getsourcefile
    except (ImportError, AttributeError):
        return
    if getattr(inside, "shortcut", False):
        return

    def _inside_class(level_of_class_stackframe):
        try:          # the decorating frame, one below the level Taichi 1.7 reads: a module's body
            module_body = sys._getframe(level_of_class_stackframe - 1).f_code.co_name == "<module>"
        except ValueError:
            module_body = False
        return False if module_body else inside(level_of_class_stackframe + 1)

    def _memo(lookup):
        cache = {}

        def known(obj):
            code = getattr(obj, "__code__", None)
            if code is None or not code.co_filename.endswith(TRANSLATED):
                return lookup(obj)
            if code not in cache:
                cache[code] = lookup(obj)
            return cache[code]
        return known

    _inside_class.shortcut = True
    ki._inside_class = _inside_class
    ki.getsourcelines = _memo(lines)
    ki.getsourcefile = _memo(sfile)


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
    _short_position_info()
    _shortcut_source_lookups()
    kw = dict(CPU_THREADING) if device == "cpu" else {}
    if device == "cpu" and threads:
        kw["cpu_max_num_threads"] = int(threads)
    with framework_output("taichi"):       # "[Taichi] Starting on arch=...": logged, not printed
        ti.init(arch=arch, default_fp=ti.f64, default_ip=ti.i32, offline_cache=True,
                log_level=os.environ.get("GELSHELL_TAICHI_LOG", "warn"), **COMPILE_OPTIONS, **kw)
    if device == "cuda" and ti.lang.impl.current_cfg().arch != ti.cuda:
        raise RuntimeError("taichi: no CUDA device available")
    _STATE["arch"] = device
    _STATE["threads"] = int(ti.lang.impl.current_cfg().cpu_max_num_threads) if device == "cpu" else None


class TaichiBackend:
    """Float64 Taichi kernels on `device` ('cpu' uses all cores unless `threads` is given)."""

    name = "taichi"
    dialect = DIALECT
    #: launches run one at a time: Taichi's own CPU threads share each launch's items
    host_threads = 1

    def __init__(self, device="cpu", threads=None):
        _init(device, threads)
        self.device = device
        self._cupy = _cupy() if device == "cuda" else None
        self.version = ti.__version__ if isinstance(ti.__version__, str) else ".".join(map(str, ti.__version__))

    def array(self, a):
        """A Taichi ndarray holding a copy of `a` (int32 or float64): for tables uploaded once."""
        a = np.ascontiguousarray(a)
        dtype = ti.i32 if a.dtype.kind in "iu" else ti.f64
        arr = ti.ndarray(dtype=dtype, shape=a.shape)
        arr.from_numpy(a.astype(np.int32 if dtype == ti.i32 else np.float64))
        return arr

    def zeros(self, shape):
        """A float64 array of zeros for what the host writes or reads at every call (states,
        residual, tangent values, status): on the CPU a numpy array, which Taichi's kernels take
        as an external array without a copy (Taichi's ndarray from_numpy, to_numpy and fill are
        kernel launches: 1.9 ms of seed 9.1's 12 ms assembly, docs/performance.md "CPU
        threads"); on CUDA a ndarray."""
        shape = shape if isinstance(shape, tuple) else (shape,)
        if self.device == "cpu":
            return np.zeros(shape)
        arr = ti.ndarray(dtype=ti.f64, shape=shape)
        arr.fill(0.0)
        return arr

    def assign(self, arr, a):
        """Copy host values `a` into `arr`: on CUDA with CuPy one host-to-device copy into the
        float64 ndarray's memory (after Taichi's launches in flight), else Taichi's from_numpy,
        a launch of its own copy kernel through Taichi's Python launch path (docs/performance.md,
        "The end of a process, ...": 2.4 of them per seed 9.1 assembly on taichi:cuda)."""
        if isinstance(arr, np.ndarray):
            np.copyto(arr, np.reshape(a, arr.shape))
        elif self._cupy is not None and arr.dtype == ti.f64:
            view = self.device_view(arr)
            view.set(np.ascontiguousarray(a, dtype=np.float64).reshape(-1))
            self._cupy.cuda.get_current_stream().synchronize()
        else:
            arr.from_numpy(np.ascontiguousarray(a, dtype=np.float64))

    def clear(self, arr):
        arr.fill(0.0)

    def numpy(self, arr):
        """A host copy of `arr` (on CUDA with CuPy one device-to-host copy of a float64 ndarray,
        as `assign`)."""
        if isinstance(arr, np.ndarray):
            return arr.copy()
        if self._cupy is not None and arr.dtype == ti.f64:
            return self.device_view(arr).get().reshape(arr.shape)
        return arr.to_numpy()

    def device_view(self, arr):
        """A CuPy array over the memory of a float64 ndarray on CUDA, without a copy (Taichi 1.7
        has no DLPack: the device pointer of the ndarray, which stays alive with the view), after
        the launches in flight have finished (solvers/cudss.py).  None on the CPU."""
        if self.device != "cuda":
            return None
        import cupy

        ti.sync()
        ptr = ti.lang.impl.get_runtime().prog.get_ndarray_data_ptr_as_int(arr.arr)
        n = int(np.prod(arr.shape))
        mem = cupy.cuda.UnownedMemory(ptr, n * 8, arr)
        return cupy.ndarray((n,), dtype=cupy.float64, memptr=cupy.cuda.MemoryPointer(mem, 0))

    def launch(self, kernel, dim, args, cache=None):
        """Launch `kernel` with `args` (its grid is in the kernel).  With a `cache` dict (owned by
        the caller, an assembler) a launch is recorded once per kernel and set of array arguments
        (`_RecordedLaunch`): Taichi's argument checks, its compiled-kernel lookup and packing
        took about 0.25 ms of Python per launch on the CPU, nine launches per assembly
        (docs/performance.md, "Recorded Taichi launches"), and 0.6 s of a seed 9.1 run on CUDA.
        On the CPU the record's launch context is replayed with the scalar arguments set anew;
        on CUDA Taichi's launcher replaces a context's argument buffer by a device copy that it
        frees, so a context is not replayed there: each launch fills a new one (`REPLAYED`)."""
        if cache is None:
            kernel(*args)
            return
        recorded(cache, _launch_key(kernel, args),
                 lambda: _RecordedLaunch(kernel, args, replay=self.device in REPLAYED)).launch(args)

    def launch_concurrent(self, kernel, runs, cache=None):
        """The runs' launches one after the other (host_threads = 1)."""
        for dim, args in runs:
            self.launch(kernel, dim, args, cache)

    def synchronize(self):
        ti.sync()

    def release(self):
        """Finalise Taichi's program (backends.release_backends): its offline cache is written."""
        if _STATE["arch"] is not None:
            ti.lang.impl.get_runtime().clear()
            _STATE["arch"] = None


def _cupy():
    """CuPy where it imports (the host-device copies of TaichiBackend.assign/numpy), else None."""
    try:
        import cupy
    except ImportError:
        return None
    return cupy


_SCALARS = (int, float, np.integer, np.floating)


def _launch_key(kernel, args):
    """The key of a recorded launch: kernel and the identity of its array arguments (the grid is
    in a Taichi kernel's arguments)."""
    return (id(kernel),) + tuple(None if isinstance(a, _SCALARS) else id(a) for a in args)


#: devices on which a recorded launch replays its launch context (TaichiBackend.launch)
REPLAYED = ("cpu",)


class _RecordedLaunch:
    """One Taichi launch of a kernel whose array arguments were set once: the compiled kernel
    (Taichi's `ensure_compiled` with the first call's arguments, then its offline or online
    cache) and how each argument enters a launch context.  With `replay` (the CPU) one context
    holds every array as a raw host pointer with its shape, a Taichi ndarray included (on the
    CPU its memory is host memory), and `launch(args)` sets the scalar arguments and runs the
    kernel on it: Taichi 1.7's CPU launcher allows that for external arrays (it only rewrites
    their pointers with the same values).  Without (CUDA), `launch(args)` fills a new context
    as Taichi's own launch does (ndarrays as ndarrays, host arrays as external arrays) without
    Taichi's checks and lookups.  The record keeps the first call's arrays alive, so that their
    ids, the key of a record, stay theirs; a later call must pass the same arrays
    (TaichiBackend.launch keys on them)."""

    def __init__(self, kernel, args, replay=True):
        from taichi.lang import impl
        from taichi.types import primitive_types

        prim = kernel._primal
        self._kernel = t_kernel = prim.compiled_kernels[prim.ensure_compiled(*args)]
        self._prog = prog = impl.get_runtime().prog
        self._compiled = prog.compile_kernel(prog.config(), prog.get_device_caps(), t_kernel)
        self._arrays = [a for a in args if not isinstance(a, _SCALARS)]
        if len(prim.arguments) != len(args):
            raise TypeError(f"taichi kernel {prim.func.__name__}: {len(args)} arguments for "
                            f"{len(prim.arguments)} parameters")
        self._sets = []          # (index, kind): "ext" a host pointer, "nd" an ndarray, "int", "float"
        for i, (param, a) in enumerate(zip(prim.arguments, args)):
            ann = param.annotation
            if isinstance(a, np.ndarray):
                if not a.flags.c_contiguous:
                    raise ValueError(f"taichi kernel {prim.func.__name__}: argument {param.name} is not "
                                     "C-contiguous")
                self._sets.append((i, "ext"))
            elif isinstance(a, ti.lang._ndarray.Ndarray):
                self._sets.append((i, "ext" if replay else "nd"))
            elif id(ann) in primitive_types.integer_type_ids:
                self._sets.append((i, "int"))
            elif id(ann) in primitive_types.real_type_ids:
                self._sets.append((i, "float"))
            else:
                raise TypeError(f"taichi kernel {prim.func.__name__}: argument {param.name} of type "
                                f"{type(a).__name__} cannot be recorded")
        self._fixed = [self._array_setting(i, args[i], kind) for i, kind in self._sets if kind in ("ext", "nd")]
        self._scalar_kinds = [(i, kind == "int") for i, kind in self._sets if kind in ("int", "float")]
        self._ctx = None
        if replay:
            self._ctx = ctx = self._context(args)
            self._scalars = [(i, ctx.set_arg_int if is_int else ctx.set_arg_float, int if is_int else float)
                             for i, is_int in self._scalar_kinds]

    def _array_setting(self, i, a, kind):
        """(launch-context method name, its arguments) that set array argument i to `a`."""
        from taichi.lang.util import to_numpy_type

        if kind == "nd":
            return "set_arg_ndarray", ((i,), a.arr)
        if isinstance(a, np.ndarray):
            return "set_arg_external_array_with_shape", ((i,), int(a.ctypes.data), a.nbytes, list(a.shape), 0)
        nbytes = int(np.prod(a.shape)) * np.dtype(to_numpy_type(a.dtype)).itemsize    # an ndarray in host memory
        return "set_arg_external_array_with_shape", ((i,), int(self._prog.get_ndarray_data_ptr_as_int(a.arr)), nbytes,
                                                     list(a.shape), 0)

    def _context(self, args):
        """A new launch context with the record's arrays and the scalars of `args`."""
        ctx = self._kernel.make_launch_context()
        for name, setting in self._fixed:
            getattr(ctx, name)(*setting)
        for i, is_int in self._scalar_kinds:
            if is_int:
                ctx.set_arg_int((i,), int(args[i]))
            else:
                ctx.set_arg_float((i,), float(args[i]))
        return ctx

    def launch(self, args):
        ctx = self._ctx
        if ctx is None:
            ctx = self._context(args)
        else:
            for i, setter, cast in self._scalars:
                setter((i,), cast(args[i]))
        self._prog.launch_kernel(self._compiled, ctx)
