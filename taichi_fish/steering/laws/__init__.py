"""The built-in steering laws (the interface: :mod:`taichi_fish.steering.law`; the guide with each
law's equations, source and parameters: ``docs/steering.md``).

``[controller] law = NAME`` picks one of :data:`BUILTIN`; ``paper`` is the default.
"""

from __future__ import annotations

from .attenuating import AttenuatingLaw
from .leaky import LeakyLaw
from .paper import PaperLaw
from .phase import PhaseLaw
from .speed import SpeedLaw

#: name -> class, in the order ``config --defaults`` lists them
BUILTIN: dict[str, type] = {law.name: law for law in (PaperLaw, LeakyLaw, PhaseLaw, SpeedLaw,
                                                      AttenuatingLaw)}

__all__ = ["BUILTIN", "AttenuatingLaw", "LeakyLaw", "PaperLaw", "PhaseLaw", "SpeedLaw"]
