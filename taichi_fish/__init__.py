"""taichi-fish: a Joukowski-foil fish in an ideal fluid, swimming by shedding point vortices,
steered toward a signal source by extremum seeking.

Quick use::

    import taichi_fish
    result = taichi_fish.run("scenarios/forward.toml")   # or a dict of config sections
    result.save("out/")

See MODEL.md (shared with the project) for every equation; docstrings cite its sections.

Layers, bottom to top (each subpackage's docstring says what it may import): ``base`` (Taichi
set-up, arrays, errors, atomic files), ``vortex_sums``, ``model``, ``steering``, ``flow``
(psi grids and pictures), ``running`` (config, runner, results, checkpoints, CLI). The kernels
live in ``taichi_fish.kernels`` (the repository's ``kernels/``).
"""

from __future__ import annotations

import sys

__version__ = "0.1.0"

from .base.errors import ConfigError  # noqa: E402
from .model.simulation import Simulation  # noqa: E402
from .running import sweep  # noqa: E402
from .running.result import Result  # noqa: E402
from .running.runner import build, run  # noqa: E402
from .steering import fields, gaits  # noqa: E402
from .vortex_sums import summation  # noqa: E402

# Public module paths kept from the flat layout: ``from taichi_fish.gaits import CallableGait``,
# ``taichi_fish.fields.CallableField`` and ``taichi_fish.summation.cauchy_sum`` keep working;
# ``taichi_fish.sweep.load(DIR)`` reads a sweep's table.
for _name, _module in {"gaits": gaits, "fields": fields, "summation": summation, "sweep": sweep}.items():
    sys.modules[f"{__name__}.{_name}"] = _module
del _name, _module

__all__ = ["ConfigError", "Result", "Simulation", "build", "fields", "gaits", "run", "summation",
           "sweep", "__version__"]
