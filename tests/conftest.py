"""Shared fixtures: every physics test runs on every backend available on the CPU."""
import os

import pytest

os.environ.setdefault("GELSHELL_TAICHI_LOG", "error")

CPU_BACKENDS = ["taichi:cpu", "warp:cpu"]


def _importable(name):
    try:
        __import__(name)
    except ImportError:
        return False
    return True


@pytest.fixture(scope="session", params=CPU_BACKENDS)
def backend(request):
    """Backend spec string; kernels compile once per process and stay cached."""
    name = request.param.split(":")[0]
    if not _importable(name):
        pytest.skip(f"{name} is not installed")
    return request.param
