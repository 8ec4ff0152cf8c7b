"""The loads of one recorded row in one serial kernel, :func:`row_loads`
(``taichi_fish.model.load_row``), of three passes:

1. :func:`wake_load_sums`, over the vortices: their circle-plane velocities, the sums of the
   vortex impulse's rate and of w' at the trailing edge, and the series of the wake on the body
   circle (the terms of ``kernels.loads.circle_series``, summed over blocks of BLOCK vortices in
   vectorised loops) turned into the waves of an inverse FFT onto the nodes;
2. the inverse FFT of the waves onto the nodes (``kernels.fft``);
3. :func:`circle_loads`: the body's accelerations from the differentiated balance
   (``kernels.balance_rate``), then over the nodes the pressure and its three means, and the
   edge suction (MODEL.md sections 3-5, docs/forces.md).

The passes read one parameter block ``par`` (P_* below) and run serially, so every sum is taken
in one order, bit for bit the same at every call (the vectorised loops' sums in the order of
their vector lanes: another rounding than one vortex after another, the same at every call).
Each pass is a kernel of its own too (the benchmarks time them apart). The waves and the node
values are the two halves of one flat float64 work array, ``kernels.fft``'s layout: each ROWS (two)
rows of n complex values (re, im), row after row; the first pass writes the waves into the
half where the FFT's stages start (``kernels.fft.input_offset``), the FFT leaves the node values
in the second.
"""

import taichi as ti

from . import balance_rate as br
from .complex_ops import cconj, cinv1, mul_i, re_mul, vec2
from .complex_ops import cmul as _c
from .fft import ROWS, input_offset, inverse_dft_from
from .wake import GAMMA, WAKE_ROWS, ZETA_IM, ZETA_RE  # noqa: F401 (WAKE_ROWS: load_row's layout)

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
F2 = ti.types.ndarray(dtype=ti.f64, ndim=2)
#: Vortices per block of the first pass: its loops run over a block's local arrays, which LLVM
#: vectorises four lanes wide and eight deep (32 at a time on AVX2; fewer leave the vector loop).
BLOCK = 32
LOCAL = ti.types.vector(BLOCK, ti.f64)

# Parameters ``par`` (F1) of both kernels, by index: the pose angle theta, the body velocities, the
# shape (zeta_c, alpha and their zeta_y-rates, r_c), the node count n, the first node's angle and
# the quadrature's NODE_DIGITS (a vortex at radius ratio R needs 2 NODE_DIGITS / ln R nodes)
P_THETA, P_U, P_V, P_OMEGA, P_PSI, P_ZCX, P_ZCY, P_ALPHA, P_DZCX, P_DZCY, P_DALPHA, P_RC = range(12)
P_NODES, P_PHI0, P_DIGITS = 12, 13, 14
#: the second pass's inputs from index P_SYSTEM on: mu, zeta_c'' and alpha'' (real), the fluid
#: density, the body's mass, centroid and its rate (complex as re, im), w_Omega's a, b and
#: constant and w_s's a, b, d (complex), the balance's Psi column (rows A, P_x, P_y) and the
#: nine factors of its 3x3 matrix (``MomentumSystem.solve``), Psi' and the drag's impulse rate
#: (A_ext', P_ext' as re, im; zero without drag); last, the first pass's vortex count m
P_SYSTEM = 15
P_MU, P_D2ZC, P_D2AL, P_RHO, P_MB = range(P_SYSTEM, P_SYSTEM + 5)
P_ZCM, P_DZCM, P_WO, P_WS = P_SYSTEM + 5, P_SYSTEM + 7, P_SYSTEM + 9, P_SYSTEM + 15
P_BCOL, P_FACTORS = P_SYSTEM + 21, P_SYSTEM + 24
P_DPSI, P_EXT = P_SYSTEM + 33, P_SYSTEM + 34
P_COUNT = P_SYSTEM + 37
N_PAR = P_SYSTEM + 38
#: ``out`` of the second pass: the pressure's (force re, im, torque, power) and the edge
#: suction's (force re, im, torque, power), body frame, then the accelerations (Omega', U', V')
O_FORCE, O_TORQUE, O_POWER, O_SUCTION, O_S_TORQUE, O_S_POWER, O_ACC = 0, 2, 3, 4, 6, 7, 8
N_OUT = 11
#: ``sums`` of the first pass: complex sums over the vortices (re, im) of gamma zeta',
#: gamma zeta'/zeta^2, gamma zeta'/s^2, gamma/zeta, gamma/s, gamma/s^2, then the real sums of
#: gamma and gamma Re(conj(z) z'), the number of near vortices and the series' length, then the
#: vortices' w' (with their images) at the trailing edge zeta_te = alpha - zeta_c (re, im)
S_GZD, S_GZD_IZ2, S_GZD_INV2, S_G_IZ, S_G_INV, S_G_INV2 = 0, 2, 4, 6, 8, 10
S_G, S_KINETIC, S_NEAR, S_TERMS, S_EDGE = 12, 13, 14, 15, 16
N_SUMS = 18


@ti.func
def _local() -> LOCAL:
    """A block's local array (indexed at run time: Taichi keeps it on the stack)."""
    return LOCAL(0.0)


@ti.func
def _pc(par: ti.template(), i: ti.i32) -> vec2:
    return vec2(par[i], par[i + 1])


@ti.func
def _wave(work: ti.template(), base: ti.i32, n: ti.i32, row: ti.i32, i: ti.i32, v: vec2):
    """Wave i of row ``row`` of the waves, at ``base`` in ``work`` (ROWS rows of n complex)."""
    e = base + 2 * (row * n + i)
    work[e], work[e + 1] = v[0], v[1]


@ti.func
def circle_rate(zeta: vec2, dZ: vec2, rot: vec2, uv: vec2, om: ti.f64, psi: ti.f64, zc: vec2, dzc: vec2,
                al: ti.f64, dal: ti.f64):
    """A vortex's circle-plane velocity from its world one ``dZ`` (MODEL.md 5): z' = e^{-i theta}
    dZ - (U + iV) - i Omega z, zeta' = (z' - dF/dzeta_y Psi)/F' (``rot`` = e^{-i theta}). Returns
    1/s (s = zeta + zeta_c), z, z' and zeta'."""
    inv = cinv1(zeta + zc)
    a2inv = al * al * inv
    dF = vec2(1.0, 0.0) - _c(a2inv, inv)
    z = zeta + zc + a2inv
    dFy = _c(dF, dzc) + 2.0 * al * dal * inv
    z_dot = _c(rot, dZ) - uv - om * vec2(-z[1], z[0])
    zd = _c(z_dot - psi * dFy, cinv1(dF))
    return inv, z, z_dot, zd


@ti.func
def body_potential(par: ti.template()):
    """The body potential sum_j q_j w_j of the row's velocities as a Laurent triple (a, b, d)
    (w_U = (-r_c^2, alpha^2, 0), w_V = -i w_U; ``MomentumSystem.body_potential``)."""
    uv = vec2(par[P_U], par[P_V])
    om, psi = par[P_OMEGA], par[P_PSI]
    r2, a2 = par[P_RC] * par[P_RC], par[P_ALPHA] * par[P_ALPHA]
    wO_a, wO_b = _pc(par, P_WO), _pc(par, P_WO + 2)
    ws_a, ws_b, ws_d = _pc(par, P_WS), _pc(par, P_WS + 2), _pc(par, P_WS + 4)
    ba = om * wO_a + vec2(-uv[0] * r2, -uv[1] * r2) + psi * ws_a
    bb = om * wO_b + vec2(uv[0] * a2, -uv[1] * a2) + psi * ws_b
    bd = psi * ws_d
    return ba, bb, bd


@ti.func
def node_values(zeta: vec2, work: ti.template(), v0: ti.i32, j: ti.i32, par: ti.template(), ba: vec2,
                bb: vec2, bd: vec2):
    """At node j, zeta on the circle: 1/s, 1/s^2, 1/zeta (= conj(zeta)/r_c^2), z, w' (the vortices'
    node value in ``work`` at v0 plus the body's ``ba``, ``bb``, ``bd``), the surface velocity
    u_s = U + iV + i Omega z + Psi dF/dzeta_y, C = 1/|F'|^2, A = u_s/F' and dz/dtheta = i zeta F'."""
    uv = vec2(par[P_U], par[P_V])
    om, psi = par[P_OMEGA], par[P_PSI]
    zc = vec2(par[P_ZCX], par[P_ZCY])
    dzc = vec2(par[P_DZCX], par[P_DZCY])
    al, dal, r = par[P_ALPHA], par[P_DALPHA], par[P_RC]
    r2, a2 = r * r, al * al
    s = zeta + zc
    inv = cinv1(s)
    iz = vec2(zeta[0], -zeta[1]) / r2
    a2inv = a2 * inv
    dF = vec2(1.0, 0.0) - _c(a2inv, inv)
    z = s + a2inv
    dFy = _c(dF, dzc) + 2.0 * al * dal * inv
    inv2, iz2 = _c(inv, inv), _c(iz, iz)
    wp = vec2(work[v0 + 2 * j], work[v0 + 2 * j + 1]) + _c(bd, inv - iz) - _c(ba, iz2) - _c(bb, inv2)
    u_s = uv + om * vec2(-z[1], z[0]) + psi * dFy
    C = 1.0 / (dF[0] * dF[0] + dF[1] * dF[1])
    A = C * _c(u_s, vec2(dF[0], -dF[1]))  # u_s / F'
    dz = _c(vec2(-zeta[1], zeta[0]), dF)  # i zeta F'
    return inv, inv2, iz, z, wp, u_s, C, A, dz


@ti.kernel
def wake_load_sums(wake: F2, dZ: F2, lengths: F1, par: F1, sums: F1, series: F2, work: F1):
    """Per vortex j < m = P_COUNT of the packed ``wake`` (``kernels.wake`` rows: zeta at rows ZETA_RE, ZETA_IM
    and gamma at GAMMA, column j; a step's k1 leaves it in ``WakeStepper.wake1``) with its
    world-frame velocity ``dZ`` (row j as re, im: ``WakeStepper.K1``), into ``lengths`` (>= m)
    each vortex's number of series terms (0 for a near one): the circle-plane velocity zeta' =
    (z' - dF/dzeta_y Psi)/F', z' = e^{-i theta} dZ - (U + iV) - i Omega z (MODEL.md 5), the
    sums of the vortex impulse's rate (``sums``, S_*), the vortices' w' at the trailing edge
    and, for each vortex that the nodes resolve (2 NODE_DIGITS / ln(|zeta|/r_c) <= P_NODES,
    NODE_DIGITS = P_DIGITS; the others are counted in S_NEAR), its terms of the series of
    ``circle_series`` turned by the first node's angle phi0, G_k e^{i k phi0} (weight gamma)
    and H_k e^{i k phi0} (gamma zeta'), ceil(need/2) + 1 of them (at most n/2; its running
    power held after its last), into ``series`` (n/2 rows, zeroed here); then the waves of
    ``circle_node_sums`` on the nodes, turned by phi0, into ``work`` at ``kernels.fft.input_offset`` (two rows
    of n complex: w' and dw/dt, the latter with the body's D log(s/zeta); wave m at m mod n),
    whose inverse FFT (no 1/n) is their values on the nodes: with the series'
    G~_k = G_k e^{i k phi0}, w' has i G~_k at k >= 0, i conj(G~_(m-1)) e^{-2 i phi0} at -(m+1)
    and i conj(G_-1) e^{-i phi0} at -1 (G_-1 = -sum gamma / r_c over the series' vortices),
    dw/dt -i H~_k at k >= 0 and i conj(H~_(m+1)) at -(m+1). Serial: the blocks in vortex order."""
    ti.loop_config(serialize=True)
    for _ in range(1):  # one serial task: the loops inside run in order
        _wake_load_sums(wake, dZ, lengths, par, sums, series, work)


@ti.func
def _wake_load_sums(wake: ti.template(), dZ: ti.template(), lengths: ti.template(),
                    par: ti.template(), sums: ti.template(), series: ti.template(),
                    work: ti.template()):
    m = ti.cast(par[P_COUNT], ti.i32)
    th = par[P_THETA]
    rot = vec2(ti.cos(th), -ti.sin(th))
    uv = vec2(par[P_U], par[P_V])
    om, psi = par[P_OMEGA], par[P_PSI]
    zc = vec2(par[P_ZCX], par[P_ZCY])
    dzc = vec2(par[P_DZCX], par[P_DZCY])
    al, dal, r = par[P_ALPHA], par[P_DALPHA], par[P_RC]
    n_nodes = par[P_NODES]
    turn = r * vec2(ti.cos(par[P_PHI0]), ti.sin(par[P_PHI0]))
    half = ti.cast(n_nodes, ti.i32) // 2
    half_f = ti.cast(half, ti.f64)
    for k in range(half):
        for c in ti.static(range(4)):
            series[k, c] = 0.0
    te = vec2(al - zc[0], -zc[1])
    s_gzd, s_iz2, s_inv2 = vec2(0.0, 0.0), vec2(0.0, 0.0), vec2(0.0, 0.0)
    s_giz, s_ginv, s_ginv2, s_edge = vec2(0.0, 0.0), vec2(0.0, 0.0), vec2(0.0, 0.0), vec2(0.0, 0.0)
    s_g, s_kin, near, longest, s_g_series = 0.0, 0.0, 0.0, 0, 0.0
    for blk in range((m + BLOCK - 1) // BLOCK):
        j0 = BLOCK * blk
        nb = ti.min(BLOCK, m - j0)
        # The block's series starts p = -1/s, ratios x = r e^{i phi0}/s, weights (gamma,
        # gamma zeta') and lengths stay in local arrays: a loop that stores only there (not into
        # an ndarray, whose pointer Taichi reloads after each store) is vectorised
        # (benchmarks/vector_loops.py), and the series below reads them in place.
        pr, pi_, xr, xi = _local(), _local(), _local(), _local()
        wg, whr, whi, nt, lg = _local(), _local(), _local(), _local(), _local()
        for i in range(nb):  # the logs apart: a call in the loop below would keep it scalar
            zx, zy = wake[ZETA_RE, j0 + i], wake[ZETA_IM, j0 + i]
            lg[i] = ti.log((zx * zx + zy * zy) / (r * r))
        kmax = 0.0
        for i in range(nb):
            j = j0 + i
            zeta = vec2(wake[ZETA_RE, j], wake[ZETA_IM, j])
            g = wake[GAMMA, j]
            inv, z, z_dot, zd = circle_rate(zeta, vec2(dZ[j, 0], dZ[j, 1]), rot, uv, om, psi, zc, dzc, al,
                                            dal)
            iz = cinv1(zeta)
            gzd = g * zd
            inv2 = _c(inv, inv)
            s_gzd += gzd
            s_iz2 += _c(gzd, _c(iz, iz))
            s_inv2 += _c(gzd, inv2)
            s_giz += g * iz
            s_ginv += g * inv
            s_ginv2 += g * inv2
            s_g += g
            s_kin += g * (z[0] * z_dot[0] + z[1] * z_dot[1])
            # i gamma [1/(te - zeta) - 1/(te - r_c^2/conj(zeta))]
            e1, e2 = te - zeta, te - r * r * vec2(iz[0], -iz[1])
            edge = _c(e2 - e1, cinv1(_c(e1, e2)))  # 1/e1 - 1/e2 with one division
            s_edge += g * vec2(-edge[1], edge[0])
            # a vortex the nodes resolve gets ceil(need/2) + 1 terms (at most n/2); a near one
            # none (weights and length zero), and is counted
            need = 4.0 * par[P_DIGITS] / ti.max(lg[i], 1e-300)
            resolved = need <= n_nodes
            terms = ti.select(resolved, ti.min(ti.ceil(0.5 * need) + 1.0, half_f), 0.0)
            near += ti.select(resolved, 0.0, 1.0)
            g_s = ti.select(resolved, g, 0.0)
            s_g_series += g_s
            kmax = ti.max(kmax, terms)
            x = _c(turn, iz)
            pr[i], pi_[i], xr[i], xi[i], nt[i] = -iz[0], -iz[1], x[0], x[1], terms
            wg[i], whr[i], whi[i] = g_s, ti.select(resolved, gzd[0], 0.0), ti.select(resolved, gzd[1], 0.0)
        for i in range(nb):
            lengths[j0 + i] = nt[i]  # the host finds the near vortices here (length zero)
        longest = ti.max(longest, ti.cast(kmax, ti.i32))
        # the block's terms, term after term: the block's vortices summed in one vectorised
        # loop, each its own number of terms (its running power held after its last)
        for k in range(ti.cast(kmax, ti.i32)):
            fk = ti.cast(k, ti.f64)
            t0, t1, t2, t3 = 0.0, 0.0, 0.0, 0.0
            for i in range(nb):
                on = nt[i] > fk
                qr, qi = pr[i], pi_[i]
                g_k = ti.select(on, wg[i], 0.0)
                hr, hi = ti.select(on, whr[i], 0.0), ti.select(on, whi[i], 0.0)
                t0 += g_k * qr
                t1 += g_k * qi
                t2 += hr * qr - hi * qi
                t3 += hr * qi + hi * qr
                pr[i] = ti.select(on, qr * xr[i] - qi * xi[i], qr)
                pi_[i] = ti.select(on, qr * xi[i] + qi * xr[i], qi)
            series[k, 0] += t0
            series[k, 1] += t1
            series[k, 2] += t2
            series[k, 3] += t3
    for c in ti.static(range(2)):
        sums[S_GZD + c] = s_gzd[c]
        sums[S_GZD_IZ2 + c] = s_iz2[c]
        sums[S_GZD_INV2 + c] = s_inv2[c]
        sums[S_G_IZ + c] = s_giz[c]
        sums[S_G_INV + c] = s_ginv[c]
        sums[S_G_INV2 + c] = s_ginv2[c]
        sums[S_EDGE + c] = s_edge[c]
    sums[S_G] = s_g
    sums[S_KINETIC] = s_kin
    sums[S_NEAR] = near
    sums[S_TERMS] = ti.cast(longest, ti.f64)
    # the waves, where the FFT's stages start (all n of both rows written: the rest zero)
    n = ti.cast(n_nodes, ti.i32)
    base = input_offset(n)
    for e in range(base, base + 2 * ROWS * n):
        work[e] = 0.0
    e1 = vec2(ti.cos(par[P_PHI0]), -ti.sin(par[P_PHI0]))  # e^{-i phi0}
    e2 = _c(e1, e1)
    if longest > 0:
        # i conj(G_-1) e^{-i phi0}, G_-1 = -sum gamma / r_c over the series' vortices (real)
        _wave(work, base, n, 0, n - 1, vec2(s_g_series / r * e1[1], -s_g_series / r * e1[0]))
    neg = ti.min(longest + 1, half)
    for kk in range(longest):
        G = vec2(series[kk, 0], series[kk, 1])
        H = vec2(series[kk, 2], series[kk, 3])
        _wave(work, base, n, 0, kk, vec2(-G[1], G[0]))  # i G
        _wave(work, base, n, 1, kk, vec2(H[1], -H[0]))  # -i H
        if kk + 1 < neg:  # wave -(kk + 2): i e^{-2 i phi0} conj(G_kk)
            t = _c(e2, vec2(G[0], -G[1]))
            _wave(work, base, n, 0, n - 2 - kk, vec2(-t[1], t[0]))
        if kk >= 1:  # wave -kk: i conj(H_kk)
            _wave(work, base, n, 1, n - kk, vec2(H[1], H[0]))
    # the body's D log(s/zeta) term of dw/dt (only Re(dw/dt) enters the pressure, so it goes into
    # the second row): log(s/zeta) = log(1 + zeta_c/zeta) = sum_k (-1)^(k+1) (zeta_c/zeta)^k / k on
    # the nodes (|zeta_c| < r_c: zeta_c/zeta = (zeta_c e^{-i phi0}/r_c) e^{-i 2 pi j/n} at wave -k),
    # to terms below 1e-18, times D = Psi' w_s's d + Psi (Psi A3'), the node pass's; no log per node
    dA3 = br.log_rate(r * r, al, zc, dzc, dal, par[P_D2ZC], par[P_D2AL])
    t_D = par[P_DPSI] * _pc(par, P_WS + 4) + psi * (psi * dA3)
    zr = _c(zc, e1) / r
    pk = zr
    k = 1
    sign = 1.0
    while k < n and pk[0] * pk[0] + pk[1] * pk[1] > 1e-36 * k * k:
        e = base + 2 * (n + n - k)
        v = _c(t_D, vec2(sign * pk[0] / k, sign * pk[1] / k))
        work[e], work[e + 1] = work[e] + v[0], work[e + 1] + v[1]
        pk = _c(pk, zr)
        k += 1
        sign = -sign


@ti.kernel
def circle_loads(work: F1, unit: F2, par: F1, sums: F1, out: F1):
    """The loads of a recorded row from the first pass's ``sums`` and the vortices' values on the
    n = P_NODES nodes (the second half of ``work``: two rows w', dw/dt (with the body's D
    log(s/zeta), the first pass's) of n complex each):

    1. the body's accelerations from the differentiated balance (MODEL.md 4, ``balance_rate``):
       I (Omega, U, V)' = -(dT/dzeta_y q Psi + b Psi' + p_v' - ext'), with the vortex impulse's
       rate p_v' from ``sums`` (``model.loads.vortex_impulse_rate``);
    2. the body potentials of the velocities (w') and of the accelerations with the shape's
       rate (dw/dt at fixed zeta: A/zeta + B/s + E/s^2 + D log(s/zeta) + K, D log(s/zeta) from
       the node values);
    3. over the nodes zeta_j = r_c e^{i phi0} ``unit[j]`` (``unit``: e^{2 pi i j / n} as re, im),
       the means of p/rho times the three output kernels (force i dz, torque
       Re(conj(z - z_cm) dz), power Im(conj(u_s) dz)), p/rho = -Re(dw/dt) + Re(W' u_s) - |W'|^2/2,
       W' = w'/F' (MODEL.md 3-5, docs/forces.md);
    4. the edge suction, the half residue at the cusp acting at z_te (docs/forces.md).

    ``out``: O_*, body frame, the means times 2 pi rho. Serial: the sums in node order."""
    ti.loop_config(serialize=True)
    for _ in range(1):  # one serial task: the loops inside run in order
        _circle_loads(work, unit, par, sums, out)


@ti.kernel
def row_loads(wake: F2, dZ: F2, lengths: F1, par: F1, sums: F1, series: F2, work: F1,
              unit: F2, out: F1):
    """One recorded row: :func:`wake_load_sums` (the waves into ``work`` where the FFT starts), the
    inverse FFT (``kernels.fft.inverse_dft_from``: the node values into its second half) and
    :func:`circle_loads`, in one launch. ``unit``: e^{2 pi i j / n}, the nodes' unit vectors and
    the FFT's twiddles."""
    ti.loop_config(serialize=True)
    for _ in range(1):  # one serial task: the passes run in order
        _wake_load_sums(wake, dZ, lengths, par, sums, series, work)
        inverse_dft_from(work, unit, ti.cast(par[P_NODES], ti.i32))
        _circle_loads(work, unit, par, sums, out)


@ti.func
def _circle_loads(work: ti.template(), unit: ti.template(), par: ti.template(), sums: ti.template(),
                  out: ti.template()):
    n = ti.cast(par[P_NODES], ti.i32)
    v0 = 2 * ROWS * n  # the node values: the second half of work
    uv = vec2(par[P_U], par[P_V])
    om, psi = par[P_OMEGA], par[P_PSI]
    zc = vec2(par[P_ZCX], par[P_ZCY])
    dzc = vec2(par[P_DZCX], par[P_DZCY])
    al, dal, r = par[P_ALPHA], par[P_DALPHA], par[P_RC]
    mu, d2zc, rho = par[P_MU], par[P_D2ZC], par[P_RHO]
    r2, a2 = r * r, al * al
    z_cm, dz_cm = _pc(par, P_ZCM), _pc(par, P_DZCM)
    wO_a, wO_b, wO_k = _pc(par, P_WO), _pc(par, P_WO + 2), _pc(par, P_WO + 4)
    ws_a, ws_b = _pc(par, P_WS), _pc(par, P_WS + 2)
    ba, bb, bd = body_potential(par)
    # the coefficients' rates and their sums over q (dv, dk), then the body potential's rate
    da_O, db_O, dk_O, da2, dA1, dA2, dA3 = br.coefficient_rates(r2, al, zc, mu, dzc, dal, d2zc,
                                                                par[P_D2AL])
    dv_a = om * da_O + psi * dA1
    dv_b = om * db_O + vec2(uv[0] * da2, -uv[1] * da2) + psi * dA2
    dv_d = psi * dA3
    # d/dt of the vortex impulse (model.loads.vortex_impulse_rate) from the first pass's sums
    tau = 2.0 * 3.141592653589793 * rho
    g_zd_iz2 = _pc(sums, S_GZD_IZ2)
    dP = tau * mul_i(_pc(sums, S_GZD) + r2 * cconj(g_zd_iz2))
    flow = -_c(wO_a, g_zd_iz2) - _c(wO_b, _pc(sums, S_GZD_INV2))
    rO_e = -_c(wO_b, dzc)
    shape = (_c(da_O, _pc(sums, S_G_IZ)) + _c(db_O, _pc(sums, S_G_INV)) + _c(rO_e, _pc(sums, S_G_INV2))
             + sums[S_G] * dk_O)
    dA = tau * ((flow + psi * shape)[1] + sums[S_KINETIC])
    sp0, sp1, sp2 = br.shape_rate_product(r2, rho, zc, dzc, mu, d2zc, ti.math.vec4(om, uv[0], uv[1], psi),
                                          ba, bb, bd, dv_a, dv_b, dv_d, wO_a, wO_b, a2, da_O, db_O, da2,
                                          par[P_MB], z_cm, dz_cm)
    dpsi = par[P_DPSI]
    p_A = sp0 * psi + dA - par[P_EXT]
    p_x = sp1 * psi + dP[0] - par[P_EXT + 1]
    p_y = sp2 * psi + dP[1] - par[P_EXT + 2]
    x0, x1, x2 = br.solve3(par, P_FACTORS, -(par[P_BCOL] * dpsi + p_A), -(par[P_BCOL + 1] * dpsi + p_x),
                           -(par[P_BCOL + 2] * dpsi + p_y))
    # dw/dt at fixed zeta: the body potential of the accelerations and Psi times its shape rate
    # (a', b' + d zeta_c', -b zeta_c', d', const'; model.basis.LaurentRate)
    tA = x0 * wO_a + vec2(-x1 * r2, -x2 * r2) + dpsi * ws_a + psi * dv_a
    tB = x0 * wO_b + vec2(x1 * a2, -x2 * a2) + dpsi * ws_b + psi * (dv_b + _c(bd, dzc))
    tE = -psi * _c(bb, dzc)
    tK = x0 * wO_k + psi * (om * dk_O)
    rot0 = r * vec2(ti.cos(par[P_PHI0]), ti.sin(par[P_PHI0]))
    f_x, f_y, tq, pw = 0.0, 0.0, 0.0, 0.0
    for j in range(n):
        zeta = _c(rot0, vec2(unit[j, 0], unit[j, 1]))
        inv, inv2, iz, z, wp, u_s, C, A, dz = node_values(zeta, work, v0, j, par, ba, bb, bd)
        # only Re(dw/dt) enters the pressure; its D log(s/zeta) is in the node values' second row
        wt = work[v0 + 2 * (n + j)] + re_mul(tA, iz) + re_mul(tB, inv) + re_mul(tE, inv2) + tK[0]
        f = -wt + (wp[0] * A[0] - wp[1] * A[1]) - 0.5 * (wp[0] * wp[0] + wp[1] * wp[1]) * C
        zr = z - z_cm
        f_x += -dz[1] * f  # i dz
        f_y += dz[0] * f
        tq += (zr[0] * dz[0] + zr[1] * dz[1]) * f
        pw += (u_s[0] * dz[1] - u_s[1] * dz[0]) * f  # Im(conj(u_s) dz)
    scale = tau / n
    out[O_FORCE], out[O_FORCE + 1] = f_x * scale, f_y * scale
    out[O_TORQUE], out[O_POWER] = tq * scale, pw * scale
    # the edge suction -rho pi conj(w_te^2 / F''(zeta_te)) / 2 at z_te = 2 alpha, with w_te the
    # body's w' there plus the vortices' (the first pass's S_EDGE)
    te = vec2(al - zc[0], -zc[1])
    s = te + zc
    inv = cinv1(s)
    ite = cinv1(te)
    wte = (-_c(ba, _c(ite, ite)) - _c(bb, _c(inv, inv)) + _c(bd, inv - ite)) + _pc(sums, S_EDGE)
    d2F = 2.0 * a2 * _c(inv, _c(inv, inv))
    suction = -0.5 * rho * 3.141592653589793 * cconj(_c(_c(wte, wte), cinv1(d2F)))
    dF_te = vec2(1.0, 0.0) - a2 * _c(inv, inv)
    u_te = uv + om * vec2(0.0, 2.0 * al) + psi * (_c(dF_te, dzc) + 2.0 * al * dal * inv)
    zr = vec2(2.0 * al, 0.0) - z_cm
    out[O_SUCTION], out[O_SUCTION + 1] = suction[0], suction[1]
    out[O_S_TORQUE] = zr[0] * suction[1] - zr[1] * suction[0]  # Im(conj(z_te - z_cm) suction)
    out[O_S_POWER] = -(suction[0] * u_te[0] + suction[1] * u_te[1])  # -Re(suction conj(u_te))
    out[O_ACC], out[O_ACC + 1], out[O_ACC + 2] = x0, x1, x2
