"""From a config to a finished run: build the simulation, run it, package the result."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from typing import Any

from . import backend
from . import config as config_mod
from .dynamics import Dynamics
from .gaits import Gait, SinusoidalGait
from .result import Result
from .simulation import Simulation

ConfigLike = Mapping[str, Any] | str | os.PathLike


def resolve_config(config: ConfigLike | None) -> dict[str, dict[str, Any]]:
    """A TOML path, a (partial) dict, or ``None`` (all defaults) -> the validated config."""
    if config is None:
        return config_mod.resolve({})
    if isinstance(config, (str, os.PathLike)):
        return config_mod.load(config)
    return config_mod.resolve(config)


def make_gait(cfg: Mapping[str, Any]) -> Gait:
    g = cfg["gait"]
    if g["kind"] in ("forward", "turning"):
        return SinusoidalGait(g["a"], g["omega"], g["beta"])
    from .seeking import make_seeking_gait

    return make_seeking_gait(cfg)


def make_dynamics(cfg: Mapping[str, Any]) -> Dynamics:
    f = cfg["foil"]
    backend.init(cfg["run"]["arch"])
    cauchy_sum = None
    if cfg["solver"]["summation"] != "direct":
        from .summation import make_cauchy_sum

        cauchy_sum = make_cauchy_sum(cfg["solver"]["summation"], cfg["solver"]["tolerance"])
    return Dynamics(f["r_c"], f["mu"], f["fluid_density"], f["body_density"], cauchy_sum)


def build(config: ConfigLike | None = None, gait: Gait | None = None) -> Simulation:
    """A ready-to-step :class:`Simulation` from a config (``gait`` overrides ``[gait]``)."""
    cfg = resolve_config(config)
    dt = cfg["integrator"]["dt"]
    every = cfg["output"]["every"]
    sim = Simulation(
        make_dynamics(cfg),
        gait if gait is not None else make_gait(cfg),
        dt=dt,
        shed_interval=cfg["shedding"]["interval"] if cfg["shedding"]["enabled"] else None,
        placement=cfg["shedding"]["placement"],
        record_every=max(1, int(round(every / dt))) if every > 0 else 1,
    )
    sim.config = cfg
    return sim


def result_of(sim: Simulation, wall_time: float = 0.0, status: str = "complete") -> Result:
    s = sim.state
    return Result(
        trajectory=sim.trajectory(),
        wake_Z=s.Z.copy(),
        wake_gamma=s.gamma.copy(),
        wake_t_shed=s.t_shed.copy(),
        config=sim.config,
        n_shed=s.n_shed,
        n_removed=s.n_removed,
        max_residual=sim.max_residual,
        max_edge_velocity=sim.max_edge_velocity,
        wall_time=wall_time,
        extra_columns=list(sim.extra_columns or []),
        status=status,
    )


def run(config: ConfigLike | None = None, *, gait: Gait | None = None,
        callback: Callable[[Simulation], None] | None = None) -> Result:
    """Run a whole config and return its :class:`Result` (nothing is written)."""
    sim = build(config, gait)
    start = time.perf_counter()
    sim.run(sim.config["run"]["t_end"], callback)
    return result_of(sim, time.perf_counter() - start)
