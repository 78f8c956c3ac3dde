"""Scenario files (TOML) -> validated scenarios -> models -> runs (issue 5; docs/scenarios.md).

    from gelkernels.scenario import load_scenario, run, with_overrides
    scn = load_scenario("examples/scenarios/seed_9_1.toml")
    out = run(scn, backend="warp", results="out/s.h5")
"""
from .build import build_model, material_fields, transient_arguments
from .run import RestartError, RunOutcome, results_path, run
from gelkernels.units import UNITS

from .schema import (GelScenario, ScenarioError, ShellScenario, load_scenario, parse_scenario,
                     with_overrides)
from .shipped import shipped_scenario
from .surface import build_surface
from .sweep import expand_sweep, run_sweep

__all__ = ["UNITS", "GelScenario", "ShellScenario", "ScenarioError", "RestartError", "RunOutcome",
           "load_scenario", "parse_scenario", "with_overrides", "build_model", "material_fields", "build_surface",
           "transient_arguments", "run", "results_path", "expand_sweep", "run_sweep", "shipped_scenario"]
