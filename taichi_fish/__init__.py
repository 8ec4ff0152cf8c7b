"""taichi-fish: a Joukowski-foil fish in an ideal fluid, swimming by shedding point vortices,
steered toward a signal source by extremum seeking.

Quick use::

    import taichi_fish
    result = taichi_fish.run("scenarios/forward.toml")   # or a dict of config sections
    result.save("out/")

See MODEL.md (shared with the project) for every equation; docstrings cite its sections.
"""

from __future__ import annotations

from .config import ConfigError
from .result import Result
from .runner import build, run
from .simulation import Simulation

__version__ = "0.1.0"
__all__ = ["ConfigError", "Result", "Simulation", "build", "run", "__version__"]
