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


SCORDELIS_LOAD = 1e-4


def scordelis(spec):
    """Scordelis-Lo roof solved to load factor 1e-4; displacement of every control point."""
    from solvers.static import solve_static

    from .test_shell_benchmarks import scordelis_lo

    m = scordelis_lo(spec)
    return {"u": solve_static(m, [SCORDELIS_LOAD]).x - m.disc.X}


def scordelis_corrections(spec, states):
    """How far this model (spec) would still move each solved Scordelis-Lo displacement in
    `states`: the max norm of the Newton correction K^-1 r(u), with this model's residual r and
    its reduced tangent K at the first state; and kappa_inf(K) = ||K||_inf ||K^-1||_inf."""
    import scipy.sparse.linalg as sla

    from .test_shell_benchmarks import scordelis_lo

    m = scordelis_lo(spec)
    X, red, lf = m.disc.X, m.reduced, SCORDELIS_LOAD
    out, lu = {}, None
    for i, u in enumerate(states):
        R, K = m.residual(m.apply_prescribed(X + u.reshape(X.shape), lf), lf, lu is None)
        if lu is None:
            Kr = red.matrix(K)
            lu = sla.splu(Kr.tocsc())
            out["kappa_inf"] = np.array(np.linalg.cond(Kr.toarray(), np.inf))
        out[f"correction{i}"] = np.array(np.abs(lu.solve(red.vector(R))).max())
    return out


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


def shell_gent(spec):
    """Shell residual and tangent with the Gent law (J_m = 6; the law added through the neutral
    kernel source) at the perturbed state of `shell`."""
    from gelkernels.model.materials import Gent

    from .test_shell_tangent import _curved_model, _perturbed

    m = _curved_model(spec, Gent(1.0, 6.0), pressure=0.3, moment=True)
    R, K = m.residual(_perturbed(m, seed=5), 1.0, True)
    return {"R": R, "K": K}


def gel_laminate(spec):
    """Coupled residual, tangent and per-layer phi of a bilayer of different G and chi
    (F4.1, F5.1: the L x L local solve and its condensation) at a random swollen state."""
    from .test_laminate import BI, GEL, _gel_setup

    d, _, asm = _gel_setup(spec, BI)
    rng = np.random.default_rng(0)
    x = d.X * 1.3 + 0.05 * rng.standard_normal(d.X.shape)
    mu = GEL.mu_free(0.3) + 1e5 * rng.standard_normal(d.n_nodes)
    asm.set_history(np.full(d.wq.shape + (2,), 0.35))
    R, K = asm.assemble(x, mu, 10.0, True)
    return {"R": R, "K": K, "phi": asm.phi}


CASES = {"shell_svk": lambda s: shell(s, "svk"), "shell_neo_hookean": lambda s: shell(s, "neo_hookean"),
         "shell_gent": shell_gent, "scordelis": scordelis, "gel_coupled": gel_coupled,
         "gel_laminate": gel_laminate, "gel_transient": gel_transient}


#: solved states: case -> (key of the state, its check in the reference model: corrections)
SOLVED = {"scordelis": ("u", scordelis_corrections)}


if __name__ == "__main__":
    # python -m tests.gpu_cases CASE SPEC OUT.npz [OTHER.npz]: with OTHER (another device's
    # arrays of the case), a solved case also writes the Newton corrections this model would
    # apply to its own state (correction0) and to OTHER's (correction1), and kappa_inf
    case, spec, out = sys.argv[1:4]
    got = CASES[case](spec)
    if len(sys.argv) > 4 and case in SOLVED:
        key, check = SOLVED[case]
        with np.load(sys.argv[4]) as f:
            other = f[key]
        got.update({f"check_{k}": v for k, v in check(spec, [got[key], other]).items()})
    np.savez(out, **got)
