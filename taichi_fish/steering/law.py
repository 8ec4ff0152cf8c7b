"""The steering-law interface: what any source-seeking law implements (MODEL.md section 8).

A steering law turns the signal J measured at the sensor into the shape input
``Psi = d zeta_y/dt`` (MODEL.md section 1). The paper's extremum-seeking law (paper eqs. 31-33,
:mod:`taichi_fish.steering.laws.paper`) is one; the built-in others live beside it in
:mod:`taichi_fish.steering.laws`, and a user's law is any class with the members below, chosen
by ``[controller] law = "package.module:Class"`` or passed as ``taichi_fish.run(cfg, law=obj)``.
``docs/steering.md`` is the user's guide.

The contract (:class:`SteeringLaw` gives the defaults and the parameter checks):

- **Parameters.** ``params``: a class attribute mapping each ``[controller]`` key the law
  takes to a :class:`Param` (default, range, one line of doc). The law is constructed as
  ``Law(**values)``, the values checked against ``params`` (an unknown or out-of-range key is a
  :class:`~taichi_fish.base.errors.ConfigError` naming ``controller.key`` and the law).
  ``gait_keys``: the ``[gait]`` keys it also receives (``"a"``, the dither amplitude;
  ``"omega"``, its frequency). The noise on J (``noise_std``, ``seed``) belongs to the
  sensor, never to a law.
- **State.** ``n_states``; ``initial_state(J0) -> ndarray`` of that length, from the first
  measurement. The state lives in ``SimState.ctrl``, is integrated by the host's RK4 with the
  body, and is checkpointed with it, so a resumed run continues bit for bit.
- **Rates.** ``rates(t, state, J) -> (d state/dt, Psi)``: called at every RK stage with the J
  measured at that stage (and on the retries of a refined step), so it must be a pure function
  of its arguments. It sees time and the measured J only, as the paper's law does.
- **Camber.** ``zeta_y0``: the camber at t = 0. ``zeta_y_max``: a bound on ``|zeta_y|`` the law
  guarantees for all time; the config check of MODEL.md section 2 requires
  ``zeta_y_max < foil.r_c`` (``zeta_y_max_text`` names the keys it comes from, for the message).
- **Optional hooks.** ``project(t, zeta_y, state) -> (zeta_y, state)``, applied after each
  accepted RK4 (sub)step ending at time t, e.g. the paper's saturation clip of beta (which
  shifts zeta_y by the same amount); ``outputs(t, state, J) -> dict`` of extra trajectory
  columns (beta, xi, ...), the same names at every row.
- **Own motion.** A law that also reads the swimmer's own motion declares
  ``reads_motion = True``; its ``rates`` is then called as ``rates(t, state, J, motion=(U, V,
  Omega))`` with the body-frame velocity ``U + iV = e^{-i theta_m} dz0/dt`` and the turn rate
  ``Omega = d theta/dt`` averaged over the last accepted (sub)step (``theta_m``: the mean heading
  over it), held over the RK stages of the next one (sample and hold, so RK4 stays well
  defined; zero at t = 0, the fish starts at rest). What is held is part of ``SimState.ctrl``
  (:class:`~taichi_fish.steering.seeking.SeekingGait`), so it is checkpointed too.

Two optional class members serve configs written before a law was chosen: ``config_aliases``
(more ``[controller]`` keys the config accepts for the law) and ``from_config(values)`` (builds
the law from them; the paper's law turns ``beta_leak > 0`` into the leaky law).
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ..base.errors import ConfigError

__all__ = ["GAIT_KEYS", "Param", "SteeringLaw", "check_law", "law_label", "law_params", "make_law",
           "resolve_law"]

#: The ``[gait]`` keys a law may ask for in ``gait_keys``.
GAIT_KEYS = ("a", "omega")


@dataclass(frozen=True)
class Param:
    """One parameter of a law: its default, a line of doc and its range (``check``/``allowed``)."""

    default: float | int
    doc: str
    check: Callable[[Any], bool] | None = None
    allowed: str = ""  # the range in words, for messages and ``config --defaults``
    kind: type = float  # float or int


def positive(doc: str, default: float) -> Param:
    """A parameter that must be > 0."""
    return Param(default, doc, lambda x: x > 0, "> 0")


def nonneg(doc: str, default: float) -> Param:
    """A parameter that must be >= 0."""
    return Param(default, doc, lambda x: x >= 0, ">= 0")


def law_label(law: Any) -> str:
    """A law's name in messages: its built-in name, else ``module:Class``."""
    cls = law if isinstance(law, type) else type(law)
    name = getattr(cls, "name", "")
    return name or f"{cls.__module__}:{cls.__qualname__}"


def coerce_param(law: str, key: str, p: Param, value: Any, section: str = "controller"
                 ) -> float | int:
    """``value`` for parameter ``key`` of ``law`` checked against ``p``; ConfigError otherwise
    (naming ``section.key``)."""
    where = f"{section}.{key}"
    if p.kind is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ConfigError(f"{where} must be an integer for law {law!r}, got {value!r}")
        value = int(value)
    else:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ConfigError(f"{where} must be a number for law {law!r}, got "
                              f"{type(value).__name__} {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{where} must be finite for law {law!r}, got {value!r}")
    if p.check is not None and not p.check(value):
        raise ConfigError(f"{where} must be {p.allowed} for law {law!r}, got {value!r}")
    return value


class SteeringLaw:
    """Base class of the steering laws: parameter checks from :attr:`params` and the defaults
    of the optional members (see the module docstring for the contract).

    A subclass sets ``params`` (and ``gait_keys``), ``n_states``, and implements
    :meth:`initial_state`, :meth:`rates` and :attr:`zeta_y_max`; cross-checks between its
    parameters go in :meth:`validate` (raise ValueError naming ``controller.key``).
    """

    #: built-in name ("" for a user's law: then ``module:Class`` names it)
    name: ClassVar[str] = ""
    params: ClassVar[Mapping[str, Param]] = {}
    gait_keys: ClassVar[tuple[str, ...]] = ()
    reads_motion: ClassVar[bool] = False
    #: how zeta_y_max reads in config keys, for the camber check's message
    zeta_y_max_text: ClassVar[str] = ""
    n_states: int = 0

    def __init__(self, **values: Any) -> None:
        label = law_label(self)
        allowed = {**{k: Param(0.0, "") for k in self.gait_keys}, **self.params}
        for key in values:
            if key not in allowed:
                raise ConfigError(f"unknown key controller.{key} for law {label!r}; allowed: "
                                  + (", ".join(allowed) or "none"))
        for key in self.gait_keys:
            if key not in values:
                raise ConfigError(f"law {label!r} needs gait.{key}")
            setattr(self, key, coerce_param(label, key, Param(0.0, ""), values[key], "gait"))
        for key, p in self.params.items():
            setattr(self, key, coerce_param(label, key, p, values.get(key, p.default)))
        try:
            self.validate()
        except ConfigError:
            raise
        except ValueError as exc:
            raise ConfigError(f"{exc} (law {label!r})") from None

    def validate(self) -> None:
        """Cross-checks between parameters (none by default)."""

    def initial_state(self, J0: float) -> np.ndarray:
        raise NotImplementedError

    def rates(self, t: float, state: np.ndarray, J: float) -> tuple[np.ndarray, float]:
        raise NotImplementedError

    @property
    def zeta_y0(self) -> float:
        """Camber at t = 0 (0: start on the straight foil)."""
        return 0.0

    @property
    def zeta_y_max(self) -> float:
        raise NotImplementedError

    def project(self, t: float, zeta_y: float, state: np.ndarray) -> tuple[float, np.ndarray]:
        """After each accepted step (ending at ``t``): nothing by default."""
        return zeta_y, state

    def outputs(self, t: float, state: np.ndarray, J: float) -> dict[str, float]:
        """Extra trajectory columns: none by default."""
        return {}

    def describe(self) -> dict[str, Any]:
        """The law's name and parameter values."""
        return {"law": law_label(self), **{k: getattr(self, k) for k in (*self.gait_keys, *self.params)}}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={getattr(self, k)!r}" for k in (*self.gait_keys, *self.params))
        return f"{type(self).__name__}({args})"


_SPEC = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)*:[A-Za-z_]\w*(\.[A-Za-z_]\w*)*$")
_MEMBERS = ("n_states", "initial_state", "rates", "zeta_y0", "zeta_y_max")


def resolve_law(spec: Any) -> type:
    """The law class named by ``controller.law``: a built-in name or ``package.module:Class``
    (imported here, so wherever a run executes, a sweep's Dask workers too).

    ConfigError (one line, naming ``controller.law``) for a malformed string, a module that does
    not import, a missing class, or a class that is not a law.
    """
    from .laws import BUILTIN

    if not isinstance(spec, str):
        raise ConfigError(f"controller.law must be a string, got {type(spec).__name__} {spec!r}")
    if spec in BUILTIN:
        return BUILTIN[spec]
    where = f"controller.law = {spec!r}"
    if not _SPEC.match(spec):
        raise ConfigError(f"{where} is neither a built-in law ({', '.join(BUILTIN)}) nor "
                          "'package.module:Class'")
    module_name, _, qualname = spec.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        raise ConfigError(f"{where}: cannot import module {module_name!r} ({exc}); is it on "
                          "PYTHONPATH where the run executes?") from None
    except Exception as exc:  # noqa: BLE001 - the user's module failed while importing
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise ConfigError(f"{where}: importing module {module_name!r} failed "
                          f"({type(exc).__name__}: {first})") from None
    obj: Any = module
    for part in qualname.split("."):
        if not hasattr(obj, part):
            raise ConfigError(f"{where}: module {module_name!r} has no class {qualname!r}")
        obj = getattr(obj, part)
    if not isinstance(obj, type):
        raise ConfigError(f"{where}: {qualname!r} is a {type(obj).__name__}, not a law class")
    missing = [m for m in _MEMBERS if not hasattr(obj, m)]
    if missing:
        raise ConfigError(f"{where}: {qualname!r} is not a steering law (it lacks "
                          f"{', '.join(missing)}; see taichi_fish.steering.law)")
    return obj


def law_params(cls: type) -> dict[str, Param]:
    """The ``[controller]`` keys of law class ``cls``: its ``params`` and ``config_aliases``
    (the paper's law also takes ``beta_leak``, which selects the leaky law when > 0)."""
    params = dict(getattr(cls, "params", {}) or {})
    extra = getattr(cls, "config_aliases", {}) or {}
    return {**params, **extra}


def make_law(controller: Mapping[str, Any], gait: Mapping[str, Any]) -> Any:
    """The law of a resolved config's ``[controller]`` (``gait``: its ``[gait]`` section)."""
    cls = resolve_law(controller.get("law", "paper"))
    keys = law_params(cls)
    values = {k: controller[k] for k in keys if k in controller}
    for k in getattr(cls, "gait_keys", ()):
        values[k] = gait[k]
    convert = getattr(cls, "from_config", None)
    try:
        law = convert(values) if convert is not None else cls(**values)
    except ConfigError:
        raise
    except Exception as exc:  # noqa: BLE001 - a user's constructor: one line, naming the law
        raise ConfigError(f"controller.law = {law_label(cls)!r}: constructing it failed "
                          f"({type(exc).__name__}: {exc})") from None
    return check_law(law)


def check_law(law: Any) -> Any:
    """``law`` if it has the members of the contract with sane values; ConfigError otherwise."""
    label = law_label(law)
    if isinstance(law, type):
        raise ConfigError(f"law {label!r}: pass an instance of the law class, not the class")
    missing = [m for m in _MEMBERS if not hasattr(law, m)]
    if missing:
        raise ConfigError(f"law {label!r} is not a steering law (it lacks {', '.join(missing)}; "
                          "see taichi_fish.steering.law)")
    n = law.n_states
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ConfigError(f"law {label!r}: n_states must be an integer >= 0, got {n!r}")
    for member in ("zeta_y0", "zeta_y_max"):
        v = getattr(law, member)
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not math.isfinite(v):
            raise ConfigError(f"law {label!r}: {member} must be a finite number, got {v!r}")
    if not abs(law.zeta_y0) <= law.zeta_y_max:
        raise ConfigError(f"law {label!r}: |zeta_y0| = {abs(law.zeta_y0)!r} exceeds its own bound "
                          f"zeta_y_max = {law.zeta_y_max!r}")
    return law


def check_camber(law: Any, r_c: float) -> str | None:
    """The problem with ``law``'s bound against the circle (MODEL.md section 2), or None."""
    reach = float(law.zeta_y_max)
    if reach < r_c:
        return None
    text = getattr(law, "zeta_y_max_text", "") or f"zeta_y_max of law {law_label(law)!r}"
    return f"{text} must be < foil.r_c = {r_c} so |zeta_y| < r_c, got {reach}"


def check_initial(law: Any, state: Any, J0: float, t0: float) -> np.ndarray:
    """``law``'s initial state as float64, checked, with one trial call of its rates at t0 (a
    pure function: nothing is kept), so a law that returns the wrong shapes fails here, in one
    line naming it, and not deep inside a step."""
    label = law_label(law)
    x = np.asarray(state, dtype=np.float64)
    n = int(law.n_states)
    if x.shape != (n,) or not np.isfinite(x).all():
        raise ConfigError(f"law {label!r}: initial_state(J0) must be {n} finite numbers "
                          f"(n_states), got {state!r}")
    motion = {"motion": (0.0, 0.0, 0.0)} if getattr(law, "reads_motion", False) else {}
    try:
        out = law.rates(t0, x.copy(), J0, **motion)
        rate, psi = out
        rate = np.asarray(rate, dtype=np.float64)
        psi = float(psi)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"law {label!r}: rates(t, state, J) must return (d state/dt, Psi) "
                          f"({type(exc).__name__}: {exc})") from None
    if rate.shape != (n,) or not (np.isfinite(rate).all() and math.isfinite(psi)):
        raise ConfigError(f"law {label!r}: rates(t, state, J) must return {n} finite rates and a "
                          f"finite Psi at t = {t0}, got {out!r}")
    return x
