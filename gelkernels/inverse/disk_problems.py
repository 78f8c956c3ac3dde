"""Forward problems of the seed disk examples 9.4 and 9.5 (seed paper sections 9.4, 9.5;
FORMULATION F10): the shipped scenarios examples/scenarios/seed_9_4.toml and seed_9_5.toml
(the one source of the cases, issue 12) as inverse builders; examples/seed_9_4_disk.py and
examples/seed_9_5_composite.py load them too.

Design-variable paths (internal units, F1), besides the generic gel paths of problems.py
(model.mu0, model.mu_i, model.phi0, model.t_d, material.*; no bc.* paths, the disks' sides are
(patch, side) pairs):

  seed_9_4   load.u   end value [mm] of the prescribed vertical centre displacement
                      u_A(t) = u min(t, t_ramp) / t_ramp (the [[bc]] type = "prescribe"
                      history), in [0, radius)
  seed_9_5   load.q   lateral follower pressure [N/mm^2] on the inner disk (the magnitude of
                      [[loads.pressure]] value, which points up), ramped linearly over the first
                      `ramp` seconds, in [0, 1]

Both builders are registered in problems.BUILDERS when this module is imported (the package
gelkernels.inverse imports it, so spawned workers find the names).
"""
import math

from .problems import PATH_RANGES, register_builder, seed_scenario

LOAD_RANGES = {
    "seed_9_4": {"load.u": (0.0, None, True, False)},        # upper: the disk radius (option)
    "seed_9_5": {"load.q": (0.0, 1.0, True, True)},
}


def _disk_range(name, path, radius=10.0):
    """(lower, upper, lower closed, upper closed) of `path` for builder `name`; ValueError naming
    the path and the known paths when the builder does not understand it."""
    if path in PATH_RANGES:
        return PATH_RANGES[path]
    loads = LOAD_RANGES[name]
    if path in loads:
        lo, up, lc, uc = loads[path]
        return (lo, float(radius) if up is None else up, lc, uc)
    raise ValueError(f"unknown design-variable path {path!r} of problem {name}; known: "
                     f"{sorted(PATH_RANGES) + sorted(loads)}")


def seed_9_4_path_range(path, radius=10.0, **_options):
    """Admissible range of a seed_9_4 design path (module docstring)."""
    return _disk_range("seed_9_4", path, radius)


def seed_9_5_path_range(path, **_options):
    """Admissible range of a seed_9_5 design path (module docstring)."""
    return _disk_range("seed_9_5", path)


def _check(name, values, radius=10.0):
    """Validate every value against its path's range before anything is built; returns the
    values as floats.  ValueError naming the path otherwise."""
    out = {}
    for path, v in dict(values or {}).items():
        lo, up, lc, uc = _disk_range(name, path, radius)
        try:
            v = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: need a number, got {v!r}") from None
        ok = math.isfinite(v) and (v >= lo if lc else v > lo) and (v <= up if uc else v < up)
        if not ok:
            raise ValueError(f"{path} = {v!r} outside its admissible range "
                             f"{'[' if lc else '('}{lo:g}, {up:g}{']' if uc else ')'}")
        out[path] = v
    if "model.mu_i" in out and "model.phi0" in out:
        raise ValueError("model.mu_i and model.phi0 both fix the initial state; give one of them")
    return out


def _index(d, table, kind):
    """Index of the first entry of list `table` of scenario dict d whose type is `kind`."""
    return next(k for k, b in enumerate(d[table]) if b.get("type") == kind)


def seed_9_4_scenario(values=None, n=None, t_ramp=None, radius=None):
    """The seed 9.4 scenario (examples/scenarios/seed_9_4.toml) with the design values applied
    (load.u: the end value of the centre's prescribed history) and, when given, n x n elements,
    the ramp time t_ramp [s] and the (dry) radius [mm]; validated."""
    from gelkernels.scenario import load_scenario, shipped_scenario

    d = load_scenario(shipped_scenario("seed_9_4")).to_dict()
    v = _check("seed_9_4", values, d["geometry"]["radius"] if radius is None else radius)
    k = _index(d, "bc", "prescribe")
    (t0, t1), (u0, u1) = d["bc"][k]["history"]["times"], d["bc"][k]["history"]["values"]
    over = {f"bc.{k}.history": {"times": [t0, t1 if t_ramp is None else float(t_ramp)],
                                "values": [u0, v.pop("load.u", u1)]}}
    if n is not None:
        over["mesh.elements"] = [int(n), int(n)]
    if radius is not None:
        over["geometry.radius"] = float(radius)
    return seed_scenario("seed_9_4", v, over)


def build_seed_9_4(values=None, backend=None, threads=None, n=None, t_ramp=None, radius=None, device=None):
    """Seed 9.4 (section 9.4; examples/scenarios/seed_9_4.toml): the clamped disk in the solvent
    whose centre and first ring are lifted by u_A(t) = u min(t, t_ramp) / t_ramp (u = load.u),
    on n x n elements (default the file's 16 x 16, t_ramp 1 h, radius 10 mm)."""
    from gelkernels.scenario import build_model

    from .problems import _spec

    return build_model(seed_9_4_scenario(values, n, t_ramp, radius), backend=_spec(backend, device), threads=threads)


def seed_9_5_scenario(values=None, n_u=None, n_v=None, ramp=None):
    """The seed 9.5 scenario (examples/scenarios/seed_9_5.toml) with the design values applied
    (load.q: the magnitude of the inner-disk pressure) and, when given, n_u circumferential
    elements per patch, n_v = (inner disk, ring, ring) radial elements and the ramp time [s] of
    the pressure; validated."""
    from gelkernels.scenario import load_scenario, shipped_scenario

    d = load_scenario(shipped_scenario("seed_9_5")).to_dict()
    v = _check("seed_9_5", values)
    pr = d["loads"]["pressure"][0]
    over = {}
    if "load.q" in v:
        over["loads.pressure.0.value"] = math.copysign(v.pop("load.q"), pr["value"])
    if ramp is not None:
        over["loads.pressure.0.history.times"] = [pr["history"]["times"][0], float(ramp)]
    if n_u is not None or n_v is not None:
        patches = d["geometry"]["patches"]
        per = [p.get("elements") or d["mesh"]["elements"] for p in patches]
        rings = [int(k) for k in n_v] if n_v is not None else None
        if rings is not None and len(rings) != 3:
            raise ValueError(f"seed_9_5: n_v needs three radial counts (inner disk, two rings), got {n_v!r}")
        for k, (eu, ev) in enumerate(per):
            over[f"geometry.patches.{k}.elements"] = [eu if n_u is None else int(n_u),
                                                      ev if rings is None else rings[k // 3]]
    return seed_scenario("seed_9_5", v, over)


def build_seed_9_5(values=None, backend=None, threads=None, n_u=None, n_v=None, ramp=None, device=None):
    """Seed 9.5 (section 9.5; examples/scenarios/seed_9_5.toml): the nine-patch composite disk,
    clamped and in the solvent at its outer edge, under the follower pressure q = load.q on the
    inner disk ramped over `ramp` seconds (default the file's: 6 x (4, 3, 3) elements per
    sector, q = 5e-3 N/mm^2, 600 s)."""
    from gelkernels.scenario import build_model

    from .problems import _spec

    return build_model(seed_9_5_scenario(values, n_u, n_v, ramp), backend=_spec(backend, device), threads=threads)


register_builder("seed_9_4", build_seed_9_4, seed_9_4_path_range)
register_builder("seed_9_5", build_seed_9_5, seed_9_5_path_range)
