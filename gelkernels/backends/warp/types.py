"""Float64 vector and matrix types shared by the Warp kernels.

The packed-derivative convention (used by the point laws and the thickness
integration, FORMULATION F4): a matrix whose row 0 holds the gradient of a
scalar function and whose rows 1..n hold its Hessian.
"""
import warp as wp

f64 = wp.float64
vec3 = wp.vec3d
vec4 = wp.types.vector(length=4, dtype=f64)
vec6 = wp.types.vector(length=6, dtype=f64)
mat25 = wp.types.matrix(shape=(2, 5), dtype=f64)   # reference solvent flux and its derivatives
mat33 = wp.mat33d
mat43 = wp.types.matrix(shape=(4, 3), dtype=f64)   # per-node frame of the second variation
mat53 = wp.types.matrix(shape=(5, 3), dtype=f64)
mat54 = wp.types.matrix(shape=(5, 4), dtype=f64)   # point law: d/d(g11, g22, g12, phi) and Hessian
mat63 = wp.types.matrix(shape=(6, 3), dtype=f64)   # d(a11, a22, a12, b11, b22, b12)/d(u_A)
mat87 = wp.types.matrix(shape=(8, 7), dtype=f64)   # thickness-integrated: d/d(a11..b12, phi) and Hessian
nd1 = wp.array(dtype=f64)
nd2 = wp.array2d(dtype=f64)
nd3 = wp.array3d(dtype=f64)
nd4 = wp.array4d(dtype=f64)
ni1 = wp.array(dtype=wp.int32)
ni2 = wp.array2d(dtype=wp.int32)
ni3 = wp.array3d(dtype=wp.int32)
