"""The outcome of a run and how it is saved (open formats: CSV, NPZ, TOML, JSON, PNG)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..base.atomic_io import atomic_path, write_text
from ..model.drag import drag_work
from ..model.loads import load_summary
from ..model.simulation import BASE_COLUMNS
from . import config as config_mod


@dataclass
class Result:
    """Time series (``trajectory``), final wake and diagnostics of a run.

    ``trajectory`` maps column names to arrays: t, x, y, theta, zeta_y, U, V, Omega,
    n_vortices, residual (momentum balance), the loads (Fx, Fy world frame, torque about the
    centroid, power; with ``[output] forces``), the shed impulses and the gait's extra columns.
    Wake: world positions ``wake_Z`` (complex), strengths ``wake_gamma`` and shedding times
    ``wake_t_shed`` of the vortices alive at the end.

    Columns are attributes too; :meth:`save` writes a run directory whose tables read back as
    the arrays they came from (10 significant digits) and whose config.toml resolves to the
    same config:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import taichi_fish
    >>> from taichi_fish.running import config
    >>> res = taichi_fish.run({"run": {"t_end": 0.02}})
    >>> res.x is res.trajectory["x"], res.n_shed          # a shed every 0.005 s
    (True, 4)
    >>> out = res.save(tempfile.mkdtemp(), plot=False)
    >>> table = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    >>> header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    >>> bool(np.allclose(table[:, header.index("x")], res.x, rtol=1e-9, atol=1e-12))
    True
    >>> config.load(out / "config.toml") == res.config
    True
    >>> res.summary()["n_shed"], res.summary()["status"]
    (4, 'complete')
    """

    trajectory: dict[str, np.ndarray]
    wake_Z: np.ndarray
    wake_gamma: np.ndarray
    wake_t_shed: np.ndarray
    config: dict[str, dict[str, Any]]
    n_shed: int = 0
    n_removed: int = 0
    n_refined: int = 0
    n_local: int = 0  # refined steps finished by local refinement
    max_residual: float = 0.0
    max_edge_velocity: float = 0.0
    wall_time: float = 0.0
    extra_columns: list[str] = field(default_factory=list)
    status: str = "complete"
    #: The pair terms of the run's vortex sums (``vortex_sums.pair_terms.PairTerms.as_dict``;
    #: a resumed run's include those before its checkpoint), or None.
    pair_terms: dict[str, int] | None = None
    #: A streamed run's row sums (``running.metrics.RowTotals``): summary.json takes the metrics
    #: and the load summary from them, since ``trajectory`` then holds only the last row.
    totals: Any = None
    #: Its ``model.drag.DragTotals`` (drag_work), for a run with drag; like ``totals``.
    drag_totals: Any = None

    def __getattr__(self, name: str) -> np.ndarray:
        traj = self.__dict__.get("trajectory", {})
        if name in traj:
            return traj[name]
        raise AttributeError(name)

    @property
    def residual(self) -> np.ndarray:
        return self.trajectory["residual"]

    def summary(self) -> dict[str, Any]:
        from .metrics import n_waypoints, run_metrics

        t = self.trajectory
        out = {
            "status": self.status,
            "t_end": float(t["t"][-1]) if len(t["t"]) else 0.0,
            "final_pose": {"x": float(t["x"][-1]), "y": float(t["y"][-1]),
                           "theta": float(t["theta"][-1])} if len(t["t"]) else None,
            "n_shed": self.n_shed,
            "n_removed": self.n_removed,
            "n_refined_steps": self.n_refined,
            "n_locally_refined_steps": self.n_local,
            "n_vortices": int(self.wake_Z.size),
            "max_momentum_residual": self.max_residual,
            "max_edge_velocity_after_shed": self.max_edge_velocity,
            "wall_time_s": self.wall_time,
        }
        if self.pair_terms is not None:
            out["pair_terms"] = dict(self.pair_terms)
        # The sweep metrics, same names as runs.csv columns (n_vortices, n_refined_steps agree),
        # and work, mean_power, energy_per_distance (model.loads): the same row-by-row sums
        # whether the rows were streamed (totals) or are all here.
        n_wp = n_waypoints(self.config)  # a waypoint mission's arrival times
        if self.totals is not None:
            out.update(self.totals.summary(self.wake_Z.size, self.n_refined, self.wall_time, n_wp))
            if self.drag_totals is not None:  # drag_work, the integral of the dissipation
                out.update(self.drag_totals.summary())
            return out
        out.update(run_metrics(t, self.wake_Z.size, self.n_refined, self.wall_time, n_wp))
        if "power" in t:
            out.update(load_summary(t, self.config["foil"]["r_c"], self.config["foil"]["mu"]))
        out.update(drag_work(t))
        return out

    def save(self, out_dir: str | os.PathLike, plot: bool = True, tables: bool = True) -> Path:
        """Write trajectory.csv, diagnostics.csv, wake.npz, config.toml, summary.json (and
        trajectory.png). ``tables=False`` leaves out the two CSV files (a run directory streams
        them as it goes, :mod:`taichi_fish.running.outputs`)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        if tables:
            from .outputs import FMT, table_columns, table_headers

            cols, diag = table_columns(list(BASE_COLUMNS) + ["residual"] + list(self.extra_columns))
            headers = table_headers(cols, diag)
            for name, columns, header in (("trajectory.csv", cols, headers[0]),
                                          ("diagnostics.csv", diag, headers[1])):
                data = np.column_stack([self.trajectory[c] for c in columns])
                with atomic_path(out / name) as tmp:
                    np.savetxt(tmp, data, delimiter=",", header=header, comments="", fmt=FMT)
        with atomic_path(out / "wake.npz") as tmp, open(tmp, "wb") as f:
            np.savez_compressed(f, x=self.wake_Z.real, y=self.wake_Z.imag, gamma=self.wake_gamma,
                                t_shed=self.wake_t_shed)
        write_text(out / "config.toml", config_mod.dumps(self.config))
        write_text(out / "summary.json", json.dumps(self.summary(), indent=2) + "\n")
        if plot:
            self.save_plot(out)
        return out

    def save_plot(self, out_dir: str | os.PathLike) -> None:
        """Write trajectory.png (needs the t, x, y, theta, zeta_y columns of ``trajectory``) and,
        when the loads were recorded, forces.png."""
        out = Path(out_dir)
        from ..flow.plotting import plot_trajectory

        field = mission = None
        if self.config["gait"]["kind"] in ("source_seeking", "path_following"):
            from ..steering.seeking import field_from_config, mission_from_config

            field = field_from_config(self.config)
            mission = mission_from_config(self.config, field)
            if mission is not None and len(self.trajectory["t"]):  # the target at the end
                if "waypoint" in self.trajectory:
                    mission.restore({"reached": int(self.trajectory["waypoint"][-1])})
                field = mission.field_at(float(self.trajectory["t"][-1]))
        with atomic_path(out / "trajectory.png") as tmp:
            plot_trajectory(self, tmp, field, mission)
        if "power" in self.trajectory:
            from ..flow.plotting import plot_forces

            with atomic_path(out / "forces.png") as tmp:
                plot_forces(self, tmp)
