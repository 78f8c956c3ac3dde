"""Backend selection: `taichi` or `warp`, on `cpu` or `cuda` (DESIGN: backends).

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


def get_backend(spec=None, device=None, threads=None):
    """Return the (process-wide, cached) backend object for a spec such as 'warp:cpu'."""
    name, dev = parse_spec(spec, device)
    key = (name, dev)
    if key not in _CACHE:
        if name == "taichi":
            from .taichi.backend import TaichiBackend
            _CACHE[key] = TaichiBackend(dev, threads)
        else:
            from .warp.backend import WarpBackend
            _CACHE[key] = WarpBackend(dev, threads)
    return _CACHE[key]


def available_backends():
    """Specs of every backend/device combination that initialises on this machine."""
    found = []
    for name in BACKENDS:
        for dev in DEVICES:
            try:
                get_backend(name, dev)
            except Exception:  # noqa: BLE001 - probing: anything that fails is 'not available'
                continue
            found.append(f"{name}:{dev}")
    return found
