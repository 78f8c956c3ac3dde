"""What a backend tells the kernel translator (gelkernels/kernels/lang.py): how it spells the
backend-neutral kernel language (docs/architecture.md, "Kernels: one source, two backends")."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Dialect:
    """What one backend needs to run the neutral source.

    name: 'taichi' or 'warp'; namespace(types): the globals the translated code runs in (the
    backend module, the types of `TYPES`, the functions of `FUNCTIONS`); decorators: the spelling
    of ``@func`` and ``@kernel``;
    static_ranges: wrap constant-bound ``range`` loops in ``ti.static`` (Taichi unrolls only
    those; Warp unrolls constant bounds by itself); wrap_literals: spell float literals
    ``f64(x)`` and integer literals assigned to a name ``int(x)`` (Warp's literals are float32
    and constant); constant(value): how a module-level number becomes a kernel constant;
    grid_style: 'ndrange' (a parallel loop over ti.ndrange) or 'tid' (the loop header becomes
    ``i, j = wp.tid()`` and the body moves out by one level); atomic_style: 'call'
    (atomic_add(a, i, v)) or 'ref' (ti.atomic_add(a[i], v)); zero_arg: the argument that makes
    a type constructor with no arguments the zero value (Taichi ``mat33(0.0)``) or None;
    item_grid: a statement put before the grid loop of a @kernel (not a @light_kernel), or ""
    (Taichi: ``ti.loop_config(block_dim=ITEM_GRAIN)``, which gives its CPU threads one item at a
    time: backends/taichi/backend.py, "CPU threads")."""

    name: str
    namespace: callable
    decorators: dict
    static_ranges: bool
    wrap_literals: bool
    constant: callable
    grid_style: str
    atomic_style: str
    zero_arg: str | None = None
    item_grid: str = ""
