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


def _installed_spec(request):
    """The fixture's backend spec, or a skip when its framework is not installed."""
    name = request.param.split(":")[0]
    if not _importable(name):
        pytest.skip(f"{name} is not installed")
    return request.param


@pytest.fixture(scope="session", params=CPU_BACKENDS)
def backend(request):
    """Backend spec string; kernels compile once per process and stay cached."""
    return _installed_spec(request)


#: laminates (FORMULATION F4.1): Taichi's first compile of a laminate's kernel set takes minutes
#: (its layer loops are unrolled: the gel element 72 s at L = 2 and 183 s at L = 3 on the 2-core
#: VM, the sensitivities longer; docs/performance.md), so on Taichi these run under -m slow
LAMINATE_BACKENDS = [pytest.param("taichi:cpu", marks=pytest.mark.slow), "warp:cpu"]


@pytest.fixture(scope="session", params=LAMINATE_BACKENDS)
def laminate_backend(request):
    """Backend spec string for tests that build laminate kernel sets (Taichi under -m slow)."""
    return _installed_spec(request)
