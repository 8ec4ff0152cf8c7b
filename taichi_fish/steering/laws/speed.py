"""Extremum seeking with forward-speed tuning: the flapping amplitude (the thrust) follows the
high-passed signal, slowing where J rises.

    zeta_y = A sin(omega t) + beta,          beta_dot = sat(c xi sin(omega t))  (the paper's)
    A_dot  = (A_cmd - A) / tau_a,            A_cmd = clip(a - k_v y1, a_min, a_max)
    Psi    = d zeta_y/dt = A omega cos(omega t) + A_dot sin(omega t) + beta_dot

with ``y1 = J - h x1`` the first stage of the washout (a high-pass of J: ``dJ/dt / h`` below the
corner h) and ``xi`` the double washout of the paper. Where J rises (the nose runs up the
gradient) the amplitude drops toward a_min, so the fish arrives slower; where J falls it flaps
harder, up to a_max. The amplitude A is a state, so Psi is the exact derivative of zeta_y; the
lag tau_a keeps the dither's own oscillation of y1 out of A. This is the forward-velocity
tuning of the unicycle source seekers of Cochran & Krstic (DSCC 2010; IEEE TAC 54(4), 2009),
moved to the swimmer, whose forward speed comes from its flapping amplitude.

State: ``(x1, x2, beta, A)``, A(0) = gait.a. After each step beta is held in
``[-beta_max, beta_max]`` and A in ``[a_min, a_max]`` (zeta_y shifted with them), so
``|zeta_y| <= a_max + beta_max``.
"""

from __future__ import annotations

import math

import numpy as np

from ..law import Param, SteeringLaw, positive
from .shared import ES_PARAMS, clip, es_columns, saturate, washout


class SpeedLaw(SteeringLaw):
    """The paper's steering with the flapping amplitude cut where J rises (forward-speed tuning)."""

    name = "speed"
    params = {**ES_PARAMS,
              "k_v": Param(3e-4, "speed gain k_v: amplitude command a - k_v y1 (k_v > 0 slows "
                           "where J rises)"),
              "a_min": positive("least flapping amplitude", 0.15),
              "a_max": positive("largest flapping amplitude (a_max + beta_max < r_c)", 0.35),
              "tau_a": positive("time constant of the amplitude's lag", 0.5)}
    gait_keys = ("a", "omega")
    zeta_y_max_text = "controller.a_max + controller.beta_max"
    n_states = 4

    def validate(self) -> None:
        if not self.a_min <= self.a <= self.a_max:
            raise ValueError(f"gait.a = {self.a!r} must lie in [controller.a_min, controller.a_max]"
                             f" = [{self.a_min!r}, {self.a_max!r}]")

    def initial_state(self, J0: float) -> np.ndarray:
        return np.array([float(J0) / self.h, 0.0, 0.0, self.a])

    def rates(self, t: float, state: np.ndarray, J: float) -> tuple[np.ndarray, float]:
        x1, x2, beta, amp = (float(v) for v in state)
        y1, xi = washout(self.h, x1, x2, J)
        wt = self.omega * t
        s, co = math.sin(wt), math.cos(wt)
        beta_dot = saturate(beta, self.c * xi * s, self.beta_max, self.beta_rate_max)
        amp_dot = (clip(self.a - self.k_v * y1, self.a_min, self.a_max) - amp) / self.tau_a
        psi = amp * self.omega * co + amp_dot * s + beta_dot
        return np.array([y1, xi, beta_dot, amp_dot]), psi

    @property
    def zeta_y0(self) -> float:
        return 0.0

    @property
    def zeta_y_max(self) -> float:
        return self.a_max + self.beta_max

    def project(self, t: float, zeta_y: float, state: np.ndarray) -> tuple[float, np.ndarray]:
        new = np.array(state, dtype=np.float64)
        new[2] = clip(new[2], -self.beta_max, self.beta_max)
        new[3] = clip(new[3], self.a_min, self.a_max)
        shift = (new[2] - state[2]) + (new[3] - state[3]) * math.sin(self.omega * t)
        return zeta_y + shift, new

    def outputs(self, t: float, state: np.ndarray, J: float) -> dict[str, float]:
        return {**es_columns(self.h, state, J), "amplitude": float(state[3])}
