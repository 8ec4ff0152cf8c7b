"""The wake's half of an RK4 step, on buffers the kernels chain on.

:class:`WakeStepper` holds the stage positions S, the stage rates K and the running RK4 sum
of the vortices as capacity-grown (2 x growth) arrays of ``kernels.stepping``; the evaluation
kernels of ``kernels.wake`` read S and write K in place, so a step's stages make no numpy
copies of the wake. The host sees per stage only the impulse sums (``Dynamics.evaluate_into``)
and per test three numbers: the largest radial ratio, the smallest gap to the body and a count
of non-finite values (MODEL.md section 5, ``model.simulation``).

The buffers are those of ``model.buffers``: numpy arrays on a CPU arch, which Taichi's CPU
backend reads and writes in place, Taichi ndarrays on a GPU arch. There the end positions stay
on the device (``model.positions``: :meth:`WakeStepper.end` returns them held in one of two
end buffers, and the next :meth:`WakeStepper.load` copies them from there), so per step only a
shed vortex goes in. The results are those of the numpy expressions they replace, bit for bit.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

from ..base import backend
from ..base.launch import Launcher
from . import buffers
from .positions import HeldPositions, release
from .shape import Shape

#: Below this many vortices the stepping kernels run serially (a parallel launch costs more;
#: on a CPU arch only: ``base.backend.serial_below``).
SERIAL_BELOW = 20000

#: A kernel's radial ratio or gap this close to its threshold is decided by the host's own
#: numpy computation instead (the kernel's inverse map may differ from numpy's in the last
#: bits): decisions are then exactly those of the host code.
RATIO_MARGIN = 1e-6
GAP_MARGIN = 1e-9


class WakeStepper:
    """Stage combinations, the RK4 sum and the radial tests of the wake as kernel launches.

    Per RK4 step: :meth:`load` (the start positions, before k1 is evaluated into :attr:`K1`),
    :meth:`begin` (after k1), :meth:`next` (after k2 and k3), :meth:`end` (after k4); the stage
    rates go into :attr:`K` and the stage positions are :attr:`S`. The start positions are
    copied into the stepper's own buffer, so every launch binds the same arrays (re-pointing
    an argument costs more than the copy at small N).
    """

    def __init__(self, owned: bool | None = None) -> None:
        from ..kernels import stepping  # late: Taichi is initialised by then
        from ..kernels.wake import WAKE_ROWS

        # Taichi ndarrays (True) or numpy buffers; None: model.buffers' choice
        self.owned = buffers.taichi_owned() if owned is None else owned
        self._first = Launcher(stepping.stage_first)
        self._next = Launcher(stepping.stage_next)
        self._last = Launcher(stepping.stage_last)
        self._serial_below = backend.serial_below(SERIAL_BELOW)
        # parameter blocks and the tests' four numbers (model.buffers.Params / Results)
        self._p_start = buffers.Params(15, self.owned)
        self._p_end = buffers.Params(9, self.owned)
        self._out = buffers.Results(4, self.owned)
        self._wake_rows = WAKE_ROWS
        self.capacity = 0
        self.n = 0
        self.generation = 0  # counts k1 loads: a kept k1 is on the buffers while it matches
        self._k1_ev = None
        self._end_Z = None  # the host array end() returned (CPU layout), while Z1 holds it
        self.reserve(0)

    def reserve(self, n: int) -> None:
        """Room for n vortices; the buffers grow by doubling (their contents are per step)."""
        self.n = n
        if n > self.capacity or not self.capacity:
            cap = max(n, 2 * self.capacity, 64)
            self.capacity = cap
            self._end_Z = None
            # Z, K1: the step's start positions and k1 rates; S, K: a stage's positions and
            # rates; acc: the running RK4 sum; Z1: the result
            for name in ("Z", "K1", "S", "K", "acc", "Z1"):
                setattr(self, name, buffers.empty_vec2(cap, self.owned))
            if self.owned:  # two end buffers, the last step's positions held in one of them
                self._ends = (self.Z1, buffers.empty_vec2(cap, True))
                self._held = (weakref.WeakSet(), weakref.WeakSet())
                self._end = 0
            self.r0 = buffers.empty((cap,), self.owned)
            # k1's packed wake (kernels.wake rows), kept for begin() and a lazy ev.zeta
            self.wake1 = buffers.empty((self._wake_rows, cap), self.owned)

    def load(self, Z: np.ndarray | HeldPositions) -> int:
        """Before a k1 (into :attr:`K1`, its packed wake into :attr:`wake1`): the start
        positions ``Z`` (a host array, or positions held in a kernel buffer: copied on the
        device, their tail uploaded) into :attr:`Z`, after the previous k1's evaluation has
        read what it still needs from those buffers. Returns the generation of this k1's
        buffers."""
        ev = self._k1_ev() if self._k1_ev is not None else None
        if ev is not None:
            ev.materialize()
        self._k1_ev = None
        self._end_Z = None
        self.reserve(Z.shape[0])
        if isinstance(Z, HeldPositions):
            Z.copy_into(self.Z)
        elif self.n:
            buffers.load(self.Z, Z, self.n)
        self.generation += 1
        return self.generation

    def keep(self, ev) -> None:
        """``ev`` (a BufferEvaluation) reads K1 and the first wake lazily: materialize it
        before the next :meth:`load` overwrites them (a weak reference: a dropped one costs
        nothing)."""
        self._k1_ev = weakref.ref(ev)

    def begin(self, h: float, shape: Shape, theta: float, k1: tuple, dt: float,
              fraction: float, predict: bool) -> tuple[float, int]:
        """After k1 (rates in :attr:`K1`, its packed wake in :attr:`wake1`): acc = K1,
        S = Z + h K1, the start radii r0 = |zeta| kept for :meth:`end`, and with ``predict``
        the k1 prediction of the radial test (``Simulation._rk4``). Returns (max ratio,
        non-finite count) of the prediction."""
        n = self.n
        if not n:
            return 0.0, 0
        Omega, dz0, Psi = k1[0], k1[1], k1[2]  # (a sixth slot, the drag's impulse, is not read)
        zc = shape.zeta_c
        dzc = shape.dzeta_c
        self._p_start.values[:] = (zc.real, zc.imag, shape.alpha, dzc.real, dzc.imag, shape.dalpha,
                            math.cos(theta), math.sin(theta), dz0.real, dz0.imag, Omega, Psi, dt,
                            fraction if predict else 1.0, shape.r_c)
        self._first(self.Z, self.K1, self.wake1, self._p_start.sync(), h, n, self.S, self.acc,
                    self.r0, self._out.arg, predict, n < self._serial_below)
        out = self._out.read()
        return float(out[0]), int(out[2])

    def next(self, h: float) -> None:
        """After k2 or k3 (rates in :attr:`K`): acc = acc + 2 K, S = Z + h K."""
        if self.n:
            self._next(self.Z, self.K, h, 2.0, self.n, self.S, self.acc,
                       self.n < self._serial_below)

    def end(self, h: float, shape: Shape, theta: float, z0: complex,
            fraction: float) -> tuple[np.ndarray | HeldPositions, tuple[float, float, int, int]]:
        """After k4 (rates in :attr:`K`): the new positions Z + h/6 (K1 + 2 K2 + 2 K3 + K4) (a
        new complex array; Taichi-owned, held in :attr:`Z1`, one of two end buffers
        used in turn) and their tests at the end pose (theta, z0, ``shape``): (max radial
        ratio against r0, min gap |zeta| - r_c, non-finite positions, non-finite ratios); the
        radial ratio only if ``fraction`` > 0."""
        n = self.n
        if not n:
            return np.empty(0, np.complex128), (0.0, math.inf, 0, 0)
        radial = fraction > 0
        end_pose_params(self._p_end.values, shape, theta, z0, fraction)
        if self.owned:  # the other end buffer: the last one may hold a retried step's start
            self._end ^= 1
            release(self._held[self._end])
            self.Z1 = self._ends[self._end]
        self._last(self.Z, self.K, self.acc, h / 6.0, self.r0, self._p_end.sync(), n, self.Z1,
                   self._out.arg, radial, n < self._serial_below)
        out = self._out.read()
        tests = (float(out[0]), float(out[1]), int(out[2]), int(out[3]))
        if self.owned:
            return HeldPositions(self.Z1, n, self._held[self._end], finite=not tests[2]), tests
        self._end_Z = Z = buffers.to_complex(self.Z1, n)
        return Z, tests

    def holding(self, Z: np.ndarray | HeldPositions) -> Any:
        """A kernel buffer that holds the positions ``Z`` in its first rows, or None: a shed
        after the step reads them there instead of copying them in again. Held positions
        (Taichi-owned) say so themselves; a host array is held in :attr:`Z1` if it is the one
        the last :meth:`end` returned (until the next :meth:`load`)."""
        if isinstance(Z, HeldPositions):
            return Z.buffer if Z.on_device and not Z.tail.size else None
        return self.Z1 if Z is self._end_Z and Z is not None else None


def end_pose_params(out: np.ndarray, shape: Shape, theta: float, z0: complex,
                    fraction: float) -> np.ndarray:
    """Fill the 9 end-pose parameters of the tests after a step (``kernels.stepping.end_pose``):
    the pose (theta, z0), the shape at the step's end and the radial fraction (1 where there is
    no radial test, ``fraction`` <= 0, so that nothing divides by 0)."""
    zc = shape.zeta_c
    out[:] = (z0.real, z0.imag, math.cos(theta), math.sin(theta), zc.real, zc.imag, shape.alpha,
              shape.r_c, fraction if fraction > 0 else 1.0)
    return out
