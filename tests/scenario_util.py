"""Helpers for the scenario tests: a minimal TOML writer for scenario dicts (inline tables)."""
import json
import math
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "tests" / "scenarios" / "small_sheet.toml"
EXAMPLES = ROOT / "examples" / "scenarios"


def load_dict(path):
    with open(path, "rb") as f:
        return tomllib.load(f)


def _key(k):
    """A TOML key: bare when it can be, else quoted (a dotted path such as "gel.mu0")."""
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(d):
    """TOML text of a scenario dict (top-level keys, everything nested as inline values)."""
    return "\n".join(f"{k} = {_value(v)}" for k, v in d.items()) + "\n"


def write(d, path):
    Path(path).write_text(to_toml(d))
    return path
