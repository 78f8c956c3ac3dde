"""The backend-neutral kernel language and its translator (docs/architecture.md, "Kernels: one
source, two backends").

The physics kernels (point laws, thickness integration, local phi solve, shell and gel elements,
surface loads) are written ONCE, in the modules of this package, in a small subset of Python that
both Taichi and Warp accept after a few mechanical rewrites.  At first use, `translate` rewrites
a module's text for one backend and `build_namespace` executes it, so both backends run the same
lines.  The rewrites keep every line where it was: a traceback or a compiler message from a
generated kernel names the neutral file (with the backend in brackets) and the line number of
the neutral source, which `linecache` serves.

The vocabulary, which the neutral modules import from here so that they also import as plain
Python (nothing in them runs then):

* decorators ``@func`` (a device function) and ``@kernel`` (a launchable kernel whose body is
  a docstring and one loop ``for i, j in grid(n_i, n_j):``; the loop bounds are expressions of
  the kernel's arguments, evaluated by the launcher, so callers never pass launch dimensions);
  a kernel's thread does an element's or a point's work (thousands of operations), so a backend
  may hand its CPU threads one grid item at a time (the dialect's `item_grid`); a
  ``@light_kernel`` (a few operations per thread: the ordered sums of gather.py) keeps the
  backend's default chunking of its grid;
* the types of `TYPES` (vectors, matrices, arrays; ``mat33()`` is the zero matrix) and the
  scalars ``f64`` and ``int``;
* the functions of `FUNCTIONS` (``cross``, ``dot``, ``length``, ``outer``, ``transpose``,
  ``log``, ``pow``, ``sqrt``, ``abs``, ``min``, ``max``, ``atomic_add(array, index, value)``);
* ``for i in range(n)`` with ``n`` a literal or a module constant is unrolled on both backends;
  any other bound gives a run-time loop; ``for i in loop(n)`` is a run-time loop whatever ``n``
  (Taichi compiles its body once: for a large body, a call of a large function, that would
  otherwise be copied n times; Warp may still unroll it), except that a constant n = 1 is
  unrolled (one pass);
* module-level ``NAME = <number>`` constants (the packed layouts in `layout`);
* no tuple assignment (except in ``grid``), one ``return`` per function at its end, float
  literals for float arithmetic (``2.0 * x``, never ``2 * x``).

What each backend needs beyond that is a `Dialect` (backends/taichi/dialect.py,
backends/warp/dialect.py): its decorators, types and functions, and which rewrites it wants.
"""
from __future__ import annotations

import ast
import linecache
import os
from pathlib import Path

from ..backends.dialect import Dialect  # noqa: F401  (re-exported: the translator's input)
from . import layout

# --- the vocabulary, as plain-Python placeholders (the neutral modules import these) ---------



def kernel_types(layers):
    """name -> ("vector", n) | ("matrix", (n, m)) | ("array", (dtype, ndim)): one table for both
    backends, for a kernel set of `layers` layers through the thickness (FORMULATION F4.1): the
    packed derivatives in (q, phi_0..phi_{L-1}) `qmat` ((1 + 6 + L) x (6 + L)), the layers'
    parameter rows `layprm` (L x NPRM), L-vectors and L x L matrices of the local solve
    (`layvec`, `laymat`), the solve's result `solvec` (phi_0..phi_{L-1}, iterations, ok), the
    layers' phi-derivatives of the metric `lay3` (L x 3) and of phi by q `lay6` (L x 6), the
    per-layer thickness geometry `laygeo` (L x (NLG + L)) and the sensitivities' slot table `slotmat`."""
    nq = layout.NQS + layers
    return {
        "vec2": ("vector", 2), "vec3": ("vector", 3), "vec4": ("vector", 4), "vec6": ("vector", 6),
        "mat25": ("matrix", (2, 5)), "mat33": ("matrix", (3, 3)), "mat43": ("matrix", (4, 3)),
        "mat53": ("matrix", (5, 3)), "mat54": ("matrix", (5, 4)), "mat63": ("matrix", (6, 3)),
        "qmat": ("matrix", (1 + nq, nq)), "slotmat": ("matrix", (layout.NPRM, 9)),
        "framemat": ("matrix", (layout.NPF, 3)),
        "layvec": ("vector", layers), "laymat": ("matrix", (layers, layers)), "solvec": ("vector", layers + 2),
        "layprm": ("matrix", (layers, layout.NPRM)), "lay3": ("matrix", (layers, 3)),
        "lay6": ("matrix", (layers, 6)), "laygeo": ("matrix", (layers, layout.NLG + layers)),
        "nd1": ("array", ("f64", 1)), "nd2": ("array", ("f64", 2)), "nd3": ("array", ("f64", 3)),
        "prmvec": ("vector", layout.NPRM),
        "nd4": ("array", ("f64", 4)),
        "ni1": ("array", ("i32", 1)), "ni2": ("array", ("i32", 2)), "ni3": ("array", ("i32", 3)),
    }


#: the types of a one-layer kernel set (kernel_types(1))
TYPES = kernel_types(1)
FUNCTIONS = ("cross", "dot", "length", "outer", "transpose", "log", "exp", "pow", "sqrt", "abs",
             "min", "max", "atomic_add")


def func(f):
    """Marks a device function (identity in plain Python)."""
    return f


def kernel(f):
    """Marks a kernel (identity in plain Python)."""
    return f


def light_kernel(f):
    """Marks a kernel whose threads do a few operations each (identity in plain Python)."""
    return f


KERNEL_DECORATORS = ("kernel", "light_kernel")


def loop(n):
    """A run-time loop over range(n), never unrolled by the translator (plain Python: range)."""
    return range(n)


def grid(*bounds):
    """The kernel's thread grid (plain Python: the full index range)."""
    import itertools
    return itertools.product(*(range(b) for b in bounds))


f64 = float
law = law_domain = None          # bindings: the point law a kernel set is built over
NL = 1                           # binding: the number of layers a kernel set is built for
vec2 = vec3 = vec4 = vec6 = prmvec = layvec = solvec = None
mat25 = mat33 = mat43 = mat53 = mat54 = mat63 = qmat = slotmat = framemat = None
laymat = layprm = lay3 = lay6 = laygeo = None
nd1 = nd2 = nd3 = nd4 = ni1 = ni2 = ni3 = None
cross = dot = length = outer = transpose = log = exp = sqrt = atomic_add = None
pow, abs, min, max = pow, abs, min, max   # re-exported so the neutral modules can import them


# --- the translator ---------------------------------------------------------------------------

class _Edits:
    """Byte-offset edits on a source's lines, applied from the end so offsets stay valid."""

    def __init__(self, text):
        self.lines = [ln.encode() for ln in text.splitlines(keepends=True)]
        self.ops = []                     # (line0, col, end_col, depth, replacement bytes)

    def replace(self, line, col, end_col, text, depth=1):
        self.ops.append((line - 1, col, end_col, depth, text.encode()))

    def insert(self, line, col, text, depth=1):
        """Insert at (line, col); of two insertions at one place the shallower one ends up first."""
        self.replace(line, col, col, text, depth)

    def apply(self):
        lines = list(self.lines)
        for ln, c0, c1, _, txt in sorted(self.ops, key=lambda o: (o[0], o[1], o[2], o[3]), reverse=True):
            b = lines[ln]
            lines[ln] = b[:c0] + txt + b[c1:]
        return [ln.decode() for ln in lines]


def _is_name(node, name):
    return isinstance(node, ast.Name) and node.id == name


def _constants(tree, known):
    """Module-level integer/float constants of a neutral module (NAME = number or expression of
    known constants), added to `known`."""
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            try:
                val = eval(compile(ast.Expression(node.value), "<const>", "eval"), {"__builtins__": {}}, dict(known))
            except Exception:
                continue
            if isinstance(val, (int, float)) and not isinstance(val, bool):
                known[node.targets[0].id] = val
    return known


def _static_bound(call, known):
    """True when a range(...) call has bounds fixed at translation time."""
    try:
        vals = [eval(compile(ast.Expression(a), "<range>", "eval"), {"__builtins__": {}}, dict(known))
                for a in call.args]
    except Exception:
        return False
    return all(isinstance(v, int) for v in vals)


def _bound_value(call, known):
    """The bound of a one-argument range/loop call when fixed at translation time, else None."""
    if len(call.args) != 1 or not _static_bound(call, known):
        return None
    return eval(compile(ast.Expression(call.args[0]), "<range>", "eval"), {"__builtins__": {}}, dict(known))


def translate(text, dialect, known=None):
    """Rewrite neutral kernel source `text` for `dialect`, line for line (same line numbers).

    `known` holds the integer constants of modules translated before (loop bounds); this
    module's own constants are added to it."""
    known = {} if known is None else known
    tree = ast.parse(text)
    _constants(tree, known)
    ed = _Edits(text)
    blank = set()
    parents = {}
    for node in ast.walk(tree):
        for ch in ast.iter_child_nodes(node):
            parents[ch] = node
    # imports: blanked (the namespace supplies every name)
    for node in tree.body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            blank.update(range(node.lineno - 1, node.end_lineno))
    # module constants
    for node in tree.body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name) \
                and node.targets[0].id in known:
            pre, post = dialect.constant(known[node.targets[0].id])
            if pre or post:
                v = node.value
                ed.insert(v.lineno, v.col_offset, pre, depth=0)
                ed.insert(v.end_lineno, v.end_col_offset, post, depth=0)
    dedent = []                       # (first, last) line ranges to move out one level (tid grids)
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                if isinstance(dec, ast.Name) and dec.id in ("func",) + KERNEL_DECORATORS:
                    ed.replace(dec.lineno, dec.col_offset, dec.end_col_offset,
                               dialect.decorators["kernel" if dec.id in KERNEL_DECORATORS else dec.id])
            if _is_kernel(node):
                _kernel_grid(node, dialect, ed, dedent)
        elif isinstance(node, ast.For) and isinstance(node.iter, ast.Call) and _is_name(node.iter.func, "loop"):
            f = node.iter.func
            ed.replace(f.lineno, f.col_offset, f.end_col_offset, "range")
            if dialect.static_ranges and _bound_value(node.iter, known) == 1:      # one pass: nothing to copy
                ed.insert(f.lineno, f.col_offset, "ti.static(")
                ed.insert(node.iter.end_lineno, node.iter.end_col_offset, ")")
        elif isinstance(node, ast.For) and isinstance(node.iter, ast.Call) and _is_name(node.iter.func, "range"):
            if dialect.static_ranges and _static_bound(node.iter, known):
                it = node.iter
                ed.insert(it.lineno, it.col_offset, "ti.static(")
                ed.insert(it.end_lineno, it.end_col_offset, ")")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            name = node.func.id
            if name in TYPES and not node.args and dialect.zero_arg is not None:
                ed.insert(node.end_lineno, node.end_col_offset - 1, dialect.zero_arg)
            elif name == "atomic_add" and dialect.atomic_style == "ref":
                arr, idx, val = node.args
                ed.replace(node.func.lineno, node.func.col_offset, node.func.end_col_offset, "ti.atomic_add")
                ed.replace(arr.end_lineno, arr.end_col_offset, idx.col_offset, "[")
                ed.insert(idx.end_lineno, idx.end_col_offset, "]")
        elif dialect.wrap_literals and isinstance(node, ast.Constant) and not isinstance(node.value, bool):
            par = parents.get(node)
            if isinstance(node.value, float):
                ed.insert(node.lineno, node.col_offset, "f64(")
                ed.insert(node.end_lineno, node.end_col_offset, ")")
            elif isinstance(node.value, int) and isinstance(par, ast.Assign) and par.value is node \
                    and not isinstance(parents.get(par), ast.Module):
                ed.insert(node.lineno, node.col_offset, "int(")
                ed.insert(node.end_lineno, node.end_col_offset, ")")
    lines = ed.apply()
    for i in blank:
        lines[i] = "\n"
    for first, last in dedent:
        for i in range(first, last + 1):
            if lines[i].startswith("    "):
                lines[i] = lines[i][4:]
    return "".join(lines)


def _is_kernel(fn):
    """True for a function decorated @kernel or @light_kernel."""
    return any(isinstance(d, ast.Name) and d.id in KERNEL_DECORATORS for d in fn.decorator_list)


def _kernel_grid(fn, dialect, ed, dedent):
    """A kernel's body is a docstring and one `for idx in grid(bounds):` loop; the dialect's
    `item_grid` statement (a @kernel's, not a @light_kernel's) goes after the docstring, on its
    last line, so that the lines keep their numbers."""
    doc = fn.body[0] if fn.body and isinstance(fn.body[0], ast.Expr) and isinstance(fn.body[0].value, ast.Constant) \
        and isinstance(fn.body[0].value.value, str) else None
    loop = fn.body[1] if doc is not None and len(fn.body) == 2 else None
    if not (isinstance(loop, ast.For) and isinstance(loop.iter, ast.Call) and _is_name(loop.iter.func, "grid")):
        raise SyntaxError(f"kernel {fn.name} (line {fn.lineno}): the body must be a docstring and one "
                          "`for ... in grid(...)` loop")
    if dialect.item_grid and any(_is_name(d, "kernel") for d in fn.decorator_list):
        ed.insert(doc.end_lineno, doc.end_col_offset, f"; {dialect.item_grid}")
    if dialect.grid_style == "ndrange":
        g = loop.iter.func
        ed.replace(g.lineno, g.col_offset, g.end_col_offset, "ti.ndrange")
    else:
        t = loop.target
        tgt = ", ".join(ast.unparse(v) for v in t.elts) if isinstance(t, ast.Tuple) else ast.unparse(t)
        if loop.lineno != loop.iter.end_lineno:
            raise SyntaxError(f"kernel {fn.name}: keep the grid loop header on one line")
        ed.replace(loop.lineno, loop.col_offset, loop.iter.end_col_offset + 1, f"{tgt} = wp.tid()")
        dedent.append((loop.body[0].lineno - 1, loop.end_lineno - 1))


def kernel_grid(fn_source_tree):
    """(argument names, grid bound expressions) of every kernel of a neutral module tree."""
    out = {}
    for node in fn_source_tree.body:
        if isinstance(node, ast.FunctionDef) and _is_kernel(node):
            loop = [s for s in node.body if isinstance(s, ast.For)][0]
            out[node.name] = ([a.arg for a in node.args.args],
                              [compile(ast.Expression(b), f"<grid of {node.name}>", "eval") for b in loop.iter.args])
    return out


HERE = Path(__file__).resolve().parent


def run_module(ns, path, text, dialect, known, tag):
    """Translate one neutral module `text` (file `path`) for `dialect` and execute it into the
    namespace `ns`; the translated lines are served to tracebacks and to the backends' source
    readers under the name '<path> [<backend>]'.  Returns its kernels' (arg names, grid bounds)."""
    code_text = translate(text, dialect, known)
    fname = f"{path} [{dialect.name}]"
    linecache.cache[fname] = (len(code_text), None, code_text.splitlines(keepends=True), fname)
    dump = os.environ.get("GELSHELL_KERNEL_SOURCE_DIR")
    if dump:
        Path(dump).mkdir(parents=True, exist_ok=True)
        (Path(dump) / f"{dialect.name}_{tag}_{Path(path).stem}.py").write_text(code_text)
    exec(compile(code_text, fname, "exec", dont_inherit=True), ns)
    return kernel_grid(ast.parse(text))


def build_namespace(modules, dialect, aliases, tag, layers=1):
    """Translate the neutral `modules` (names of files in this package, in dependency order) for
    `dialect` and execute them into one namespace; `aliases` bind names to functions defined by
    the modules (e.g. ``law -> "gel_law"``: the point law a kernel set is built over) as soon as
    they exist.  `layers` binds the constant NL (layers through the thickness, FORMULATION F4.1)
    and sizes the layer types (kernel_types).  `tag` names the namespace (Warp groups functions
    into modules by it).  Returns (namespace, {kernel name: (arg names, grid bounds)})."""
    ns = dialect.namespace(kernel_types(layers))
    ns["__name__"] = f"gelkernels.kernels._{dialect.name}_{tag}"
    pre, post = dialect.constant(layers)
    ns["NL"] = eval(f"{pre}{int(layers)}{post}", ns)
    known = {"NL": int(layers)}
    grids = {}
    for mod in modules:
        path = HERE / f"{mod}.py"
        grids.update(run_module(ns, path, path.read_text(), dialect, known, tag))
        for name, target in aliases.items():
            if target in ns:
                ns[name] = ns[target]
    return ns, grids
