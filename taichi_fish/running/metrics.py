"""Scalar metrics of one run, for ``summary.json`` and a sweep's ``runs.csv`` (same names).

Distances are from the nose (the ES sensor) to the field's target or path: the trajectory's
``distance`` column. Runs without one (open-loop gaits, fields with neither target nor path)
get ``None`` for the distance metrics. Fractions are over the recorded rows, which are evenly
spaced in time (``output.every``) except the final row.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

#: Metric names in the order of runs.csv columns.
NAMES = ("final_distance", "min_distance", "t_first_within_2", "frac_within_2", "frac_within_4",
         "mean_speed", "path_length", "n_vortices", "n_refined_steps", "wall_s")

#: The load summary (``model.loads.LoadTotals``; absent with ``[output] forces = false``).
LOAD_NAMES = ("work", "mean_power", "energy_per_distance")

#: The columns of a sweep's runs.csv after the swept keys and the status.
TABLE_NAMES = NAMES + LOAD_NAMES

#: The "near" radii of the fraction metrics (units of r_c: one body length is ~4).
NEAR, CLOSE = 2.0, 4.0


class RunningMetrics:
    """The :data:`NAMES` metrics accumulated one recorded row at a time (O(1) memory).

    A streamed run feeds its rows as they are written; :func:`run_metrics` feeds a whole
    trajectory the same way, so both give the same numbers to the last bit.
    """

    def __init__(self) -> None:
        self.n = 0
        self.t0 = self.t = 0.0
        self.z = 0j
        self.path_length = 0.0
        self.n_d = self.n_near = self.n_close = 0  # rows with a finite distance; within 2, 4
        self.d_min = math.inf
        self.d_last = math.nan
        self.t_first_near: float | None = None

    def add(self, t: float, x: float, y: float, distance: float | None = None) -> None:
        z = complex(x, y)
        if self.n:
            self.path_length += abs(z - self.z)
        else:
            self.t0 = t
        self.n += 1
        self.t, self.z = t, z
        if distance is not None:
            self.d_last = distance
            if math.isfinite(distance):
                self.n_d += 1
                self.d_min = min(self.d_min, distance)
            if distance < NEAR:
                self.n_near += 1
                if self.t_first_near is None:
                    self.t_first_near = t
            if distance < CLOSE:
                self.n_close += 1

    def metrics(self, n_vortices: int, n_refined_steps: int, wall_s: float) -> dict[str, Any]:
        out: dict[str, Any] = dict.fromkeys(NAMES[:5])
        if self.n_d:
            out.update(
                final_distance=self.d_last,
                min_distance=self.d_min,
                t_first_within_2=self.t_first_near,
                frac_within_2=self.n_near / self.n,
                frac_within_4=self.n_close / self.n,
            )
        duration = self.t - self.t0 if self.n > 1 else 0.0
        out.update(
            mean_speed=self.path_length / duration if duration > 0 else 0.0,
            path_length=self.path_length,
            n_vortices=int(n_vortices),
            n_refined_steps=int(n_refined_steps),
            wall_s=float(wall_s),
        )
        return out


class RowTotals:
    """Everything ``summary.json`` derives from the recorded rows, accumulated row by row:
    the run metrics and, when the loads are recorded, ``model.loads.LoadTotals``.

    ``names``: the columns of a row (``Simulation`` layout: BASE_COLUMNS, residual, extras).
    """

    def __init__(self, names: list[str], r_c: float, mu: float) -> None:
        from ..model.loads import LoadTotals

        ix = {n: i for i, n in enumerate(names)}
        self._path = (ix["t"], ix["x"], ix["y"])
        self._distance = ix.get("distance")
        self._loads = (ix["t"], ix["x"], ix["y"], ix["theta"], ix["zeta_y"], ix["power"]) \
            if "power" in ix else None
        self.metrics = RunningMetrics()
        self.loads = LoadTotals(r_c, mu) if self._loads else None

    def add(self, row: list[float]) -> None:
        self.metrics.add(*(row[i] for i in self._path),
                         None if self._distance is None else row[self._distance])
        if self.loads is not None:
            self.loads.add(*(row[i] for i in self._loads))

    def state(self) -> dict[str, Any]:
        """The sums so far as JSON-ready values (a checkpoint keeps them; floats round-trip)."""
        parts = {"metrics": self.metrics, "loads": self.loads}
        return {name: {k: [v.real, v.imag] if isinstance(v, complex) else v for k, v in vars(o).items()
                       if k not in ("r_c", "mu")} for name, o in parts.items() if o is not None}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state` (a resumed run)."""
        for name, values in state.items():
            target = getattr(self, name)
            for k, v in values.items():
                setattr(target, k, complex(*v) if isinstance(v, list) else v)

    def summary(self, n_vortices: int, n_refined_steps: int, wall_s: float) -> dict[str, Any]:
        out = self.metrics.metrics(n_vortices, n_refined_steps, wall_s)
        if self.loads is not None:  # work, mean_power, energy_per_distance
            out.update(self.loads.summary())
        return out


def run_metrics(trajectory: Mapping[str, np.ndarray], n_vortices: int, n_refined_steps: int,
                wall_s: float) -> dict[str, Any]:
    """The :data:`NAMES` metrics of a trajectory (see the README's "Metrics" for definitions)."""
    acc = RunningMetrics()
    cols = [np.asarray(trajectory[c], dtype=float).tolist() for c in ("t", "x", "y")]
    d = np.asarray(trajectory["distance"], dtype=float).tolist() if "distance" in trajectory else None
    for i, (t, x, y) in enumerate(zip(*cols, strict=True)):
        acc.add(t, x, y, None if d is None else d[i])
    return acc.metrics(n_vortices, n_refined_steps, wall_s)
