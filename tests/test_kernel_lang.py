"""The backend-neutral kernel language (gelkernels/kernels/lang.py): translation keeps every line
where it was, and an error in a kernel is reported at the neutral file's line on both backends."""
import ast

import numpy as np
import pytest

from gelkernels.backends import get_backend
from gelkernels.kernels import LOAD_MODULES, MODULES
from gelkernels.kernels.lang import HERE, TYPES, _constants, run_module, translate

BROKEN = '''from .lang import f64, func, grid, kernel, nd1


@func
def twice(v: f64) -> f64:
    return 2.0 * v + undefined_name


@kernel
def k(a: nd1):
    """Doubles a."""
    for i in grid(a.shape[0]):
        a[i] = twice(a[i])
'''


def _defs(text):
    return {n.name: n.lineno for n in ast.walk(ast.parse(text)) if isinstance(n, ast.FunctionDef)}


@pytest.mark.parametrize("spec", ["taichi:cpu", "warp:cpu"])
def test_translation_keeps_lines(spec):
    """Same line count and every function at the line where the neutral source defines it."""
    dialect = get_backend(spec).dialect
    known = {}
    for mod in dict.fromkeys(MODULES + LOAD_MODULES):
        text = (HERE / f"{mod}.py").read_text()
        out = translate(text, dialect, dict(known))
        _constants(ast.parse(text), known)
        assert out.count("\n") == text.count("\n"), mod
        assert _defs(out) == _defs(text), mod


def test_translations_differ_only_in_spelling():
    """The Taichi and Warp texts of a module are rewrites of one source: stripping the backend
    spellings leaves the same statements."""
    import re
    known_t, known_w = {}, {}
    strip = [(r"ti\.static\((range\([^()]*\))\)", r"\1"), (r"f64\(([-+0-9.e]+)\)", r"\1"), (r"int\((\d+)\)", r"\1"),
             (r"wp\.constant\((.*)\)$", r"\1"), (r"ti\.atomic_add\((\w+)\[(.*)\], ", r"atomic_add(\1, \2, "),
             (r"\b(ti|wp)\.(func|kernel)\b.*$", "DECORATOR"), (r"\(0\.0\)", "()"),
             (r"^for (.*) in ti\.ndrange\(.*\):$", r"GRID \1"), (r"^(.*) = wp\.tid\(\)$", r"GRID \1"),
             (r"; ti\.loop_config\(block_dim=ITEM_GRAIN\)$", "")]
    for mod in ("point_laws", "thickness", "local_solve", "element", "gel"):
        text = (HERE / f"{mod}.py").read_text()
        t = translate(text, get_backend("taichi:cpu").dialect, known_t).splitlines()
        w = translate(text, get_backend("warp:cpu").dialect, known_w).splitlines()
        for a, b in zip(t, w):
            for pat, rep in strip:
                a, b = re.sub(pat, rep, a.strip()), re.sub(pat, rep, b.strip())
            assert a == b, f"{mod}: {a!r} vs {b!r}"


def test_item_grid_for_kernels_not_light_kernels():
    """Taichi hands its CPU threads one grid item at a time in a @kernel (an element's or a
    point's work: a colour of 22 elements ran on one of 2 threads before, docs/performance.md, "CPU
    threads") and keeps its default chunks in a @light_kernel (the gathers); Warp's text has no
    such statement.  Every kernel of the shipped modules has the docstring the statement follows."""
    dialect = get_backend("taichi:cpu").dialect
    known = {}
    for mod in dict.fromkeys(MODULES + LOAD_MODULES):
        text = (HERE / f"{mod}.py").read_text()
        out = translate(text, dialect, known).splitlines()
        tree = ast.parse(text)
        for fn in (n for n in tree.body if isinstance(n, ast.FunctionDef)):
            decs = {d.id for d in fn.decorator_list if isinstance(d, ast.Name)}
            if not decs & {"kernel", "light_kernel"}:
                continue
            doc_end = fn.body[0].end_lineno
            has = out[doc_end - 1].endswith("; ti.loop_config(block_dim=ITEM_GRAIN)")
            assert has == ("kernel" in decs), f"{mod}.{fn.name}"
        assert "loop_config" not in translate(text, get_backend("warp:cpu").dialect, dict(known))
    assert get_backend("taichi:cpu").dialect.namespace(dict(TYPES))["ITEM_GRAIN"] == 1


def test_kernel_needs_a_docstring():
    with pytest.raises(SyntaxError, match="must be a docstring and one"):
        translate(BROKEN.replace('    """Doubles a."""\n', ""), get_backend("taichi:cpu").dialect, {})


@pytest.mark.parametrize("spec", ["taichi:cpu", "warp:cpu"])
def test_errors_name_the_neutral_line(spec):
    b = get_backend(spec)
    ns = b.dialect.namespace(dict(TYPES))
    ns["__name__"] = f"gelkernels.kernels._test_{b.name}"
    run_module(ns, "/virtual/broken.py", BROKEN, b.dialect, {}, "test")
    with pytest.raises(Exception) as info:
        b.launch(ns["k"], (3,), [b.array(np.ones(3))])
        b.synchronize()
    msg = str(info.value)
    assert f"/virtual/broken.py [{b.name}]" in msg and "undefined_name" in msg
    assert ("line 6" in msg) or ("]:6" in msg)


LOOPS = '''from .lang import NL, func, loop, nd1


@func
def total(a: nd1) -> f64:
    s = 0.0
    for i in range(NL):
        s += a[i]
    for j in loop(NL):
        s += a[j]
    for k in loop(1):
        s += a[k]
    return s
'''


@pytest.mark.parametrize("spec", ["taichi:cpu", "warp:cpu"])
def test_loop_is_a_run_time_loop(spec):
    """range with a constant bound is unrolled on Taichi (ti.static), loop(n) is not (one copy of
    its body), except loop(1); Warp's loops are all plain range loops."""
    dialect = get_backend(spec).dialect
    lines = [ln.strip() for ln in translate(LOOPS, dialect, {"NL": 3}).splitlines() if ln.strip().startswith("for")]
    if spec.startswith("taichi"):
        assert lines == ["for i in ti.static(range(NL)):", "for j in range(NL):", "for k in ti.static(range(1)):"]
    else:
        assert lines == ["for i in range(NL):", "for j in range(NL):", "for k in range(1):"]
