"""Moving data in and out of Taichi-owned buffers (``taichi_fish.model.buffers``).

On a GPU arch a numpy argument is copied to the device and back at every launch (Taichi's CUDA
launcher allocates device memory, copies in, synchronises the stream, launches, synchronises
again and copies back); a ``ti.ndarray`` stays where it is. These kernels are the only places
where the wake's buffers meet numpy arrays: a host array in, a buffer's rows out. Small
parameter blocks go in as scalar arguments (:func:`set_params`: Taichi's argument buffer, sent
with the launch) and small results come out as return values (:func:`read_results`,
:func:`wake_row_sums`: its result buffer), with no numpy argument at all.
"""

import taichi as ti

from .cauchy import V2
from .wake import F1, F2

#: Vortices per block of :func:`wake_row_sums`' first (parallel) pass.
BLOCK = 256


@ti.kernel
def copy_vec2(src: V2, n: ti.i32, dst: V2, at: ti.i32):
    """dst[at + k] = src[k] for k < n: a host array into a buffer (one transfer), a buffer's
    first n rows out (read without the rest), or rows from one buffer to another."""
    for k in range(n):
        dst[at + k] = src[k]


@ti.kernel
def copy_columns(src: F2, first: ti.i32, n: ti.i32, dst: F2):
    """dst[r, k] = src[first + r, k] for r < dst.shape[0], k < n: the first n columns of some
    rows of a buffer (the packed wake's), read without the rest of it."""
    for k in range(n):
        for r in range(dst.shape[0]):
            dst[r, k] = src[first + r, k]


@ti.kernel
def copy_1d(src: ti.types.ndarray(ndim=1), n: ti.i32, dst: ti.types.ndarray(ndim=1), at: ti.i32):
    """dst[at + k] = src[k] for k < n, for 1-D arrays of one scalar dtype (float64 values, int32
    indices: one compiled instance each)."""
    for k in range(n):
        dst[at + k] = src[k]


#: Values a :func:`set_params` launch writes and a :func:`read_results` launch returns.
PARAMS_MAX = 16
RESULTS_MAX = 4


@ti.kernel
def set_params(dst: F1, m: ti.i32, p0: ti.f64, p1: ti.f64, p2: ti.f64, p3: ti.f64, p4: ti.f64,
               p5: ti.f64, p6: ti.f64, p7: ti.f64, p8: ti.f64, p9: ti.f64, p10: ti.f64,
               p11: ti.f64, p12: ti.f64, p13: ti.f64, p14: ti.f64, p15: ti.f64):
    """dst[i] = p_i for i < m (m <= PARAMS_MAX): a parameter block into a Taichi-owned buffer.
    The values travel in the launch's argument buffer, asynchronously on a GPU, where a numpy
    argument would cost two copies and two stream synchronisations."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        p = ti.Vector([p0, p1, p2, p3, p4, p5, p6, p7, p8, p9, p10, p11, p12, p13, p14, p15])
        for i in ti.static(range(PARAMS_MAX)):
            if i < m:
                dst[i] = p[i]


@ti.kernel
def read_results(src: F1) -> ti.types.vector(RESULTS_MAX, ti.f64):
    """The first RESULTS_MAX entries of a small Taichi-owned result buffer (fewer if it is
    shorter, the rest 0), as the launch's return value: one copy back, no numpy argument."""
    v = ti.Vector([0.0] * RESULTS_MAX)
    for i in ti.static(range(RESULTS_MAX)):
        if i < src.shape[0]:
            v[i] = src[i]
    return v


@ti.kernel
def wake_row_sums(wake: F2, first: ti.i32, n: ti.i32, partial: F2) -> ti.types.vector(3, ti.f64):
    """sum_{k < n} wake[first + r, k] for r < 3 (the impulse contributions) in a fixed order:
    blocks of BLOCK vortices in parallel, then their partial sums serially, so reruns give the
    same bits (an atomic reduction would not). Returned: the three sums are what crosses."""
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
    t0 = 0.0
    t1 = 0.0
    t2 = 0.0
    ti.loop_config(serialize=True)
    for _ in range(1):
        for b in range(nb):
            t0 += partial[0, b]
            t1 += partial[1, b]
            t2 += partial[2, b]
    return ti.Vector([t0, t1, t2])
