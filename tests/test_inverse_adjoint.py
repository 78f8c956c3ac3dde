"""Adjoint gradients in the inverse driver (FORMULATION F10, Eq. 104; F8; gelkernels/inverse/
adjoint.py): the gradient of the inverse objective against central differences on a coarse seed
9.1 sheet (the seed geometry, 3 x 6 elements instead of 10 x 20, measurements at 15 and 30 min),
paths the adjoint does not cover refused before any solve, and the two-variable identification
(mu0 with the solvent edge's prescribed displacement) with gradient='adjoint' reaching the
finite-difference result in fewer forward solves, on both CPU backends."""
import numpy as np
import pytest

from gelkernels.inverse import DesignVariable, ForwardProblem, InverseError, invert, synthetic
from gelkernels.inverse.adjoint import adjoint_gradient
from gelkernels.inverse.design import DesignSpace
from gelkernels.inverse.identify import Objective
from gelkernels.units import J_PER_MOL

MU0 = -200.0 * J_PER_MOL
TRUTH = {"model.mu0": MU0, "bc.u1.x": 0.5}
VARS = {"model.mu0": (1.1 * MU0, 2.0 * MU0, 0.5 * MU0), "bc.u1.x": (0.45, 0.1, 1.0),
        "material.shear_modulus": (0.11, 0.05, 0.2), "material.chi": (0.12, 0.05, 0.3)}
UV = ("uv", [(u, v) for u in (0.3, 0.6, 1.0) for v in (0.1, 0.5, 0.9)])


def _central(p, obj, s, i, h, part):
    """Central difference of obj.parts(...)[part] (0: L, 1: misfit) in s_i with step h."""
    L = []
    for sg in (1, -1):
        sp = s.copy()
        sp[i] += sg * h
        L.append(obj.parts(p.evaluate(obj.design.values(sp)), sp)[part])
    return (L[0] - L[1]) / (2 * h)


def _problem(backend, times=(900.0, 1800.0), sample=None):
    # threads=None: the Taichi threads this test process is initialised with (the runs are in-process)
    return ForwardProblem("seed_9_1", output_times=times, options={"n1": 3, "n2": 6}, backend=backend, sample=sample,
                          threads=None)


@pytest.mark.parametrize("paths, sample", [(list(VARS), None), (["model.mu0", "bc.u1.x"], UV)])
def test_adjoint_gradient_of_the_objective_matches_central_differences(backend, paths, sample):
    """dL/dgamma of Eq. 104 (u and mu misfit at two times, beta > 0 with a prior away from the
    start) by the adjoint against central differences of L (step 1e-4 in gamma): relative error
    <= 1e-6 per variable, at all control points and at parametric surface points."""
    p = _problem(backend, sample=sample)
    meas, _ = synthetic(p, TRUTH, 0.5, seed=9)
    design = DesignSpace([DesignVariable(q, *VARS[q], prior=0.98 * VARS[q][0]) for q in paths], p)
    obj = Objective(design, meas, beta=1e-3, components="xy")
    s = design.start
    grad = (adjoint_gradient(p, obj, s).grad + obj.prior_gradient(s)) * design.scale
    for i, path in enumerate(paths):
        fd = _central(p, obj, s, i, 1e-4 * design.scale[i], 0) * design.scale[i]      # dL/dgamma
        assert abs(grad[i] - fd) <= 1e-6 * abs(fd), f"{path}: adjoint {grad[i]:.12e}, central difference {fd:.12e}"


@pytest.mark.parametrize("path, why", [("model.mu_i", "initial state"), ("model.phi0", "initial state"),
                                       ("model.t_d", "non-affinely")])
def test_paths_without_adjoint_are_refused_before_any_solve(path, why):
    """Paths that change the initial state or act non-affinely on the prescribed values: a
    ValueError naming the path and the reason from invert(gradient='adjoint'), before any solve
    (the measurements are never compared: the refusal comes first)."""
    p = _problem("warp:cpu")
    start = {"model.mu_i": (-1.5e7, -2e7, -1e7), "model.phi0": (0.999, 0.99, 0.9999), "model.t_d": (330.0, 100.0, 600.0)}
    meas, _ = synthetic(p, {}, 0.5, seed=1)
    with pytest.raises(ValueError, match=rf"{path}: no adjoint gradient: .*{why}"):
        invert(p, [DesignVariable(path, *start[path])], meas, gradient="adjoint", max_iter=1)
    with pytest.raises(ValueError, match="gradient must be 'fd' or 'adjoint'"):
        invert(p, [DesignVariable("model.mu0", *VARS["model.mu0"])], meas, gradient="exact")


def test_material_path_with_fixed_mu_i_is_refused():
    """Where mu_i is fixed, phi0 = phi0(mu_i; G, chi) follows the material: a material path then
    changes the initial state and is refused, naming the path."""
    p = ForwardProblem("seed_9_1", output_times=(900.0,), options={"n1": 3, "n2": 6}, fixed={"model.mu_i": -1.4e7})
    meas, _ = synthetic(p, {}, 0.5, seed=1)
    with pytest.raises(ValueError, match="material.shear_modulus: no adjoint gradient: .*initial state"):
        invert(p, [DesignVariable("material.shear_modulus", *VARS["material.shear_modulus"])], meas,
               gradient="adjoint", max_iter=1)


@pytest.mark.slow   # 60-90 s per backend: two whole MMA runs (the numbers: docs/inverse.md)
def test_two_variable_identification_adjoint_matches_finite_differences(backend):
    """mu0 and the prescribed in-plane displacement of the solvent edge (targets -200 J/mol and
    0.5 mm, starts 10 % off, 0.5 % noise, 30 min) with tol = 1e-4: the adjoint run reaches the
    finite-difference run's identified values, within a third of the noise-implied sigma and
    its final L within 10 tol L_0 of the FD run's, in fewer than half the forward solves
    (numbers in docs/verification.md)."""
    p = _problem(backend, times=(1800.0,))
    meas, _ = synthetic(p, TRUTH, 0.5, seed=9)
    design = [DesignVariable("model.mu0", *VARS["model.mu0"]), DesignVariable("bc.u1.x", *VARS["bc.u1.x"])]
    tol = 1e-4
    runs = {g: invert(p, design, meas, components="xy", tol=tol, gradient=g) for g in ("fd", "adjoint")}
    fd, adj = runs["fd"], runs["adjoint"]
    assert fd.converged and adj.converged
    for k, t in TRUTH.items():
        sig = fd.identifiability[k]["sigma"]
        assert abs(adj.values[k] - fd.values[k]) < sig / 3, (k, adj.values, fd.values, sig)
        assert abs(adj.values[k] / t - 1) < 0.01
        assert abs(adj.identifiability[k]["sigma"] / sig - 1) < 0.01
    assert abs(adj.history[-1]["L"] - fd.history[-1]["L"]) <= 10 * tol * fd.history[0]["L"]
    assert fd.n_forward == 3 * fd.iterations and fd.n_adjoint == 0
    assert adj.n_forward == adj.iterations + 2 and adj.n_adjoint == adj.iterations
    assert [h["n_adjoint"] for h in adj.history] == list(range(1, adj.iterations + 1))
    assert adj.n_forward < fd.n_forward / 2, (adj.n_forward, fd.n_forward)
    print(f"\n{backend}: fd {fd.values} L {fd.history[-1]['L']:.5e} {fd.iterations} it {fd.n_forward} forward "
          f"{fd.wall_s:.1f} s; adjoint {adj.values} L {adj.history[-1]['L']:.5e} {adj.iterations} it "
          f"{adj.n_forward} forward + {adj.n_adjoint} adjoint {adj.wall_s:.1f} s; sigma "
          f"{ {k: v['sigma'] for k, v in fd.identifiability.items()} }")


def test_cli_inverse_with_adjoint_gradients_on_a_scenario(tmp_path, capsys):
    """gelshell inverse SCENARIO --gradient adjoint: a scenario path (gel.mu0) through the same
    path actions, recovered within 1 %; the summary counts forward solves and adjoint sweeps."""
    import json

    from gelkernels.cli import main

    from .scenario_util import SMALL
    from .test_cli import INVERSE

    out = tmp_path / "inv.json"
    assert main(["inverse", str(SMALL), *INVERSE, "--gradient", "adjoint", "--out", str(out), "--quiet"]) == 0
    data = json.loads(out.read_text())
    assert data["gradient"] == "adjoint" and data["n_adjoint"] == data["iterations"]
    assert data["n_forward"] == data["iterations"] + 1
    assert abs(data["values"]["gel.mu0"] / -2e5 - 1) < 0.01
    assert "adjoint sweeps" in capsys.readouterr().out


def test_adjoint_gradient_on_the_disk_with_a_programmed_centre_displacement(backend):
    """The multi-patch disk 9.4 (collapsed centre, 4 x 4 elements, 20 min): mu0 and load.u, the
    end value of the ramped centre displacement (its time program enters through the prescribed
    dofs of every step), against central differences of L: relative error <= 1e-6."""
    p = ForwardProblem("seed_9_4", output_times=(600.0, 1200.0), options={"n": 4, "t_ramp": 1200.0}, backend=backend,
                       threads=None)
    meas, _ = synthetic(p, {"model.mu0": MU0, "load.u": 2.0}, 0.5, seed=3)
    design = DesignSpace([DesignVariable("model.mu0", *VARS["model.mu0"]), DesignVariable("load.u", 1.8, 0.5, 3.0)], p)
    obj = Objective(design, meas)
    s = design.start
    grad = adjoint_gradient(p, obj, s).grad
    for i, path in enumerate(design.paths):
        fd = _central(p, obj, s, i, 1e-4 * design.scale[i], 1)
        assert abs(grad[i] - fd) <= 1e-6 * abs(fd), f"{path}: adjoint {grad[i]:.12e}, central difference {fd:.12e}"


def test_adjoint_run_resumes_exactly(tmp_path):
    """An adjoint run capped after 3 iterations and resumed to 6 gives the iterates of an
    uninterrupted 6-iteration run (the secant Hessian is in the records); a finished run resumes
    without solving; an FD run refuses the adjoint run's file."""
    p = _problem("warp:cpu", times=(1800.0,))
    meas, _ = synthetic(p, TRUTH, 0.5, seed=9)
    design = [DesignVariable("model.mu0", *VARS["model.mu0"]), DesignVariable("bc.u1.x", *VARS["bc.u1.x"])]
    path = str(tmp_path / "adj.h5")
    kw = dict(components="xy", gradient="adjoint")
    full = invert(p, design, meas, max_iter=6, **kw)
    invert(p, design, meas, max_iter=3, results=path, **kw)
    res = invert(p, design, meas, max_iter=6, results=path, resume=True, **kw)
    assert [h["values"] for h in res.history] == [h["values"] for h in full.history]
    assert res.n_adjoint == full.n_adjoint == 6
    again = invert(p, design, meas, max_iter=6, results=path, resume=True, **kw)
    assert again.values == res.values and again.n_forward == res.n_forward
    with pytest.raises(InverseError, match="holds another inverse run"):
        invert(p, design, meas, max_iter=6, results=path, resume=True, components="xy")
