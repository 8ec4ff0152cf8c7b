"""The loads of one recorded row in one kernel launch (docs/forces.md, MODEL.md 2-5).

The same quantities as :func:`~taichi_fish.model.loads.pressure_loads` with
:func:`~taichi_fish.model.loads.body_acceleration` (the reference, which the tests compare against
to rounding), in another order of operations and with no numpy call per term. The host computes
Psi' from the gait (:func:`~taichi_fish.model.loads.input_rate`) and passes each row's inputs in
one parameter block (the shape, the momentum system's closed forms and factors, the pose and
velocities); ``kernels.load_row.row_loads`` then runs three serial passes:

1. over the vortices: their circle-plane velocities (MODEL.md 5), the sums of the vortex
   impulse's rate, their w' at the trailing edge and the series G_k, H_k of
   :func:`~taichi_fish.model.loads.circle_node_sums`, as the waves of the nodes' values;
2. the inverse FFT of the waves onto the nodes (``kernels.fft``: the node counts are 5-smooth,
   :func:`~taichi_fish.model.loads.fft_size`);
3. the body accelerations from the differentiated balance (MODEL.md 4, ``kernels.balance_rate``:
   dT/dzeta_y q in closed form), the body potentials of the velocities and the accelerations,
   then over the nodes the body's w' and dw/dt in closed form (no spectrum), the pressure and
   its three means, and the edge suction.

So nothing of the balance is computed in Python, and the row is one launch. The vortices too
close for the nodes (the near poles of docs/forces.md section 4) are left out of the series and
added as poles by the two kernels of ``kernels.near_poles``, launched only for a row that has
any: the reference's sums (``loads._near_pole_means``) in another order, on the first kernel's
node values. The buffers are kept between rows, so each launch re-binds nothing
(``base.launch``).
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING

import numpy as np

from ..base import backend
from ..base.launch import Launcher
from . import loads
from .inputs import Gait, Pose
from .loads import fft_size

if TYPE_CHECKING:
    from .dynamics import Evaluation


def smooth_node_count(zeta_c: complex, alpha: float, r_c: float, digits: float, lo: int, hi: int) -> int:
    """:func:`~taichi_fish.model.loads.smooth_nodes` in scalar arithmetic (no numpy call)."""
    return _count_of_ratio(max(abs(zeta_c + alpha), abs(zeta_c)) / r_c, digits, lo, hi)[0]


def _count_of_ratio(ratio: float, digits: float, lo: int, hi: int) -> tuple[int, int]:
    """The node count of the shape's radius ratio, and c = ceil(need / 8) (need = digits /
    -ln ratio), which :class:`_NodeCount` brackets."""
    c = math.ceil(digits / max(-math.log(ratio), 1e-9) / 8)
    return fft_size(2 * int(min(max(8 * c, lo), hi))), c


class _NodeCount:
    """:func:`smooth_node_count` of the rows' shapes, computed again only where the shape's
    radius ratio leaves the last one's bracket. The count is a function of c = ceil(need / 8),
    which is c on exp(-digits / (8 (c - 1))) < ratio <= exp(-digits / 8c); a ratio inside that
    bracket shrunk by 1e-12 (far beyond the log's and exp's rounding) has the last count, so
    the log, the ceil and the table lookup (~4 us of a row inside a run) are skipped. Exact:
    the same count as :func:`smooth_node_count` for every ratio."""

    def __init__(self, digits: float, lo: int, hi: int) -> None:
        self.rule = (digits, lo, hi)
        self.lo = self.hi = math.nan  # the bracket (comparisons with nan fail: the first row counts)
        self.n = 0

    def __call__(self, zeta_c: complex, alpha: float, r_c: float) -> int:
        ratio = max(abs(zeta_c + alpha), abs(zeta_c)) / r_c
        if self.lo < ratio < self.hi:
            return self.n
        digits = self.rule[0]
        self.n, c = _count_of_ratio(ratio, *self.rule)
        self.lo = math.exp(-digits / (8 * (c - 1))) * (1 + 1e-12) if c > 1 else 0.0
        self.hi = math.exp(-digits / (8 * c)) * (1 - 1e-12)
        return self.n


class RowLoads:
    """The kernel of one recorded row with its buffers (kept between rows, one set of wave and
    node arrays per node count)."""

    def __init__(self, digits: float, lo: int, hi: int) -> None:
        backend.ensure()  # a library call before any run starts Taichi on the CPU
        from ..kernels import load_row as kl
        from ..kernels import near_poles as kp

        self.k = kl
        self.rule = (digits, lo, hi)  # loads.NODE_DIGITS, MIN_NODES, MAX_NODES
        self._node_count = _NodeCount(digits, lo, hi)
        self._ref = loads  # Loads, input_rate
        # one launcher per node count, each with its own launch context and its n's buffers bound
        self._kernels: dict[int, Launcher] = {}
        self.par = np.zeros(kl.N_PAR)
        # the row's N_PAR values go into par by one struct call (~1.5 us less than par[:] = ...,
        # and par stays the array the kernels are bound to)
        self._fill_par = struct.Struct(f"{kl.N_PAR}d").pack_into
        self.sums = np.zeros(kl.N_SUMS)
        self.out = np.zeros(kl.N_OUT)
        self.lengths = np.zeros(64)  # each vortex's series length (0: a near vortex)
        self._wake = self._dZ = None  # a packed wake and velocity rows of an evaluation's arrays
        self._waves: dict[int, tuple[np.ndarray, ...]] = {}
        # the near poles' two kernels (compiled at the first row that has near vortices), their
        # scratch rows of the poles, constants and output, and per node count the waves
        self.kp = kp
        self._waves_kernel, self._loads_kernel = Launcher(kp.pole_waves), Launcher(kp.pole_loads)
        self._poles = np.zeros((0, kp.N_COLS))
        self._pole_waves: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._pole_consts, self._pole_out = np.zeros(kp.N_CONSTS), np.zeros(kp.N_OUT)

    def _packed(self, ev: Evaluation, gamma: np.ndarray) -> tuple[int, np.ndarray, np.ndarray]:
        """The evaluation's vortices as the first kernel reads them: a step's k1 buffers in
        place (``BufferEvaluation.host_buffers``), else ``ev.zeta``, ``gamma`` and ``ev.dZ``
        copied into this object's packed wake and velocity rows (the same layout)."""
        get = getattr(ev, "host_buffers", None)
        src = get() if get is not None else None
        if src is not None:
            return src
        zeta, dZ = ev.zeta, ev.dZ
        m = zeta.size
        if self._wake is None or self._wake.shape[1] < m:
            cap = max(m, 64, 0 if self._wake is None else 2 * self._wake.shape[1])
            self._wake, self._dZ = np.zeros((self.k.WAKE_ROWS, cap)), np.zeros((cap, 2))
        w, v, k = self._wake, self._dZ, self.k
        w[k.ZETA_RE, :m], w[k.ZETA_IM, :m], w[k.GAMMA, :m] = zeta.real, zeta.imag, gamma
        v[:m, 0], v[:m, 1] = dZ.real, dZ.imag
        return m, w, v

    def _buffers(self, m: int, n: int) -> tuple[np.ndarray, ...]:
        """The series (n/2 rows), the work array of the waves and the node values (complex
        (2, ROWS, n): ``kernels.fft``'s two halves) with its flat float view (the kernel's), and the
        nodes' unit vectors e^{2 pi i j / n} (n, 2), for n nodes."""
        if self.lengths.size < m:
            self.lengths = np.zeros(max(m, 2 * self.lengths.size))
        out = self._waves.get(n)
        if out is None:
            work = np.zeros((2, self.k.ROWS, n), dtype=np.complex128)
            turn = np.exp(2j * np.pi * np.arange(n) / n)
            unit = np.ascontiguousarray(np.stack([turn.real, turn.imag], axis=1))
            out = self._waves[n] = (np.zeros((n // 2, 4)), work, work.view(np.float64).reshape(-1),
                                    unit)
        return out

    def loads(self, gait: Gait, pose: Pose, ctrl: np.ndarray, gamma: np.ndarray, ev: Evaluation,
              external_rate: tuple[float, complex] | None = None, dctrl: np.ndarray | None = None):
        """:class:`~taichi_fish.model.loads.Loads` of ``ev`` as ``LoadRecorder.reference`` gives
        them (to rounding); ``dctrl`` as :func:`~taichi_fish.model.loads.input_rate` takes it.
        The momentum system's 3x3 matrix must be factored (its ``_factors``; ``LoadRecorder`` takes
        the reference's pivoted solve otherwise)."""
        k, par, ref = self.k, self.par, self._ref
        system = ev.system
        sh = system.shape
        r_c, zc, al, dzc = sh.r_c, sh.zeta_c, sh.alpha, sh.dzeta_c
        n = self._node_count(zc, al, r_c)
        Om, U, V = ev.q.tolist()
        Psi = float(ev.Psi)
        m, wake, dZ = self._packed(ev, gamma)
        series, _, work_f, unit = self._buffers(m, n)
        zeta_te = sh.zeta_te
        th0 = math.atan2(zeta_te.imag, zeta_te.real)
        phi0 = th0 + math.pi / n  # the first node's angle: the nodes are symmetric about th0
        dPsi = ref.input_rate(gait, pose, ctrl, (Om, U, V, Psi), dctrl)
        ext_A, ext_P = external_rate if external_rate is not None else (0.0, 0j)
        m_b, z_cm, dz_cm, _ = system._body
        wO, ws = system.w_Omega, system.w_s
        rows = system._rows
        self._fill_par(
            par, 0, pose.theta, U, V, Om, Psi, zc.real, zc.imag, al, dzc.real, dzc.imag, sh.dalpha,
            r_c, n, phi0, self.rule[0], sh.mu, sh.d2zeta_c, sh.d2alpha, system.rho, m_b, z_cm.real,
            z_cm.imag, dz_cm.real, dz_cm.imag, wO.a.real, wO.a.imag, wO.b.real, wO.b.imag,
            wO.const.real, wO.const.imag, ws.a.real, ws.a.imag, ws.b.real, ws.b.imag, ws.d.real,
            ws.d.imag, rows[0][3], rows[1][3], rows[2][3], *system._factors, dPsi, ext_A,
            ext_P.real, ext_P.imag, m)
        self._launch(n, wake, dZ, series, work_f, unit)
        f0, f1, torque, power, s0, s1, s_torque, s_power, dO, dU, dV = self.out.tolist()
        force, suction = complex(f0, f1), complex(s0, s1)
        n_poles = 0
        near = self.sums.item(k.S_NEAR)
        if near:  # the near vortices and their images as poles, as pressure_loads takes them
            pole = self._near_poles(n, wake, dZ, work_f, unit, int(near))
            force, torque, power = force + pole[0], torque + pole[1], power + pole[2]
            n_poles = 2 * int(near)
        rot = complex(math.cos(pose.theta), math.sin(pose.theta))
        return ref.Loads(rot * (force + suction), torque + s_torque, power + s_power, rot * suction,
                         np.array((dO, dU, dV, dPsi)), n, n_poles)

    def _launch(self, n: int, wake: np.ndarray, dZ: np.ndarray, series: np.ndarray,
                work_f: np.ndarray, unit: np.ndarray) -> None:
        """The row's kernel on n nodes: relaunched as bound (``Launcher.relaunch``) where the
        last launch on n nodes had the same wake, velocity and length arrays (the node count's
        own buffers stay bound to its launcher), else called, binding them again."""
        kernel = self._kernels.get(n)
        if kernel is None:
            kernel = self._kernels[n] = Launcher(self.k.row_loads)
        if not kernel.relaunch(wake, dZ, self.lengths):
            kernel(wake, dZ, self.lengths, self.par, self.sums, series, work_f, unit, self.out)

    def _near_poles(self, n: int, wake: np.ndarray, dZ: np.ndarray, work_f: np.ndarray,
                    unit: np.ndarray, near: int) -> tuple[complex, float, float]:
        """The near vortices' part of (force, torque, power), body frame: ``kernels.near_poles``
        on the arrays the row's kernel just ran on (its node values in ``work_f``), for the
        ``near`` vortices it left out of the series (length zero), numpy's inverse DFT of the
        waves between its two kernels."""
        kp = self.kp
        if self._poles.shape[0] < 2 * near:
            self._poles = np.zeros((max(2 * near, 2 * self._poles.shape[0]), kp.N_COLS))
        pair = self._pole_waves.get(n)
        if pair is None:  # the weight groups' waves (complex rows), then their node values, and
            # the flat float view the kernels take (kept: a launch re-binds a new array object)
            waves = np.zeros((kp.GROUPS, n), dtype=np.complex128)
            pair = self._pole_waves[n] = (waves, waves.view(np.float64).reshape(-1))
        waves, flat = pair
        self._waves_kernel(wake, dZ, self.lengths, self.par, self.sums, self._poles, flat,
                           self._pole_consts)
        np.fft.ifft(waves, axis=1, norm="forward", out=waves)  # sum_j W_j e^{2 pi i j q / n}
        self._loads_kernel(work_f, unit, self.par, flat, self._pole_consts, self._pole_out)
        f0, f1, torque, power = self._pole_out.tolist()
        return complex(f0, f1), torque, power
