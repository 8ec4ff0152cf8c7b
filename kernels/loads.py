"""Vortex sums on the quadrature nodes of the surface pressure (taichi_fish.model.loads).

For each node t_i: out[i] = sum_j (w0_j, w1_j, w2_j, w3_j) / (t_i - s_j), four weight sets over
the same sources in one pass (for a vortex s_j: its part of w' and of dw/dt at fixed zeta, and
the weights from which its image's parts follow on the circle, MODEL.md section 3), summed over
the sources perm[j], ranges[i // 4, 0] <= j < ranges[i // 4, 1] (each group of four targets has
its own range: the node sets of several source groups in one launch). ``sources`` packs the
positions and the four weights as five rows of interleaved (re, im) pairs (a complex (5, M)
array viewed as floats); ``out`` has one row per node, the four sums as (re, im) pairs. The
nodes lie on the body circle, every source off it (no coincidences).
"""

import taichi as ti

F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
I2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
I1 = ti.types.ndarray(dtype=ti.i32, ndim=1)


V8 = ti.types.vector(8, ti.f64)


@ti.func
def _acc(acc: V8, tx: ti.f64, ty: ti.f64, sx: ti.f64, sy: ti.f64, w: V8) -> V8:
    """acc + (w0, w1, w2, w3) / (t - s), four complex weights w_k = (w[2k], w[2k+1])."""
    dx = tx - sx
    dy = ty - sy
    v = 1.0 / (dx * dx + dy * dy)  # w / d = w conj(d) / |d|^2
    return acc + v * V8(w[0] * dx + w[1] * dy, w[1] * dx - w[0] * dy,
                        w[2] * dx + w[3] * dy, w[3] * dx - w[2] * dy,
                        w[4] * dx + w[5] * dy, w[5] * dx - w[4] * dy,
                        w[6] * dx + w[7] * dy, w[7] * dx - w[6] * dy)


@ti.kernel
def node_sums(targets: F2, ranges: I2, perm: I1, sources: F2, out: F2, serial: ti.template()):
    n_t = targets.shape[0]  # a multiple of 4
    ti.loop_config(serialize=serial)  # a parallel launch costs ~0.1 ms (kernels.wake)
    # four nodes per iteration share each source load (as kernels.cauchy does)
    for blk in range(n_t // 4):
        i0 = 4 * blk
        t0x, t0y = targets[i0, 0], targets[i0, 1]
        t1x, t1y = targets[i0 + 1, 0], targets[i0 + 1, 1]
        t2x, t2y = targets[i0 + 2, 0], targets[i0 + 2, 1]
        t3x, t3y = targets[i0 + 3, 0], targets[i0 + 3, 1]
        a0 = V8(0.0)
        a1 = V8(0.0)
        a2 = V8(0.0)
        a3 = V8(0.0)
        for jj in range(ranges[blk, 0], ranges[blk, 1]):
            j = 2 * perm[jj]
            sx, sy = sources[0, j], sources[0, j + 1]
            w = V8(sources[1, j], sources[1, j + 1], sources[2, j], sources[2, j + 1],
                   sources[3, j], sources[3, j + 1], sources[4, j], sources[4, j + 1])
            a0 = _acc(a0, t0x, t0y, sx, sy, w)
            a1 = _acc(a1, t1x, t1y, sx, sy, w)
            a2 = _acc(a2, t2x, t2y, sx, sy, w)
            a3 = _acc(a3, t3x, t3y, sx, sy, w)
        for c in ti.static(range(8)):
            out[i0, c] = a0[c]
            out[i0 + 1, c] = a1[c]
            out[i0 + 2, c] = a2[c]
            out[i0 + 3, c] = a3[c]
