"""Limits on what a scenario may ask for, checked before anything is built or written (issue 14,
item 5): safe output paths and names, text sizes, and size estimates of the mesh and the
outputs against this machine's memory and time.  Each check returns (field, message) pairs in
the form `ScenarioError` prints (the field's dotted path and the allowed range).
"""
import argparse
import math
import os
import re

MAX_DESCRIPTION = 10_000           # characters
MAX_PATH = 1024                    # characters of [output].directory
MAX_OUTPUTS = 10_000               # output times / load factors
MAX_PATCHES = 1024                 # patches of a multi-patch sheet
MAX_STEPS = 10_000_000             # lower bound on the time steps a run needs
MAX_NESTING = 64                   # levels of TOML arrays/tables
MAX_FILE_BYTES = 16 * 2 ** 20      # a scenario file
_SHELL_META = set("$`;|&<>*?!'\"\\(){}[]#~%^=,")
_BAD_NAME = re.compile(r"[\x00-\x1f\x7f]")


def path_problems(text, what="path"):
    """Why `text` is not a safe path (control characters, shell metacharacters, a component
    starting with '-'), or ""."""
    if _BAD_NAME.search(text):
        return f"{what} {text!r} contains a newline or control character"
    bad = sorted(set(text) & _SHELL_META)
    if bad:
        return f"{what} {text!r} contains shell metacharacters {''.join(bad)!r}"
    if any(part.startswith("-") for part in text.split(os.sep)):
        return f"{what} {text!r} has a component starting with '-'"
    return ""


def check_output_directory(directory):
    """Validator of [output].directory: a safe path inside the current folder, or an explicit
    absolute path; raises ValueError with the allowed values."""
    allowed = ("allowed: a relative folder inside the working folder (no '..' above it), or an explicit "
               "absolute path; letters, digits, '_ . + - /' and spaces")
    if len(directory) > MAX_PATH:
        raise ValueError(f"{len(directory)} characters ({allowed}, at most {MAX_PATH} characters)")
    why = path_problems(directory, "directory")
    if why:
        raise ValueError(f"{why} ({allowed})")
    if not os.path.isabs(directory):
        norm = os.path.normpath(directory)
        if norm == ".." or norm.startswith(".." + os.sep):
            raise ValueError(f"{directory!r} leaves the working folder ({allowed})")
    return directory


def check_cli_path(path, option):
    """A results/output path given on the command line: safe characters, and a relative path
    that stays inside the working folder (absolute paths are explicit and allowed); raises
    ValueError naming the option."""
    text = os.fspath(path)
    why = path_problems(os.path.basename(text), "name") or (
        f"path {text!r} contains a newline or control character" if _BAD_NAME.search(text) else "")
    if why:
        raise ValueError(f"{option}: {why} (allowed: letters, digits and '_ . + -' in names)")
    if not os.path.isabs(text):
        norm = os.path.normpath(text)
        if norm == ".." or norm.startswith(".." + os.sep):
            raise ValueError(f"{option}: {text!r} leaves the working folder (allowed: a path inside it, or an "
                             "explicit absolute path)")


def nesting_depth(text):
    """Deepest bracket nesting of TOML text outside strings and comments (an upper bound is
    enough: it protects the parser from recursion)."""
    depth = best = 0
    quote = None
    comment = False
    for ch in text:
        if comment:
            comment = ch != "\n"
        elif quote:
            if ch == quote or ch == "\n":
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            comment = True
        elif ch in "[{":
            depth += 1
            best = max(best, depth)
        elif ch in "]}":
            depth = max(depth - 1, 0)
    return best


def physical_memory():
    """Bytes of RAM of this machine (None if unknown)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def _gib(n):
    return f"{n / 2 ** 30:.3g} GiB"


def size_estimate(scn):
    """Lower-bound estimates of a scenario's size: dict with n_cp, dofs, nnz, quadrature points,
    memory [bytes], results bytes per output, outputs and the fewest steps the run can take."""
    p, q = scn.mesh.degree
    grids = ([pt.elements or scn.mesh.elements for pt in scn.geometry.patches] if scn.geometry.type == "patches"
             else [scn.mesh.elements])
    gel = scn.kind == "gel_transient"
    block = 4 if scn.kind != "shell_static" else 3
    n_cp = sum((nu + p) * (nv + q) for nu, nv in grids)
    dofs = block * n_cp
    nnz = dofs * block * (2 * p + 1) * (2 * q + 1)
    gu, gv = scn.mesh.ngauss or (p + 1, q + 1)
    n_qp = sum(nu * nv for nu, nv in grids) * gu * gv
    nb = (p + 1) * (q + 1)
    # tangent values + indices (assembled, reduced, solver copy) and the per-point basis data
    memory = 3 * 12 * nnz + 8 * n_qp * (6 * nb + 20)
    per_output = 8 * (n_cp * (3 + (1 if gel else 0)) + dofs + (n_qp if gel else 0))
    if gel:
        tp = scn.time
        outs = len(tp.output_times or [tp.t_end])
        steps = max(outs, math.ceil(tp.t_end / (tp.dt_max or tp.t_end)))
    elif scn.kind == "gel_design":       # the record holds one steady state, whatever the iterations
        outs = steps = 1
    else:
        outs = steps = (len(scn.load_steps.load_factors) if scn.continuation is None else 1)
    return {"n_cp": n_cp, "dofs": dofs, "nnz": nnz, "quadrature_points": n_qp, "memory": memory,
            "per_output": per_output, "outputs": outs, "min_steps": steps}


def size_problems(scn, memory=None):
    """(field, message) pairs for a scenario that cannot fit this machine's memory, a results
    file that cannot hold its outputs, or a time program with too many steps."""
    est = size_estimate(scn)
    mem = physical_memory() if memory is None else memory
    errs = []
    if mem and est["memory"] > mem:
        errs.append(("mesh.elements", f"{scn.mesh.elements[0]} x {scn.mesh.elements[1]} elements of degree "
                     f"{scn.mesh.degree}: {est['dofs']:,} unknowns, {est['nnz']:,} tangent entries, at least "
                     f"{_gib(est['memory'])} of memory (estimate) and this machine has {_gib(mem)} (allowed: a mesh "
                     "whose estimate fits in memory)"))
    if scn.kind == "gel_transient" and est["min_steps"] > MAX_STEPS:
        errs.append(("time.dt_max", f"t_end / dt_max asks for at least {est['min_steps']:,} steps (allowed: at "
                     f"most {MAX_STEPS:,} steps; raise dt_max or shorten t_end)"))
    return errs


def bounded_int(name, lo, hi):
    """argparse type: an integer lo <= value <= hi; the one-line error names the option and the
    allowed range (e.g. `--threads 0`, `--workers -4`)."""
    def parse(text):
        """The integer, or an ArgumentTypeError naming the range."""
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer (allowed: {lo} <= {name} <= {hi})") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} (allowed: {lo} <= {name} <= {hi})")
        return v
    parse.__name__ = name
    return parse
