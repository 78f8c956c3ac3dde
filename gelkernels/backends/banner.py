"""The kernel frameworks' own output goes through the package's logging (issue 16, item 3).

Taichi prints a banner on import and "Starting on arch=..." on ti.init (Python prints to
stdout); Warp's native library writes "Warp CUDA warning: Could not find or load the NVIDIA CUDA
driver" to the C stderr on every wp.init of a machine without a driver.  `framework_output`
catches both kinds (sys.stdout/sys.stderr and the file descriptors 1 and 2) while a framework
is imported or initialised and logs each line on the logger ``gelkernels.backends.<name>``:
INFO for banners, DEBUG for lines that match `debug` (the missing CUDA driver when the CPU was
asked for), WARNING for every line when the block raises.  The `gelshell` CLI shows INFO on
stderr and hides it with --quiet; a script sees nothing below WARNING unless it configures
logging.
"""
import contextlib
import ctypes
import io
import logging
import os
import sys
import tempfile


@contextlib.contextmanager
def framework_output(name, debug=()):
    """Capture what the block prints (Python and C level) and log it on
    ``gelkernels.backends.<name>``; lines containing one of the strings in `debug` are logged
    at DEBUG."""
    log = logging.getLogger(f"gelkernels.backends.{name}")
    py = io.StringIO()
    for s in (sys.stdout, sys.stderr):
        s.flush()
    saved = []
    with tempfile.TemporaryFile() as native:
        try:
            for fd in (1, 2):
                saved.append((fd, os.dup(fd)))
                os.dup2(native.fileno(), fd)
        except OSError:            # no such descriptor (an embedded interpreter): Python level only
            pass
        failed = False
        # Python streams are redirected only when they are not the process's own: Taichi decides
        # at import, from `sys.stdout is sys.__stdout__`, whether to wrap its kernel prints, and
        # that choice must not change because of the capture
        wrapped = sys.stdout is not sys.__stdout__ or sys.stderr is not sys.__stderr__
        try:
            with (contextlib.redirect_stdout(py) if wrapped else contextlib.nullcontext()), \
                    (contextlib.redirect_stderr(py) if wrapped else contextlib.nullcontext()):
                yield log
        except BaseException:
            failed = True
            raise
        finally:
            for s in (sys.stdout, sys.stderr):
                s.flush()
            _flush_c_stdio()
            for fd, dup in saved:
                os.dup2(dup, fd)
                os.close(dup)
            native.seek(0)
            text = py.getvalue() + native.read().decode("utf-8", "replace")
            for line in filter(None, (ln.strip() for ln in text.splitlines())):
                level = (logging.WARNING if failed else
                         logging.DEBUG if any(d in line for d in debug) else logging.INFO)
                log.log(level, line)


def _flush_c_stdio():
    """fflush(NULL): what native code left in its stdio buffers reaches the captured descriptors."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
