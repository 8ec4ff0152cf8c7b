"""Number checks that name the parameter: the one rule for scalar arguments of the library API.

``ValueError`` (not :class:`~taichi_fish.base.errors.ConfigError`): these guard Python calls
such as ``ExtremumSeeking(h=...)`` or ``make_field({...})``; the config schema has its own
checks and reports ``section.key``.
"""

from __future__ import annotations

import math
import numbers
from typing import Any


def finite_real(name: str, value: Any) -> float:
    """``value`` as a float; ValueError naming ``name`` unless it is a finite real number.

    bool is refused although Python counts it as an integer: ``h = true`` is a mistake.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def positive_real(name: str, value: Any) -> float:
    """As :func:`finite_real`, and > 0."""
    v = finite_real(name, value)
    if not v > 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return v
