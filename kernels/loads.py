"""Vortex sums on the quadrature nodes of the surface pressure (taichi_fish.model.loads).

For each node t_i: out[i] = sum_j (a_j, b_j) / (t_i - s_j), two weight sets over the same
sources in one pass (the vortex part of w' and of dw/dt at fixed zeta, MODEL.md section 3), the
sum over the sources perm[j], ranges[i // 4, 0] <= j < ranges[i // 4, 1] (each group of four
targets has its own range: the node sets of several source groups in one launch).
``sources`` packs positions, a and b as three rows of interleaved (re, im) pairs (a complex
(3, M) array viewed as floats); ``out`` has one row per node: (sum a re, sum a im, sum b re,
sum b im). The nodes lie on the body circle, every source off it (no coincidences).
"""

import taichi as ti

F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
I2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
I1 = ti.types.ndarray(dtype=ti.i32, ndim=1)


@ti.func
def _acc(acc: ti.math.vec4, tx: ti.f64, ty: ti.f64, sx: ti.f64, sy: ti.f64, ar: ti.f64, ai: ti.f64,
         br: ti.f64, bi: ti.f64) -> ti.math.vec4:
    dx = tx - sx
    dy = ty - sy
    v = 1.0 / (dx * dx + dy * dy)  # w / d = w conj(d) / |d|^2
    return acc + v * ti.math.vec4(ar * dx + ai * dy, ai * dx - ar * dy, br * dx + bi * dy,
                                  bi * dx - br * dy)


@ti.kernel
def node_sums(targets: F2, ranges: I2, perm: I1, sources: F2, out: F2, serial: ti.template()):
    n_t = targets.shape[0]  # a multiple of 4
    ti.loop_config(serialize=serial)  # a parallel launch costs ~0.1 ms (kernels.wake)
    # four nodes per iteration share each source load (as kernels.cauchy does)
    for blk in range(n_t // 4):
        i0 = 4 * blk
        i1 = i0 + 1
        i2 = i0 + 2
        i3 = i0 + 3
        t0x, t0y = targets[i0, 0], targets[i0, 1]
        t1x, t1y = targets[i1, 0], targets[i1, 1]
        t2x, t2y = targets[i2, 0], targets[i2, 1]
        t3x, t3y = targets[i3, 0], targets[i3, 1]
        a0 = ti.math.vec4(0.0)
        a1 = ti.math.vec4(0.0)
        a2 = ti.math.vec4(0.0)
        a3 = ti.math.vec4(0.0)
        for jj in range(ranges[blk, 0], ranges[blk, 1]):
            j = 2 * perm[jj]
            sx, sy = sources[0, j], sources[0, j + 1]
            ar, ai, br, bi = sources[1, j], sources[1, j + 1], sources[2, j], sources[2, j + 1]
            a0 = _acc(a0, t0x, t0y, sx, sy, ar, ai, br, bi)
            a1 = _acc(a1, t1x, t1y, sx, sy, ar, ai, br, bi)
            a2 = _acc(a2, t2x, t2y, sx, sy, ar, ai, br, bi)
            a3 = _acc(a3, t3x, t3y, sx, sy, ar, ai, br, bi)
        for k in ti.static(range(4)):
            out[i0, k] = a0[k]
            out[i1, k] = a1[k]
            out[i2, k] = a2[k]
            out[i3, k] = a3[k]
