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


def gel_fields(spec):
    """Coupled residual, tangent, phi and the adjoint-weighted parameter partials lam . dR/dp
    (kernels/sensitivity.py; F5-F7) of a sheet with a spline G field, an element chi field and a
    spline dry-thickness field evaluated at the Gauss points (issue 13's material fields), at a
    random swollen state."""
    from .test_adjoint_static import _fields, _sheet

    m = _sheet(spec, _fields())
    asm, d = m.assembler, m.disc
    rng = np.random.default_rng(3)
    x = d.X * 1.3 + 0.05 * rng.standard_normal(d.X.shape)
    mu = m.material.mu_free(0.3) + 1e5 * rng.standard_normal(d.n_nodes)
    asm.set_history(np.full(d.wq.shape, 0.35), np.full(d.wq.shape, 0.3))
    R, K = asm.assemble(x, mu, 10.0, True)
    s = asm.parameter_partials(x, mu, 10.0, rng.standard_normal(R.size))
    return {"R": R, "K": K, "phi": asm.phi, "partials": s}


def design_gradient(spec):
    """The steady state of the fields' sheet in its bath (solved) and the adjoint gradient of a
    random linear objective of x in every field's coefficients (gelkernels/design/adjoint.py)."""
    from gelkernels.design.adjoint import equilibrium_sensitivity
    from solvers.linear import DirectSolver

    from .test_adjoint_static import T_END, _equilibrium, _fields, _resolve, _sheet

    fields = _fields()
    m = _sheet(spec, fields)
    z = _resolve(m, _equilibrium(m))
    dJdz = np.zeros_like(z)
    dJdz[:, :3] = np.random.default_rng(1).standard_normal((m.disc.n_nodes, 3))
    sens = equilibrium_sensitivity(m, z, T_END, dJdz, DirectSolver())
    pts = m.quadrature_points()
    out = {"z": z}
    for name, field in fields.items():
        out[f"grad_{name}"] = sens.field_gradient(name, field, pts)
    return out


def gel_sheet(spec, n=8, mu0_J=0.0):
    """The coupled gel sheet of benchmarks/bench_newton_split.py (10 x 10 x 1 mm, seed gel,
    pinned at X1 = 0, solvent contact at X1 = L: seed 9.1's conditions) with n x n quadratic
    elements, at the start of its first step (dt = 10 s, F8): (model, state).  Unlike seed 9.1
    its rotation about the pinned edge is held (the second control-point row's z fixed): the
    flat sheet's first tangents are singular in that hinge mode (a singular value 7e-18 of the
    scaled tangent's 3), so whether a direct solver met an exact zero pivot there was a matter
    of round-off."""
    from gelkernels.inverse.problems import seed_gel
    from gelkernels.model.gel import GelModel
    from gelkernels.nurbs.geometry import rectangle
    from gelkernels.units import J_PER_MOL

    m = GelModel(rectangle(10.0, 10.0, nx=n, ny=n), seed_gel(), 1.0, mu0=mu0_J * J_PER_MOL, backend=spec)
    m.fix("u0", "xyz")
    m.fix("u0", "z", layer=1)
    m.solvent_contact("u1")
    z, phi = m.initial_state()
    m.begin_step(10.0, phi)
    return m, m.apply_prescribed(z.copy(), 10.0)


def _np(a):
    """numpy values of a host or CuPy array."""
    return a.get() if hasattr(a, "get") else np.asarray(a)


def cudss_solve(spec, make=None):
    """The reduced Newton system K du = -r of the gel sheet solved by cudss (tangent handed over
    on the device, reduced there) and by SuperLU (host), at the first state and at a state one
    Newton update on (a refactorisation of the analysed pattern); with what a bound from the
    conditioning needs: per state the solutions, kappa_inf of the scaled tangent D^-1/2 K
    D^-1/2 and the normwise backward errors of both solutions.  Also whether the device hand-over
    and the device reduction are bitwise the host's."""
    from solvers.cudss import CuDSSSolver
    from solvers.linear import DirectSolver

    m, z = gel_sheet(spec)
    phi0 = m.initial_state()[1]
    red = m.reduced
    lin = (make or CuDSSSolver)()
    out = {}
    for k in range(2):
        m.tangent_on_device = True
        m.begin_step(10.0, phi0)         # the same warm start of the local phi solves for both
        R, Kd = m.residual(z, 10.0, True)
        m.tangent_on_device = False
        m.begin_step(10.0, phi0)
        _, Kh = m.residual(z, 10.0, True)
        K = red.matrix(Kh)
        b = -red.vector(R)
        Ad = lin.matrix(red, Kd)
        xc = lin.solve(Ad, b)
        xs = DirectSolver(threads=1).solve(K, b)
        d = 1.0 / np.sqrt(np.abs(K.diagonal()))
        A = (K.multiply(d[:, None]).multiply(d[None, :])).toarray()
        c = d * b
        norm_a = np.abs(A).sum(axis=1).max()
        kappa = norm_a * np.abs(np.linalg.inv(A)).sum(axis=1).max()

        def eta(y):
            return np.abs(A @ y - c).max() / (norm_a * np.abs(y).max() + np.abs(c).max())

        yc, ys = xc / d, xs / d
        out.update({f"K_on_card{k}": np.array(type(Kd).__module__.startswith("cupy")),
                    f"device_K_is_host_K{k}": np.array(np.array_equal(_np(Kd), Kh)),
                    f"device_reduction_is_host{k}": np.array(np.array_equal(_np(Ad.data), K.data)),
                    f"y_cudss{k}": yc, f"y_superlu{k}": ys, f"kappa{k}": np.array(kappa),
                    f"eta_cudss{k}": np.array(eta(yc)), f"eta_superlu{k}": np.array(eta(ys))})
        z = z + red.expand(xs).reshape(z.shape)
    out["analyses"] = np.array(lin.stats["analyses"])
    out["factorisations"] = np.array(lin.stats["factorisations"])
    return out


def cudss_newton(spec, members=1, make=None):
    """One step's Newton solve of the gel sheet (a stack of `members` sheets of different mu0
    when members > 1: one block-diagonal system, gelkernels/model/stacked.py) with cudss (the
    tangent handed over and reduced on the device) and with direct (SuperLU, host), from the
    same start on one model: the states, the iteration counts, and per field (x, mu) the max
    norm of the correction K^-1 r that the model would still apply at each solved state (its
    resolution: tests/test_gpu.py solved_state_bound)."""
    from gelkernels.model.stacked import StackedGelModel
    from solvers.cudss import CuDSSSolver
    from solvers.linear import DirectSolver
    from solvers.newton import newton_solve

    if members == 1:
        m, _ = gel_sheet(spec)
    else:
        m = StackedGelModel([gel_sheet(spec, mu0_J=-100.0 * k)[0] for k in range(members)])
    z0, phi0 = m.initial_state()
    red = m.reduced
    out = {}
    for name, lin in (("cudss", (make or CuDSSSolver)()), ("direct", DirectSolver(threads=1))):
        m.begin_step(10.0, phi0)
        m.tangent_on_device = name == "cudss"
        z, log = newton_solve(m, m.apply_prescribed(z0.copy(), 10.0), 10.0, lin)
        out.update({f"z_{name}": z, f"iterations_{name}": np.array(log.iterations)})
        if name == "cudss":
            out["analyses"] = np.array(lin.stats["analyses"])
    m.tangent_on_device = False
    for name in ("cudss", "direct"):
        m.begin_step(10.0, phi0)
        R, K = m.residual(out[f"z_{name}"], 10.0, True)
        d = red.expand(DirectSolver(threads=1).solve(red.matrix(K), -red.vector(R))).reshape(z0.shape)
        out[f"correction_x_{name}"] = np.array(np.abs(d[:, :3]).max())
        out[f"correction_mu_{name}"] = np.array(np.abs(d[:, 3]).max())
    return out


CASES = {"shell_svk": lambda s: shell(s, "svk"), "shell_neo_hookean": lambda s: shell(s, "neo_hookean"),
         "shell_gent": shell_gent, "scordelis": scordelis, "gel_coupled": gel_coupled,
         "gel_laminate": gel_laminate, "gel_transient": gel_transient, "gel_fields": gel_fields,
         "design_gradient": design_gradient}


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
