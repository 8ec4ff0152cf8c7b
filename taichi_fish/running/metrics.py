"""Scalar metrics of one run, for ``summary.json`` and a sweep's ``runs.csv`` (same names).

Distances are from the nose (the ES sensor) to the field's target or path: the trajectory's
``distance`` column. Runs without one (open-loop gaits, fields with neither target nor path)
get ``None`` for the distance metrics. Fractions are over the recorded rows, which are evenly
spaced in time (``output.every``) except the final row.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

#: Metric names in the order of runs.csv columns.
NAMES = ("final_distance", "min_distance", "t_first_within_2", "frac_within_2", "frac_within_4",
         "mean_speed", "path_length", "n_vortices", "n_refined_steps", "wall_s")

#: The "near" radii of the fraction metrics (units of r_c: one body length is ~4).
NEAR, CLOSE = 2.0, 4.0


def run_metrics(trajectory: Mapping[str, np.ndarray], n_vortices: int, n_refined_steps: int,
                wall_s: float) -> dict[str, Any]:
    """The :data:`NAMES` metrics of a trajectory (see the README's "Metrics" for definitions)."""
    t = np.asarray(trajectory["t"], dtype=float)
    z = np.asarray(trajectory["x"], dtype=float) + 1j * np.asarray(trajectory["y"], dtype=float)
    path_length = float(np.abs(np.diff(z)).sum()) if z.size > 1 else 0.0
    duration = float(t[-1] - t[0]) if t.size > 1 else 0.0
    out: dict[str, Any] = dict.fromkeys(NAMES[:5])
    d = np.asarray(trajectory.get("distance", []), dtype=float)
    if d.size and np.isfinite(d).any():
        within = np.flatnonzero(d < NEAR)
        out.update(
            final_distance=float(d[-1]),
            min_distance=float(np.nanmin(d)),
            t_first_within_2=float(t[within[0]]) if within.size else None,
            frac_within_2=float(np.mean(d < NEAR)),
            frac_within_4=float(np.mean(d < CLOSE)),
        )
    out.update(
        mean_speed=path_length / duration if duration > 0 else 0.0,
        path_length=path_length,
        n_vortices=int(n_vortices),
        n_refined_steps=int(n_refined_steps),
        wall_s=float(wall_s),
    )
    return out
