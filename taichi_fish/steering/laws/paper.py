"""The paper's extremum-seeking law behind the law interface (MODEL.md section 8, paper eqs. 31-33).

    Psi = a omega cos(omega t) + beta_dot,   beta_dot = sat(c xi sin(omega t)),
    zeta_y = a sin(omega t) + beta,          xi = H(s)[J],  H(s) = (s/(s+h))^2

with the saturation of the paper's section III-C (|beta_dot| <= beta_rate_max, beta held at
+-beta_max). The arithmetic is :class:`~.washout.WashoutLaw`'s, shared with the leaky law, which
calls :class:`~taichi_fish.steering.controller.ExtremumSeeking` as it is, so trajectories are those
of the law before it had an interface, bit for bit.
State: ``(x1, x2, beta)``.
"""

from __future__ import annotations

from typing import Any

from ..controller import ExtremumSeeking
from ..law import Param, nonneg
from .leaky import LeakyLaw
from .washout import WashoutLaw


class PaperLaw(WashoutLaw):
    """The paper's law (no leak). ``[controller] beta_leak > 0`` with ``law = "paper"`` (the key
    from before there was a ``law``) gives the leaky law, :class:`~.leaky.LeakyLaw`."""

    name = "paper"
    config_aliases: dict[str, Param] = {
        "beta_leak": nonneg("extension, not in the paper: d beta/dt -= beta_leak * beta "
                            "(0: the paper's law; > 0: law = 'leaky')", 0.0)}

    @classmethod
    def from_config(cls, values: dict[str, Any]) -> WashoutLaw:
        """The law of a config's values: the leaky law where the old key beta_leak is > 0."""
        values = dict(values)
        leak = values.pop("beta_leak", 0.0)
        return LeakyLaw(**values, beta_leak=leak) if leak > 0 else cls(**values)

    @classmethod
    def wrap(cls, es: ExtremumSeeking) -> WashoutLaw:
        """The law of an :class:`ExtremumSeeking` built by hand (its beta0 and beta_leak too)."""
        kind = LeakyLaw if es.beta_leak > 0 else cls
        law = kind.__new__(kind)
        for k in ("a", "omega", "c", "h", "beta_max", "beta_rate_max"):
            setattr(law, k, getattr(es, k))
        if es.beta_leak > 0:
            law.beta_leak = es.beta_leak
        law.es = es
        return law
