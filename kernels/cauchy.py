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
    for i in range(targets.shape[0]):
        t = targets[i]
        acc_re = 0.0
        acc_im = 0.0
        for j in range(n_s):
            dx = t[0] - sources[j][0]
            dy = t[1] - sources[j][1]
            r2 = dx * dx + dy * dy
            # w / d = w * conj(d) / |d|^2 ; the self term has r2 == 0 and is skipped.
            inv = 0.0
            if r2 > 0.0:
                inv = 1.0 / r2
            wr = weights[j][0]
            wi = weights[j][1]
            acc_re += (wr * dx + wi * dy) * inv
            acc_im += (wi * dx - wr * dy) * inv
        out[i] = vec2(acc_re, acc_im)


@ti.kernel
def log_sum_direct(targets: V2, sources: V2, weights: V2, out: V2):
    """out[i] = sum_j weights[j] * log(targets[i] - sources[j]) (principal branch).

    The real part of w*log needs only log|d|, which is branch-free; the stream function uses
    Im(i*gamma*log d) = gamma*log|d|, so callers wanting psi read it without branch cuts.
    Coincident points are skipped.
    """
    n_s = sources.shape[0]
    for i in range(targets.shape[0]):
        t = targets[i]
        acc_re = 0.0
        acc_im = 0.0
        for j in range(n_s):
            dx = t[0] - sources[j][0]
            dy = t[1] - sources[j][1]
            r2 = dx * dx + dy * dy
            if r2 > 0.0:
                lr = 0.5 * ti.log(r2)
                la = ti.atan2(dy, dx)
                wr = weights[j][0]
                wi = weights[j][1]
                acc_re += wr * lr - wi * la
                acc_im += wr * la + wi * lr
        out[i] = vec2(acc_re, acc_im)
