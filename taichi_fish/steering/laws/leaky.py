"""The leaky law: the paper's with a leak on beta (an extension, not in the paper).

    beta_dot = sat(c xi sin(omega t)) - lambda beta    (then held at +-beta_max),

lambda = ``beta_leak``. beta follows the demodulated gradient with time constant 1/lambda
instead of integrating it, which removes one integrator from the steering loop (beta -> turn
rate -> heading), otherwise without damping. The arithmetic is the paper's law's
(:class:`~.washout.WashoutLaw`: :class:`~taichi_fish.steering.controller.ExtremumSeeking` with
``beta_leak``), so
``law = "paper"`` with ``beta_leak = lambda`` (the key from before there was a ``law``) is the
same law, bit for bit. State: ``(x1, x2, beta)``.
"""

from __future__ import annotations

from ..law import nonneg
from .shared import ES_PARAMS
from .washout import WashoutLaw


class LeakyLaw(WashoutLaw):
    """The paper's law with a leak on beta: beta_dot = sat(c xi sin(omega t)) - beta_leak beta."""

    name = "leaky"
    params = {**ES_PARAMS, "beta_leak": nonneg("leak lambda: d beta/dt -= lambda beta", 1.0)}

    def _leak(self) -> float:
        return self.beta_leak
