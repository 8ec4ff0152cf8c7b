"""Direct Cauchy sums: the N-targets x M-sources core of every vortex computation.

S(t_i) = sum_j w_j / (t_i - s_j), skipping any source that coincides exactly with the target
(a vortex does not induce velocity on itself; its own image is a different source and is kept).
With w_j = i*gamma_j for vortices and -i*gamma_j for images this is the circle-plane vortex
part of w'(zeta) (MODEL.md section 3/5).
"""

import taichi as ti

from .complex_ops import vec2

V2 = ti.types.ndarray(dtype=vec2, ndim=1)


@ti.kernel
def cauchy_sum_direct(targets: V2, sources: V2, weights: V2, out: V2):
    """out[i] = sum_j weights[j] / (targets[i] - sources[j]), exact coincidences skipped."""
    n_s = sources.shape[0]
    n_t = targets.shape[0]
    # Four targets per iteration share each source load; the inner loop is vectorised over j.
    # ~1.3x the pair rate of one target per iteration (the loop is load/port bound).
    for blk in range((n_t + 3) // 4):
        i0 = 4 * blk
        t0 = targets[i0]
        t1 = targets[ti.min(i0 + 1, n_t - 1)]  # lanes past the end repeat the last target
        t2 = targets[ti.min(i0 + 2, n_t - 1)]
        t3 = targets[ti.min(i0 + 3, n_t - 1)]
        a0r = 0.0
        a0i = 0.0
        a1r = 0.0
        a1i = 0.0
        a2r = 0.0
        a2i = 0.0
        a3r = 0.0
        a3i = 0.0
        for j in range(n_s):
            sx = sources[j][0]
            sy = sources[j][1]
            wr = weights[j][0]
            wi = weights[j][1]
            d0x = t0[0] - sx
            d0y = t0[1] - sy
            d1x = t1[0] - sx
            d1y = t1[1] - sy
            d2x = t2[0] - sx
            d2y = t2[1] - sy
            d3x = t3[0] - sx
            d3y = t3[1] - sy
            q0 = d0x * d0x + d0y * d0y
            q1 = d1x * d1x + d1y * d1y
            q2 = d2x * d2x + d2y * d2y
            q3 = d3x * d3x + d3y * d3y
            # w / d = w * conj(d) / |d|^2 ; the self term has |d|^2 == 0 and is skipped.
            v0 = 1.0 / q0 if q0 > 0.0 else 0.0
            v1 = 1.0 / q1 if q1 > 0.0 else 0.0
            v2 = 1.0 / q2 if q2 > 0.0 else 0.0
            v3 = 1.0 / q3 if q3 > 0.0 else 0.0
            a0r += (wr * d0x + wi * d0y) * v0
            a0i += (wi * d0x - wr * d0y) * v0
            a1r += (wr * d1x + wi * d1y) * v1
            a1i += (wi * d1x - wr * d1y) * v1
            a2r += (wr * d2x + wi * d2y) * v2
            a2i += (wi * d2x - wr * d2y) * v2
            a3r += (wr * d3x + wi * d3y) * v3
            a3i += (wi * d3x - wr * d3y) * v3
        out[i0] = vec2(a0r, a0i)
        if i0 + 1 < n_t:
            out[i0 + 1] = vec2(a1r, a1i)
        if i0 + 2 < n_t:
            out[i0 + 2] = vec2(a2r, a2i)
        if i0 + 3 < n_t:
            out[i0 + 3] = vec2(a3r, a3i)

