"""Direct Cauchy sums: the N-targets x M-sources core of every vortex computation.

S(t_i) = sum_j w_j / (t_i - s_j), skipping any source that coincides exactly with the target
(a vortex does not induce velocity on itself; its own image is a different source and is kept).
With w_j = i*gamma_j for vortices and -i*gamma_j for images this is the circle-plane vortex
part of w'(zeta) (MODEL.md section 3/5).
"""

import taichi as ti

from .complex_ops import vec2

V2 = ti.types.ndarray(dtype=vec2, ndim=1)


@ti.func
def cauchy_pairs4(dx: ti.math.vec4, dy: ti.math.vec4, wr: ti.f64, wi: ti.f64):
    """(Re, Im) of w / d for four separations d = dx + i dy at once; 0 where d == 0.

    w / d = w conj(d) / |d|^2, so the self term (|d|^2 == 0) is skipped without a branch. The
    one pair loop of every direct sum here and of the FMM near field (``treecode.tree_eval``).
    """
    q = dx * dx + dy * dy
    v = ti.select(q > 0.0, 1.0 / q, 0.0)
    return (wr * dx + wi * dy) * v, (wi * dx - wr * dy) * v


@ti.func
def lanes4(t0: vec2, t1: vec2, t2: vec2, t3: vec2):
    """Four complex targets as (x, y) lane vectors."""
    return ti.math.vec4(t0[0], t1[0], t2[0], t3[0]), ti.math.vec4(t0[1], t1[1], t2[1], t3[1])


@ti.kernel
def cauchy_sum_direct(targets: V2, sources: V2, weights: V2, out: V2):
    """out[i] = sum_j weights[j] / (targets[i] - sources[j]), exact coincidences skipped."""
    n_s = sources.shape[0]
    n_t = targets.shape[0]
    # Four targets per iteration share each source load; the inner loop is vectorised over j.
    # ~1.3x the pair rate of one target per iteration (the loop is load/port bound).
    for blk in range((n_t + 3) // 4):
        i0 = 4 * blk
        # lanes past the end repeat the last target and are not written
        tx, ty = lanes4(targets[i0], targets[ti.min(i0 + 1, n_t - 1)],
                        targets[ti.min(i0 + 2, n_t - 1)], targets[ti.min(i0 + 3, n_t - 1)])
        ar = ti.math.vec4(0.0)
        ai = ti.math.vec4(0.0)
        for j in range(n_s):
            pr, pi = cauchy_pairs4(tx - sources[j][0], ty - sources[j][1], weights[j][0], weights[j][1])
            ar += pr
            ai += pi
        for k in ti.static(range(4)):
            if k == 0 or i0 + k < n_t:
                out[i0 + k] = vec2(ar[k], ai[k])
