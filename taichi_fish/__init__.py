"""taichi-fish: a Joukowski-foil fish in an ideal fluid, swimming by shedding point vortices,
steered toward a signal source by extremum seeking.

Quick use: ``taichi_fish.run`` takes a scenario file or a dict of config sections and returns
a :class:`Result`; ``taichi_fish.build`` returns the :class:`Simulation` to step by hand. A
twentieth of a second of the forward gait sheds a vortex every 0.005 s, keeps the momentum
balance (MODEL.md section 4) at rounding and the Kutta condition at every shed (section 6), and
moves toward +x, the nose:

>>> import taichi_fish
>>> res = taichi_fish.run({"run": {"t_end": 0.05}})   # or taichi_fish.run("scenarios/forward.toml")
>>> res.n_shed, res.wake_Z.size
(10, 10)
>>> bool(res.max_residual < 1e-12), bool(res.max_edge_velocity < 1e-10)
(True, True)
>>> bool(res.trajectory["x"][-1] > 0)
True
>>> sim = taichi_fish.build({"gait": {"kind": "turning", "beta": 0.1}})
>>> _ = sim.run(0.01)
>>> round(sim.t, 6)
0.01

See MODEL.md (shared with the project) for every equation; docstrings cite its sections.

Layers, bottom to top (each subpackage's docstring says what it may import): ``base`` (Taichi
set-up, arrays, errors, atomic files), ``vortex_sums``, ``model``, ``steering``, ``flow``
(psi grids and pictures), ``running`` (config, runner, results, checkpoints, CLI). The kernels
live in ``taichi_fish.kernels`` (the repository's ``kernels/``).
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from typing import Any

__version__ = "0.1.0"

# The base layer first: it switches Taichi's start-up banner off before anything imports taichi.
from .base.errors import ConfigError  # noqa: E402
from .steering import fields, gaits  # noqa: E402  (neither imports taichi)

# Everything that loads Taichi is imported on first use, so that ``taichi-fish --help`` or
# ``config --defaults`` start without it: ``taichi_fish.run`` and friends resolve lazily.
_LAZY = {"Simulation": ".model.simulation", "Result": ".running.result", "build": ".running.runner",
         "run": ".running.runner", "summation": ".vortex_sums.summation", "sweep": ".running.sweep"}

# Public module paths kept from the flat layout: ``from taichi_fish.gaits import CallableGait``,
# ``taichi_fish.fields.CallableField`` and ``taichi_fish.summation.cauchy_sum`` keep working;
# ``taichi_fish.sweep.load(DIR)`` reads a sweep's table.
_ALIASES = {f"{__name__}.gaits": gaits.__name__, f"{__name__}.fields": fields.__name__,
            f"{__name__}.summation": f"{__name__}.vortex_sums.summation",
            f"{__name__}.sweep": f"{__name__}.running.sweep"}


class _AliasFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Imports ``taichi_fish.summation`` (a flat-layout name) as the layered module, on demand."""

    def find_spec(self, name: str, path: Any = None, target: Any = None):
        return importlib.util.spec_from_loader(name, self) if name in _ALIASES else None

    def create_module(self, spec):
        module = importlib.import_module(_ALIASES[spec.name])
        self._own = (module.__spec__, module.__loader__)  # the import machinery overwrites them
        return module

    def exec_module(self, module) -> None:
        module.__spec__, module.__loader__ = self._own


sys.meta_path.insert(0, _AliasFinder())
sys.modules[f"{__name__}.gaits"] = gaits
sys.modules[f"{__name__}.fields"] = fields


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        module = importlib.import_module(_LAZY[name], __name__)
        value = module if name in ("summation", "sweep") else getattr(module, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ConfigError", "Result", "Simulation", "build", "fields", "gaits", "run", "summation",
           "sweep", "__version__"]
