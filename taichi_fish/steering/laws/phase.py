"""Extremum seeking with a demodulation phase (the classical ES phase correction).

    beta_dot = sat(c xi sin(omega t + phi)),   Psi = a omega cos(omega t) + beta_dot,
    zeta_y = a sin(omega t) + beta,            xi = H(s)[J],  H(s) = (s/(s+h))^2

The paper's law (phi = 0) demodulates xi with the dither itself. But the body answers the camber
dither late (the yaw and the nose's lateral swing lag zeta_y) and the washout leads, so the
omega-component of xi is ``B sin(omega t + psi)`` and the average of ``xi sin(omega t + phi)``
is ``B cos(psi - phi) / 2``: largest at ``phi = psi``, and only ``cos(psi)`` of it at phi = 0.
The default phi is psi measured on the Fig. 4 gait by ``benchmarks/yaw_lag.py`` (docs/steering.md
"phase"); see Krstic & Wang (2000) and Ariyur & Krstic, *Real-Time Optimization by Extremum-Seeking
Control* (2003), on the demodulation phase. State: ``(x1, x2, beta)``; saturation as the paper's.
"""

from __future__ import annotations

import math

import numpy as np

from ..law import Param, SteeringLaw
from .shared import ES_PARAMS, es_columns, project_beta, saturate, washout

#: The best phi for the Fig. 4 gait (a = 0.3, omega = 20, h = 10) swimming at ~20 units/s,
#: from ``python benchmarks/yaw_lag.py`` (t in [2, 6] s; benchmarks/results.json "yaw_lag"):
#: xi's omega-component is at 150.2 deg and beta > 0 turns toward -y, so phi = 150.2 - 180 deg.
#: It drifts with the speed (-0.8 deg at 13 units/s, -41 deg at 23; docs/steering.md).
MEASURED_PHI = -0.52


class PhaseLaw(SteeringLaw):
    """The paper's law demodulating with sin(omega t + phi)."""

    name = "phase"
    params = {**ES_PARAMS,
              "phi": Param(MEASURED_PHI, "demodulation phase phi of sin(omega t + phi) (rad; 0: the "
                           "paper's law); default measured by benchmarks/yaw_lag.py",
                           lambda x: -math.pi <= x <= math.pi, "in [-pi, pi]")}
    gait_keys = ("a", "omega")
    zeta_y_max_text = "gait.a + controller.beta_max"
    n_states = 3

    def validate(self) -> None:
        if not self.a > 0:
            raise ValueError(f"gait.a must be > 0 for extremum seeking, got {self.a!r}")

    def initial_state(self, J0: float) -> np.ndarray:
        """Washout at rest for the first measurement, beta = 0."""
        return np.array([float(J0) / self.h, 0.0, 0.0])

    def rates(self, t: float, state: np.ndarray, J: float) -> tuple[np.ndarray, float]:
        x1, x2, beta = (float(v) for v in state)
        y1, xi = washout(self.h, x1, x2, J)
        wt = self.omega * t
        beta_dot = saturate(beta, self.c * xi * math.sin(wt + self.phi), self.beta_max,
                            self.beta_rate_max)
        return np.array([y1, xi, beta_dot]), self.a * self.omega * math.cos(wt) + beta_dot

    @property
    def zeta_y_max(self) -> float:
        return self.a + self.beta_max

    def project(self, t: float, zeta_y: float, state: np.ndarray) -> tuple[float, np.ndarray]:
        return project_beta(zeta_y, state, self.beta_max)

    def outputs(self, t: float, state: np.ndarray, J: float) -> dict[str, float]:
        return es_columns(self.h, state, J)
