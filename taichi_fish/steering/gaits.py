"""Shape inputs Psi = d zeta_y/dt (MODEL.md section 7, paper eqs. 29-30).

A gait gives the initial camber, Psi at each RK stage, and the rates of any controller states
it carries (none for the open-loop gaits; the ES gait of :mod:`taichi_fish.steering.seeking` has three).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..model.inputs import Gait, Pose

__all__ = ["CallableGait", "Gait", "Pose", "SinusoidalGait"]


class _OpenLoop:
    n_states = 0

    def begin_step(self, step: int) -> None:
        pass

    def outputs(self, pose: Pose, ctrl: np.ndarray) -> dict[str, float]:
        return {}


@dataclass(frozen=True)
class SinusoidalGait(_OpenLoop):
    """Psi = a omega cos(omega t), zeta_y(0) = beta: forward (beta = 0) or turning (beta != 0).

    zeta_y(t) = a sin(omega t) + beta (paper eq. 30).
    """

    a: float
    omega: float
    beta: float = 0.0
    n_states: int = 0

    def initial(self, pose: Pose) -> tuple[float, np.ndarray]:
        return self.beta, np.zeros(0)

    def rates(self, pose: Pose, ctrl: np.ndarray) -> tuple[float, np.ndarray]:
        return self.a * self.omega * np.cos(self.omega * pose.t), ctrl


class CallableGait(_OpenLoop):
    """Any user function Psi = fn(t, pose); zeta_y starts at ``zeta_y0``."""

    def __init__(self, fn: Callable[[float, Pose], float], zeta_y0: float = 0.0):
        self.fn = fn
        self.zeta_y0 = float(zeta_y0)

    def initial(self, pose: Pose) -> tuple[float, np.ndarray]:
        return self.zeta_y0, np.zeros(0)

    def rates(self, pose: Pose, ctrl: np.ndarray) -> tuple[float, np.ndarray]:
        psi = float(self.fn(pose.t, pose))
        if not np.isfinite(psi):
            raise FloatingPointError(f"gait callable returned Psi = {psi} at t = {pose.t}")
        return psi, ctrl
