"""The scenario files shipped with the repository (examples/scenarios/*.toml): the one source of
the seed paper's cases 9.1-9.5 (issue 12), which the inverse builders and the example scripts
load instead of restating geometry, material, boundary conditions, loads and time program.
"""
from pathlib import Path

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "examples" / "scenarios"


def shipped_scenario(name):
    """Path of the shipped scenario `name` (e.g. "seed_9_1", the seed cases with the sizes of
    FORMULATION F9.7): examples/scenarios/<name>.toml of
    the source tree this package runs from; FileNotFoundError naming the path when it is not
    there (an installation without the repository's examples/)."""
    path = SCENARIO_DIR / f"{name}.toml"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the shipped scenario {name!r} is missing (it is read from the "
                                "repository's examples/scenarios; run from a source checkout)")
    return str(path)
