"""Scalar metrics of one run, for ``summary.json`` and a sweep's ``runs.csv`` (same names).

Distances are from the nose (the ES sensor) to the field's target or path: the trajectory's
``distance`` column (to the active waypoint, or the moving source at that time, for a mission:
``docs/missions.md``). Runs without one (open-loop gaits, fields with neither target nor path)
get ``None`` for the distance metrics. Fractions are over the recorded rows, which are evenly
spaced in time (``output.every``) except the final row.

The arrival metrics start at the first row within :data:`NEAR` (``t_first_within_2``):
``reached`` (1 if there is one, else 0: its mean over runs is the success rate),
``frac_within_2_after_arrival`` and ``frac_within_4_after_arrival`` (fractions of the rows from
that one on, it included) and ``work_to_arrival`` (the trapezoid of the ``power`` column up to
that row, as ``model.loads.LoadTotals`` sums ``work``; None without loads). A waypoint mission's
``waypoint`` column gives ``waypoints_reached`` and, in summary.json only,
``waypoint_arrival_times`` (per waypoint: the first row at which it counts as reached, i.e. at
which the column exceeds its index; null if never).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

#: The distance metrics (None without a ``distance`` column).
DISTANCE_NAMES = ("final_distance", "min_distance", "t_first_within_2", "frac_within_2",
                  "frac_within_4", "reached", "frac_within_2_after_arrival",
                  "frac_within_4_after_arrival", "work_to_arrival")

#: Metric names in the order of runs.csv columns.
NAMES = DISTANCE_NAMES + ("waypoints_reached", "mean_speed", "path_length", "n_vortices",
                          "n_refined_steps", "wall_s")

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
        self.n_after = self.n_near_after = self.n_close_after = 0  # rows from the arrival on
        self.power: float | None = None  # the previous row's power (None: no loads)
        self.work = 0.0  # trapezoid of power up to this row, until the arrival
        self.work_to_arrival: float | None = None
        self.arrivals: list[float] = []  # time each waypoint counted as reached

    def add(self, t: float, x: float, y: float, distance: float | None = None,
            power: float | None = None, waypoint: float | None = None) -> None:
        z = complex(x, y)
        if self.n:
            self.path_length += abs(z - self.z)
            if power is not None and self.t_first_near is None:  # LoadTotals' trapezoid
                self.work += 0.5 * (power + self.power) * (t - self.t)
        else:
            self.t0 = t
        self.n += 1
        self.t, self.z, self.power = t, z, power
        if distance is not None:
            self.d_last = distance
            if math.isfinite(distance):
                self.n_d += 1
                self.d_min = min(self.d_min, distance)
            if distance < NEAR:
                self.n_near += 1
                if self.t_first_near is None:
                    self.t_first_near = t
                    self.work_to_arrival = None if power is None else self.work
            if distance < CLOSE:
                self.n_close += 1
            if self.t_first_near is not None:
                self.n_after += 1
                self.n_near_after += distance < NEAR
                self.n_close_after += distance < CLOSE
        if waypoint is not None:
            while len(self.arrivals) < int(waypoint):
                self.arrivals.append(t)

    def metrics(self, n_vortices: int, n_refined_steps: int, wall_s: float,
                n_waypoints: int = 0) -> dict[str, Any]:
        """The :data:`NAMES` metrics; with ``n_waypoints`` > 0 (a waypoint mission) also
        ``waypoint_arrival_times`` (n_waypoints entries, None where not reached)."""
        out: dict[str, Any] = dict.fromkeys(DISTANCE_NAMES)
        if self.n_d:
            arrived = self.t_first_near is not None
            out.update(
                final_distance=self.d_last,
                min_distance=self.d_min,
                t_first_within_2=self.t_first_near,
                frac_within_2=self.n_near / self.n,
                frac_within_4=self.n_close / self.n,
                reached=int(arrived),
                frac_within_2_after_arrival=self.n_near_after / self.n_after if arrived else None,
                frac_within_4_after_arrival=self.n_close_after / self.n_after if arrived else None,
                work_to_arrival=self.work_to_arrival,
            )
        duration = self.t - self.t0 if self.n > 1 else 0.0
        out.update(
            waypoints_reached=len(self.arrivals) if n_waypoints else None,
            mean_speed=self.path_length / duration if duration > 0 else 0.0,
            path_length=self.path_length,
            n_vortices=int(n_vortices),
            n_refined_steps=int(n_refined_steps),
            wall_s=float(wall_s),
        )
        if n_waypoints:
            times: list[float | None] = list(self.arrivals[:n_waypoints])
            out["waypoint_arrival_times"] = times + [None] * (n_waypoints - len(times))
        return out


def n_waypoints(cfg: Mapping[str, Any] | None) -> int:
    """The number of waypoints of a config's mission (0 for any other mission)."""
    m = (cfg or {}).get("mission")
    return len(m["waypoints"]) if m and m["kind"] == "waypoints" else 0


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
        self._power = ix.get("power")
        self._waypoint = ix.get("waypoint")
        self._loads = (ix["t"], ix["x"], ix["y"], ix["theta"], ix["zeta_y"], ix["power"]) \
            if "power" in ix else None
        self.metrics = RunningMetrics()
        self.loads = LoadTotals(r_c, mu) if self._loads else None

    def add(self, row: list[float]) -> None:
        self.metrics.add(*(row[i] for i in self._path),
                         *(None if i is None else row[i] for i in (self._distance, self._power,
                                                                   self._waypoint)))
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
            for k, v in values.items():  # complex values were written as [re, im]
                setattr(target, k, complex(*v) if isinstance(getattr(target, k, None), complex) else v)

    def summary(self, n_vortices: int, n_refined_steps: int, wall_s: float,
                n_waypoints: int = 0) -> dict[str, Any]:
        out = self.metrics.metrics(n_vortices, n_refined_steps, wall_s, n_waypoints)
        if self.loads is not None:  # work, mean_power, energy_per_distance
            out.update(self.loads.summary())
        return out


def run_metrics(trajectory: Mapping[str, np.ndarray], n_vortices: int, n_refined_steps: int,
                wall_s: float, n_waypoints: int = 0) -> dict[str, Any]:
    """The :data:`NAMES` metrics of a trajectory (definitions: this module's docstring and
    docs/sweeps.md#metrics); ``n_waypoints``: see :meth:`RunningMetrics.metrics`."""
    acc = RunningMetrics()
    cols = [np.asarray(trajectory[c], dtype=float).tolist() for c in ("t", "x", "y")]
    n = len(cols[0])
    opt = [np.asarray(trajectory[c], dtype=float).tolist() if c in trajectory else [None] * n
           for c in ("distance", "power", "waypoint")]
    for row in zip(*cols, *opt, strict=True):
        acc.add(*row)
    return acc.metrics(n_vortices, n_refined_steps, wall_s, n_waypoints)
