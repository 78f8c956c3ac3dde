"""Backend selection: `taichi` or `warp`, on `cpu` or `cuda` (docs/architecture.md, "Backends").

A backend spec is "name" or "name:device" (e.g. "warp:cuda"); the default comes from
the environment variable GELSHELL_BACKEND, else "taichi:cpu".
"""
import os

BACKENDS = ("taichi", "warp")
DEVICES = ("cpu", "cuda")
_CACHE = {}


def parse_spec(spec=None, device=None):
    """Split a backend spec into (name, device), validating both."""
    spec = spec or os.environ.get("GELSHELL_BACKEND", "taichi:cpu")
    name, _, dev = spec.partition(":")
    dev = device or dev or "cpu"
    if name not in BACKENDS:
        raise ValueError(f"backend: {name!r} is not one of {BACKENDS}")
    if dev.split(":")[0] not in DEVICES:
        raise ValueError(f"device: {dev!r} is not one of {DEVICES}")
    return name, dev


def cpu_cores():
    """CPUs this process may run on (its affinity where the OS has one, else os.cpu_count())."""
    affinity = getattr(os, "sched_getaffinity", None)
    return len(affinity(0)) if affinity else (os.cpu_count() or 1)


#: most recorded launches a caller's cache holds (the backends' `launch` with a cache): a record
#: keeps its arrays alive and is keyed on their ids, so a caller that passed new arrays at every
#: call would grow its cache without end; a full cache starts over
RECORDED_LAUNCHES = 256


def recorded(cache, key, record):
    """The recorded launch of `key` in a caller's `cache`, made by `record()` when missing."""
    rec = cache.get(key)
    if rec is None:
        if len(cache) >= RECORDED_LAUNCHES:
            cache.clear()
        rec = cache[key] = record()
    return rec


def get_backend(spec=None, device=None, threads=None):
    """Return the (process-wide, cached) backend object for a spec such as 'warp:cpu'.

    `threads`: CPU threads (None: all cores).  Taichi's: on the first request, whatever is
    initialised on later ones; Taichi is initialised once per process, so a request for another
    device or another thread count than the initialised one raises RuntimeError naming both.
    Warp's: the host threads that launch a colour's parts at once (WarpBackend.host_threads), one
    backend object per thread count."""
    name, dev = parse_spec(spec, device)
    key = (name, dev)
    if name == "warp" and dev.startswith("cpu"):
        from .warp.backend import host_threads

        key = (name, dev, host_threads(dev, threads))
    if name == "taichi":
        from .taichi.backend import TaichiBackend, _init

        _init(dev, threads)      # checks a cached backend's device and threads against this request
        if key not in _CACHE:
            _CACHE[key] = TaichiBackend(dev, threads)
    elif key not in _CACHE:
        from .warp.backend import WarpBackend

        _CACHE[key] = WarpBackend(dev, threads)
    return _CACHE[key]


def release_backends():
    """Finish the initialised backends before a process ends without the interpreter's teardown
    (cli.console): Taichi's program finalised, which writes its offline cache; Warp's pool of
    host threads shut down.  The backend objects are unusable afterwards."""
    for key in list(_CACHE):
        _CACHE.pop(key).release()


def cuda_driver_available():
    """True when the CUDA driver library loads and cuInit succeeds (no backend is initialised)."""
    import ctypes

    try:
        lib = ctypes.CDLL("libcuda.so.1")
    except OSError:
        return False
    return lib.cuInit(0) == 0


def available_backends():
    """Specs of the backend/device combinations usable on this machine (packages importable,
    a CUDA driver for 'cuda'); nothing is initialised."""
    import importlib.util

    found = []
    for name in BACKENDS:
        if importlib.util.find_spec(name) is None:
            continue
        found.append(f"{name}:cpu")
        if cuda_driver_available():
            found.append(f"{name}:cuda")
    return found
