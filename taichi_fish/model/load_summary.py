"""The loads' summary over a run: work, mean power and energy per distance of the centroid, from
the recorded rows (``power`` of :mod:`taichi_fish.model.loads`; MODEL.md section 2 for the
centroid X_cm = z0 + e^{i theta} z_cm(zeta_y))."""

from __future__ import annotations

import cmath

import numpy as np

from .shape import Shape


def centroid(x: float, y: float, theta: float, zeta_y: float, r_c: float, mu: float) -> complex:
    """World-frame centroid X_cm = z0 + e^{i theta} z_cm(zeta_y) of one pose (MODEL.md 2)."""
    return complex(x, y) + cmath.exp(1j * theta) * Shape(zeta_y, r_c, mu).z_cm


def centroid_path(trajectory: dict[str, np.ndarray], r_c: float, mu: float) -> np.ndarray:
    """:func:`centroid` of every row of ``trajectory``."""
    rows = zip(*(np.asarray(trajectory[c], dtype=float).tolist() for c in ("x", "y", "theta", "zeta_y")),
               strict=True)
    return np.array([centroid(*row, r_c, mu) for row in rows], dtype=np.complex128)


class LoadTotals:
    """The sums of :func:`load_summary`, accumulated one recorded row at a time (O(1) memory).

    A streamed run (``running.outputs``) feeds its rows as they are written; ``load_summary``
    feeds a whole trajectory the same way, so both give the same numbers to the last bit.
    """

    def __init__(self, r_c: float, mu: float) -> None:
        self.r_c, self.mu = r_c, mu
        self.n = 0
        self.t0 = self.t = self.power = 0.0
        self.cm = 0j
        self.work = self.path = 0.0

    def add(self, t: float, x: float, y: float, theta: float, zeta_y: float, power: float) -> None:
        """One row: trapezoid of power since the previous row, and the centroid's step."""
        cm = centroid(x, y, theta, zeta_y, self.r_c, self.mu)
        if self.n:
            self.work += 0.5 * (power + self.power) * (t - self.t)
            self.path += abs(cm - self.cm)
        else:
            self.t0 = t
        self.n += 1
        self.t, self.power, self.cm = t, power, cm

    def summary(self) -> dict[str, float]:
        if self.n < 2:
            return {"work": 0.0, "mean_power": 0.0, "energy_per_distance": float("nan")}
        return {"work": self.work, "mean_power": self.work / (self.t - self.t0),
                "energy_per_distance": self.work / self.path if self.path > 0 else float("nan")}


def load_summary(trajectory: dict[str, np.ndarray], r_c: float, mu: float) -> dict[str, float]:
    """``work`` (trapezoidal integral of ``power`` over the rows), ``mean_power`` (work over the
    recorded time span) and ``energy_per_distance`` (work over the path length of the centroid,
    the sum of |X_cm(t_{i+1}) - X_cm(t_i)| over the rows). The impulsive exchanges at sheds are
    not in ``work`` (they are the shed impulses of diagnostics.csv)."""
    totals = LoadTotals(r_c, mu)
    for row in zip(*(np.asarray(trajectory[c], dtype=float).tolist()
                     for c in ("t", "x", "y", "theta", "zeta_y", "power")), strict=True):
        totals.add(*row)
    return totals.summary()
