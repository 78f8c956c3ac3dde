"""Scenario -> model: the GelModel/ShellModel with its boundary conditions and loads
(FORMULATION F2-F8), and the solver arguments of its program.

`build_model` is the first place a backend is initialised; the numpy-only parts it starts from
(surface, material, length scale) are in scenario/surface.py, which validation uses too.
"""
import numpy as np

from gelkernels.model.materials import Section

from .schema import (Clamp, Fix, FixAll, FixNodes, FixPole, GelScenario, PoleConstraint, Prescribe, RigidDiaphragm,
                     ShellScenario, SolventContact, Symmetry, load_scenario)
from .surface import (build_field, build_material, build_surface, build_surfaces, initial_phi0, is_multi_patch,
                      length_scale)


def build_model(scenario, backend=None, device=None, threads=None):
    """GelModel (gel_transient, gel_design) or ShellModel (shell_static) of a scenario, with
    its material fields ([fields], ShellModel.set_material_fields), its boundary conditions
    applied in file order and its loads (F6, F8); a disk or a 'patches' sheet is a
    MultiPatchGelModel / MultiPatchModel, a disk's centre and seam merged into single nodes
    (docs/multipatch.md).  backend/device/threads override the scenario's [backend] table; the
    backend is initialised here."""
    scn = load_scenario(scenario)
    be = scn.backend
    backend = backend or be.name
    device = device or be.device
    threads = threads or be.threads
    m = _make_model(scn, backend, device, threads)
    fields = material_fields(scn)
    if fields:
        m.set_material_fields(fields)
    multi = is_multi_patch(scn)
    for b in scn.bc:
        side = (b.patch or 0, b.side) if multi and getattr(b, "side", None) else getattr(b, "side", None)
        if isinstance(b, Fix):
            m.fix(side, b.components, b.layer, b.value)
        elif isinstance(b, PoleConstraint):
            m.pole_constraint(side, b.normal)
        elif isinstance(b, FixPole):
            _fix_pole(m, side, b)
        elif isinstance(b, Prescribe):
            _prescribe(m, b, multi)
        elif isinstance(b, FixNodes):
            m.fix_nodes(b.nodes, b.components, b.value)
        elif isinstance(b, Clamp):
            m.clamp(side)
        elif isinstance(b, Symmetry):
            m.symmetry(side, b.normal)
        elif isinstance(b, RigidDiaphragm):
            m.rigid_diaphragm(side, b.normal)
        elif isinstance(b, SolventContact):
            m.solvent_contact(side)
        else:
            _fix_selection(m, b)
    ld = scn.loads
    for f in ld.point_force:
        if f.node is not None:
            m.add_point_force(f.node, f.force)
        else:
            m.add_point_force_at(f.at[0], f.at[1], f.force)
    for f in ld.edge_force:
        m.add_edge_force(f.side, f.force)
    for f in ld.edge_moment:
        m.add_edge_moment(f.side, f.axis, f.moment)
    if isinstance(scn, ShellScenario):
        if ld.pressure:
            m.add_pressure(ld.pressure)
        if any(ld.body_force):
            m.add_body_force(ld.body_force)
    else:
        for pr in ld.pressure:
            m.add_pressure(pr.value, elements=_pressure_elements(m, pr),
                           history=None if pr.history is None else (pr.history.times, pr.history.values))
    return m


def material_fields(scenario):
    """{field name: model.fields.Field} of a scenario's [fields] tables (a scenario, its dict as
    a results file stores it, or a path); {} without fields (docs/scenarios.md, "Material
    fields")."""
    scn = load_scenario(scenario)
    return {name: build_field(spec, f"fields.{name}") for name, spec in scn.fields.given().items()}


def _make_model(scn, backend, device, threads):
    """The model class of the scenario's kind and sheet, before BCs and loads (F3-F5)."""
    from gelkernels.model.gel import GelModel
    from gelkernels.model.multipatch import MultiPatchGelModel, MultiPatchModel
    from gelkernels.model.shell import ShellModel

    ngauss = tuple(scn.mesh.ngauss) if scn.mesh.ngauss else None
    lam = length_scale(scn)
    common = dict(backend=backend, device=device, ngauss=ngauss, threads=threads)
    g = scn.geometry
    multi = {} if g.type != "patches" else dict(merge_tol=g.merge_tol, coupling=g.coupling, penalty=g.penalty)
    if isinstance(scn, ShellScenario):
        section = Section(scn.section.thickness, scn.section.n_thickness or 3)
        if is_multi_patch(scn):
            return MultiPatchModel(build_surfaces(scn), build_material(scn), section, **common, **multi)
        return ShellModel(build_surface(scn), build_material(scn), section, **common)
    gs = scn.gel
    if is_multi_patch(scn):
        return MultiPatchGelModel(build_surfaces(scn), build_material(scn), scn.section.thickness * lam,
                                  phi0=initial_phi0(scn), mu0=gs.mu0, t_d=gs.t_d,
                                  n_thickness=scn.section.n_thickness or 5, **common, **multi)
    return GelModel(build_surface(scn), build_material(scn), scn.section.thickness * lam, phi0=gs.phi0, mu0=gs.mu0,
                    t_d=gs.t_d, mu_i=gs.mu_i, n_thickness=scn.section.n_thickness or 5, **common)


def _pressure_elements(m, pr):
    """Elements of a [[loads.pressure]] entry: those of its patches, of its rows along sides,
    or None (every element; F6)."""
    if pr.patches is not None:
        return m.patch_elements(pr.patches)
    if pr.sides is not None:
        return side_elements(m.surface if m.surface is not None else m.surfaces[0], pr.sides, pr.rows)
    return None


def _prescribe(m, b, multi):
    """[[bc]] type = "prescribe": the displacement history of a side's row, listed nodes, or
    a collapsed side's centre and first ring (F8; GelModel.prescribe)."""
    if b.pole is not None:
        centre, ring = m.pole_nodes((b.patch or 0, b.pole))
        nodes = np.append(ring, centre)
    elif b.side is not None:
        nodes = m.side_nodes((b.patch or 0, b.side) if multi else b.side, b.layer)
    else:
        nodes = b.nodes
    m.prescribe(nodes, b.components, (b.history.times, b.history.values))


def _fix_selection(m, b):
    """[[bc]] type = "fix_all" / "fix_boundary": every control point, or those on the four sides."""
    nodes = np.arange(m.disc.n_nodes) if isinstance(b, FixAll) else m.boundary_nodes()
    m.fix_nodes(nodes, b.components, b.value)


def _fix_pole(m, side, b):
    """[[bc]] type = "fix_pole": components of the centre node and of the first ring around a
    collapsed side; no_spin fixes y of the ring node with the largest x (docs/scenarios.md)."""
    centre, ring = m.pole_nodes(side)
    if b.centre:
        m.fix_nodes(centre, b.centre)
    if b.ring:
        m.fix_nodes(ring, b.ring)
    if b.no_spin:
        m.fix_nodes([ring[np.argmax(m.disc.X[ring, 0])]], "y")


def side_elements(surface, sides, rows=1):
    """Elements (e = eu * E_v + ev) within `rows` element rows of each of `sides` of a patch
    (a pressure on the rows along an edge, F6)."""
    Eu, Ev = surface.n_elements
    eu, ev = np.divmod(np.arange(Eu * Ev), Ev)
    near = {"u0": eu < rows, "u1": eu >= Eu - rows, "v0": ev < rows, "v1": ev >= Ev - rows}
    return np.nonzero(np.logical_or.reduce([near[s] for s in sides]))[0]


def monitor_function(scn, m):
    """[output].monitor of a scenario on its model m: a function (state x, reactions R) ->
    (displacement component at the monitor point [mm], that component of the support
    reaction [N] summed over the monitored supports' control points, or over every control
    point without `supports`); the reaction at a constrained dof is its residual entry (F6)."""
    mon = scn.output.monitor
    c = "xyz".index(mon.component)
    multi = is_multi_patch(scn)
    where = {"patch": mon.patch or 0} if multi else {}
    u, v = (np.array([a]) for a in mon.point)
    n_cp = m.n_cp if multi else m.disc.n_nodes
    nodes = np.arange(n_cp)
    if mon.supports is not None:
        nodes = np.unique(np.concatenate([m.side_nodes((sup.patch or 0, sup.side) if multi else sup.side, layer)
                                          for sup in mon.supports for layer in range(sup.layers)]))

    def monitor(x, reactions):
        """(u_c at the point, F_c over the supports) of state x and its reactions."""
        x = np.asarray(x)
        d = m.displacement_at(x[:, :3], u, v, **where)[0, c]
        return float(d), float(np.asarray(reactions).reshape(-1, m.block)[nodes, c].sum())

    return monitor


def newton_options(scn):
    """NewtonOptions from [solver]: the program's default options (TransientOptions().newton for
    a gel run, NewtonOptions() for a static one) with the settings the file gives; None when it
    gives none (the solver's own defaults)."""
    from dataclasses import replace

    from solvers.newton import NewtonOptions
    from solvers.transient import TransientOptions

    sv = scn.solver
    given = {k: v for k, v in (("rtol", sv.newton_rtol), ("max_iter", sv.newton_max_iter)) if v is not None}
    if sv.line_search:
        given["line_search"] = True
    if not given:
        return None
    base = TransientOptions().newton if isinstance(scn, GelScenario) else NewtonOptions()
    return replace(base, **given)


def transient_arguments(scn):
    """Keyword arguments of solvers.transient.solve_transient for a gel scenario (F8, F8.1)."""
    tp = scn.time
    return dict(t_end=tp.t_end, output_times=tp.output_times or [tp.t_end], dt0=tp.dt0, dt_min=tp.dt_min,
                dt_max=tp.dt_max, grow=tp.grow, easy_iterations=tp.easy_iterations, rtol_time=tp.rtol_time,
                linear_solver=scn.solver.linear, newton=newton_options(scn), predictor=scn.solver.predictor)
