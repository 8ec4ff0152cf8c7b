"""Wake kernels: circle-plane geometry, impulse contributions and vortex velocities.

MODEL.md sections 4-5. One launch of :func:`wake_geometry` then one of
:func:`wake_velocity_direct` (or a fast Cauchy sum followed by :func:`wake_velocity`) per
right-hand-side evaluation; the host solves the 3x3 momentum balance between the two.

``serial`` (compile-time) runs the loop on the calling thread: Taichi's parallel-for costs about
0.1 ms per launch on CPU, more than the whole loop at small N.

Parameter arrays (float64, filled by ``taichi_fish.dynamics``):

``geo`` = [z0.re, z0.im, cos(theta), sin(theta), zeta_c.re, zeta_c.im, alpha, r_c, rho,
           aO.re, aO.im, bO.re, bO.im, constO.im]      (a, b, const of w_Omega)
``vel`` = [A.re, A.im, B.re, B.im, D.re, D.im, zeta_c.re, zeta_c.im, alpha, cos(theta), sin(theta)]
          (the body potential U w_U + V w_V + Omega w_Omega + Psi w_s as one Laurent triple)
"""

import taichi as ti

from .cauchy import V2
from .complex_ops import cabs2, cconj, cdiv, cinv, cmul, csqrt, vec2

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)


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


@ti.kernel
def wake_geometry(
    Z: V2, gamma: F1, geo: F1, zeta: V2, sources: V2, weights: V2, impulse: F2,
    serial: ti.template(),
):
    """World positions Z_k -> circle-plane zeta_k; Cauchy sources (vortices then images) with
    weights i*gamma and -i*gamma; per-vortex impulse contributions (A_k, Px_k, Py_k).

    Contributions are written per vortex and summed on the host, so the sum is deterministic
    (bit-identical reruns), unlike a parallel atomic reduction.
    """
    n = Z.shape[0]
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
    for k in range(n):
        z = cmul(rot_inv, Z[k] - z0)  # body frame
        zk = inverse_map(z, zeta_c, alpha)
        img = r2 * zk / cabs2(zk)  # r_c^2 / conj(zeta_k)
        g = gamma[k]
        zeta[k] = zk
        sources[k] = zk
        sources[n + k] = img
        weights[k] = vec2(0.0, g)
        weights[n + k] = vec2(0.0, -g)
        # P_k = 2 pi i rho gamma (zeta - image)
        dp = zk - img
        impulse[k, 1] = -two_pi * rho * g * dp[1]
        impulse[k, 2] = two_pi * rho * g * dp[0]
        # A_k = rho gamma (2 pi Im w_Omega(zeta) + pi |z|^2)
        wO = cdiv(aO, zk) + cdiv(bO, zk + zeta_c)
        impulse[k, 0] = rho * g * (two_pi * (wO[1] + cO) + ti.math.pi * cabs2(z))


@ti.func
def direct_sum(t: vec2, sources: ti.template(), weights: ti.template()) -> vec2:
    """sum_j w_j / (t - s_j), exact coincidences skipped (the vortex's own singular term)."""
    acc_re = 0.0
    acc_im = 0.0
    for j in range(sources.shape[0]):
        dx = t[0] - sources[j][0]
        dy = t[1] - sources[j][1]
        r2 = dx * dx + dy * dy
        inv = 0.0
        if r2 > 0.0:
            inv = 1.0 / r2
        wr = weights[j][0]
        wi = weights[j][1]
        acc_re += (wr * dx + wi * dy) * inv
        acc_im += (wi * dx - wr * dy) * inv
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
def wake_velocity_direct(zeta: V2, sources: V2, weights: V2, vel: F1, dZ: V2,
                         serial: ti.template()):
    """World-frame vortex velocities with the Cauchy sum done directly (N x 2N)."""
    ti.loop_config(serialize=serial)
    for k in range(zeta.shape[0]):
        zk = zeta[k]
        s = direct_sum(zk, sources, weights)
        dZ[k] = world_velocity(zk, weights[k][1], s, vel)


@ti.kernel
def wake_velocity(zeta: V2, weights: V2, cauchy: V2, vel: F1, dZ: V2, serial: ti.template()):
    """World-frame vortex velocities from a precomputed Cauchy sum (fast summation path)."""
    ti.loop_config(serialize=serial)
    for k in range(zeta.shape[0]):
        dZ[k] = world_velocity(zeta[k], weights[k][1], cauchy[k], vel)
