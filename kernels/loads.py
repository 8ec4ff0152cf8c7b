"""Series of the vortex sums on the body circle (taichi_fish.model.loads).

For sources s_j outside the circle |zeta| = r (the vortices), on the circle

    sum_j g_j / (zeta - s_j) = sum_k G_k (zeta / r)^k,   G_k = -sum_j g_j r^k / s_j^(k+1),

and likewise H_k for weights h_j. The kernel accumulates G_k for a real weight g_j (gamma_j)
and H_k for a complex weight h_j (gamma_j times the vortex's circle-plane velocity) for
k < terms[j], each source's own number of terms (its series falls like (r/|s_j|)^k); the images'
series follow from these (host code, MODEL.md section 3). ``sources``: (M, 2) positions as
(re, im); ``weights``: (M, 3) rows (g, Re h, Im h); ``out``: (K, 4), zeroed by the caller,
rows (Re G_k, Im G_k, Re H_k, Im H_k).

Four consecutive sources go together (four independent running powers per step, the terms of
the group's longest series; extra terms only add accuracy), in a serial loop: each G_k sums its
terms in source order, bit for bit the same at every call.
"""

import taichi as ti

F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
I1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
V4 = ti.types.vector(4, ti.f64)


@ti.func
def _start(sources: ti.template(), weights: ti.template(), j: ti.i32, r: ti.f64):
    """Source j's k = 0 term p = -1/s, its ratio x = r/s and weights (zero past the end)."""
    sx, sy, g, hr, hi = 2.0 * r, 0.0, 0.0, 0.0, 0.0
    if j < sources.shape[0]:
        sx, sy = sources[j, 0], sources[j, 1]
        g, hr, hi = weights[j, 0], weights[j, 1], weights[j, 2]
    inv = 1.0 / (sx * sx + sy * sy)
    return V4(-sx * inv, sy * inv, r * sx * inv, -r * sy * inv), V4(g, hr, hi, 0.0)


@ti.func
def _term(p: V4, w: V4) -> V4:
    """(g p, h p) as (re, im, re, im)."""
    return V4(w[0] * p[0], w[0] * p[1], w[1] * p[0] - w[2] * p[1], w[1] * p[1] + w[2] * p[0])


@ti.func
def _next(p: V4) -> V4:
    """p times x (p[0:2] the term, p[2:4] the ratio)."""
    return V4(p[0] * p[2] - p[1] * p[3], p[0] * p[3] + p[1] * p[2], p[2], p[3])


@ti.func
def add_group_terms(out: ti.template(), n_k: ti.i32, p0: V4, p1: V4, p2: V4, p3: V4, w0: V4,
                    w1: V4, w2: V4, w3: V4):
    """out[k] += the k-th terms of four sources' series, k < n_k, summed in source order: each
    source's start p (its k = 0 term, then its ratio x) and weights w (g, Re h, Im h, unused)."""
    q0, q1, q2, q3 = p0, p1, p2, p3
    for k in range(n_k):
        t = (_term(q0, w0) + _term(q1, w1)) + (_term(q2, w2) + _term(q3, w3))
        for c in ti.static(range(4)):
            out[k, c] += t[c]
        q0 = _next(q0)
        q1 = _next(q1)
        q2 = _next(q2)
        q3 = _next(q3)


@ti.kernel
def circle_series(sources: F2, weights: F2, terms: I1, r: ti.f64, out: F2):
    m = sources.shape[0]
    if m > 0:  # a loop inside a branch is a serial task (plain additions to ``out``)
        for q in range((m + 3) // 4):
            j = 4 * q
            n_k = terms[j]
            for i in ti.static(range(1, 4)):
                if j + i < m:
                    n_k = ti.max(n_k, terms[j + i])
            p0, w0 = _start(sources, weights, j, r)
            p1, w1 = _start(sources, weights, j + 1, r)
            p2, w2 = _start(sources, weights, j + 2, r)
            p3, w3 = _start(sources, weights, j + 3, r)
            add_group_terms(out, n_k, p0, p1, p2, p3, w0, w1, w2, w3)
