"""CUDA paths of both backends against the CPU (marker `gpu`; skipped without a CUDA driver).

Run in its own process: `python -m pytest -m gpu` (Taichi holds one device per process, so the
CPU reference here is Warp's CPU path)."""
import numpy as np
import pytest

from gelkernels.backends import cuda_driver_available

pytestmark = [pytest.mark.gpu,
              pytest.mark.skipif(not cuda_driver_available(), reason="no CUDA driver")]

from .test_shell_benchmarks import scordelis_lo  # noqa: E402
from .test_shell_tangent import _curved_model, _perturbed  # noqa: E402


@pytest.mark.parametrize("spec", ["taichi:cuda", "warp:cuda"])
@pytest.mark.parametrize("law", ["svk", "neo_hookean"])
def test_cuda_matches_cpu(spec, law):
    ref = _curved_model("warp:cpu", law, pressure=0.3, moment=True)
    gpu = _curved_model(spec, law, pressure=0.3, moment=True)
    x = _perturbed(ref, seed=5)
    (R1, K1), (R2, K2) = ref.residual(x, 1.0, True), gpu.residual(x, 1.0, True)
    assert np.abs(R1 - R2).max() <= 1e-10 * np.abs(R1).max()
    assert np.abs(K1 - K2).max() <= 1e-10 * np.abs(K1).max()


@pytest.mark.parametrize("spec", ["taichi:cuda", "warp:cuda"])
def test_cuda_scordelis_lo(spec):
    from solvers.static import solve_static

    a = solve_static(scordelis_lo("warp:cpu"), [1e-4]).x
    m = scordelis_lo(spec)
    b = solve_static(m, [1e-4]).x
    assert np.abs(a - b).max() <= 1e-8 * np.abs(a - m.disc.X).max()
