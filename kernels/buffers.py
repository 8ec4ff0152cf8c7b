"""Moving data in and out of Taichi-owned buffers (``taichi_fish.model.buffers``, issue 15).

On a GPU arch a numpy argument is copied to the device and back at every launch; a
``ti.ndarray`` stays where it is. These kernels are the only places where the wake's buffers
meet numpy arrays: a host array in, a few sums out.
"""

import taichi as ti

from .cauchy import V2
from .wake import F1, F2

#: Vortices per block of :func:`wake_row_sums`' first (parallel) pass.
BLOCK = 256


@ti.kernel
def copy_vec2(src: V2, n: ti.i32, dst: V2):
    """dst[k] = src[k] for k < n: a host array into a buffer (one transfer), or a buffer's first
    n rows into a smaller one (read without the rest)."""
    for k in range(n):
        dst[k] = src[k]


@ti.kernel
def copy_1d(src: ti.types.ndarray(ndim=1), n: ti.i32, dst: ti.types.ndarray(ndim=1)):
    """dst[k] = src[k] for k < n, for 1-D arrays of one scalar dtype (float64 values, int32
    indices: one compiled instance each)."""
    for k in range(n):
        dst[k] = src[k]


@ti.kernel
def wake_row_sums(wake: F2, first: ti.i32, n: ti.i32, partial: F2, out: F1):
    """out[r] = sum_{k < n} wake[first + r, k] for r < 3 (the impulse contributions) in a fixed
    order: blocks of BLOCK vortices in parallel, then their partial sums serially, so reruns give
    the same bits (an atomic reduction would not)."""
    nb = (n + BLOCK - 1) // BLOCK
    for b in range(nb):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        ti.loop_config(serialize=True)
        for k in range(b * BLOCK, ti.min(n, (b + 1) * BLOCK)):
            s0 += wake[first, k]
            s1 += wake[first + 1, k]
            s2 += wake[first + 2, k]
        partial[0, b] = s0
        partial[1, b] = s1
        partial[2, b] = s2
    ti.loop_config(serialize=True)
    for _ in range(1):
        t0 = 0.0
        t1 = 0.0
        t2 = 0.0
        for b in range(nb):
            t0 += partial[0, b]
            t1 += partial[1, b]
            t2 += partial[2, b]
        out[0] = t0
        out[1] = t1
        out[2] = t2
