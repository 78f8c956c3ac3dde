"""Error-controlled time steps (FORMULATION F8.1, docs/time_integration.md): on a clamped gel
strip with one solvent-contact edge, BDF2 with rtol_time meets the tolerance against a
converged reference (Richardson extrapolation of two fixed-step backward-Euler runs), its
error falls with the tolerance, and it conserves solvent as backward Euler does (F7)."""
import numpy as np
import pytest

from gelkernels.inverse.problems import seed_gel
from gelkernels.model.gel import GelModel
from gelkernels.nurbs.geometry import rectangle
from solvers.transient import TransientOptions, solve_transient

T_END, OUTS = 1200.0, [600.0, 1200.0]


def strip(backend, mu0=0.0):
    """10 mm x 2 mm x 1 mm seed-gel strip, 6 x 1 quadratic elements: clamped (xyz) at u0, flat
    (z fixed everywhere), solvent at u1 (mu_bar(t), t_d = 300 s, environment mu0)."""
    m = GelModel(rectangle(10.0, 2.0, nx=6, ny=1), seed_gel(), 1.0, mu0=mu0, backend=backend)
    m.fix("u0", "xyz")
    m.fix_nodes(np.arange(m.disc.n_nodes), "z")
    m.solvent_contact("u1")
    return m


def phi_error(res, ref):
    """max over outputs and quadrature points of |phi / phi_ref - 1| (the relative error of
    the volume swelling ratio J = 1/phi)."""
    return max(float(np.abs(p / r - 1).max()) for p, r in zip(res.phi, ref))


@pytest.fixture(scope="module")
def reference(backend):
    """Richardson extrapolation 2 phi(dt) - phi(2 dt) of backward Euler at dt = 4 s (F8; 7e-7 from the one at 2 s)."""
    a, b = (solve_transient(strip(backend), T_END, output_times=OUTS, dt0=dt, dt_max=dt) for dt in (4.0, 8.0))
    return [2 * pa - pb for pa, pb in zip(a.phi, b.phi)]


def test_bdf2_meets_rtol_time(backend, reference):
    """rtol_time = 1e-2, 1e-3: the achieved phi error is below rtol_time (safety factor 1; the
    estimates of a run sum to at most rtol_time, F8.1), falls with it, and the solvent gained
    equals the time-integrated influx to 1e-8 (the BDF2 storage carried over, F8.1)."""
    errs = []
    for rtol in (1e-2, 1e-3):
        m = strip(backend)
        res = solve_transient(m, T_END, output_times=OUTS, rtol_time=rtol)
        assert res.completed and res.info["integrator"] == "bdf2"
        errs.append(phi_error(res, reference))
        assert errs[-1] <= rtol, (rtol, errs[-1])
        gained = m.solvent_content(res.phi[-1]) - m.solvent_content(np.full_like(res.phi[-1], m.phi0))
        assert abs(gained - res.influx) <= 1e-8 * abs(gained)
    assert errs[1] < 0.5 * errs[0]


def test_backward_euler_stays_the_default():
    """No rtol_time: the paper's program (backward Euler, Newton-driven dt); rtol_time outside
    [1e-8, 0.1] is refused."""
    assert TransientOptions().rtol_time is None
    res = solve_transient(strip("warp:cpu"), 60.0, dt0=10.0)
    assert res.info["integrator"] == "backward_euler"
    for bad in (0.0, 0.5, float("nan")):
        with pytest.raises(ValueError, match="rtol_time"):
            TransientOptions(rtol_time=bad)


def _iterations(res):
    return sum(it for _, _, it in res.step_log)


def test_extrapolated_starts_agree_and_save_iterations(backend):
    """Newton's start (solvers/transient.py): on fixed 40 s steps the extrapolated starts
    ("quadratic" and "linear") and the last state ("constant", the default) converge to the
    same states to the Newton tolerance, and each order of extrapolation needs fewer Newton
    iterations than the one below it."""
    assert TransientOptions().predictor == "constant"
    runs = {p: solve_transient(strip(backend), T_END, output_times=OUTS, dt0=40.0, dt_max=40.0, predictor=p)
            for p in ("quadratic", "linear", "constant")}
    const = runs["constant"]
    for p in ("quadratic", "linear"):
        res = runs[p]
        assert res.completed and res.failed_steps == res.predictor_fallbacks == 0
        assert [s[:2] for s in res.step_log] == [s[:2] for s in const.step_log]
        for a, b in zip(res.states, const.states):
            assert np.abs(a[:, :3] - b[:, :3]).max() <= 1e-9 * 10.0            # mm, on a 10 mm strip
            assert np.abs(a[:, 3] - b[:, 3]).max() <= 1e-9 * np.abs(b[:, 3]).max()
        for a, b in zip(res.phi, const.phi):
            assert np.abs(a / b - 1).max() <= 1e-9
    counts = [_iterations(runs[p]) for p in ("quadratic", "linear", "constant")]
    assert counts[0] < counts[1] < counts[2], counts


def test_failed_extrapolated_step_is_retried_from_the_last_state(backend):
    """A step that fails from the extrapolated start is tried once more from the last state with
    the same dt (a predictor fallback, no failed step, dt not halved); with the constant start
    the same failure is a failed step and halves dt."""
    from gelkernels.model.state import LocalSolveError

    for predictor, retried_dt in (("quadratic", 40.0), ("constant", 20.0)):
        m = strip(backend)
        begin, residual, calls = m.begin_step, m.residual, {"steps": 0, "failed": False}

        def count_steps(*a):
            calls["steps"] += 1
            return begin(*a)

        def fail_once(z, t, tangent):        # the first attempt of the third step fails
            if calls["steps"] == 3 and not calls["failed"]:
                calls["failed"] = True
                raise LocalSolveError("injected")
            return residual(z, t, tangent)

        m.begin_step, m.residual = count_steps, fail_once
        said = []
        res = solve_transient(m, 200.0, dt0=40.0, dt_max=40.0, grow=1.0, predictor=predictor, log_fn=said.append)
        fallback = predictor != "constant"
        assert res.completed and (res.failed_steps, res.predictor_fallbacks) == (1 - fallback, fallback)
        assert res.step_log[2][1] == retried_dt, res.step_log
        assert any("retrying from the last state" in s for s in said) == fallback, said
    with pytest.raises(ValueError, match="predictor"):
        TransientOptions(predictor="cubic")


def test_scenario_predictor_reaches_the_solver(tmp_path):
    """[solver] predictor of a gel_transient scenario is solve_transient's (the small sheet:
    fewer Newton iterations, the same outputs to the tolerance); other kinds refuse anything but
    'constant' with a one-line error naming the field."""
    from gelkernels.scenario import ScenarioError, build_model, load_scenario, transient_arguments

    from .scenario_util import EXAMPLES, SMALL, load_dict, write

    runs = {}
    for p in ("constant", "quadratic"):
        d = load_dict(SMALL)
        d["solver"] = {"predictor": p}
        scn = load_scenario(str(write(d, tmp_path / f"{p}.toml")))
        kw = transient_arguments(scn)
        assert kw["predictor"] == p
        runs[p] = solve_transient(build_model(scn, backend="warp:cpu"), **kw)
    a, b = runs["quadratic"], runs["constant"]
    assert a.completed and b.completed and _iterations(a) < _iterations(b)
    for za, zb in zip(a.states, b.states):
        assert np.abs(za[:, :3] - zb[:, :3]).max() <= 1e-9 * 4.0         # mm, on a 4 mm sheet
    d = load_dict(EXAMPLES / "scordelis_lo.toml")
    d.setdefault("solver", {})["predictor"] = "linear"
    with pytest.raises(ScenarioError, match="solver.predictor: 'linear' applies to gel_transient runs only"):
        load_scenario(str(write(d, tmp_path / "shell.toml")))


def _split_sheet(backend):
    """A 2 x 1 mm sheet as two patches joined by Lagrange multipliers (rows after the control
    points of the state), pinned at one end, solvent at the other."""
    from gelkernels.model.materials import Gel
    from gelkernels.model.multipatch import MultiPatchGelModel
    from gelkernels.nurbs.split import split_patch

    m = MultiPatchGelModel(split_patch(rectangle(2.0, 1.0, nx=4, ny=2), "u", 0.5), Gel(0.1, 0.1), 0.2,
                           backend=backend)
    m.fix((0, "u0"), "xyz")
    m.solvent_contact((1, "u1"))
    return m


def _stack(backend):
    """Two members of the strip, mu0 = 0 and -1e5 N mm/mol, as one block-diagonal model."""
    from gelkernels.model.stacked import StackedGelModel

    return StackedGelModel([strip(backend, mu0) for mu0 in (0.0, -1.0e5)])


@pytest.mark.parametrize("build", [_split_sheet, _stack], ids=["multipatch-multipliers", "stacked"])
def test_quadratic_start_on_multipatch_and_stacked_models(backend, build):
    """The extrapolated start on a state with multiplier rows (a multi-patch sheet) and on a
    stacked batch: on fixed steps the same states as the constant start to the Newton tolerance,
    in fewer Newton iterations."""
    runs = {p: solve_transient(build(backend), 300.0, output_times=[100.0, 300.0], dt0=20.0, dt_max=20.0, predictor=p)
            for p in ("quadratic", "constant")}
    a, b = runs["quadratic"], runs["constant"]
    assert a.completed and b.completed and a.predictor_fallbacks == 0
    assert [s[:2] for s in a.step_log] == [s[:2] for s in b.step_log]
    for za, zb in zip(a.states, b.states):
        assert np.abs(za[:, :3] - zb[:, :3]).max() <= 1e-8 * max(1.0, np.abs(zb[:, :3]).max())
        assert np.abs(za[:, 3] - zb[:, 3]).max() <= 1e-8 * np.abs(zb[:, 3]).max()
    assert _iterations(a) < _iterations(b), (_iterations(a), _iterations(b))
