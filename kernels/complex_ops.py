"""Complex arithmetic on ``vec2`` for use inside kernels (``ti.func``)."""

import taichi as ti

vec2 = ti.math.vec2


@ti.func
def cmul(a: vec2, b: vec2) -> vec2:
    return vec2(a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


@ti.func
def cinv(a: vec2) -> vec2:
    r2 = a[0] * a[0] + a[1] * a[1]
    return vec2(a[0] / r2, -a[1] / r2)


@ti.func
def cinv1(a: vec2) -> vec2:
    """1/a with one division and two products (:func:`cinv` divides twice: other roundings)."""
    t = 1.0 / (a[0] * a[0] + a[1] * a[1])
    return vec2(a[0] * t, -a[1] * t)


@ti.func
def mul_i(a: vec2) -> vec2:
    """i a."""
    return vec2(-a[1], a[0])


@ti.func
def re_mul(a: vec2, b: vec2) -> ti.f64:
    """Re(a b)."""
    return a[0] * b[0] - a[1] * b[1]


@ti.func
def cdiv(a: vec2, b: vec2) -> vec2:
    return cmul(a, cinv(b))


@ti.func
def cconj(a: vec2) -> vec2:
    return vec2(a[0], -a[1])


@ti.func
def cabs2(a: vec2) -> ti.f64:
    return a[0] * a[0] + a[1] * a[1]


@ti.func
def csqrt(a: vec2) -> vec2:
    """Principal square root (branch cut on the negative real axis)."""
    r = ti.sqrt(cabs2(a))
    re = ti.sqrt(ti.max(0.5 * (r + a[0]), 0.0))
    im = ti.sqrt(ti.max(0.5 * (r - a[0]), 0.0))
    if a[1] < 0.0:
        im = -im
    return vec2(re, im)


@ti.func
def clog(a: vec2) -> vec2:
    """Principal logarithm."""
    return vec2(0.5 * ti.log(cabs2(a)), ti.atan2(a[1], a[0]))
