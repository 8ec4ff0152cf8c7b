"""The right-hand side of the swimmer (MODEL.md sections 4-5, paper eqs. 17-20, 23, 26).

Frames: ``Z`` are world-frame vortex positions (the stored state), ``z`` body-frame, ``zeta``
circle-plane. One evaluation: Taichi maps Z -> zeta and writes the impulse contributions; the
host sums them and solves the 3x3 balance for (Omega, U, V); Taichi then evaluates every vortex
velocity (N targets x 2N sources: vortices and images) and returns dZ/dt.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import taichi as ti

from ..base.arrays import as_vec2, from_vec2
from .momentum import MomentumSystem
from .shape import Shape

#: Below these sizes a kernel loop runs serially: a parallel launch costs 0.1-0.3 ms on CPU.
#: Pair terms (targets x 2 N sources): on the 2-vCPU development machine serial and parallel
#: break even near 2e6 (the near-set evaluations of local refinement, ~4e5, ran 2x slower in
#: parallel); above, two threads give 1.1-1.8x.
SERIAL_BELOW_GEOMETRY = 20000
SERIAL_BELOW_PAIRS = 2_000_000

#: Up to this many targets a subset evaluation sums directly even with a fast ``cauchy_sum``:
#: a tree over all 2N sources costs more than a few hundred direct rows (and is less exact).
SUBSET_DIRECT_MAX = 256

#: A Cauchy-sum backend: (targets, sources, weights) complex arrays -> sum_j w_j/(t_i - s_j).
CauchySum = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Evaluation:
    """Everything one right-hand-side evaluation knows (body-frame components)."""

    system: MomentumSystem
    Psi: float
    q: np.ndarray  # (Omega, U, V)
    A_v: float
    P_v: complex
    zeta: np.ndarray  # circle-plane vortex positions
    dZ: np.ndarray  # world-frame vortex velocities

    @cached_property
    def residual(self) -> float:
        """Relative momentum-balance residual (computed on demand: only recorded stages ask)."""
        return self.system.residual(self.q, self.Psi, self.A_v, self.P_v)

    @property
    def Omega(self) -> float:
        return float(self.q[0])

    @property
    def U(self) -> float:
        return float(self.q[1])

    @property
    def V(self) -> float:
        return float(self.q[2])


class Dynamics:
    """Evaluates (Omega, U, V) and dZ_k/dt for a given state (the kernels do the vortex work).

    ``cauchy_sum`` replaces the fused direct kernel with another summation (e.g. a treecode)
    for large N; ``None`` keeps the direct N x 2N kernel. ``blob`` > 0 regularises the
    vortex-vortex and vortex-image kernels (Krasny): 1/|d|^2 -> 1/(|d|^2 + blob^2).
    """

    def __init__(
        self,
        r_c: float = 1.0,
        mu: float = 0.74,
        fluid_density: float = 1.0,
        body_density: float = 1.0,
        cauchy_sum: CauchySum | None = None,
        blob: float = 0.0,
    ):
        from ..kernels import wake  # imported late: Taichi must be initialised first

        self._wake = wake
        self._vec2 = ti.math.vec2
        self.r_c = r_c
        self.mu = mu
        self.rho = fluid_density
        self.rho_b = body_density
        self.cauchy_sum = cauchy_sum
        if blob < 0 or (blob > 0 and cauchy_sum is not None):
            raise ValueError("wake.blob must be >= 0 and needs solver.summation = 'direct'")
        self.blob = float(blob)  # Krasny blob radius delta in the circle plane (0: point vortices)

    def system(self, zeta_y: float) -> MomentumSystem:
        """Shape-only quantities at camber zeta_y (computed once per evaluation)."""
        return MomentumSystem(Shape(zeta_y, self.r_c, self.mu), self.rho, self.rho_b)

    def geometry(self, system: MomentumSystem, theta: float, z0: complex, Z: np.ndarray,
                 gamma: np.ndarray) -> tuple[np.ndarray, float, complex]:
        """Kernel 1: the packed wake (rows zeta_k, image_k, gamma_k, impulse contributions, as
        named in ``kernels.wake``; one column per vortex) and the vortex impulse (A_v, P_v)."""
        n = Z.shape[0]
        sh = system.shape
        wO = system.w_Omega
        geo = np.array([
            z0.real, z0.imag, np.cos(theta), np.sin(theta), sh.zeta_c.real, sh.zeta_c.imag,
            sh.alpha, sh.r_c, self.rho, wO.a.real, wO.a.imag, wO.b.real, wO.b.imag,
            wO.const.imag,
        ])
        wake = np.empty((self._wake.WAKE_ROWS, n))
        if n == 0:
            return wake, 0.0, 0j
        self._wake.wake_geometry(as_vec2(Z), gamma, geo, wake, n < SERIAL_BELOW_GEOMETRY)
        tot = wake[self._wake.IMP_A:].sum(axis=1)
        return wake, float(tot[0]), complex(tot[1], tot[2])

    def velocity_params(self, system: MomentumSystem, q: np.ndarray, Psi: float,
                        theta: float) -> np.ndarray:
        body = system.body_potential(q[0], q[1], q[2], Psi)
        sh = system.shape
        return np.array([
            body.a.real, body.a.imag, body.b.real, body.b.imag, body.d.real, body.d.imag,
            sh.zeta_c.real, sh.zeta_c.imag, sh.alpha, np.cos(theta), np.sin(theta),
            self.blob**2,
        ])

    def evaluate(self, theta: float, z0: complex, zeta_y: float, Psi: float, Z: np.ndarray,
                 gamma: np.ndarray, targets: np.ndarray | None = None) -> Evaluation:
        """Body velocities and world-frame vortex velocities at one instant.

        ``targets`` (indices into Z) limits the vortex velocities to those vortices: ``dZ`` then
        has one row per target. Every vortex is still a source and enters the impulse, so the
        body velocities are the same as with all targets.
        """
        system = self.system(zeta_y)
        wake, A_v, P_v = self.geometry(system, theta, z0, Z, gamma)
        q = system.solve(Psi, A_v, P_v)
        n = Z.shape[0]
        m = n if targets is None else targets.shape[0]
        dZ = np.empty((m, 2))
        if m:
            vel = self.velocity_params(system, q, Psi, theta)
            if self.cauchy_sum is None or (targets is not None and m <= SUBSET_DIRECT_MAX):
                serial = 2 * n * m < SERIAL_BELOW_PAIRS
                if targets is None:
                    self._wake.wake_velocity_direct(wake, vel, dZ, serial)
                else:
                    idx = np.asarray(targets, np.int32)
                    self._wake.wake_velocity_direct_subset(wake, idx, vel, dZ, serial)
            else:
                zeta, sources, weights = cauchy_sources(wake)
                own = wake if targets is None else np.ascontiguousarray(wake[:, targets])
                pair = self.cauchy_sum(zeta if targets is None else zeta[targets], sources, weights)
                self._wake.wake_velocity(own, as_vec2(pair), vel, dZ, m < SERIAL_BELOW_GEOMETRY)
        zeta = wake[0] + 1j * wake[1]
        return Evaluation(system, Psi, q, A_v, P_v, zeta, from_vec2(dZ))

    def edge_vortex_sum(self, zeta_te: complex, wake: np.ndarray) -> complex:
        """Vortex part of w'(zeta_te): sum_j i gamma_j [1/(zeta_te - zeta_j) - 1/(zeta_te - image_j)]."""
        if wake.shape[1] == 0:
            return 0j
        out = np.empty((1, 2))
        self._wake.edge_sum(wake, self._vec2(zeta_te.real, zeta_te.imag), out)
        return complex(out[0, 0], out[0, 1])


def cauchy_sources(wake: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets, sources and weights of the generic Cauchy sum from the packed wake:
    sources = vortices then images, weights = i gamma then -i gamma."""
    zeta = wake[0] + 1j * wake[1]
    image = wake[2] + 1j * wake[3]
    g = 1j * wake[4]
    return zeta, np.concatenate([zeta, image]), np.concatenate([g, -g])
