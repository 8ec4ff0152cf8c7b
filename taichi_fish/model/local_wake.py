"""The wake of a locally refined step on buffers the kernels chain on.

``Simulation._step_local`` (REFINEMENTS "local") substeps the body and the near set C and
takes one RK4 step of dt for the far set R; each of its evaluations needs all N positions.
:class:`LocalWake` keeps them in one evaluation buffer :attr:`P`: the far positions are written
there by ``kernels.local`` (a straight line in pass 1, the far set's RK4 stages in pass 2, its
Hermite curve in pass 3), the near ones are scattered in from the host's substep state. So per
evaluation m near positions go in and m near rates come out, where the numpy code assembled and
uploaded all N; per step the start positions and k1's rates go in (and the host's start
radii of R), the far set's end positions come out.

Buffers as in ``model.buffers``: numpy on a CPU arch (used in place), Taichi ndarrays elsewhere.
Results are those of the numpy expressions they replace, bit for bit (tests/test_local_wake.py).
"""

from __future__ import annotations

import numpy as np

from ..base import backend
from ..base.launch import Launcher
from . import buffers
from .shape import Shape
from .wake_stepper import SERIAL_BELOW, end_pose_params


class LocalWake:
    """Per locally refined step: :meth:`start`, then for each evaluation the far positions
    (:meth:`far_line`, :meth:`far_stage`, :meth:`far_hermite`) and the near ones
    (:meth:`near`) into :attr:`P`; the evaluations write the near rates into :attr:`VC` (read by
    :meth:`near_rates`) and the far rates into :attr:`VR` (R's order)."""

    def __init__(self, owned: bool | None = None) -> None:
        from ..kernels import local  # late: Taichi is initialised by then

        self.owned = buffers.taichi_owned() if owned is None else owned
        self._line = Launcher(local.far_line)
        self._stage = Launcher(local.far_stage)
        self._last = Launcher(local.far_last)
        self._hermite = Launcher(local.far_hermite)
        self._scatter = Launcher(local.scatter)
        self._serial_below = backend.serial_below(SERIAL_BELOW)
        self._p_end = buffers.Params(9, self.owned)
        self._out = buffers.Results(3, self.owned)
        self.capacity = 0
        self.n = self.mC = self.mR = 0
        self.C = self.R = np.empty(0, np.int32)
        self._reserve(0)

    def _reserve(self, n: int) -> None:
        if n > self.capacity or not self.capacity:
            cap = max(n, 2 * self.capacity, 64)
            self.capacity = cap
            # Z0, V0: start positions and k1 rates (all vortices); P: an evaluation's
            # positions; ZC: near positions to scatter (Taichi-owned buffers only: numpy's P
            # takes them directly); VC, VR: near and far rates; acc: the far RK4 sum; Z1, V1:
            # the far set's end positions and rates; r0: its start radii
            names = ("Z0", "V0", "P", "VC", "VR", "acc", "Z1", "V1") + (("ZC",) if self.owned else ())
            for name in names:
                setattr(self, name, buffers.empty_vec2(cap, self.owned))
            self.r0 = buffers.empty((cap,), self.owned)
            self._C = buffers.empty_index(cap, self.owned)
            self._R = buffers.empty_index(cap, self.owned)

    def start(self, Z0: np.ndarray, V0: np.ndarray, C: np.ndarray, R: np.ndarray,
              r0: np.ndarray) -> None:
        """A local step from positions ``Z0`` with k1's rates ``V0`` (complex, all N); the
        near and far sets ``C``, ``R`` (int32 indices, kept as :attr:`C`, :attr:`R` for the
        evaluations' targets) and the host's start radii ``r0`` of all vortices (|zeta|, as
        the host's radial test reads them)."""
        n = Z0.shape[0]
        self._reserve(n)
        self.n, self.mC, self.mR = n, C.shape[0], R.shape[0]
        self.C, self.R = C, R
        buffers.load(self.Z0, Z0, n)
        buffers.load(self.V0, V0, n)
        buffers.load_array(self._C, C, self.mC)
        buffers.load_array(self._R, R, self.mR)
        buffers.load_array(self.r0, r0[R], self.mR)

    def far_line(self, s: float, by_target: bool = False) -> None:
        """Far positions Z0 + s V0 (or + s VR, far rates in R's order, with ``by_target``)."""
        if self.mR:
            self._line(self.Z0, self.VR if by_target else self.V0, self._R, s, self.mR, self.P,
                       by_target, self.mR < self._serial_below)

    def far_stage(self, h: float, first: bool) -> None:
        """After far stage 2 (``first``) or 3 (rates in VR): the running RK4 sum and the next
        stage's far positions Z0 + h VR."""
        if self.mR:
            self._stage(self.Z0, self.V0, self.VR, self._R, h, 2.0, self.mR, self.P, self.acc,
                        first, self.mR < self._serial_below)

    def far_end(self, dt: float, shape: Shape, theta: float, z0: complex,
                fraction: float) -> tuple[float, int, int]:
        """After far stage 4 (rates in VR): the far set's end positions Z1 and rates V1, and
        their radial test at the end pose: (max ratio, non-finite positions, non-finite
        ratios); the ratio only if ``fraction`` > 0."""
        if not self.mR:
            return 0.0, 0, 0
        radial = fraction > 0
        end_pose_params(self._p_end.values, shape, theta, z0, fraction)
        self._last(self.Z0, self.VR, self.acc, self._R, dt / 6.0, self.r0, self._p_end.sync(),
                   self.mR, self.Z1, self.V1, self._out.arg, radial, self.mR < self._serial_below)
        out = self._out.read()
        return float(out[0]), int(out[1]), int(out[2])

    def far_hermite(self, u: float, dt: float) -> None:
        """Far positions on the cubic Hermite curve from (Z0, V0) to (Z1, V1) at u = (t - t0)/dt,
        with the basis written as the numpy expression it replaces."""
        if self.mR:
            self._hermite(self.Z0, self.V0, self.Z1, self.V1, self._R,
                          (1 + 2 * u) * (1 - u) ** 2, u * (1 - u) ** 2 * dt,
                          u * u * (3 - 2 * u), u * u * (1 - u) * dt, self.mR, self.P,
                          self.mR < self._serial_below)

    def near(self, ZC: np.ndarray) -> None:
        """Near positions ``ZC`` (complex, C's order) into P."""
        if not self.mC:
            return
        if self.owned:
            buffers.load(self.ZC, ZC, self.mC)
            self._scatter(self.ZC, self._C, self.mC, self.P)
        else:  # numpy's buffer: one indexed copy costs less than a launch (the same values)
            buffers.complex_view(self.P)[self.C] = ZC

    def near_rates(self) -> np.ndarray:
        """The near rates an evaluation wrote into VC, as a new complex array (m rows read)."""
        return buffers.to_complex(self.VC, self.mC)

    def far_positions(self) -> np.ndarray:
        """The far set's end positions Z1 (R's order), as a new complex array."""
        return buffers.to_complex(self.Z1, self.mR)
