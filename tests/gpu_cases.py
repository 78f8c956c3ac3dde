"""The computations the GPU tests compare across devices (tests/test_gpu.py): each case runs
on one backend spec and returns a dict of numpy arrays.  `python -m tests.gpu_cases CASE SPEC
OUT.npz` runs one case in a fresh process (Taichi holds one arch per process, so a test on
taichi:cuda gets its taichi:cpu reference this way)."""
import sys

import numpy as np


def shell(spec, law):
    """Shell residual and tangent (F2, F4) at a perturbed state of a rational cylindrical patch
    with follower pressure and an edge moment."""
    from .test_shell_tangent import _curved_model, _perturbed

    m = _curved_model(spec, law, pressure=0.3, moment=True)
    R, K = m.residual(_perturbed(m, seed=5), 1.0, True)
    return {"R": R, "K": K}


def scordelis(spec):
    """Scordelis-Lo roof solved to load factor 1e-4; displacement of every control point."""
    from solvers.static import solve_static

    from .test_shell_benchmarks import scordelis_lo

    m = scordelis_lo(spec)
    return {"u": solve_static(m, [1e-4]).x - m.disc.X}


def gel_coupled(spec):
    """Coupled (x, mu) residual, tangent and local phi (F5-F7) at a random swollen state."""
    from .test_gel_element import DT, _setup

    _, _, asm, x, mu = _setup(spec)
    R, K = asm.assemble(x, mu, DT, True)
    return {"Rx": R.reshape(-1, 4)[:, :3], "Rmu": R.reshape(-1, 4)[:, 3], "K": K, "phi": asm.phi}


def gel_transient(spec):
    """A 600 s free-swelling transient (F8): states at 300 and 600 s and the Newton counts."""
    from solvers.transient import solve_transient

    from .test_gel_transient import _sheet

    m = _sheet(spec)
    m.fix("u0", "x")
    m.fix("v0", "y")
    res = solve_transient(m, 600.0, output_times=[300.0, 600.0], dt0=5.0)
    if not res.completed:
        raise RuntimeError(res.message)
    z = np.array(res.states)
    return {"x": z[..., :3], "mu": z[..., 3], "newton": np.array([s[2] for s in res.step_log])}


CASES = {"shell_svk": lambda s: shell(s, "svk"), "shell_neo_hookean": lambda s: shell(s, "neo_hookean"),
         "scordelis": scordelis, "gel_coupled": gel_coupled, "gel_transient": gel_transient}


if __name__ == "__main__":
    case, spec, out = sys.argv[1:4]
    np.savez(out, **CASES[case](spec))
