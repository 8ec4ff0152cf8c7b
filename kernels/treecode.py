"""Fast multipole (dual-tree FMM) kernels for the Cauchy sum and the log-potential sum.

For sources s_j with complex weights w_j and a target z the two sums are

    S(z) = sum_j w_j / (z - s_j)           (mode CAUCHY; exact coincidences skipped)
    F(z) = sum_j w_j log(z - s_j)          (mode LOG; the caller uses real weights and Re F)

Expansions (all scaled by the cell radius rho so coefficients stay O(sum |w|) at any order):

* multipole of source cell B about c_B:  M_k = sum_j w_j ((s_j - c_B) / rho_B)^k,  k = 0..p
  (S(z) = sum_k M_k rho_B^k / (z - c_B)^(k+1); the log expansion uses the same moments);
* local of target cell A about c_A:      S(z) ~ sum_l L_l ((z - c_A) / rho_A)^l.

M2L keeps exactly the terms of total degree k + l <= p of the double Taylor series of
1 / (D + u - v) (D = c_A - c_B, u = z - c_A, v = s - c_B), so with the separation test
r_A + r_B <= theta |D| the dropped part is bounded by theta^(p+1) / ((1 - theta) |D|) per unit
weight; M2M and L2L are exact re-expansions. The host (``taichi_fish.vortex_sums.summation``)
turns a tolerance into p and builds the tree and interaction lists
(``taichi_fish.vortex_sums.tree``); these kernels only do the arithmetic. Every kernel is
parallel over its outermost loop and writes disjoint outputs; the compile-time flag ``serial``
runs that loop on the calling thread instead, for inputs so small that waking the thread pool
(~50-100 us) would cost more than the work.

Per-cell data comes packed in two tables, because every ndarray argument costs ~10 us of launch
overhead and small problems launch ~100 kernels:

* ``geo``  float64 (cells, 4): centre x, centre y, expansion scale rho, separation radius;
* ``topo`` int32   (cells, 5): first child, child count, parent, first point, end point.
"""

import taichi as ti

from .cauchy import cauchy_pairs4, lanes4
from .complex_ops import cinv, clog, cmul, vec2

V2 = ti.types.ndarray(dtype=vec2, ndim=1)
C2 = ti.types.ndarray(dtype=vec2, ndim=2)  # (cells, p + 1) expansion coefficients
F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
I1 = ti.types.ndarray(dtype=ti.i32, ndim=1)
I2 = ti.types.ndarray(dtype=ti.i32, ndim=2)

#: Largest supported expansion order (size of the per-thread scratch arrays).
P_MAX = 64

MODE_CAUCHY = 0
MODE_LOG = 1

#: Pair kinds of the dual-tree traversal.
PAIR_M2L = 0
PAIR_P2P = 1
PAIR_SPLIT_T = 2
PAIR_SPLIT_S = 3

# columns of geo / topo
GX, GY, GRHO, GRAD = 0, 1, 2, 3
TCF, TCC, TPAR, TS, TE = 0, 1, 2, 3, 4


@ti.func
def _center(geo: ti.template(), c):
    return vec2(geo[c, GX], geo[c, GY])


# --------------------------------------------------------------------------------------------
# dual-tree traversal


@ti.func
def _classify(
    a,
    b,
    geo_t: ti.template(),
    topo_t: ti.template(),
    geo_s: ti.template(),
    topo_s: ti.template(),
    theta2,
    pair_limit,
):
    """(kind, number of child pairs) of the cell pair (a, b); see :func:`tree_classify`."""
    dx = geo_t[a, GX] - geo_s[b, GX]
    dy = geo_t[a, GY] - geo_s[b, GY]
    ra = geo_t[a, GRAD]
    rb = geo_s[b, GRAD]
    rsum = ra + rb
    far = rsum * rsum < theta2 * (dx * dx + dy * dy)
    ca = topo_t[a, TCC]
    cb = topo_s[b, TCC]
    k = PAIR_SPLIT_S
    m = cb
    if ca == 0 and cb == 0:
        na = ti.cast(topo_t[a, TE] - topo_t[a, TS], ti.f64)
        nb = ti.cast(topo_s[b, TE] - topo_s[b, TS], ti.f64)
        k = PAIR_P2P
        m = 0
        if far and na * nb > pair_limit:
            k = PAIR_M2L
    elif far:
        k = PAIR_M2L
        m = 0
    elif ca > 0 and (cb == 0 or ra >= rb):
        k = PAIR_SPLIT_T
        m = ca
    return ti.math.ivec2(k, m)


@ti.kernel
def tree_classify(
    pairs: I2,
    geo_t: F2,
    topo_t: I2,
    geo_s: F2,
    topo_s: I2,
    theta2: ti.f64,
    pair_limit: ti.f64,
    out: I2,
    serial: ti.template(),
):
    """Classify target/source cell pairs for the dual-tree traversal.

    Far (r_a + r_b < theta |c_a - c_b|) -> M2L, unless both are leaves with n_a n_b <= pair_limit
    (then P2P, cheaper); near leaves -> P2P; otherwise split the non-leaf / larger cell.
    ``out[i] = (kind, number of child pairs a split produces or 0)``.
    """
    ti.loop_config(serialize=serial)
    for i in range(pairs.shape[0]):
        km = _classify(pairs[i, 0], pairs[i, 1], geo_t, topo_t, geo_s, topo_s, theta2, pair_limit)
        out[i, 0] = km[0]
        out[i, 1] = km[1]


@ti.kernel
def tree_traverse_serial(
    geo_t: F2,
    topo_t: I2,
    geo_s: F2,
    topo_s: I2,
    theta2: ti.f64,
    pair_limit: ti.f64,
    buf: I2,
    m2l: I2,
    p2p: I2,
    counts: I1,
):
    """The whole breadth-first traversal in one serial launch, for small trees.

    Same classification and the same output order as the tree_classify / tree_expand rounds
    (so results are identical), without ~2 launches per tree level. ``buf`` holds two
    frontiers of ``buf.shape[0] // 2`` pairs; ``counts = (n_m2l, n_p2p, overflow)``, and on
    overflow the caller retries with the parallel rounds.
    """
    ti.loop_config(serialize=True)
    for _ in range(1):
        cap = buf.shape[0] // 2
        buf[0, 0] = 0
        buf[0, 1] = 0
        n = 1
        base = 0
        nm = 0
        n_p = 0
        bad = 0
        while n > 0 and bad == 0:
            nxt = cap - base
            nn = 0
            for i in range(n):
                a = buf[base + i, 0]
                b = buf[base + i, 1]
                km = _classify(a, b, geo_t, topo_t, geo_s, topo_s, theta2, pair_limit)
                k = km[0]
                m = km[1]
                if k == PAIR_M2L:
                    if nm < m2l.shape[0]:
                        m2l[nm, 0] = a
                        m2l[nm, 1] = b
                    nm += 1
                elif k == PAIR_P2P:
                    if n_p < p2p.shape[0]:
                        p2p[n_p, 0] = a
                        p2p[n_p, 1] = b
                    n_p += 1
                elif nn + m <= cap:
                    if k == PAIR_SPLIT_T:
                        c0 = topo_t[a, TCF]
                        for c in range(m):
                            buf[nxt + nn + c, 0] = c0 + c
                            buf[nxt + nn + c, 1] = b
                    else:
                        c0 = topo_s[b, TCF]
                        for c in range(m):
                            buf[nxt + nn + c, 0] = a
                            buf[nxt + nn + c, 1] = c0 + c
                    nn += m
                else:
                    bad = 1
            if nm > m2l.shape[0] or n_p > p2p.shape[0]:
                bad = 1
            base = nxt
            n = nn
        counts[0] = nm
        counts[1] = n_p
        counts[2] = bad


@ti.kernel
def tree_expand(pairs: I2, kn: I2, off: I1, topo_t: I2, topo_s: I2, new: I2, serial: ti.template()):
    """Write the child pairs of every split pair i at offset ``off[i]`` of ``new``."""
    ti.loop_config(serialize=serial)
    for i in range(pairs.shape[0]):
        k = kn[i, 0]
        o = off[i]
        a = pairs[i, 0]
        b = pairs[i, 1]
        if k == PAIR_SPLIT_T:
            c0 = topo_t[a, TCF]  # children of a cell are contiguous ids
            for c in range(kn[i, 1]):
                new[o + c, 0] = c0 + c
                new[o + c, 1] = b
        elif k == PAIR_SPLIT_S:
            c0 = topo_s[b, TCF]
            for c in range(kn[i, 1]):
                new[o + c, 0] = a
                new[o + c, 1] = c0 + c


@ti.kernel
def tree_group(keys: I1, cursor: I1, perm: I1):
    """Stable counting sort: perm lists the i with keys[i] == k at cursor[k], cursor[k] + 1, ...

    ``cursor`` starts as the CSR row starts and is advanced in place. Serial on purpose: the
    order within a row is then the input order, so results are bitwise reproducible.
    """
    ti.loop_config(serialize=True)
    for i in range(keys.shape[0]):
        k = keys[i]
        perm[cursor[k]] = i
        cursor[k] += 1


# --------------------------------------------------------------------------------------------
# upward pass


@ti.kernel
def tree_p2m(pts: V2, w: V2, leaves: I1, geo: F2, topo: I2, M: C2, serial: ti.template()):
    """Multipole moments of the listed leaves from their (sorted) points."""
    p1 = M.shape[1]
    ti.loop_config(serialize=serial)
    for q in range(leaves.shape[0]):
        c = leaves[q]
        accr = ti.Vector.zero(ti.f64, P_MAX + 1)
        acci = ti.Vector.zero(ti.f64, P_MAX + 1)
        cc = _center(geo, c)
        inv = 1.0 / geo[c, GRHO]
        j0 = topo[c, TS]
        j1 = topo[c, TE]
        # Four points at a time: four independent power chains hide the multiply latency.
        for blk in range((j1 - j0 + 3) // 4):
            j = j0 + 4 * blk
            z0 = (pts[j] - cc) * inv
            z1 = z0
            z2 = z0
            z3 = z0
            w0 = w[j]
            w1 = vec2(0.0, 0.0)
            w2 = vec2(0.0, 0.0)
            w3 = vec2(0.0, 0.0)
            if j + 1 < j1:
                z1 = (pts[j + 1] - cc) * inv
                w1 = w[j + 1]
            if j + 2 < j1:
                z2 = (pts[j + 2] - cc) * inv
                w2 = w[j + 2]
            if j + 3 < j1:
                z3 = (pts[j + 3] - cc) * inv
                w3 = w[j + 3]
            for k in range(p1):
                accr[k] += w0[0] + w1[0] + w2[0] + w3[0]
                acci[k] += w0[1] + w1[1] + w2[1] + w3[1]
                w0 = cmul(w0, z0)
                w1 = cmul(w1, z1)
                w2 = cmul(w2, z2)
                w3 = cmul(w3, z3)
        for k in range(p1):
            M[c, k] = vec2(accr[k], acci[k])


@ti.kernel
def tree_m2m(cells: I1, lo: ti.i32, hi: ti.i32, geo: F2, topo: I2, binom: F2, M: C2, serial: ti.template()):
    """Moments of parents cells[lo:hi] from their children (exact binomial shift)."""
    p1 = M.shape[1]
    ti.loop_config(serialize=serial)
    for q in range(lo, hi):
        c = cells[q]
        accr = ti.Vector.zero(ti.f64, P_MAX + 1)
        acci = ti.Vector.zero(ti.f64, P_MAX + 1)
        ar = ti.Vector.zero(ti.f64, P_MAX + 1)
        ai = ti.Vector.zero(ti.f64, P_MAX + 1)
        cc = _center(geo, c)
        inv = 1.0 / geo[c, GRHO]
        c0 = topo[c, TCF]
        for ch in range(c0, c0 + topo[c, TCC]):
            d = (_center(geo, ch) - cc) * inv
            t = geo[ch, GRHO] * inv
            tp = 1.0
            for j in range(p1):
                ar[j] = M[ch, j][0] * tp
                ai[j] = M[ch, j][1] * tp
                tp *= t
            # new_k = sum_{j<=k} C(k, j) a_j d^(k-j), by Horner in d (rows k are independent).
            for k in range(p1):
                s = vec2(0.0, 0.0)
                for j in range(k + 1):
                    s = cmul(s, d) + binom[k, j] * vec2(ar[j], ai[j])
                accr[k] += s[0]
                acci[k] += s[1]
        for k in range(p1):
            M[c, k] = vec2(accr[k], acci[k])


# --------------------------------------------------------------------------------------------
# M2L


@ti.kernel
def tree_m2l(
    targets: I1,
    ptr: I1,
    sources: I1,
    geo_t: F2,
    geo_s: F2,
    M: C2,
    table: F2,
    mode: ti.i32,
    L: C2,
    serial: ti.template(),
):
    """Add to L[a] the local expansions of all far source cells of each listed target a.

    ``table[l, k]`` is C(k + l, k) (Cauchy) or C(k + l, k) / (k + l) (log), zero for k + l > p.
    Per pair: e_k = M_k (rho_B / D)^k, g_l = sum_{k <= p - l} table[l, k] e_k,
    L_l += f_l g_l with f_l = (-rho_A / D)^l / D (Cauchy) or -(-rho_A / D)^l (log, plus
    e_0 log D in L_0).
    """
    p1 = M.shape[1]
    ti.loop_config(serialize=serial)
    for q in range(targets.shape[0]):
        a = targets[q]
        accr = ti.Vector.zero(ti.f64, P_MAX + 1)
        acci = ti.Vector.zero(ti.f64, P_MAX + 1)
        er = ti.Vector.zero(ti.f64, P_MAX + 1)
        ei = ti.Vector.zero(ti.f64, P_MAX + 1)
        fr = ti.Vector.zero(ti.f64, P_MAX + 1)
        fi = ti.Vector.zero(ti.f64, P_MAX + 1)
        ca = _center(geo_t, a)
        rho_a = geo_t[a, GRHO]
        for idx in range(ptr[q], ptr[q + 1]):
            b = sources[idx]
            D = ca - _center(geo_s, b)
            inv_d = cinv(D)
            rb = geo_s[b, GRHO] * inv_d
            ra = -rho_a * inv_d
            f0 = inv_d
            if mode == MODE_LOG:
                f0 = vec2(-1.0, 0.0)
            # Powers as four interleaved chains: a single chain of p dependent complex
            # multiplies would cost more than the O(p^2) part below.
            rb2 = cmul(rb, rb)
            ra2 = cmul(ra, ra)
            rb4 = cmul(rb2, rb2)
            ra4 = cmul(ra2, ra2)
            x1 = cmul(rb2, rb)
            f1 = cmul(f0, ra)
            f2 = cmul(f0, ra2)
            f3 = cmul(f1, ra2)
            er[0] = 1.0
            ei[0] = 0.0
            er[1] = rb[0]
            ei[1] = rb[1]
            er[2] = rb2[0]
            ei[2] = rb2[1]
            er[3] = x1[0]
            ei[3] = x1[1]
            fr[0] = f0[0]
            fi[0] = f0[1]
            fr[1] = f1[0]
            fi[1] = f1[1]
            fr[2] = f2[0]
            fi[2] = f2[1]
            fr[3] = f3[0]
            fi[3] = f3[1]
            for k in range(4, p1):
                x = cmul(vec2(er[k - 4], ei[k - 4]), rb4)
                er[k] = x[0]
                ei[k] = x[1]
                y = cmul(vec2(fr[k - 4], fi[k - 4]), ra4)
                fr[k] = y[0]
                fi[k] = y[1]
            for k in range(p1):
                ek = cmul(M[b, k], vec2(er[k], ei[k]))
                er[k] = ek[0]
                ei[k] = ek[1]
            for l in range(p1):
                gr = 0.0
                gi = 0.0
                for k in range(p1 - l):
                    gr += table[l, k] * er[k]
                    gi += table[l, k] * ei[k]
                accr[l] += fr[l] * gr - fi[l] * gi
                acci[l] += fr[l] * gi + fi[l] * gr
            if mode == MODE_LOG:
                v = cmul(vec2(er[0], ei[0]), clog(D))
                accr[0] += v[0]
                acci[0] += v[1]
        for l in range(p1):
            L[a, l] += vec2(accr[l], acci[l])


# --------------------------------------------------------------------------------------------
# downward pass and evaluation


@ti.kernel
def tree_l2l(cells: I1, lo: ti.i32, hi: ti.i32, geo: F2, topo: I2, binom: F2, L: C2, serial: ti.template()):
    """Add the parent's local expansion, re-centred (exactly), to each of cells[lo:hi]."""
    p1 = L.shape[1]
    ti.loop_config(serialize=serial)
    for q in range(lo, hi):
        c = cells[q]
        par = topo[c, TPAR]
        inv = 1.0 / geo[par, GRHO]
        d = (_center(geo, c) - _center(geo, par)) * inv
        t = geo[c, GRHO] * inv
        tp = 1.0
        for l in range(p1):
            # sum_{n >= l} C(n, l) L_n d^(n - l), Horner from the top (rows l independent).
            s = vec2(0.0, 0.0)
            for m in range(p1 - l):
                n = p1 - 1 - m
                s = cmul(s, d) + binom[n, l] * L[par, n]
            L[c, l] += tp * s
            tp *= t


@ti.func
def _l2p(L: ti.template(), c, u, p1):
    """sum_l L[c, l] u^l by Horner in u^4 on the four residue classes (independent chains)."""
    u2 = cmul(u, u)
    u4 = cmul(u2, u2)
    h0 = vec2(0.0, 0.0)
    h1 = vec2(0.0, 0.0)
    h2 = vec2(0.0, 0.0)
    h3 = vec2(0.0, 0.0)
    nq = (p1 + 3) // 4
    for m in range(nq):
        l = 4 * (nq - 1 - m)
        h0 = cmul(h0, u4) + L[c, l]
        if l + 1 < p1:
            h1 = cmul(h1, u4) + L[c, l + 1]
        if l + 2 < p1:
            h2 = cmul(h2, u4) + L[c, l + 2]
        if l + 3 < p1:
            h3 = cmul(h3, u4) + L[c, l + 3]
    return h0 + cmul(u, h1) + cmul(u2, h2 + cmul(u, h3))


@ti.kernel
def tree_eval(
    tpts: V2,
    tperm: I1,
    blocks: I2,
    geo: F2,
    L: C2,
    ptr: I1,
    ranges: I2,
    spts: V2,
    sw: V2,
    mode: ti.i32,
    out: V2,
    serial: ti.template(),
):
    """Far field (L2P) plus near field (P2P) for blocks of up to four sorted targets of a leaf.

    ``blocks[b] = (first sorted target, leaf, count <= 4)``; ``tperm[i]`` is the input index of
    sorted target i; the near sources of a leaf are the point ranges ``ranges[ptr[leaf]:ptr[leaf + 1]]``.
    Four targets share every source load (the P2P is load/port bound, not division bound).
    Cauchy: near = sum w / (t - s), exact coincidences skipped (like the direct kernel).
    Log: near = sum w log|t - s| (the real part of w log(t - s) for real w).
    """
    p1 = L.shape[1]
    ti.loop_config(serialize=serial)
    for bq in range(blocks.shape[0]):
        i0 = blocks[bq, 0]
        c = blocks[bq, 1]
        nb = blocks[bq, 2]
        # lanes past the block's count duplicate the first target and are not written
        i1 = i0 + 1 if nb > 1 else i0
        i2 = i0 + 2 if nb > 2 else i0
        i3 = i0 + 3 if nb > 3 else i0
        t0 = tpts[i0]
        t1 = tpts[i1]
        t2 = tpts[i2]
        t3 = tpts[i3]
        cc = _center(geo, c)
        inv = 1.0 / geo[c, GRHO]
        f0 = _l2p(L, c, (t0 - cc) * inv, p1)
        f1 = _l2p(L, c, (t1 - cc) * inv, p1)
        f2 = _l2p(L, c, (t2 - cc) * inv, p1)
        f3 = _l2p(L, c, (t3 - cc) * inv, p1)
        ar = ti.math.vec4(f0[0], f1[0], f2[0], f3[0])
        ai = ti.math.vec4(f0[1], f1[1], f2[1], f3[1])
        tx, ty = lanes4(t0, t1, t2, t3)
        for r in range(ptr[c], ptr[c + 1]):
            for j in range(ranges[r, 0], ranges[r, 1]):
                dx = tx - spts[j][0]
                dy = ty - spts[j][1]
                wr = sw[j][0]
                wi = sw[j][1]
                if mode == MODE_CAUCHY:
                    pr, pi = cauchy_pairs4(dx, dy, wr, wi)
                    ar += pr
                    ai += pi
                else:
                    q = dx * dx + dy * dy
                    g = ti.select(q > 0.0, 0.5 * ti.log(q), 0.0)
                    ar += wr * g
                    ai += wi * g
        out[tperm[i0]] = vec2(ar[0], ai[0])
        if nb > 1:
            out[tperm[i1]] = vec2(ar[1], ai[1])
        if nb > 2:
            out[tperm[i2]] = vec2(ar[2], ai[2])
        if nb > 3:
            out[tperm[i3]] = vec2(ar[3], ai[3])


@ti.kernel
def log_abs_sum_direct(targets: V2, sources: V2, weights: V2, out: V2):
    """out[i] = sum_j weights[j] * log|targets[i] - sources[j]|, coincident points skipped.

    The branch-free part of the log sum: for w = i*gamma, Im(w log d) = gamma log|d|, so this is
    what a stream function needs, and what the fast path can reproduce exactly.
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
                acc_re += weights[j][0] * lr
                acc_im += weights[j][1] * lr
        out[i] = vec2(acc_re, acc_im)
