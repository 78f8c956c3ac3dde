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


@pytest.mark.parametrize("spec", ["taichi:cuda", "warp:cuda"])
def test_cuda_gel_coupled_matches_cpu(spec):
    """Coupled (x, mu) residual, tangent and local phi (F5-F7) on cuda against warp:cpu."""
    from .test_gel_element import DT, _setup

    out = []
    for s in ("warp:cpu", spec):
        _, _, asm, x, mu = _setup(s)
        R, K = asm.assemble(x, mu, DT, True)
        out.append((R, K, asm.phi))
    (R1, K1, p1), (R2, K2, p2) = out
    for a, b in ((R1[0::4], R2[0::4]), (R1[3::4], R2[3::4]), (K1, K2), (p1, p2)):
        assert np.abs(a - b).max() <= 1e-10 * np.abs(a).max()


@pytest.mark.parametrize("spec", ["taichi:cuda", "warp:cuda"])
def test_cuda_gel_transient_matches_cpu(spec):
    """A short free-swelling transient (F8) on cuda against warp:cpu to 1e-8, same step log."""
    from solvers.transient import solve_transient

    from .test_gel_transient import _sheet

    out = []
    for s in ("warp:cpu", spec):
        m = _sheet(s)
        m.fix("u0", "x")
        m.fix("v0", "y")
        out.append(solve_transient(m, 600.0, output_times=[300.0, 600.0], dt0=5.0))
    a, b = out
    assert a.completed and b.completed
    assert [s[2] for s in a.step_log] == [s[2] for s in b.step_log]
    for za, zb in zip(a.states, b.states):
        assert np.abs(za[:, :3] - zb[:, :3]).max() <= 1e-8 * np.abs(za[:, :3]).max()
        assert np.abs(za[:, 3] - zb[:, 3]).max() <= 1e-8 * np.abs(za[:, 3]).max()
