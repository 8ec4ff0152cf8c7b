"""Checkpoints: the complete state of a run in one ``.npz``, enough to continue bit for bit.

Holds the :class:`~taichi_fish.model.simulation.SimState`, the trajectory rows recorded so far and the
run diagnostics. The resolved config lives next to it (``config.toml``). Written atomically.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..base.atomic_io import atomic_path
from ..model.loads import SHED_COLUMNS
from ..model.simulation import BASE_COLUMNS, SimState, Simulation

FORMAT = 1
NAME = "checkpoint.npz"


def save(path: str | os.PathLike, sim: Simulation) -> Path:
    """Write ``sim``'s state, rows and diagnostics to ``path`` (atomically)."""
    s = sim.state
    path = Path(path)
    rows = np.array(sim.rows, dtype=np.float64)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(
            f,
            format=FORMAT,
            step=s.step,
            pose=np.array([s.theta, s.z0.real, s.z0.imag, s.zeta_y]),
            ctrl=s.ctrl,
            Z=s.Z,
            gamma=s.gamma,
            t_shed=s.t_shed,
            counts=np.array([s.n_shed, s.n_removed]),
            rows=rows,
            diagnostics=np.array([sim.max_residual, sim.max_edge_velocity]),
            refinement=np.array([sim.n_refined, sim.n_local, sim.n_merged]),
            extra_columns=json.dumps(sim.extra_columns),
            shed_pending=sim.loads.pending if sim.loads is not None else np.zeros(3),
            dt=sim.dt,
        )
    return path


def shed_columns(sim: Simulation, rows: list) -> np.ndarray:
    """Sum of the shed-impulse columns (model.loads.SHED_COLUMNS) over ``rows``."""
    names = list(BASE_COLUMNS) + ["residual"] + list(sim.extra_columns or [])
    if not rows or not set(SHED_COLUMNS) <= set(names):
        return np.zeros(3)
    idx = [names.index(c) for c in SHED_COLUMNS]
    return np.array([sum(float(r[i]) for r in rows) for i in idx])


def load(path: str | os.PathLike) -> dict[str, Any]:
    """Read a checkpoint into a plain dict (see :func:`restore`)."""
    path = Path(path)
    if not path.is_file():
        from ..base.errors import ConfigError

        raise ConfigError(f"no checkpoint at {path}: was the run started with "
                          f"[output] checkpoint_every > 0?")
    with np.load(path, allow_pickle=False) as d:
        return {k: d[k] for k in d.files}


def restore(sim: Simulation, ckpt: dict[str, Any]) -> None:
    """Put a loaded checkpoint into a freshly built simulation of the same config."""
    if int(ckpt["format"]) != FORMAT:
        raise ValueError(f"checkpoint format {int(ckpt['format'])} is not {FORMAT}")
    if float(ckpt["dt"]) != sim.dt:
        raise ValueError(f"checkpoint dt {float(ckpt['dt'])} differs from the config's {sim.dt}")
    theta, x, y, zeta_y = (float(v) for v in ckpt["pose"])
    n_shed, n_removed = (int(v) for v in ckpt["counts"])
    sim.state = SimState(int(ckpt["step"]), theta, complex(x, y), zeta_y,
                         ckpt["ctrl"].astype(np.float64), ckpt["Z"].astype(np.complex128),
                         ckpt["gamma"].astype(np.float64), ckpt["t_shed"].astype(np.float64),
                         n_shed, n_removed)
    # A row at (or after) the checkpoint time was the final record of a stopped run; the
    # continued run records that instant itself, exactly as an uninterrupted run would.
    t_now = sim.state.step * sim.dt
    sim.rows = [list(r) for r in ckpt["rows"] if r[0] < t_now - 0.5 * sim.dt]
    dropped = [r for r in ckpt["rows"] if r[0] >= t_now - 0.5 * sim.dt]
    sim.max_residual, sim.max_edge_velocity = (float(v) for v in ckpt["diagnostics"])
    if "refinement" in ckpt:  # absent in checkpoints written before it was kept
        sim.n_refined, sim.n_local, sim.n_merged = (int(v) for v in ckpt["refinement"])
    sim.extra_columns = json.loads(str(ckpt["extra_columns"]))
    if sim.loads is not None and "shed_pending" in ckpt:  # shed impulses not yet in a row
        # ... and those of a dropped final row: the continued run records them again
        sim.loads.pending = ckpt["shed_pending"].astype(np.float64) + shed_columns(sim, dropped)
