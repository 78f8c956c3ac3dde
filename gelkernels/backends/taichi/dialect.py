"""How the backend-neutral kernel language (gelkernels/kernels/lang.py) is spelled in Taichi."""
import taichi as ti

from ..dialect import Dialect


@ti.func
def _outer(a, b):
    return a.outer_product(b)


@ti.func
def _transpose(A):
    return A.transpose()


def _namespace(types):
    ns = {"ti": ti, "f64": ti.f64}
    for name, (kind, spec) in types.items():
        if kind == "vector":
            ns[name] = ti.types.vector(spec, ti.f64)
        elif kind == "matrix":
            ns[name] = ti.types.matrix(spec[0], spec[1], ti.f64)
        else:
            dtype, ndim = spec
            ns[name] = ti.types.ndarray(dtype=ti.f64 if dtype == "f64" else ti.i32, ndim=ndim)
    ns.update(cross=ti.math.cross, dot=ti.math.dot, length=ti.math.length, outer=_outer,
              transpose=_transpose, log=ti.log, exp=ti.exp, pow=ti.pow, sqrt=ti.sqrt, abs=ti.abs,
              min=ti.min, max=ti.max)
    # the grid grain of a @kernel (item_grid): one item per CPU task; on CUDA Taichi's block size
    ns["ITEM_GRAIN"] = None if ti.lang.impl.current_cfg().arch == ti.cuda else 1
    return ns


DIALECT = Dialect(name="taichi", namespace=_namespace, decorators={"func": "ti.func", "kernel": "ti.kernel"},
                  static_ranges=True, wrap_literals=False, constant=lambda value: ("", ""),
                  grid_style="ndrange", atomic_style="ref", zero_arg="0.0",
                  item_grid="ti.loop_config(block_dim=ITEM_GRAIN)")
