"""Extremum seeking with an attenuating dither: the dither amplitude follows the gradient
estimate, so the flapping fades where the gradient does (near the source).

    g_dot  = (xi sin(omega t) / A(g) - g) / tau_g          (the classical ES gradient estimate)
    A(g)   = a_min + (a - a_min) g^2 / (g^2 + g0^2)
    zeta_y = A(g) sin(omega t) + beta,   beta_dot = sat(c xi sin(omega t))   (the paper's)
    Psi    = A(g) omega cos(omega t) + A'(g) g_dot sin(omega t) + beta_dot,
    A'(g)  = 2 (a - a_min) g g0^2 / (g^2 + g0^2)^2

g is the washout output demodulated by the dither's own amplitude, sin(omega t) / A, and
low-passed with time constant tau_g: the ES estimate of the gradient along the dither (times half
the washout's gain at omega, and the body's answer to a unit of camber), independent of how far
the dither has faded, so a faded dither does not shrink its own estimate and fade further. Far
from the source |g| >> g0 and the dither is the paper's, a; as |g| falls below g0 it fades
smoothly toward a_min > 0 (a floor: the dither is what measures the gradient). The line of
oscillation-attenuating extremum seeking, where the dither amplitude is scaled by the gradient
estimate so the steady-state oscillation vanishes at the extremum (arXiv 2311.04330;
arXiv 2501.02184). Here only the dither is scaled; the steering keeps the paper's
saturated rate. A is a function of the state, so Psi is the exact derivative of zeta_y.

State: ``(x1, x2, beta, g)``, g(0) = 3 g0 (the dither starts at 90 % of the way from a_min to
a). ``|zeta_y| <= a + beta_max`` since ``A <= a``.
"""

from __future__ import annotations

import math

import numpy as np

from ..law import SteeringLaw, positive
from .shared import ES_PARAMS, es_columns, project_beta, saturate, washout


class AttenuatingLaw(SteeringLaw):
    """The paper's steering with a dither that fades with the gradient estimate."""

    name = "attenuating"
    params = {**ES_PARAMS,
              "a_min": positive("least dither amplitude (a_min < gait.a)", 0.1),
              "g0": positive("gradient estimate below which the dither fades", 15.0),
              "tau_g": positive("time constant of the gradient estimate's low-pass", 0.5)}
    gait_keys = ("a", "omega")
    zeta_y_max_text = "gait.a + controller.beta_max"
    n_states = 4

    def validate(self) -> None:
        if not self.a_min < self.a:
            raise ValueError(f"controller.a_min = {self.a_min!r} must be < gait.a = {self.a!r}")

    def amplitude(self, g: float) -> float:
        """The dither amplitude A(g)."""
        g2, q2 = g * g, self.g0 * self.g0
        return self.a_min + (self.a - self.a_min) * g2 / (g2 + q2)

    def initial_state(self, J0: float) -> np.ndarray:
        return np.array([float(J0) / self.h, 0.0, 0.0, 3.0 * self.g0])

    def rates(self, t: float, state: np.ndarray, J: float) -> tuple[np.ndarray, float]:
        x1, x2, beta, g = (float(v) for v in state)
        y1, xi = washout(self.h, x1, x2, J)
        wt = self.omega * t
        s, co = math.sin(wt), math.cos(wt)
        beta_dot = saturate(beta, self.c * xi * s, self.beta_max, self.beta_rate_max)
        amp = self.amplitude(g)
        g_dot = (xi * s / amp - g) / self.tau_g
        q2 = self.g0 * self.g0
        dA = 2.0 * (self.a - self.a_min) * g * q2 / (g * g + q2) ** 2
        psi = amp * self.omega * co + dA * g_dot * s + beta_dot
        return np.array([y1, xi, beta_dot, g_dot]), psi

    @property
    def zeta_y0(self) -> float:
        return 0.0

    @property
    def zeta_y_max(self) -> float:
        return self.a + self.beta_max

    def project(self, t: float, zeta_y: float, state: np.ndarray) -> tuple[float, np.ndarray]:
        return project_beta(zeta_y, state, self.beta_max)

    def outputs(self, t: float, state: np.ndarray, J: float) -> dict[str, float]:
        return {**es_columns(self.h, state, J), "amplitude": self.amplitude(float(state[3])),
                "g": float(state[3])}
