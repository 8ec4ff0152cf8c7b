"""The extremum-seeking arithmetic the paper's law and the leaky law share, behind the law
interface (MODEL.md section 8, paper eqs. 31-33).

:class:`WashoutLaw` calls :class:`~taichi_fish.steering.controller.ExtremumSeeking` as it is, so a
law built on it gives the trajectories of the controller before it had an interface, bit for bit;
a subclass chooses only the leak on beta (:meth:`WashoutLaw._leak`). State: ``(x1, x2, beta)``.
"""

from __future__ import annotations

import math

import numpy as np

from ..controller import ExtremumSeeking
from ..law import SteeringLaw
from .shared import ES_PARAMS


class WashoutLaw(SteeringLaw):
    """The double-washout ES law with the paper's saturation; the leak on beta is the subclass's."""

    params = ES_PARAMS
    gait_keys = ("a", "omega")
    zeta_y_max_text = "gait.a + controller.beta_max"
    n_states = 3

    def _leak(self) -> float:
        return 0.0

    def validate(self) -> None:
        if not self.a > 0:  # ExtremumSeeking would name it controller.a
            raise ValueError(f"gait.a must be > 0 for extremum seeking, got {self.a!r}")
        self.es = ExtremumSeeking(a=self.a, omega=self.omega, c=self.c, h=self.h,
                                  beta_max=self.beta_max, beta_rate_max=self.beta_rate_max,
                                  beta_leak=self._leak())

    def initial_state(self, J0: float) -> np.ndarray:
        return self.es.initial_state(J0)

    def rates(self, t: float, state: np.ndarray, J: float) -> tuple[np.ndarray, float]:
        return self.es.rates(t, state, J)

    @property
    def zeta_y0(self) -> float:
        """``a sin(0) + beta0``, as the law computed it before."""
        return self.es.a * math.sin(self.es.omega * 0.0) + float(self.es.beta0)

    @property
    def zeta_y_max(self) -> float:
        return self.es.zeta_y_max

    def project(self, t: float, zeta_y: float, state: np.ndarray) -> tuple[float, np.ndarray]:
        """Clip beta into [-beta_max, beta_max]; zeta_y moves by the same amount."""
        new = self.es.project(state)
        return zeta_y + (new[2] - state[2]), new

    def outputs(self, t: float, state: np.ndarray, J: float) -> dict[str, float]:
        return {"xi": self.es.xi(state, J), "beta": self.es.beta(state)}
