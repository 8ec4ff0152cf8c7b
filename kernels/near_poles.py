"""The near vortices' part of a recorded row's loads, exactly, as poles (docs/forces.md section 4).

The kernel form of ``taichi_fish.model.loads._near_pole_means`` (the reference): after
``kernels.load_row.row_loads`` has left the vortices the nodes cannot resolve out of its series
(length 0 in ``lengths``, counted in ``sums[S_NEAR]``) and the other vortices' w' on the nodes
in the second half of its ``work``, two kernels add the near ones' (force, torque, power):
:func:`pole_waves`, then the host's inverse DFT of its waves (numpy's; a transform inlined here
would add ~0.6 s to the front-end that every process runs, ``benchmarks/startup.py``), then
:func:`pole_loads` on the nodes. Per near vortex and its image (the poles a_i: the k vortices,
then their k images in the same order) it forms the reference's coefficients and six weight
groups; the reference then
takes the Fourier coefficients c_j of six smooth rows G_g on the nodes (numpy's FFT) and sums
weights times powers of the poles against them. Here the order of the two sums is swapped, which
needs one transform per weight group instead of one per group and output row:

    sum_i w_i/a_i sum_{l<h} x_i^l c_{-l} = (1/n) sum_q G(zeta_q) X(q),  X(q) = sum_j W_j e^{2 pi i j q/n},

with the waves W_l = -sum_i w_i x_i^l / a_i (l < h = n/2, poles outside the circle, x = r_c
e^{i phi0}/a) and W_{n-m} = sum_i w_i y_i^m / a_i (m = 1 .. h, the images inside, y = conj(x)),
and likewise the second moments (weights (l + 1) and (m - 1), over a_i^2) on the group they
multiply. The same finite sums as the reference (its truncation at h terms included), so the
loads agree to rounding. Serial, one task each: every sum in one order, the same bits at every
call.
"""

import taichi as ti

from . import load_row as lr
from .complex_ops import cconj, cinv1, mul_i, vec2
from .complex_ops import cmul as _c
from .fft import ROWS

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)

#: Columns of ``poles`` (complex values as re, im), one row per pole: its position a, its
#: coefficients in w' and dw/dt at fixed zeta (pw, pt) and their reflections (pwr, ptr: the
#: partner's terms of conj(P) on the circle), d = 1/(a - zeta_te), qt = pwr d, the weight of the
#: fifth group and of the second moments
C_A, C_PW, C_PT, C_PWR, C_PTR, C_D, C_QT, C_G5, C_W2 = 0, 2, 4, 6, 8, 10, 12, 14, 16
N_COLS = 18
#: the weight groups, one transform row each (the reference's G rows: K, A K/2, conj(A) K/2,
#: H_w G^, H_r G^, -G^/2)
GROUPS = 6
#: ``consts`` (complex as re, im): the constants c0 of the reflected pole sums of w' and dw/dt
#: and the pole sums P(t), Q(t) at the trailing edge t
K_C0W, K_C0T, K_PTE, K_QTE = 0, 2, 4, 6
N_CONSTS = 8
#: ``out``: force (re, im), torque, power of the near poles, body frame
N_OUT = 4


#: Poles per block of the waves' loop (its vectorised loop: four lanes times four)
POLE_BLOCK = 16
POLE_LOCAL = ti.types.vector(POLE_BLOCK, ti.f64)


@ti.func
def _pole_local() -> POLE_LOCAL:
    """A block's local array (indexed at run time: Taichi keeps it on the stack)."""
    return POLE_LOCAL(0.0)


@ti.func
def _get(a: ti.template(), i: ti.i32, c: ti.i32) -> vec2:
    return vec2(a[i, c], a[i, c + 1])


@ti.func
def _set(a: ti.template(), i: ti.i32, c: ti.i32, v: vec2):
    a[i, c], a[i, c + 1] = v[0], v[1]


@ti.func
def _wave(waves: ti.template(), n: ti.i32, g: ti.i32, j: ti.i32) -> vec2:
    """Value j of group g's row (n complex) in the flat ``waves``."""
    return lr._pc(waves, 2 * (g * n + j))


@ti.func
def _add_wave(waves: ti.template(), n: ti.i32, g: ti.i32, j: ti.i32, v: vec2):
    e = 2 * (g * n + j)
    waves[e], waves[e + 1] = waves[e] + v[0], waves[e + 1] + v[1]


@ti.func
def _reflect(poles: ti.template(), k: ti.i32, src: ti.i32, dst: ti.i32) -> vec2:
    """The reflection of the pole sum with coefficients in column ``src``: conj(p/(zeta - a)) =
    -conj(p/a) - conj(p) a*/conj(a) / (zeta - a*) on the circle, a* = r_c^2/conj(a) the partner;
    the partners' coefficients into column ``dst``, the constant -sum conj(p/a) returned."""
    c0 = vec2(0.0, 0.0)
    for i in range(2 * k):
        partner = ti.select(i < k, i + k, i - k)
        a, p = _get(poles, i, C_A), _get(poles, i, src)
        ca = cconj(a)
        _set(poles, partner, dst, -_c(_c(cconj(p), _get(poles, partner, C_A)), cinv1(ca)))
        c0 -= cconj(_c(p, cinv1(a)))
    return c0


@ti.kernel
def pole_waves(wake: F2, dZ: F2, lengths: F1, par: F1, sums: F1, poles: F2, waves: F1,
               consts: F1):
    """First half: the near vortices of the row whose ``row_loads`` launch just ran on these
    arrays (``wake``, ``dZ``, ``lengths``, ``par``, ``sums``: the same), k = sums[S_NEAR] of
    them, and their images as poles (``poles``: (>= 2 k, N_COLS) scratch), the waves of the
    GROUPS weight groups into ``waves`` (GROUPS rows of n complex, flat: the float view of a
    complex (GROUPS, n) array, whose inverse DFT the host takes) and the constants the node pass
    needs into ``consts`` (N_CONSTS)."""
    ti.loop_config(serialize=True)
    for _ in range(1):  # one serial task: the loops inside run in order
        _pole_waves(wake, dZ, lengths, par, sums, poles, waves, consts)


@ti.func
def _pole_waves(wake: ti.template(), dZ: ti.template(), lengths: ti.template(), par: ti.template(),
                sums: ti.template(), poles: ti.template(), waves: ti.template(),
                consts: ti.template()):
    m = ti.cast(par[lr.P_COUNT], ti.i32)
    k = ti.cast(sums[lr.S_NEAR], ti.i32)
    n = ti.cast(par[lr.P_NODES], ti.i32)
    h = n // 2
    th = par[lr.P_THETA]
    rot = vec2(ti.cos(th), -ti.sin(th))
    uv = vec2(par[lr.P_U], par[lr.P_V])
    om, psi = par[lr.P_OMEGA], par[lr.P_PSI]
    zc = vec2(par[lr.P_ZCX], par[lr.P_ZCY])
    dzc = vec2(par[lr.P_DZCX], par[lr.P_DZCY])
    al, dal, r = par[lr.P_ALPHA], par[lr.P_DALPHA], par[lr.P_RC]
    r2 = r * r
    te = vec2(al - zc[0], -zc[1])  # zeta_te
    # 1. the near vortices (length 0) and their images as sources of w' and dw/dt at fixed zeta
    # (``loads.wake_sources``): i gamma at zeta, -i gamma at its image r_c^2/conj(zeta), which
    # moves with -r_c^2 conj(zeta')/conj(zeta)^2
    count = 0
    for j in range(m):
        if lengths[j] == 0.0:
            i = count
            zeta = vec2(wake[lr.ZETA_RE, j], wake[lr.ZETA_IM, j])
            g = wake[lr.GAMMA, j]
            _, _, _, zd = lr.circle_rate(zeta, vec2(dZ[j, 0], dZ[j, 1]), rot, uv, om, psi, zc, dzc, al, dal)
            cz = cconj(zeta)
            image = r2 * cinv1(cz)
            image_dot = -r2 * _c(cconj(zd), cinv1(_c(cz, cz)))
            ig = vec2(0.0, g)
            _set(poles, i, C_A, zeta)
            _set(poles, k + i, C_A, image)
            _set(poles, i, C_PW, ig)
            _set(poles, k + i, C_PW, -ig)
            _set(poles, i, C_PT, -_c(ig, zd))
            _set(poles, k + i, C_PT, _c(ig, image_dot))
            count += 1
    c0w = _reflect(poles, k, C_PW, C_PWR)
    c0t = _reflect(poles, k, C_PT, C_PTR)
    # 2. the trailing edge's principal values P(t), Q(t) and the weights of the partial fractions
    p_te, q_te = vec2(0.0, 0.0), vec2(0.0, 0.0)
    for i in range(2 * k):
        d = cinv1(_get(poles, i, C_A) - te)
        pwr = _get(poles, i, C_PWR)
        _set(poles, i, C_D, d)
        _set(poles, i, C_QT, _c(pwr, d))
        p_te -= _c(_get(poles, i, C_PW), d)
        q_te -= _c(pwr, d)
    for i in range(2 * k):
        a, pw, qt = _get(poles, i, C_A), _get(poles, i, C_PW), _get(poles, i, C_QT)
        dq, dp = vec2(0.0, 0.0), vec2(0.0, 0.0)  # the sums over the other poles, 1/(a_i - a_j)
        for j in range(2 * k):
            if j != i:
                inv = cinv1(a - _get(poles, j, C_A))
                dq += _c(_get(poles, j, C_QT), inv)
                dp += _c(_get(poles, j, C_PW), inv)
        _set(poles, i, C_G5, _c(pw, dq) + _c(qt, dp) + _c(q_te, _c(pw, _get(poles, i, C_D))))
        _set(poles, i, C_W2, _c(pw, qt))
    # 3. the waves of the six groups (module docstring), the second moments on the sixth
    for e in range(2 * GROUPS * n):
        waves[e] = 0.0
    rho_c = r * vec2(ti.cos(par[lr.P_PHI0]), ti.sin(par[lr.P_PHI0]))
    for side in range(2):  # the k poles outside the circle, then their k images inside
        outside = side == 0
        sign = ti.select(outside, -1.0, 1.0)
        for blk in range((k + POLE_BLOCK - 1) // POLE_BLOCK):
            b0 = POLE_BLOCK * blk
            nb = ti.min(POLE_BLOCK, k - b0)
            # the block's coefficients (seven complex rows), powers and ratios in local arrays:
            # the loop over the block below stores only there, so it is vectorised
            # (benchmarks/vector_loops.py)
            cf = ti.Matrix.zero(ti.f64, 2 * (GROUPS + 1), POLE_BLOCK)
            pr, pi_, sr, si = _pole_local(), _pole_local(), _pole_local(), _pole_local()
            for u in range(nb):
                i = side * k + b0 + u
                ia = cinv1(_get(poles, i, C_A))
                x = _c(rho_c, cinv1(_get(poles, b0 + u, C_A)))  # r_c e^{i phi0} / a (outside)
                step = ti.select(outside, x, cconj(x))
                pw, d = _get(poles, i, C_PW), _get(poles, i, C_D)
                c = ti.Matrix.cols([
                    sign * _c(-0.5 * (_get(poles, i, C_PT) + _get(poles, i, C_PTR)), ia),
                    sign * _c(pw, ia), sign * _c(_get(poles, i, C_PWR), ia), sign * _c(_c(pw, d), ia),
                    sign * _c(_get(poles, i, C_QT), ia), sign * _c(_get(poles, i, C_G5), ia),
                    _c(_get(poles, i, C_W2), _c(ia, ia))])
                for g in ti.static(range(GROUPS + 1)):
                    cf[2 * g, u], cf[2 * g + 1, u] = c[0, g], c[1, g]
                p0 = ti.select(outside, vec2(1.0, 0.0), step)
                pr[u], pi_[u], sr[u], si[u] = p0[0], p0[1], step[0], step[1]
            for l in range(h):
                acc = ti.Vector.zero(ti.f64, 2 * (GROUPS + 1))
                for u in range(nb):
                    qr, qi = pr[u], pi_[u]
                    for g in ti.static(range(GROUPS + 1)):
                        acc[2 * g] += cf[2 * g, u] * qr - cf[2 * g + 1, u] * qi
                        acc[2 * g + 1] += cf[2 * g, u] * qi + cf[2 * g + 1, u] * qr
                    pr[u], pi_[u] = qr * sr[u] - qi * si[u], qr * si[u] + qi * sr[u]
                # outside: power l at wave l, second-moment weight l + 1; inside: power l + 1 at
                # wave n - (l + 1), weight l
                j = ti.select(outside, l, n - 1 - l)
                wt = ti.cast(ti.select(outside, l + 1, l), ti.f64)
                for g in ti.static(range(GROUPS)):
                    v = vec2(acc[2 * g], acc[2 * g + 1])
                    if ti.static(g == GROUPS - 1):
                        v += wt * vec2(acc[2 * GROUPS], acc[2 * GROUPS + 1])
                    _add_wave(waves, n, g, j, v)
    for c in ti.static(range(2)):
        consts[K_C0W + c], consts[K_C0T + c] = c0w[c], c0t[c]
        consts[K_PTE + c], consts[K_QTE + c] = p_te[c], q_te[c]


@ti.kernel
def pole_loads(work: F1, unit: F2, par: F1, waves: F1, consts: F1, out: F1):
    """Second half: over the n nodes of the row (``work``, ``unit``, ``par``: the row kernel's),
    the pole sums against the smooth rows (``waves``: now the groups' inverse DFTs X_g on the
    nodes, GROUPS rows of n complex, flat), the constants c0 and the trailing edge's principal
    values (``consts``), times the three output kernels (force i dz, torque
    Re(conj(z - z_cm) dz), power Im(conj(u_s) dz)): the near poles' (force, torque, power),
    body frame, into ``out`` (N_OUT)."""
    ti.loop_config(serialize=True)
    for _ in range(1):  # one serial task: the sums in node order
        _pole_loads(work, unit, par, waves, consts, out)


@ti.func
def _pole_loads(work: ti.template(), unit: ti.template(), par: ti.template(), waves: ti.template(),
                consts: ti.template(), out: ti.template()):
    n = ti.cast(par[lr.P_NODES], ti.i32)
    r = par[lr.P_RC]
    te = vec2(par[lr.P_ALPHA] - par[lr.P_ZCX], -par[lr.P_ZCY])  # zeta_te
    rho_c = r * vec2(ti.cos(par[lr.P_PHI0]), ti.sin(par[lr.P_PHI0]))
    c0w, c0t = lr._pc(consts, K_C0W), lr._pc(consts, K_C0T)
    p_te, q_te = lr._pc(consts, K_PTE), lr._pc(consts, K_QTE)
    ba, bb, bd = lr.body_potential(par)
    z_cm = lr._pc(par, lr.P_ZCM)
    v0 = 2 * ROWS * n  # the row's node values: the second half of work
    pq = _c(p_te, q_te)
    f = vec2(0.0, 0.0)
    tq, pwr_sum = 0.0, 0.0
    for q in range(n):
        zeta = _c(rho_c, vec2(unit[q, 0], unit[q, 1]))
        _, _, _, z, B, u_s, C, A, dz = lr.node_values(zeta, work, v0, q, par, ba, bb, bd)
        X0, X1, X2 = _wave(waves, n, 0, q), _wave(waves, n, 1, q), _wave(waves, n, 2, q)
        X3, X4, X5 = _wave(waves, n, 3, q), _wave(waves, n, 4, q), _wave(waves, n, 5, q)
        H_w, H_r = -0.5 * (cconj(B) + c0w), -0.5 * B
        cA = cconj(A)
        phi = (X0 + 0.5 * (_c(A, X1) + _c(cA, X2))
               + C * _c(zeta - te, _c(H_w, X3) + _c(H_r, X4) - 0.5 * X5)
               - 0.5 * c0t + 0.5 * _c(c0w, cA) - 0.5 * C * _c(c0w, B)
               + C * (_c(p_te, H_w) + _c(q_te, H_r) - 0.5 * pq))
        zr = z - z_cm
        f += _c(mul_i(dz), phi)
        tq += (zr[0] * dz[0] + zr[1] * dz[1]) * phi[0]
        pwr_sum += (u_s[0] * dz[1] - u_s[1] * dz[0]) * phi[0]
    scale = 2.0 * 3.141592653589793 * par[lr.P_RHO] / n
    out[0], out[1] = f[0] * scale, f[1] * scale
    out[2], out[3] = tq * scale, pwr_sum * scale
