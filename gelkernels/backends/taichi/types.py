"""Float64 vector and matrix types shared by the Taichi kernels.

The packed-derivative convention (used by the point laws and the thickness
integration, FORMULATION F4): a matrix whose row 0 holds the gradient of a
scalar function and whose rows 1..n hold its Hessian.
"""
import taichi as ti

f64 = ti.f64
vec3 = ti.types.vector(3, f64)
vec4 = ti.types.vector(4, f64)
vec6 = ti.types.vector(6, f64)
mat25 = ti.types.matrix(2, 5, f64)   # reference solvent flux and its derivatives
mat33 = ti.types.matrix(3, 3, f64)
mat43 = ti.types.matrix(4, 3, f64)   # per-node frame of the second variation
mat53 = ti.types.matrix(5, 3, f64)
mat54 = ti.types.matrix(5, 4, f64)   # point law: d/d(g11, g22, g12, phi) and Hessian
mat63 = ti.types.matrix(6, 3, f64)   # d(a11, a22, a12, b11, b22, b12)/d(u_A)
mat87 = ti.types.matrix(8, 7, f64)   # thickness-integrated: d/d(a11..b12, phi) and Hessian
nd1 = ti.types.ndarray(dtype=f64, ndim=1)
nd2 = ti.types.ndarray(dtype=f64, ndim=2)
nd3 = ti.types.ndarray(dtype=f64, ndim=3)
nd4 = ti.types.ndarray(dtype=f64, ndim=4)
ni1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
ni2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
ni3 = ti.types.ndarray(dtype=ti.i32, ndim=3)
