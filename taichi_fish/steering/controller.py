"""Extremum-seeking steering of the Joukowski foil (MODEL.md section 8; paper eqs. 31-33).

The control law is

    Psi = a omega cos(omega t) + beta_dot,    beta_dot = c xi sin(omega t)  (saturated)
    zeta_y = a sin(omega t) + beta,           xi = H(s)[J],  H(s) = (s / (s + h))^2

with J the signal measured at the sensor (the nose). The controller only ever receives J as a
float; it knows nothing about the field, the target or the body. Its state vector is
``(x1, x2, beta)``: the two washout states (MODEL.md section 8, "Washout state form") and the
steering offset beta (paper eq. 30 with beta made time dependent).

The host integrates ``(zeta_y, controller state)`` with RK4 alongside the body, calling
:meth:`ExtremumSeeking.rates` at every stage with the J measured at that stage. Because
``d zeta_y / dt = Psi`` exactly, the host may equally take ``zeta_y = zeta_y(t, state)``
(= a sin(omega t) + beta) at each stage instead of integrating zeta_y separately.

Saturation ("we constrain both beta and beta_dot", paper section III-C): ``|beta_dot| <=
beta_rate_max``, and at ``|beta| >= beta_max`` a rate pointing outward is zeroed. RK4 with this
switch can cross the bound within one step by at most ``dt * beta_rate_max``; call
:meth:`ExtremumSeeking.project` after each accepted step to clip beta back (and shift an
integrated zeta_y by the same amount), which keeps ``|beta| <= beta_max`` at every step.

Measurement noise (:class:`NoisySensor`) is Gaussian, sampled once per time step and held over
the four RK stages, so every stage of one step sees the same offset and RK4 stays well defined.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from ..base.checks import finite_real, positive_real

__all__ = [
    "DoubleWashout",
    "Washout",
    "ExtremumSeeking",
    "NoisySensor",
    "check_amplitude",
]


def _check_J(J: float) -> float:
    """The measured signal must be a finite scalar: a NaN would silently poison the washout."""
    try:
        v = float(J)
    except (TypeError, ValueError):
        raise ValueError(f"controller: J must be a real scalar, got {J!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"controller: measured J is not finite ({J!r})")
    return v


def check_amplitude(a: float, beta_max: float, r_c: float) -> None:
    """Check that the camber can never leave the circle: ``a + beta_max < r_c``.

    ``|zeta_y| = |a sin(omega t) + beta| <= a + beta_max`` and the map of MODEL.md section 2 needs
    ``|zeta_y| < r_c`` at all times ("Valid input"). Raises ValueError otherwise.
    """
    a = finite_real("controller.a", a)
    beta_max = finite_real("controller.beta_max", beta_max)
    r_c = positive_real("body.r_c", r_c)
    if not abs(a) + beta_max < r_c:
        raise ValueError(
            "controller.a + controller.beta_max must be < r_c so that |zeta_y| < r_c "
            f"(MODEL.md section 2), got {abs(a)!r} + {beta_max!r} = {abs(a) + beta_max!r} "
            f">= r_c = {r_c!r}"
        )


@dataclass(frozen=True)
class DoubleWashout:
    """Double washout filter ``H(s) = (s / (s + h))^2`` (paper eq. 33) in state form.

    MODEL.md section 8::

        x1' = -h x1 + J,    y1 = J - h x1
        x2' = -h x2 + y1,   xi = y1 - h x2

    Started at rest for the initial input: ``x1(0) = J(0)/h``, ``x2(0) = 0``, so ``xi(0) = 0``.
    """

    h: float
    n_states: ClassVar[int] = 2

    def __post_init__(self) -> None:
        positive_real("controller.h", self.h)

    def initial_state(self, J0: float) -> np.ndarray:
        """Rest state for a constant input ``J0``: ``(J0/h, 0)``."""
        return np.array([_check_J(J0) / self.h, 0.0])

    def output(self, state: np.ndarray, J: float) -> float:
        """``xi = y1 - h x2`` with ``y1 = J - h x1`` (the filter has direct feed-through)."""
        h = self.h
        y1 = J - h * state[0]
        return float(y1 - h * state[1])

    def rates(self, state: np.ndarray, J: float) -> tuple[np.ndarray, float]:
        """Return ``(d(x1, x2)/dt, xi)`` for input ``J``."""
        h = self.h
        y1 = J - h * state[0]
        xi = y1 - h * state[1]
        # x1' = -h x1 + J = y1 ; x2' = -h x2 + y1 = xi
        return np.array([y1, xi]), float(xi)

    def frequency_response(self, omega: float | np.ndarray) -> complex | np.ndarray:
        """``H(i omega) = (i omega / (i omega + h))^2``."""
        s = 1j * np.asarray(omega, dtype=float)
        return (s / (s + self.h)) ** 2


#: Alias: the controller's washout is always the double one of paper eq. 33.
Washout = DoubleWashout


@dataclass(frozen=True)
class ExtremumSeeking:
    """Extremum-seeking law of MODEL.md section 8 (paper eqs. 31-33) with beta saturation.

    Parameters (defaults: paper Fig. 4, with the saturation bounds recommended for r_c = 1):

    - ``a``: dither amplitude of zeta_y (> 0).
    - ``omega``: dither frequency (> 0).
    - ``c``: ES gain (finite; c > 0 climbs J with the signs of MODEL.md section 8, 0 = open loop).
    - ``h``: washout corner frequency (> 0).
    - ``beta_max``: bound on ``|beta|`` (> 0); together with ``a`` it must keep ``|zeta_y| < r_c``,
      see :func:`check_amplitude`.
    - ``beta_rate_max``: bound on ``|beta_dot|`` (> 0).
    - ``beta0``: initial beta, ``|beta0| <= beta_max`` (0: start on the forward gait).
    - ``beta_leak``: lambda >= 0, an extension not in the paper (0 = the paper's law): the
      saturated rate becomes ``sat(c xi sin(omega t)) - lambda beta``, so beta follows the
      demodulated gradient with time constant 1/lambda instead of integrating it. That removes
      one integrator from the steering loop (beta -> turn rate -> heading), which otherwise has
      no damping. Applied after the rate saturation, which c xi usually saturates.

    State vector (float64, length :attr:`n_states` = 3): ``(x1, x2, beta)``.
    """

    a: float = 0.3
    omega: float = 20.0
    c: float = 0.3
    h: float = 10.0
    beta_max: float = 0.4
    beta_rate_max: float = 1.0
    beta0: float = 0.0
    beta_leak: float = 0.0
    n_states: ClassVar[int] = 3

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the offending parameter and its allowed range."""
        positive_real("controller.a", self.a)
        positive_real("controller.omega", self.omega)
        finite_real("controller.c", self.c)
        positive_real("controller.h", self.h)
        positive_real("controller.beta_max", self.beta_max)
        positive_real("controller.beta_rate_max", self.beta_rate_max)
        leak = finite_real("controller.beta_leak", self.beta_leak)
        if leak < 0:
            raise ValueError(f"controller.beta_leak must be >= 0, got {self.beta_leak!r}")
        b0 = finite_real("controller.beta0", self.beta0)
        if abs(b0) > self.beta_max:
            raise ValueError(
                f"controller.beta0 must satisfy |beta0| <= controller.beta_max = "
                f"{self.beta_max!r}, got {self.beta0!r}"
            )

    def check_amplitude(self, r_c: float) -> None:
        """:func:`check_amplitude` for this controller's ``a`` and ``beta_max``."""
        check_amplitude(self.a, self.beta_max, r_c)

    @property
    def zeta_y_max(self) -> float:
        """Bound on ``|zeta_y|``: ``a + beta_max``."""
        return self.a + self.beta_max

    @property
    def washout(self) -> DoubleWashout:
        """The double washout H(s) used on J."""
        return DoubleWashout(self.h)

    # --- state ---------------------------------------------------------------------------

    def initial_state(self, J0: float) -> np.ndarray:
        """``(J0/h, 0, beta0)``: washout at rest for the first measurement, beta = beta0."""
        return np.array([_check_J(J0) / self.h, 0.0, float(self.beta0)])

    def beta(self, state: np.ndarray) -> float:
        """The steering offset beta (paper eq. 30)."""
        return float(state[2])

    def xi(self, state: np.ndarray, J: float) -> float:
        """Washout output ``xi = H(s)[J]`` (paper eq. 32) for the current state and input J."""
        h = self.h
        y1 = J - h * state[0]
        return float(y1 - h * state[1])

    def zeta_y(self, t: float, state: np.ndarray) -> float:
        """Camber ``zeta_y = a sin(omega t) + beta`` (paper eq. 30)."""
        return self.a * math.sin(self.omega * t) + float(state[2])

    def beta_dot(self, t: float, state: np.ndarray, J: float) -> float:
        """Saturated ``beta_dot``: ``c xi sin(omega t)`` clipped to ``+-beta_rate_max`` (minus
        ``beta_leak * beta``), and zero if it points outward while ``|beta| >= beta_max``."""
        xi = self.xi(state, _check_J(J))
        return self._saturate(float(state[2]), self.c * xi * math.sin(self.omega * t))

    def _saturate(self, beta: float, rate: float) -> float:
        r = self.beta_rate_max
        rate = min(max(rate, -r), r) - self.beta_leak * beta  # leak: 0 in the paper's law
        if (beta >= self.beta_max and rate > 0.0) or (beta <= -self.beta_max and rate < 0.0):
            return 0.0
        return rate

    def rates(self, t: float, state: np.ndarray, J: float) -> tuple[np.ndarray, float]:
        """Return ``(d state/dt, Psi)`` at time ``t`` for the signal ``J`` measured now.

        ``d state/dt = (y1, xi, beta_dot)`` (washout state form, MODEL.md section 8) and
        ``Psi = d zeta_y/dt = a omega cos(omega t) + beta_dot`` (paper eq. 31, saturated).
        """
        J = _check_J(J)
        h = self.h
        # Python floats: the same IEEE operations as numpy's scalars, without their overhead
        x1, x2, beta = state.tolist() if type(state) is np.ndarray else (float(v) for v in state)
        y1 = J - h * x1
        xi = y1 - h * x2
        wt = self.omega * t
        beta_dot = self._saturate(beta, self.c * xi * math.sin(wt))
        psi = self.a * self.omega * math.cos(wt) + beta_dot
        return np.array([y1, xi, beta_dot]), psi

    def project(self, state: np.ndarray) -> np.ndarray:
        """Return a copy of ``state`` with beta clipped to ``[-beta_max, beta_max]``.

        Call after each accepted RK4 step (see the module docstring); the clip is at most
        ``dt * beta_rate_max``. A host that integrates zeta_y itself should add
        ``new[2] - state[2]`` to it.
        """
        out = np.array(state, dtype=np.float64, copy=True)
        out[2] = min(max(out[2], -self.beta_max), self.beta_max)
        return out

    def describe(self) -> dict[str, float]:
        """The controller's parameters as a plain dict."""
        return asdict(self)


class NoisySensor:
    """Gaussian measurement noise on J, sampled once per time step and held over its RK stages.

    ``sensor = NoisySensor(field, std, seed)``; at the start of step ``n`` call
    ``sensor.begin_step(n)``, then ``sensor(x, y)`` returns ``field(x, y) + std * eps_n`` at
    every stage of that step. ``eps_n`` is a function of ``(seed, n)`` only, drawn from
    ``numpy.random.default_rng([seed, n])``: the sequence is deterministic given the seed and
    a run restored from ``(seed, step_index)`` sees exactly the noise it would have seen
    (no generator state to checkpoint). Before the first ``begin_step`` the step index is 0.

    ``field`` is any vectorised callable ``J(x, y)``; ``std = 0`` gives the clean field.
    """

    def __init__(
        self,
        field: Callable[[Any, Any], Any],
        std: float,
        seed: int,
        step_index: int = 0,
    ) -> None:
        if not callable(field):
            raise ValueError(f"noise: field must be callable J(x, y), got {field!r}")
        self.field = field
        std_f = finite_real("noise.std", std)
        if std_f < 0.0:
            raise ValueError(f"noise.std must be >= 0, got {std!r}")
        self.std = std_f
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"noise.seed must be an integer >= 0, got {seed!r}")
        self.seed = int(seed)
        self.begin_step(step_index)

    def noise_at(self, step_index: int) -> float:
        """The held noise value of step ``step_index`` (``std * eps_n``)."""
        if self.std == 0.0:
            return 0.0
        return self.std * float(np.random.default_rng([self.seed, step_index]).standard_normal())

    def begin_step(self, step_index: int) -> None:
        """Start step ``step_index`` (>= 0): draw and hold its noise value."""
        if isinstance(step_index, bool) or not isinstance(step_index, (int, np.integer)):
            raise ValueError(f"noise: step_index must be an integer, got {step_index!r}")
        if step_index < 0:
            raise ValueError(f"noise: step_index must be >= 0, got {step_index!r}")
        self.step_index = int(step_index)
        self.current_noise = self.noise_at(self.step_index)

    def __call__(self, x: Any, y: Any) -> Any:
        """``field(x, y)`` plus this step's held noise value."""
        return self.field(x, y) + self.current_noise

    def get_state(self) -> dict[str, float | int]:
        """What a checkpoint needs: ``NoisySensor(field, **get_state())`` restores it."""
        return {"std": self.std, "seed": self.seed, "step_index": self.step_index}
