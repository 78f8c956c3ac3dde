"""Transient swelling of gel sheets (FORMULATION F3-F8) against Flory-Rehner equilibria, solvent
conservation over a large-deformation transient, and backend agreement."""
import numpy as np

from gelkernels.model.gel import GelModel
from gelkernels.model.materials import Gel
from gelkernels.nurbs.geometry import rectangle
from solvers.transient import solve_transient

# a larger diffusivity than the paper's 5e-3 mm^2/s only shortens the approach to equilibrium
FAST = Gel(0.1, 0.1, diffusivity=1.0)


def _sheet(backend, side=2.0):
    m = GelModel(rectangle(side, side, nx=4, ny=4), FAST, 0.2, backend=backend)
    for s in ("u0", "u1", "v0", "v1"):
        m.solvent_contact(s)
    m.fix_nodes(np.arange(m.disc.n_nodes), "z")
    return m


def test_free_swelling_equilibrium_and_conservation(backend):
    """Free isotropic swelling at mu0 = 0: phi = 0.05606 and in-plane stretch (from dry) 2.6129
    within 0.2%; the solvent gained equals the integrated boundary influx to 1e-8."""
    m = _sheet(backend)
    m.fix("u0", "x")
    m.fix("v0", "y")
    res = solve_transient(m, 2.0e4, output_times=[5.0e3, 2.0e4], dt0=1.0)
    assert res.completed
    phi = res.phi[-1]
    assert np.all(np.abs(phi / 0.05606 - 1) < 2e-3)
    stretch = np.ptp(res.states[-1][:, 0]) / 2.0 * m.section.lambda0
    assert abs(stretch / 2.6129 - 1) < 2e-3
    gained = m.solvent_content(phi) - m.solvent_content(np.full_like(phi, m.phi0))
    assert abs(gained - res.influx) <= 1e-8 * abs(gained)
    assert max(it for _, _, it in res.step_log) <= 8
    # quadratic convergence of the monolithic Newton in the asymptotic range, in the largest
    # field residual relative to its value at the step's start (or to 1e4 x the field's round-off
    # floor, the model's, where that is larger: an extrapolated start can begin a field near its
    # floor, solvers/transient.py); fields count at the new iterate while above 100 floors.  Per
    # field the test would not hold: one field's residual can follow the square of the other's
    # error (the coupling), converging quadratically in the total only.  A chord step (the
    # last factorisation reused, solvers/newton.py) converges linearly: it must contract 10x.
    floors = np.array([floor for _, _, floor in m.field_masks()])
    pairs = chords = 0
    for log in res.newton_logs:
        raw = np.array(log.field_residuals)                        # (iterations + 1, fields)
        rel = raw / np.maximum(raw[0], 1e4 * floors)
        for k in range(len(raw) - 1):
            a, above = rel[k].max(), raw[k + 1] > 100.0 * floors
            if a < 1e-2 and above.any():
                b = rel[k + 1][above].max()
                if k in log.chord_updates:
                    assert b <= 0.1 * a, f"chord step {a:.2e} -> {b:.2e}"
                    chords += 1
                else:
                    assert b <= 10.0 * a * a, f"{a:.2e} -> {b:.2e}"
                    pairs += 1
    assert pairs > 5
    print(f"{pairs} Newton and {chords} chord updates in the asymptotic range")


def test_layer_held_in_plane_swells_through_thickness(backend):
    """In-plane stretch held at 1 from the dry state: phi = 0.20073 (J = 4.9819) within 0.2%."""
    m = _sheet(backend)
    nodes = np.arange(m.disc.n_nodes)
    shrink = m.disc.X * (1.0 / m.section.lambda0 - 1.0)       # back to the dry in-plane size
    for c in (0, 1):
        m.constraints.fix(4 * nodes + c, shrink[:, c])
    res = solve_transient(m, 2.0e4, dt0=1.0)
    assert res.completed
    assert np.all(np.abs(res.phi[-1] / 0.20073 - 1) < 2e-3)
    assert np.all(np.abs(1 / res.phi[-1] / 4.9819 - 1) < 2e-3)


def test_transient_backends_agree():
    out = []
    for spec in ("taichi:cpu", "warp:cpu"):
        m = _sheet(spec)
        m.fix("u0", "x")
        m.fix("v0", "y")
        out.append(solve_transient(m, 600.0, output_times=[300.0, 600.0], dt0=5.0))
    a, b = out
    assert [s[2] for s in a.step_log] == [s[2] for s in b.step_log]
    for za, zb in zip(a.states, b.states):
        assert np.abs(za[:, :3] - zb[:, :3]).max() <= 1e-8 * np.abs(za[:, :3]).max()
        assert np.abs(za[:, 3] - zb[:, 3]).max() <= 1e-8 * np.abs(za[:, 3]).max()


def test_effective_shear_modulus_of_swollen_sheet(backend):
    """A sheet swollen isotropically to phi (stress-free, F3) stretched uniaxially at fixed phi
    behaves as an incompressible neo-Hookean sheet of shear modulus G phi^(1/3): nominal force
    G phi^(1/3) (lam - lam^-2) W T at small stretch lam (within 0.5%; here to 1e-8)."""
    from gelkernels.model.materials import Section
    from gelkernels.model.shell import ShellModel
    from solvers.static import solve_static

    phi, G, W, T, Lx = 0.2, 0.1, 1.0, 0.1, 2.0
    sec = Section(T, 3, lambda0=phi ** (-1.0 / 3.0), phi=phi)
    m = ShellModel(rectangle(Lx, W, nx=3, ny=2), Gel(G, 0.1), sec, backend=backend)
    m.fix("u0", "x")
    m.fix_nodes(np.arange(m.disc.n_nodes), "z")
    m.fix_nodes([0], "y")
    R0, _ = m.residual(m.disc.X, 1.0, False)
    assert np.abs(R0).max() <= 1e-13 * G * T * Lx        # the swollen state is stress-free
    lam = 1.01
    m.fix("u1", "x", value=(lam - 1) * Lx)
    res = solve_static(m, [1.0])
    F = res.reactions[-1].reshape(-1, 3)[m.side_nodes("u1"), 0].sum()
    expected = G * phi ** (1 / 3) * (lam - lam ** -2) * W * T
    assert abs(F / expected - 1) <= 1e-8


def test_amg_krylov_agrees_with_the_direct_solver(backend):
    """The coupled (x, mu) Newton systems solved by AMG-preconditioned GMRES (seven-mode
    near-nullspace: rigid-body modes on x, uniform mu) give the direct solver's transient to
    1e-8, on the same time steps, in few Krylov iterations per solve."""
    from solvers.linear import AMGKrylovSolver

    def sheet():
        m = _sheet(backend)
        m.fix("u0", "x")
        m.fix("v0", "y")
        return m

    kw = dict(t_end=300.0, output_times=[100.0, 300.0], dt0=50.0, dt_max=50.0)
    amg = AMGKrylovSolver(rtol=1e-12)
    a = solve_transient(sheet(), linear_solver="direct", **kw)
    b = solve_transient(sheet(), linear_solver=amg, **kw)
    assert a.completed and b.completed
    assert [s[:2] for s in a.step_log] == [s[:2] for s in b.step_log]
    for za, zb in zip(a.states, b.states):
        assert np.abs(za[:, :3] - zb[:, :3]).max() <= 1e-8 * np.abs(za[:, :3]).max()
        assert np.abs(za[:, 3] - zb[:, 3]).max() <= 1e-8 * np.abs(za[:, 3]).max()
    assert 0 < max(amg.stats["krylov_iterations"]) <= 60


def test_chord_steps_save_tangents_not_accuracy(backend, tmp_path):
    """Newton's chord steps (solvers/newton.py: an update solved with the last factorisation
    where one is predicted to converge) in the first hour of seed 9.1 on a 4 x 8 sheet, against
    the same run with NewtonOptions(chord=False): the same steps, at most one Newton iteration
    more in any step, every chord step contracting the residual tenfold, fewer tangents
    assembled and factorised, and the states equal to the Newton tolerance's level (rtol 1e-9
    of the residual)."""
    import dataclasses

    from gelkernels.scenario import build_model, load_scenario, transient_arguments
    from solvers.transient import TransientOptions

    from .scenario_util import EXAMPLES, load_dict, write

    d = load_dict(EXAMPLES / "seed_9_1.toml")
    d["mesh"]["elements"] = [4, 8]
    d["time"].update(t_end=3600.0, output_times=[1800.0, 3600.0])
    scn = load_scenario(str(write(d, tmp_path / "seed_short.toml")))
    out = {}
    for chord in (False, True):
        m = build_model(scn, backend=backend)
        calls = {True: 0, False: 0}
        residual = m.residual

        def counted(z, t, tangent=True, _residual=residual, _calls=calls):
            _calls[bool(tangent)] += 1
            return _residual(z, t, tangent)

        m.residual = counted
        kw = transient_arguments(scn)
        kw["newton"] = dataclasses.replace(TransientOptions().newton, chord=chord)
        out[chord] = solve_transient(m, **kw), calls
    (a, ta), (b, tb) = out[False], out[True]
    assert a.completed and b.completed
    assert [s[:2] for s in a.step_log] == [s[:2] for s in b.step_log]
    assert all(ib <= ia + 1 for (_, _, ia), (_, _, ib) in zip(a.step_log, b.step_log))
    chords = sum(log.chord_steps for log in b.newton_logs)
    assert sum(log.chord_steps for log in a.newton_logs) == 0 and chords >= 5
    for log in b.newton_logs:
        for k in log.chord_updates:
            assert log.residuals[k + 1] < 0.1 * log.residuals[k]
    assert tb[True] <= ta[True] - chords // 2, (ta, tb)
    for za, zb in zip(a.states, b.states):
        assert np.abs(za - zb).max() <= 1e-7 * np.abs(za).max()
    print(f"{backend}: {chords} chord steps; tangents {ta[True]} -> {tb[True]}, residuals {ta[False]} -> {tb[False]}")
