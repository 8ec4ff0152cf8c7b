"""RK4 stage combinations and the radial refinement test on the wake.

The wake's part of a classic RK4 step runs here, on the buffers the evaluation kernels read and
write (``taichi_fish.model.wake_stepper``); the host keeps the body state (theta, z0, zeta_y,
controller) and gets back three numbers per test instead of N positions.

Rounding: each kernel line is one two-operand update (``acc + c K``, ``Z + h K``), because
Taichi compiles with fast-math and LLVM reassociates longer sums in its vectorised loop
(``Z + w (K1 + 2 K2 + 2 K3 + K4)`` in one line differs from numpy in the last bit for ~1 in
200 vortices). Written as the running sum ((K1 + 2 K2) + 2 K3) + K4, the results equal
numpy's expressions of ``model.simulation`` bit for bit (tests/test_wake_stepper.py).

The tests' reductions (max, min) are exact in any order, so parallel loops (atomics) give the
serial result. A non-finite value is found from its exponent bits, which fast-math cannot
fold away as it may ``x != x``.
"""

import taichi as ti

from .cauchy import V2
from .complex_ops import cabs2, cdiv, cmul, vec2
from .wake import F1, F2, inverse_map


@ti.func
def nonfinite(x: ti.f64) -> ti.i32:
    """1 if x is an infinity or a NaN (exponent bits all set), else 0."""
    return ti.i32((ti.bit_cast(x, ti.u64) >> ti.u64(52)) & ti.u64(0x7FF) == ti.u64(0x7FF))


@ti.func
def circle_radius(Zk: vec2, z0: vec2, rot_inv: vec2, zeta_c: vec2, alpha: ti.f64) -> ti.f64:
    """|zeta| of the world position Zk at the pose (z0, e^{-i theta}) of a shape (zeta_c, alpha)."""
    return ti.sqrt(cabs2(inverse_map(cmul(rot_inv, Zk - z0), zeta_c, alpha)))


@ti.func
def max_or_count(ratio: ti.f64, out: ti.template(), i_max: ti.template(), i_bad: ti.template()):
    """out[i_max] = max(out[i_max], ratio), or out[i_bad] += 1 if ratio is not finite."""
    if nonfinite(ratio):
        ti.atomic_add(out[i_bad], 1.0)
    else:
        ti.atomic_max(out[i_max], ratio)


@ti.func
def end_pose(p: ti.template()):
    """The end-pose parameters p = [z0.re, z0.im, cos(theta), sin(theta), zeta_c.re, zeta_c.im,
    alpha, r_c, fraction] (``model.wake_stepper.end_pose_params``) as (z0, e^{-i theta}, zeta_c,
    alpha, r_c, fraction)."""
    return vec2(p[0], p[1]), vec2(p[2], -p[3]), vec2(p[4], p[5]), p[6], p[7], p[8]


@ti.kernel
def stage_first(Z: V2, K: V2, wake: F2, p: F1, h: ti.f64, n: ti.i32, S: V2, acc: V2, r0: F1,
                out: F1, predict: ti.template(), serial: ti.template()):
    """After k1: acc = K1, the stage positions S = Z + h K1 and the start radii r0 = |zeta_k|
    (zeta_k: rows 0-1 of k1's packed ``wake``, ``kernels.wake.wake_geometry``);
    with ``predict``, the k1 prediction of the radial test, out[0] = max_k |d|zeta_k|/dt| dt /
    (fraction (r0_k - r_c)) (MODEL.md section 5, ``model.simulation.radial_rate``), and
    out[2] the count of non-finite ratios.

    ``p`` = [zeta_c.re, zeta_c.im, alpha, dzeta_c.re, dzeta_c.im, dalpha, cos(theta),
    sin(theta), dz0.re, dz0.im, Omega, Psi, dt, fraction, r_c] (k1's pose, shape and rates).
    """
    out[0] = 0.0
    out[2] = 0.0
    zeta_c = vec2(p[0], p[1])
    alpha = p[2]
    dzeta_c = vec2(p[3], p[4])
    dalpha = p[5]
    rot_inv = vec2(p[6], -p[7])
    dz0 = vec2(p[8], p[9])
    Omega = p[10]
    Psi = p[11]
    dt = p[12]
    fraction = p[13]
    r_c = p[14]
    a2 = alpha * alpha
    ti.loop_config(serialize=serial)
    for k in range(n):
        acc[k] = K[k]
        S[k] = Z[k] + h * K[k]
        zk = vec2(wake[0, k], wake[1, k])
        r = ti.sqrt(cabs2(zk))
        r0[k] = r
        if ti.static(predict):
            s = zk + zeta_c
            inv_s = cdiv(vec2(1.0, 0.0), s)
            z = s + a2 * inv_s
            dF = vec2(1.0, 0.0) - a2 * cmul(inv_s, inv_s)
            dF_dzeta_y = cmul(dF, dzeta_c) + (2.0 * alpha * dalpha) * inv_s
            # body-frame zdot = e^{-i theta}(dZ - dz0) - i Omega z
            zdot = cmul(rot_inv, K[k] - dz0) - Omega * vec2(-z[1], z[0])
            zeta_dot = cdiv(zdot - Psi * dF_dzeta_y, dF)
            rate = (zk[0] * zeta_dot[0] + zk[1] * zeta_dot[1]) / r
            max_or_count(ti.abs(rate) * dt / (fraction * (r - r_c)), out, 0, 2)


@ti.kernel
def stage_next(Z: V2, K: V2, h: ti.f64, c: ti.f64, n: ti.i32, S: V2, acc: V2,
               serial: ti.template()):
    """After k2 or k3: acc = acc + c K (c = 2) and S = Z + h K."""
    ti.loop_config(serialize=serial)
    for k in range(n):
        acc[k] = acc[k] + c * K[k]
        S[k] = Z[k] + h * K[k]


@ti.kernel
def stage_last(Z: V2, K: V2, acc: V2, w: ti.f64, r0: F1, p: F1, n: ti.i32, Z1: V2, out: F1,
               radial: ti.template(), serial: ti.template()):
    """After k4: the RK4 sum Z1 = Z + w (acc + K4) (w = h/6) and its tests at the step's end
    pose: out[1] = min_k (|zeta_k| - r_c) (the removal test), with ``radial`` out[0] =
    max_k | |zeta_k| - r0_k | / (fraction (r0_k - r_c)) (the radial test); out[2] counts
    non-finite positions, out[3] non-finite ratios.

    ``p`` = [z0.re, z0.im, cos(theta), sin(theta), zeta_c.re, zeta_c.im, alpha, r_c, fraction]
    (the pose and shape at the step's end).
    """
    out[0] = 0.0
    out[1] = ti.math.inf
    out[2] = 0.0
    out[3] = 0.0
    z0, rot_inv, zeta_c, alpha, r_c, fraction = end_pose(p)
    ti.loop_config(serialize=serial)
    for k in range(n):
        Zk = Z[k] + w * (acc[k] + K[k])
        Z1[k] = Zk
        r = circle_radius(Zk, z0, rot_inv, zeta_c, alpha)
        if nonfinite(Zk[0]) + nonfinite(Zk[1]):
            ti.atomic_add(out[2], 1.0)
        else:
            ti.atomic_min(out[1], r - r_c)
        if ti.static(radial):
            max_or_count(ti.abs(r - r0[k]) / (fraction * (r0[k] - r_c)), out, 0, 3)
