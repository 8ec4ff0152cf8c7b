"""Stream-function kernels: psi = Im W at world-frame points, NaN inside the foil.

MODEL.md sections 1-3. For a world point Z the body-frame point is z = e^{-i theta}(Z - z0) and
the circle-plane point zeta = F^{-1}(z) (:func:`taichi_fish.kernels.wake.inverse_map`, which
returns the root of larger |zeta|). The two roots zeta_1, zeta_2 of F(zeta) = z satisfy
(zeta_1 + zeta_c)(zeta_2 + zeta_c) = alpha^2: for z outside the foil exactly one lies outside the
circle, for z inside the foil both lie inside (the disk minus its image under
s -> alpha^2/s maps two-to-one onto the foil). So z is inside the foil iff the larger root has
|zeta| <= r_c, and that is the mask; no outline polygon is involved, the cusp included.

Outside the foil, with the body potential written as one Laurent triple (a, b, d):

    psi = Im[a/zeta + b/(zeta + zeta_c) + d log(1 + zeta_c/zeta)]
          + sum_k gamma_k (log|zeta - zeta_k| - log|zeta - r_c^2/conj zeta_k|)

(Im of i gamma log(.) is gamma log|.|, free of branch cuts; |zeta_c/zeta| < 1 outside the
circle, so the principal log(1 + zeta_c/zeta) is the branch of the basis functions.) Every term
vanishes at infinity, so psi(infinity) = 0: the additive constant of w_Omega (MODEL.md section
3), which only enters the vortex angular impulse, is left out -- kept, it would shift the whole
field by Omega Im(const) and swamp the symmetric colour scale. The vortex
pair is evaluated as (gamma_k/2) log(|zeta - zeta_k|^2 / |zeta - image_k|^2): one log per vortex,
by :func:`log_positive` (exponent bits + an atanh series, full f64 accuracy, about 3x faster
than the libm call Taichi emits, which dominates the cost at large N).

Each kernel is one launch per frame: its first top-level loop maps the wake Z_k -> zeta_k and
images into a scratch array, the second evaluates the points (Taichi runs the loops in order).

Parameter array ``par`` (float64, filled by ``taichi_fish.flow.stream.stream_params``):

    [z0.re, z0.im, cos(theta), sin(theta), zeta_c.re, zeta_c.im, alpha, r_c,
     a.re, a.im, b.re, b.im, d.re, d.im]
"""

import taichi as ti

from .cauchy import V2
from .complex_ops import cabs2, cdiv, cmul, vec2
from .wake import inverse_map

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

N_PAR = 14

_LN2 = 0.6931471805599453
_SQRT2 = 1.4142135623730951


@ti.func
def log_positive(x: ti.f64) -> ti.f64:
    """Natural log of a positive, normal f64 x (relative error a few ulp).

    x = 2^e m with m in [1/sqrt 2, sqrt 2); log m = 2 atanh(t), t = (m-1)/(m+1), |t| <= 0.1716,
    summed to t^21 (truncation below 1e-18). x = 0 gives a large negative finite value
    (about -710) instead of -inf: only a grid point sitting exactly on a vortex sees it.
    """
    bits = ti.bit_cast(x, ti.u64)
    e = ti.cast((bits >> ti.u64(52)) & ti.u64(0x7FF), ti.i32) - 1023
    m = ti.bit_cast((bits & ti.u64(0x000FFFFFFFFFFFFF)) | ti.u64(0x3FF0000000000000), ti.f64)
    if m > _SQRT2:
        m *= 0.5
        e += 1
    t = (m - 1.0) / (m + 1.0)
    t2 = t * t
    p = 1.0 / 21.0
    for k in ti.static(range(9, -1, -1)):
        p = p * t2 + 1.0 / (2 * k + 1)
    return 2.0 * t * p + ti.cast(e, ti.f64) * _LN2


@ti.func
def _world_to_circle(Zp: vec2, par: ti.template()) -> vec2:
    """zeta = F^{-1}(e^{-i theta}(Z - z0)), the root of larger |zeta|."""
    z0 = vec2(par[0], par[1])
    rot_inv = vec2(par[2], -par[3])
    zeta_c = vec2(par[4], par[5])
    return inverse_map(cmul(rot_inv, Zp - z0), zeta_c, par[6])


@ti.func
def _map_wake(Z: ti.template(), par: ti.template(), sources: ti.template(),
              serial: ti.template()):
    """sources[k] = zeta_k, sources[n + k] = r_c^2 / conj(zeta_k)."""
    n = Z.shape[0]
    r2 = par[7] * par[7]
    ti.loop_config(serialize=serial)
    for k in range(n):
        zk = _world_to_circle(Z[k], par)
        sources[k] = zk
        sources[n + k] = r2 * zk / cabs2(zk)


@ti.func
def _psi_at(Zp: vec2, gamma: ti.template(), sources: ti.template(), par: ti.template()) -> ti.f64:
    """psi = Im W at the world point Zp, NaN inside the foil (|zeta| <= r_c)."""
    zeta = _world_to_circle(Zp, par)
    r_c = par[7]
    out = ti.math.nan
    if cabs2(zeta) > r_c * r_c:
        zeta_c = vec2(par[4], par[5])
        a = vec2(par[8], par[9])
        b = vec2(par[10], par[11])
        d = vec2(par[12], par[13])
        u = cdiv(zeta_c, zeta)
        one_u = vec2(1.0 + u[0], u[1])
        log1 = vec2(0.5 * ti.log(cabs2(one_u)), ti.atan2(one_u[1], one_u[0]))
        body = cdiv(a, zeta) + cdiv(b, zeta + zeta_c) + cmul(d, log1)
        n = gamma.shape[0]
        acc = 0.0
        for k in range(n):
            d1 = zeta - sources[k]
            d2 = zeta - sources[n + k]
            acc += gamma[k] * log_positive(cabs2(d1) / cabs2(d2))
        out = body[1] + 0.5 * acc
    return out


@ti.kernel
def stream_grid(x: F1, y: F1, Z: V2, gamma: F1, par: F1, sources: V2, psi: F2,
                serial: ti.template()):
    """psi[j, i] = psi(x[i] + i y[j]) on a world-frame grid (NaN inside the foil).

    ``sources`` is scratch of length 2N (vortices then images); ``serial`` serialises the
    wake-mapping loop (small N), the grid loop is always parallel.
    """
    _map_wake(Z, par, sources, serial)
    for j, i in ti.ndrange(y.shape[0], x.shape[0]):
        psi[j, i] = _psi_at(vec2(x[i], y[j]), gamma, sources, par)


@ti.kernel
def stream_points(P: V2, Z: V2, gamma: F1, par: F1, sources: V2, psi: F1,
                  serial: ti.template()):
    """psi[m] = psi(P[m]) at arbitrary world-frame points (NaN inside the foil)."""
    _map_wake(Z, par, sources, serial)
    for m in range(P.shape[0]):
        psi[m] = _psi_at(P[m], gamma, sources, par)
