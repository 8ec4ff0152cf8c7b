"""Pieces the extremum-seeking laws share: the parameters of the washout and the beta
saturation, the washout's state form and the saturation itself (MODEL.md section 8).

The paper's and the leaky law keep their arithmetic in
:class:`taichi_fish.steering.controller.ExtremumSeeking` (through :mod:`.washout`); these functions
repeat it operation for operation, so a law built from them with the paper's choices gives the
same numbers.
"""

from __future__ import annotations

import numpy as np

from ..law import Param, positive

#: c, h, beta_max, beta_rate_max: their defaults are the Fig. 4 scenario's
#: (scenarios/source_seeking.toml), the saturation bounds tuned for r_c = 1
ES_PARAMS: dict[str, Param] = {
    "c": Param(0.3, "ES gain c (c > 0 climbs J)"),
    "h": positive("washout corner h of H(s) = (s/(s+h))^2", 10.0),
    "beta_max": positive("saturation |beta| <= beta_max (a + beta_max < r_c)", 0.25),
    "beta_rate_max": positive("saturation |d beta/dt| <= beta_rate_max", 0.5),
}


def washout(h: float, x1: float, x2: float, J: float) -> tuple[float, float]:
    """``(y1, xi)`` of the double washout (s/(s+h))^2 in state form: ``y1 = J - h x1`` (the first
    stage's output, = d x1/dt) and ``xi = y1 - h x2`` (= d x2/dt)."""
    y1 = J - h * x1
    return y1, y1 - h * x2


def saturate(value: float, rate: float, bound: float, rate_max: float) -> float:
    """``rate`` clipped to ``+-rate_max``, and zero where it points outward at ``|value| >= bound``
    (the paper's "we constrain both beta and beta_dot")."""
    rate = min(max(rate, -rate_max), rate_max)
    if (value >= bound and rate > 0.0) or (value <= -bound and rate < 0.0):
        return 0.0
    return rate


def clip(value: float, lo: float, hi: float) -> float:
    """``value`` clipped to ``[lo, hi]`` (the projection after a step)."""
    return min(max(value, lo), hi)


def project_beta(zeta_y: float, state: np.ndarray, beta_max: float) -> tuple[float, np.ndarray]:
    """The paper's projection after a step for a law whose beta is ``state[2]``: beta clipped to
    ``[-beta_max, beta_max]`` (a copy of ``state``), zeta_y moved by the same amount."""
    new = np.array(state, dtype=np.float64)
    new[2] = clip(new[2], -beta_max, beta_max)
    return zeta_y + (new[2] - state[2]), new


def es_columns(h: float, state: np.ndarray, J: float) -> dict[str, float]:
    """The trajectory columns every ES law with state ``(x1, x2, beta, ...)`` has: xi and beta."""
    return {"xi": washout(h, state[0], state[1], J)[1], "beta": float(state[2])}
