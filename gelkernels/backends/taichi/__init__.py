"""The Taichi backend (backend.py, dialect.py).  Taichi is imported here, once, with its banner
logged instead of printed (backends/banner.py)."""
from ..banner import framework_output

with framework_output("taichi"):
    import taichi  # noqa: F401
