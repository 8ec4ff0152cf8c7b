"""The inverse DFT of the two rows of a recorded row's node values, inside a serial kernel.

X_k = sum_t x_t e^{+2 pi i t k / n} (numpy's ``ifft`` with ``norm="forward"``: no 1/n) as a
self-sorting (Stockham) mixed-radix transform, n = p_1 p_2 ... p_S: radix 4 while 4 divides what
is left, then 2, 3, 5 and any other prime in increasing order. After stage s (L = p_1 ... p_s,
M = n / L) the work array holds at index k + L r (k < L, r < M) the L-point transform of the
samples x_{r + M t}, t < L; stage s + 1 combines p of them (M' = M / p):

    Y'_{k + L v, r} = sum_u e^{2 pi i u v / p} e^{2 pi i u k / (p L)} Y_{k, r + M' u},

so the result comes out in natural order, with no bit reversal. Radices 2, 3, 4 and 5 have their
butterflies and loops written out (one function of a static radix, its values in Taichi
matrices, made the front end, which runs in every process, ~0.35 s slower); another prime p
sums its p terms directly (p^2 products a group: the
loads' node counts are 5-smooth, ``taichi_fish.model.loads.fft_size``, so only a caller with
another n takes that branch).

Layout: one flat float64 work array of two halves, each ROWS rows of n complex values (re, im),
row after row: the input in the first half (or, for :func:`inverse_dft_from`, where its stages
start, :func:`input_offset`), the result in the second (numpy: the flat float view of a
complex128 array (2, ROWS, n)). The stages go back and forth between the halves, so
every stage's code is compiled once (Taichi's front end inlines each call; its compile time
grows with the code). ``unit`` is the table e^{2 pi i j / n}, (n, 2) as (re, im): every twiddle
of every stage is one of its entries.
"""

import taichi as ti

from .complex_ops import cmul, mul_i, vec2

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
ROWS = 2  # the rows every transform here takes (w' and dw/dt on the nodes)

_C3 = 0.8660254037844386  # sin(2 pi / 3)
_C51, _C52 = 0.30901699437494745, -0.8090169943749475  # cos(2 pi / 5), cos(4 pi / 5)
_S51, _S52 = 0.9510565162951535, 0.5877852522924731  # sin(2 pi / 5), sin(4 pi / 5)


@ti.func
def _at(a: ti.template(), i: ti.i32) -> vec2:
    return vec2(a[i], a[i + 1])


@ti.func
def _put(a: ti.template(), i: ti.i32, v: vec2):
    a[i], a[i + 1] = v[0], v[1]


@ti.func
def _unit(unit: ti.template(), j: ti.i32) -> vec2:
    return vec2(unit[j, 0], unit[j, 1])


@ti.func
def _radix(m: ti.i32) -> ti.i32:
    """The next stage's radix for m samples left: 4, 2, else m's smallest odd prime factor."""
    p = m
    if m % 4 == 0:
        p = 4
    elif m % 2 == 0:
        p = 2
    else:
        q = 3
        while q * q <= m:
            if m % q == 0:
                p = q
                break
            q += 2
    return p


@ti.func
def _radix4(a: ti.template(), src: ti.i32, dst: ti.i32, unit: ti.template(), n: ti.i32,
            L: ti.i32, Mp: ti.i32):
    step = 2 * L * Mp  # between a group's inputs, in floats
    for k in range(L):
        w1, w2, w3 = _unit(unit, k * Mp), _unit(unit, 2 * k * Mp), _unit(unit, 3 * k * Mp)
        for r in range(Mp):
            for row in range(ROWS):
                i0 = src + 2 * (row * n + k + L * r)
                o0 = dst + 2 * (row * n + k + 4 * L * r)
                a0 = _at(a, i0)
                a1 = cmul(w1, _at(a, i0 + step))
                a2 = cmul(w2, _at(a, i0 + 2 * step))
                a3 = cmul(w3, _at(a, i0 + 3 * step))
                s02, d02, s13 = a0 + a2, a0 - a2, a1 + a3
                j13 = mul_i(a1 - a3)  # e^{2 pi i / 4} = i
                _put(a, o0, s02 + s13)
                _put(a, o0 + 2 * L, d02 + j13)
                _put(a, o0 + 4 * L, s02 - s13)
                _put(a, o0 + 6 * L, d02 - j13)


@ti.func
def _radix2(a: ti.template(), src: ti.i32, dst: ti.i32, unit: ti.template(), n: ti.i32,
            L: ti.i32, Mp: ti.i32):
    step = 2 * L * Mp
    for k in range(L):
        w1 = _unit(unit, k * Mp)
        for r in range(Mp):
            for row in range(ROWS):
                i0 = src + 2 * (row * n + k + L * r)
                o0 = dst + 2 * (row * n + k + 2 * L * r)
                a0 = _at(a, i0)
                a1 = cmul(w1, _at(a, i0 + step))
                _put(a, o0, a0 + a1)
                _put(a, o0 + 2 * L, a0 - a1)


@ti.func
def _radix3(a: ti.template(), src: ti.i32, dst: ti.i32, unit: ti.template(), n: ti.i32,
            L: ti.i32, Mp: ti.i32):
    step = 2 * L * Mp
    for k in range(L):
        w1, w2 = _unit(unit, k * Mp), _unit(unit, 2 * k * Mp)
        for r in range(Mp):
            for row in range(ROWS):
                i0 = src + 2 * (row * n + k + L * r)
                o0 = dst + 2 * (row * n + k + 3 * L * r)
                a0 = _at(a, i0)
                a1 = cmul(w1, _at(a, i0 + step))
                a2 = cmul(w2, _at(a, i0 + 2 * step))
                t1 = a1 + a2
                t2 = a0 - 0.5 * t1
                t3 = _C3 * mul_i(a1 - a2)
                _put(a, o0, a0 + t1)
                _put(a, o0 + 2 * L, t2 + t3)
                _put(a, o0 + 4 * L, t2 - t3)


@ti.func
def _radix5(a: ti.template(), src: ti.i32, dst: ti.i32, unit: ti.template(), n: ti.i32,
            L: ti.i32, Mp: ti.i32):
    step = 2 * L * Mp
    for k in range(L):
        w1, w2 = _unit(unit, k * Mp), _unit(unit, 2 * k * Mp)
        w3, w4 = _unit(unit, 3 * k * Mp), _unit(unit, 4 * k * Mp)
        for r in range(Mp):
            for row in range(ROWS):
                i0 = src + 2 * (row * n + k + L * r)
                o0 = dst + 2 * (row * n + k + 5 * L * r)
                a0 = _at(a, i0)
                a1 = cmul(w1, _at(a, i0 + step))
                a2 = cmul(w2, _at(a, i0 + 2 * step))
                a3 = cmul(w3, _at(a, i0 + 3 * step))
                a4 = cmul(w4, _at(a, i0 + 4 * step))
                t1, t2, t3, t4 = a1 + a4, a2 + a3, a1 - a4, a2 - a3
                m1 = a0 + _C51 * t1 + _C52 * t2
                m2 = a0 + _C52 * t1 + _C51 * t2
                n1 = mul_i(_S51 * t3 + _S52 * t4)
                n2 = mul_i(_S52 * t3 - _S51 * t4)
                _put(a, o0, a0 + t1 + t2)
                _put(a, o0 + 2 * L, m1 + n1)
                _put(a, o0 + 4 * L, m2 + n2)
                _put(a, o0 + 6 * L, m2 - n2)
                _put(a, o0 + 8 * L, m1 - n1)


@ti.func
def _radix_p(a: ti.template(), src: ti.i32, dst: ti.i32, unit: ti.template(), n: ti.i32,
             L: ti.i32, Mp: ti.i32, p: ti.i32):
    """Any radix p, its p terms summed directly: output k + L v takes input u with the twiddle
    e^{2 pi i u Mp (k + L v) / n}."""
    step = 2 * L * Mp
    for k in range(L):
        for r in range(Mp):
            for row in range(ROWS):
                i0 = src + 2 * (row * n + k + L * r)
                o0 = dst + 2 * (row * n + k + p * L * r)
                for v in range(p):
                    turn = (Mp * (k + L * v)) % n
                    acc = _at(a, i0)
                    j = 0
                    for u in range(1, p):
                        j = (j + turn) % n
                        acc += cmul(_unit(unit, j), _at(a, i0 + u * step))
                    _put(a, o0 + 2 * L * v, acc)


@ti.func
def _stage(a: ti.template(), src: ti.i32, dst: ti.i32, unit: ti.template(), n: ti.i32,
           L: ti.i32, Mp: ti.i32, p: ti.i32):
    """One stage of radix p from the half at float offset ``src`` into the one at ``dst``:
    group (k, r) of each row reads elements k + L r + u L Mp (u < p) and writes k + L v + p L r
    (v < p); float index = offset + 2 (row n + element). The twiddles of u k Mp < p L Mp = n."""
    if p == 4:
        _radix4(a, src, dst, unit, n, L, Mp)
    elif p == 2:
        _radix2(a, src, dst, unit, n, L, Mp)
    elif p == 3:
        _radix3(a, src, dst, unit, n, L, Mp)
    elif p == 5:
        _radix5(a, src, dst, unit, n, L, Mp)
    else:
        _radix_p(a, src, dst, unit, n, L, Mp, p)


@ti.func
def _stages(m: ti.i32) -> ti.i32:
    count = 0
    while m > 1:
        m //= _radix(m)
        count += 1
    return count


@ti.func
def input_offset(n: ti.i32) -> ti.i32:
    """Where :func:`inverse_dft_from` takes its input, in floats: the half of ``a`` from which
    the stages, back and forth, end in the second half (the first half for an odd number of
    stages, else the second)."""
    out = 0
    if _stages(n) % 2 == 0:
        out = 2 * ROWS * n
    return out


@ti.func
def inverse_dft(a: ti.template(), unit: ti.template(), n: ti.i32):
    """The inverse DFT (no 1/n) of the ROWS rows in the first half of ``a`` into its second half
    (the first is overwritten). Serial: call it from a serial task."""
    half = 2 * ROWS * n
    src = input_offset(n)
    if src != 0:  # an even number of stages would end in the first half: copy it over
        for e in range(half):
            a[half + e] = a[e]
    inverse_dft_from(a, unit, n)


@ti.func
def inverse_dft_from(a: ti.template(), unit: ti.template(), n: ti.i32):
    """:func:`inverse_dft` of the ROWS rows at :func:`input_offset` (a caller that writes them
    there saves the copy), the result in the second half of ``a``."""
    half = 2 * ROWS * n
    src = input_offset(n)
    L, m = 1, n
    while m > 1:
        p = _radix(m)
        m //= p
        _stage(a, src, half - src, unit, n, L, m, p)
        src = half - src
        L *= p


@ti.kernel
def inverse_dft_rows(a: F1, unit: F2, n: ti.i32):
    """:func:`inverse_dft` as a kernel of its own (the tests' and benchmarks' entry point)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        inverse_dft(a, unit, n)


@ti.kernel
def inverse_dft_from_rows(a: F1, unit: F2, n: ti.i32):
    """:func:`inverse_dft_from` as a kernel of its own (the tests' and benchmarks' entry point)."""
    ti.loop_config(serialize=True)
    for _ in range(1):
        inverse_dft_from(a, unit, n)
