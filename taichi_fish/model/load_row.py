"""The loads of one recorded row in two kernel passes and one FFT (docs/forces.md, MODEL.md 2-5).

The same quantities as :func:`~taichi_fish.model.loads.pressure_loads` with
:func:`~taichi_fish.model.loads.body_acceleration` (the reference, which the tests compare against
to rounding), in another order of operations and with no numpy call per term:

1. ``kernels.loads.wake_load_sums``, one serial pass over the vortices: their circle-plane
   velocities (MODEL.md 5), the sums of the vortex impulse's rate, their w' at the trailing edge
   and the series G_k, H_k of :func:`~taichi_fish.model.loads.circle_node_sums`;
2. host, scalar arithmetic: the body accelerations from the differentiated balance (MODEL.md 4,
   dT/dzeta_y q in closed form, :func:`shape_rate_product`), the body potentials of the velocities
   and the accelerations, and one inverse FFT of the vortices' series onto the nodes;
3. ``kernels.loads.circle_pressure``, one serial pass over the nodes: the body's w' and dw/dt in
   closed form (no spectrum), the pressure and its three means.

The vortices too close for the nodes (the near poles of docs/forces.md section 4) are left out of
the series and added as the reference adds them (``loads._near_pole_means``, in numpy). The
buffers are kept between rows, so each launch re-binds nothing (``base.launch``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ..base import backend
from .basis import Laurent, coefficient_rates, gram_factors
from .inputs import Gait, Pose
from .momentum import MomentumSystem

if TYPE_CHECKING:
    from .dynamics import Evaluation


def smooth_node_count(zeta_c: complex, alpha: float, r_c: float, digits: float, lo: int, hi: int) -> int:
    """:func:`~taichi_fish.model.loads.smooth_nodes` in scalar arithmetic (no numpy call)."""
    ratio = max(abs(zeta_c + alpha), abs(zeta_c)) / r_c
    need = digits / max(-math.log(ratio), 1e-9)
    return 2 * int(min(max(8 * math.ceil(need / 8), lo), hi))


def shape_rate_product(system: MomentumSystem, q: tuple[float, float, float, float], body: Laurent,
                       dc: list[tuple[complex, ...]], dv: tuple[complex, complex, complex]
                       ) -> tuple[float, float, float]:
    """dT/dzeta_y q (rows A, P_x, P_y) of :class:`~taichi_fish.model.loads.ShapeRates` ``.total @ q``
    in scalar arithmetic: the fluid part Re(C' G C^H q + C G' C^H q + C G C'^H q) rho pi / r_c^2
    (:func:`~taichi_fish.model.basis.added_mass_rate`, rows j of C the basis' (a_j, b_j, d_j)),
    where C^H q = conj(v), v the coefficients (a, b, d) of the body potential ``body`` = sum q_j w_j
    (q is real), and C'^H q = conj(dv), dv = sum q_j (a_j', b_j', d_j') (``dc``: the rows
    (a_j', b_j', d_j', const_j') of :func:`~taichi_fish.model.basis.coefficient_rates`);
    and the body part m_b (Im(conj(z_cm') e q + conj(z_cm) e' q), e' q) with
    e q = i z_cm Omega + U + i V + z_cm' Psi, e' q = i z_cm' Omega + z_cm'' Psi."""
    sh = system.shape
    r2 = sh.r_c**2
    Om, U, V, Psi = q
    qq, dqq, x, dx, g, dg, L = gram_factors(sh)
    qc, dqc = qq.conjugate(), dqq.conjugate()
    ca, cb, cd = body.a.conjugate(), body.b.conjugate(), complex(body.d).conjugate()
    ea, eb, ed = (complex(v).conjugate() for v in dv)
    # G conj(v), G' conj(v) + G conj(dv) (G, G' of added_mass_rate)
    Gv = (ca + cb - qc * cd, ca + g * g * cb - qc * g * cd, -qq * ca - qq * g * cb + L * cd)
    Hv = (-dqc * cd + ea + eb - qc * ed,
          2.0 * g * dg * cb - (dqc * g + qc * dg) * cd + ea + g * g * eb - qc * g * ed,
          -dqq * ca - (dqq * g + qq * dg) * cb + r2 * g * dx * cd - qq * ea - qq * g * eb + L * ed)
    scale = system.rho * math.pi / r2
    m_b, z_cm, dz_cm, _ = system._body
    d2z_cm = sh.d2zeta_c * (1.0 + sh.mu**3) / (1.0 - sh.mu**2)
    eq = 1j * z_cm * Om + complex(U, V) + dz_cm * Psi
    deq = 1j * dz_cm * Om + d2z_cm * Psi
    out = [scale * (c[0] * Gv[0] + c[1] * Gv[1] + c[2] * Gv[2]
                    + w.a * Hv[0] + w.b * Hv[1] + w.d * Hv[2]).real
           for w, c in ((system.w_Omega, dc[0]), (system.w_U, dc[1]), (system.w_V, dc[2]))]
    return (out[0] + m_b * (dz_cm.conjugate() * eq + z_cm.conjugate() * deq).imag,
            out[1] + m_b * deq.real, out[2] + m_b * deq.imag)


class RowLoads:
    """The two kernels of one recorded row with their buffers (kept between rows, one set of
    wave and node arrays per node count)."""

    def __init__(self, digits: float, lo: int, hi: int) -> None:
        from ..base.launch import Launcher
        from . import loads

        backend.ensure()  # a library call before any run starts Taichi on the CPU
        from ..kernels import loads as kl

        self.k = kl
        self.rule = (digits, lo, hi)  # loads.NODE_DIGITS, MIN_NODES, MAX_NODES
        self._ref = loads  # Loads, input_rate, solve_acceleration (loads imports this module)
        self._sums_kernel = Launcher(kl.wake_load_sums)
        self._pressure_kernel = Launcher(kl.circle_pressure)
        self.par = np.zeros(kl.N_PAR)
        self.par[kl.P_DIGITS] = digits
        self.sums = np.zeros(kl.N_SUMS)
        self.means = np.zeros(4)
        self.wake = np.zeros((64, 13))
        self._waves: dict[int, tuple[np.ndarray, ...]] = {}

    def _buffers(self, m: int, n: int) -> tuple[np.ndarray, ...]:
        """The series (n/2 rows), waves W (2, n), node values, each complex one with its float
        view (the kernels'), for n nodes."""
        if self.wake.shape[0] < m:
            self.wake = np.zeros((max(m, 2 * self.wake.shape[0]), 13))
        out = self._waves.get(n)
        if out is None:
            W, vals = (np.zeros((2, n), dtype=np.complex128) for _ in range(2))
            out = self._waves[n] = (np.zeros((n // 2, 4)), W, W.view(np.float64), vals,
                                    vals.view(np.float64))
        return out

    def loads(self, gait: Gait, pose: Pose, ctrl: np.ndarray, gamma: np.ndarray, ev: Evaluation,
              external_rate: tuple[float, complex] | None = None, dctrl: np.ndarray | None = None):
        """:class:`~taichi_fish.model.loads.Loads` of ``ev`` as ``LoadRecorder.reference`` gives
        them (to rounding); ``dctrl`` as :func:`~taichi_fish.model.loads.input_rate` takes it."""
        k, par, ref = self.k, self.par, self._ref
        system = ev.system
        sh = system.shape
        r_c, zc, al, dzc = sh.r_c, sh.zeta_c, sh.alpha, sh.dzeta_c
        n = smooth_node_count(zc, al, r_c, *self.rule)
        Om, U, V = ev.q.tolist()
        Psi = float(ev.Psi)
        zeta, dZ = ev.zeta, ev.dZ
        m = zeta.size
        series, W, W_f, vals, vals_f = self._buffers(m, n)
        w = self.wake
        w[:m, 0], w[:m, 1], w[:m, 2], w[:m, 3], w[:m, 4] = zeta.real, zeta.imag, dZ.real, dZ.imag, gamma
        zeta_te = sh.zeta_te
        th0 = math.atan2(zeta_te.imag, zeta_te.real)
        phi0 = th0 + math.pi / n  # the first node's angle: the nodes are symmetric about th0
        par[:k.P_DIGITS] = (pose.theta, U, V, Om, Psi, zc.real, zc.imag, al, dzc.real, dzc.imag,
                            sh.dalpha, r_c, n, phi0)
        self._sums_kernel(w, m, par, self.sums, series, W_f)
        (gzd, gzd_y, iz2, iz2_y, inv2, inv2_y, giz, giz_y, ginv, ginv_y, ginv2, ginv2_y, g_sum, kinetic,
         near, K, edge, edge_y) = self.sums.tolist()
        q = (Om, U, V, Psi)
        ws = (system.w_Omega, system.w_U, system.w_V, system.w_s)
        dPsi = ref.input_rate(gait, pose, ctrl, q, dctrl)
        dc = coefficient_rates(sh, ws)
        # sum_j q_j of each coefficient rate; then the shape rate of the body potential
        # (basis_rates combined: a', b' + d zeta_c', -b zeta_c', d', const') and of w_Omega
        (a0, b0, d0, k0), (a1, b1, d1, k1), (a2, b2, d2, k2), (a3, b3, d3, k3) = dc
        dv = (Om * a0 + U * a1 + V * a2 + Psi * a3, Om * b0 + U * b1 + V * b2 + Psi * b3,
              Om * d0 + U * d1 + V * d2 + Psi * d3)
        dk = Om * k0 + U * k1 + V * k2 + Psi * k3
        body = system.body_potential(Om, U, V, Psi)
        ra, rb, re, rd, rk = dv[0], dv[1] + body.d * dzc, -body.b * dzc, dv[2], dk
        wO = ws[0]
        rO_a, rO_b, rO_e, rO_c = a0, b0 + wO.d * dzc, -wO.b * dzc, k0
        # d/dt of the vortex impulse (loads.vortex_impulse_rate, from the kernel's sums)
        rho = self._rho = system.rho
        g_zd_iz2 = complex(iz2, iz2_y)
        dP = 2j * math.pi * rho * (complex(gzd, gzd_y) + r_c * r_c * g_zd_iz2.conjugate())
        flow = -wO.a * g_zd_iz2 - wO.b * complex(inv2, inv2_y)
        shape = (rO_a * complex(giz, giz_y) + rO_b * complex(ginv, ginv_y)
                 + rO_e * complex(ginv2, ginv2_y) + rO_c * g_sum)
        dA = 2.0 * math.pi * rho * ((flow + Psi * shape).imag + kinetic)
        sp = shape_rate_product(system, q, body, dc, dv)
        dq = ref.solve_acceleration(system, (sp[0] * Psi, sp[1] * Psi, sp[2] * Psi), dA, dP, dPsi,
                                    external_rate)
        w_t = system.body_potential(*dq.tolist())  # the body potential of the accelerations
        # the vortices' values on the nodes: one inverse FFT of the kernel's waves
        np.fft.ifft(W, axis=-1, norm="forward", out=vals)
        z_cm = sh.z_cm
        tA, tB, tD, tK = w_t.a + Psi * ra, w_t.b + Psi * rb, w_t.d + Psi * rd, w_t.const + Psi * rk
        tE = Psi * re
        par[k.P_BODY:] = (body.d.real, body.d.imag, body.a.real, body.a.imag, body.b.real, body.b.imag,
                          tA.real, tA.imag, tB.real, tB.imag, tE.real, tE.imag, tD.real, tD.imag,
                          tK.real, tK.imag, z_cm.real, z_cm.imag)
        self._pressure_kernel(vals_f, par, self.means)
        f0, f1, tq, pw = self.means.tolist()
        scale = 2.0 * math.pi * rho / n
        force, torque, power = complex(f0, f1) * scale, tq * scale, pw * scale
        n_poles = 0
        if near:  # the near vortices and their images as poles, as pressure_loads takes them
            pole = self._near_poles(sh, pose.theta, q, zeta, dZ, gamma, body, vals[0], n, th0, z_cm)
            force, torque, power = force + pole[0], torque + pole[1], power + pole[2]
            n_poles = 2 * int(near)
        # edge suction (as pressure_loads): the half residue at the cusp, acting at z_te
        wte = complex(body.derivative(zeta_te)) + complex(edge, edge_y)
        suction = -0.5 * rho * math.pi * (wte**2 / sh.d2F(zeta_te)).conjugate()
        u_te = complex(U, V) + 1j * Om * sh.z_te + sh.dF_dzeta_y(zeta_te) * Psi
        force += suction
        torque += ((sh.z_te - z_cm).conjugate() * suction).imag
        power -= (suction * u_te.conjugate()).real
        rot = complex(math.cos(pose.theta), math.sin(pose.theta))
        return ref.Loads(rot * force, torque, power, rot * suction, dq, n, n_poles)

    def _near_poles(self, sh, theta: float, q: tuple, zeta: np.ndarray, dZ: np.ndarray,
                    gamma: np.ndarray, body: Laurent, wp_far: np.ndarray, n: int, th0: float,
                    z_cm: complex) -> tuple[complex, float, float]:
        """The near vortices' part of (force, torque, power), body frame: ``loads._near_pole_means``
        on the nodes with the rest of w' (``wp_far``, the quadrature's vortices, plus the body)
        and the smooth factors in numpy. The near vortices are those the first kernel left out
        of the series (no terms)."""
        ref = self._ref
        idx = np.flatnonzero(self.wake[:zeta.size, 12] == 0.0)
        Om, U, V, Psi = q
        wake = ref.wake_rates(sh, theta, np.array(q), zeta[idx], gamma[idx], dZ[idx])
        sources, wa, wb = ref.wake_sources(wake.zeta, wake.gamma, wake.zeta_dot, sh.r_c)
        nodes = ref.circle_nodes(n, th0, sh.r_c)
        z, dF, dF_dzeta_y = sh.map_and_rates(nodes)
        wp = wp_far + body.derivative(nodes)
        A = (complex(U, V) + 1j * Om * z + dF_dzeta_y * Psi) / dF
        C = 1.0 / np.abs(dF) ** 2
        dz = 1j * nodes * dF
        K = np.array([1j * dz, np.real(np.conj(z - z_cm) * dz), np.imag(np.conj(A * dF) * dz)])
        means = ref._near_pole_means(sources, wa, wb, wp, A, C, K, nodes, sh.zeta_te, th0, sh.r_c)
        total = 2.0 * math.pi * self._rho * means
        return complex(total[0]), float(total[1].real), float(total[2].real)
