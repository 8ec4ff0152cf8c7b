"""The paper's extremum-seeking law behind the law interface (MODEL.md section 8, paper eqs. 31-33).

    Psi = a omega cos(omega t) + beta_dot,   beta_dot = sat(c xi sin(omega t)),
    zeta_y = a sin(omega t) + beta,          xi = H(s)[J],  H(s) = (s/(s+h))^2

with the saturation of the paper's section III-C (|beta_dot| <= beta_rate_max, beta held at
+-beta_max). The arithmetic is :class:`~taichi_fish.steering.controller.ExtremumSeeking`'s, called
as it is, so trajectories are those of the law before it had an interface, bit for bit.
State: ``(x1, x2, beta)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..controller import ExtremumSeeking
from ..law import Param, SteeringLaw, nonneg
from .shared import ES_PARAMS


class PaperLaw(SteeringLaw):
    """The paper's law (no leak). ``[controller] beta_leak > 0`` with ``law = "paper"`` (the key
    from before there was a ``law``) gives the leaky law, :class:`~.leaky.LeakyLaw`."""

    name = "paper"
    params = ES_PARAMS
    gait_keys = ("a", "omega")
    config_aliases: dict[str, Param] = {
        "beta_leak": nonneg("extension, not in the paper: d beta/dt -= beta_leak * beta "
                            "(0: the paper's law; > 0: law = 'leaky')", 0.0)}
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

    @classmethod
    def from_config(cls, values: dict[str, Any]) -> PaperLaw:
        """The law of a config's values: the leaky law where the old key beta_leak is > 0."""
        from .leaky import LeakyLaw

        values = dict(values)
        leak = values.pop("beta_leak", 0.0)
        return LeakyLaw(**values, beta_leak=leak) if leak > 0 else cls(**values)

    @classmethod
    def wrap(cls, es: ExtremumSeeking) -> PaperLaw:
        """The law of an :class:`ExtremumSeeking` built by hand (its beta0 and beta_leak too)."""
        from .leaky import LeakyLaw

        kind = LeakyLaw if es.beta_leak > 0 else cls
        law = kind.__new__(kind)
        for k in ("a", "omega", "c", "h", "beta_max", "beta_rate_max"):
            setattr(law, k, getattr(es, k))
        if es.beta_leak > 0:
            law.beta_leak = es.beta_leak
        law.es = es
        return law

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
