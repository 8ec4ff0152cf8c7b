"""Wake kernels: circle-plane geometry, impulse contributions and vortex velocities.

MODEL.md sections 4-5. One launch of :func:`wake_geometry` then one of
:func:`wake_velocity_direct` (or a fast Cauchy sum followed by :func:`wake_velocity`) per
right-hand-side evaluation; the host solves the 3x3 momentum balance between the two.
Few, packed arguments: Taichi's Python-side cost is ~20 us per ndarray argument per launch.

Every kernel takes the vortex count ``n``: the arrays are the capacity-grown buffers of
``taichi_fish.model.dynamics`` / ``wake_stepper`` (allocated once, grown
geometrically as vortices are shed), of which the first ``n`` columns or rows are the wake.

``serial`` (compile-time) runs the loop on the calling thread: Taichi's parallel-for costs about
0.1 ms per launch on CPU, more than the whole loop at small N.

Parameter arrays (float64, filled by ``taichi_fish.model.dynamics``):

``geo`` = [z0.re, z0.im, cos(theta), sin(theta), zeta_c.re, zeta_c.im, alpha, r_c, rho,
           aO.re, aO.im, bO.re, bO.im, constO.im]      (a, b, const of w_Omega)
``vel`` = [A.re, A.im, B.re, B.im, D.re, D.im, zeta_c.re, zeta_c.im, alpha, cos(theta), sin(theta),
           delta^2]                                   (delta: Krasny blob radius, 0 = point vortices)
          (the body potential U w_U + V w_V + Omega w_Omega + Psi w_s as one Laurent triple)
"""

import taichi as ti

from .cauchy import V2
from .complex_ops import cabs2, cconj, cdiv, cinv, cmul, csqrt, vec2

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
I1 = ti.types.ndarray(dtype=ti.i32, ndim=1)


@ti.func
def inverse_map(z: vec2, zeta_c: vec2, alpha: ti.f64) -> vec2:
    """zeta = F^{-1}(z) outside the circle: root s of s^2 - z s + alpha^2 = 0 with the larger
    |s - zeta_c| (the two roots multiply to alpha^2, one lies inside the circle)."""
    disc = csqrt(cmul(z, z) - vec2(4.0 * alpha * alpha, 0.0))
    zeta1 = 0.5 * (z + disc) - zeta_c
    zeta2 = 0.5 * (z - disc) - zeta_c
    out = zeta1
    if cabs2(zeta2) > cabs2(zeta1):
        out = zeta2
    return out


#: Rows of the packed ``wake`` array (shape (8, N)) written by :func:`wake_geometry`. One
#: contiguous row per quantity: the pair loop then streams five contiguous arrays, which LLVM
#: vectorises (about 3x faster than one row per vortex).
ZETA_RE, ZETA_IM, IMAGE_RE, IMAGE_IM, GAMMA, IMP_A, IMP_PX, IMP_PY = range(8)
WAKE_ROWS = 8
#: Vortices per block of :func:`wake_geometry` (its vectorised loop, four lanes times eight).
GEOMETRY_BLOCK = 32


@ti.kernel
def wake_geometry(Z: V2, gamma: F1, geo: F1, wake: F2, n: ti.i32, serial: ti.template()):
    """World positions Z_k (k < n) -> packed columns, one per vortex: circle-plane zeta_k, its image
    r_c^2/conj(zeta_k), gamma_k and the impulse contributions (A_k, Px_k, Py_k).

    Contributions are written per vortex and summed on the host, so the sum is deterministic
    (bit-identical reruns), unlike a parallel atomic reduction. One row holds a vortex and its
    image so the pair sum reads each source once.
    """
    z0 = vec2(geo[0], geo[1])
    rot_inv = vec2(geo[2], -geo[3])  # e^{-i theta}
    zeta_c = vec2(geo[4], geo[5])
    alpha = geo[6]
    r2 = geo[7] * geo[7]
    rho = geo[8]
    aO = vec2(geo[9], geo[10])
    bO = vec2(geo[11], geo[12])
    cO = geo[13]
    two_pi = 2.0 * ti.math.pi
    ti.loop_config(serialize=serial)
    for blk in range((n + GEOMETRY_BLOCK - 1) // GEOMETRY_BLOCK):
        k0 = GEOMETRY_BLOCK * blk
        nb = ti.min(GEOMETRY_BLOCK, n - k0)
        # each block's results first into local arrays: a loop that stores only there is
        # vectorised, one that stores into an ndarray is not (benchmarks/vector_loops.py); the
        # stores into ``wake`` follow in a loop of their own
        out = ti.Matrix.zero(ti.f64, 7, GEOMETRY_BLOCK)
        for i in range(nb):
            k = k0 + i
            z = cmul(rot_inv, Z[k] - z0)  # body frame
            zk = inverse_map(z, zeta_c, alpha)
            img = r2 * zk / cabs2(zk)  # r_c^2 / conj(zeta_k)
            g = gamma[k]
            # A_k = rho gamma (2 pi Im w_Omega(zeta) + pi |z|^2)
            wO = cdiv(aO, zk) + cdiv(bO, zk + zeta_c)
            # P_k = 2 pi i rho gamma (zeta - image)
            dp = zk - img
            out[0, i], out[1, i], out[2, i], out[3, i] = zk[0], zk[1], img[0], img[1]
            out[4, i] = rho * g * (two_pi * (wO[1] + cO) + ti.math.pi * cabs2(z))
            out[5, i] = -two_pi * rho * g * dp[1]
            out[6, i] = two_pi * rho * g * dp[0]
        for i in range(nb):
            k = k0 + i
            wake[0, k] = out[0, i]
            wake[1, k] = out[1, i]
            wake[2, k] = out[2, i]
            wake[3, k] = out[3, i]
            wake[4, k] = gamma[k]
            wake[5, k] = out[4, i]
            wake[6, k] = out[5, i]
            wake[7, k] = out[6, i]


@ti.func
def pair_sum(t: vec2, wake: ti.template(), n: ti.i32, delta2: ti.f64, blob: ti.template()) -> vec2:
    """sum_{j<n} i gamma_j [1/(t - zeta_j) - 1/(t - image_j)]: the vortex part of w'(t)
    (:func:`pair_sum_range` over all n sources)."""
    return pair_sum_range(t, wake, 0, n, delta2, blob)


@ti.func
def pair_sum_range(t: vec2, wake: ti.template(), lo: ti.i32, hi: ti.i32, delta2: ti.f64,
                   blob: ti.template()) -> vec2:
    """sum_{lo<=j<hi} i gamma_j [1/(t - zeta_j) - 1/(t - image_j)].

    A vortex exactly at t (the target's own singular term) contributes zero; images never coincide
    with a point outside the circle. i gamma/d = gamma (dy + i dx)/|d|^2, and with a Krasny
    blob of radius delta (``blob`` True, delta2 = delta^2 > 0) every |d|^2 becomes
    |d|^2 + delta^2. ``blob`` is compile-time: point vortices skip the two additions of 0 (the
    loop is bound by its arithmetic; x + 0.0 == x for the sums of squares here, so the result
    is the same bits).
    """
    acc_re = 0.0
    acc_im = 0.0
    for j in range(lo, hi):
        g = wake[4, j]
        dx1 = t[0] - wake[0, j]
        dy1 = t[1] - wake[1, j]
        dx2 = t[0] - wake[2, j]
        dy2 = t[1] - wake[3, j]
        # The target's own term has dx1 = dy1 = 0: the 1e-200 makes it 0 * finite = 0 without a
        # branch (a branch stops LLVM vectorising the loop); it is far below any real |d|^2.
        r1 = dx1 * dx1 + dy1 * dy1
        r2 = dx2 * dx2 + dy2 * dy2
        if ti.static(blob):
            r1 = r1 + delta2
            r2 = r2 + delta2
        r1 = r1 + 1e-200
        # One division for both terms: 1/r1 = r2 q, 1/r2 = r1 q with q = 1/(r1 r2). Division
        # throughput is the limit of this loop; r1 r2 stays far inside the f64 range.
        q = g / (r1 * r2)
        acc_re += q * (dy1 * r2 - dy2 * r1)
        acc_im += q * (dx1 * r2 - dx2 * r1)
    return vec2(acc_re, acc_im)


@ti.func
def world_velocity(zk: vec2, g: ti.f64, s: vec2, vel: ti.template()) -> vec2:
    """dZ_k/dt from the regular part of w' at zeta_k (MODEL.md section 5, Routh's rule).

    u - iv = w~'(zeta)/F'(zeta) - (i gamma/2) F''(zeta)/F'(zeta)^2, w~' = body' + s,
    dZ/dt = e^{i theta} conj(u - iv).
    """
    A = vec2(vel[0], vel[1])
    B = vec2(vel[2], vel[3])
    D = vec2(vel[4], vel[5])
    zeta_c = vec2(vel[6], vel[7])
    a2 = vel[8] * vel[8]
    rot = vec2(vel[9], vel[10])
    sp = zk + zeta_c
    inv_z = cinv(zk)
    inv_s = cinv(sp)
    inv_s2 = cmul(inv_s, inv_s)
    body = -cmul(A, cmul(inv_z, inv_z)) - cmul(B, inv_s2) + cmul(D, inv_s - inv_z)
    dF = vec2(1.0, 0.0) - a2 * inv_s2
    d2F = 2.0 * a2 * cmul(inv_s2, inv_s)
    inv_dF = cinv(dF)
    routh = cmul(vec2(0.0, 0.5 * g), cmul(d2F, cmul(inv_dF, inv_dF)))
    u_minus_iv = cmul(body + s, inv_dF) - routh
    return cmul(rot, cconj(u_minus_iv))


@ti.kernel
def wake_velocity_direct(wake: F2, vel: F1, dZ: V2, n: ti.i32, serial: ti.template(),
                         blob: ti.template()):
    """World-frame vortex velocities with the pair sum done directly (N targets x 2N sources);
    ``blob``: regularise with delta^2 = vel[11] (see :func:`pair_sum`)."""
    ti.loop_config(serialize=serial)
    for k in range(n):
        zk = vec2(wake[0, k], wake[1, k])
        dZ[k] = world_velocity(zk, wake[4, k], pair_sum(zk, wake, n, vel[11], blob), vel)


@ti.kernel
def wake_velocity_direct_subset(wake: F2, targets: I1, vel: F1, dZ: V2, n: ti.i32,
                                serial: ti.template(), blob: ti.template()):
    """As :func:`wake_velocity_direct` for the vortices ``targets`` only (dZ[i] is the velocity
    of vortex targets[i]); every vortex and image is still a source. Locally refined steps use
    it for the few vortices near the body (``taichi_fish.model.simulation``)."""
    ti.loop_config(serialize=serial)
    for i in range(targets.shape[0]):
        k = targets[i]
        zk = vec2(wake[0, k], wake[1, k])
        dZ[i] = world_velocity(zk, wake[4, k], pair_sum(zk, wake, n, vel[11], blob), vel)


@ti.kernel
def wake_velocity(wake: F2, pair: V2, vel: F1, dZ: V2, n: ti.i32, serial: ti.template()):
    """World-frame vortex velocities from a precomputed pair sum (the fast-summation path)."""
    ti.loop_config(serialize=serial)
    for k in range(n):
        dZ[k] = world_velocity(vec2(wake[0, k], wake[1, k]), wake[4, k], pair[k], vel)


#: Sources per block of :func:`edge_sum_blocks`.
EDGE_BLOCK = 256


@ti.kernel
def edge_sum_blocks(wake: F2, t: F1, partial: F2, out: F1, n: ti.i32):
    """:func:`edge_sum` where loops are not serialised (a GPU arch, ``base.backend.serial_loops``):
    blocks of EDGE_BLOCK sources in parallel (partial sums in ``partial``, (>= 2, >= blocks)),
    then the blocks in a fixed order, so reruns give the same bits. The order of the sum is not
    edge_sum's, so the bits differ from it (to rounding)."""
    nb = (n + EDGE_BLOCK - 1) // EDGE_BLOCK
    for b in range(nb):
        s = pair_sum_range(vec2(t[0], t[1]), wake, b * EDGE_BLOCK, ti.min(n, (b + 1) * EDGE_BLOCK),
                           0.0, False)
        partial[0, b] = s[0]
        partial[1, b] = s[1]
    ti.loop_config(serialize=True)
    for _ in range(1):
        re = 0.0
        im = 0.0
        for b in range(nb):
            re += partial[0, b]
            im += partial[1, b]
        out[0] = re
        out[1] = im


@ti.kernel
def edge_sum(wake: F2, t: F1, out: F1, n: ti.i32):
    """The vortex part of w'(t) at one point t = (t[0], t[1]) (the trailing edge, for the Kutta
    condition), as out = (re, im). ``t`` is an array, not a vec2 argument: Taichi packs a vector
    argument in ~0.1 ms."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        # the edge sees the exact (unregularised) flow
        s = pair_sum(vec2(t[0], t[1]), wake, n, 0.0, False)
        out[0] = s[0]
        out[1] = s[1]
