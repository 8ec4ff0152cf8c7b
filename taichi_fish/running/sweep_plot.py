"""``sweep.png``: a figure that fits the sweep, with every trajectory overlaid on the field.

Left panel, by the number of swept axes besides repeats: none, the metric of each run with its
mean and standard deviation; one, the metric against the axis (every run, mean and standard
deviation); two or more, a heat map of the mean over the first two axes (averaged over the
rest). The metric is the number of waypoints reached (a waypoint mission), else the fraction
of the run within 2 and 4 units of the target or path, or the mean speed when there is neither.
Right panel: every trajectory, coloured by the first axis, over the first run's field (and its
mission's waypoints or moving-source track).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _metrics(table) -> list[str]:
    if "waypoints_reached" in table and table["waypoints_reached"].notna().any():
        return ["waypoints_reached"]
    if "frac_within_4" in table and table["frac_within_4"].notna().any():
        return ["frac_within_2", "frac_within_4"]
    if "energy_per_distance" in table and table["energy_per_distance"].notna().any():
        return ["energy_per_distance"]
    return ["mean_speed"]


def _positions(values) -> tuple[np.ndarray, list[Any] | None]:
    """x positions of an axis' values: the values if numeric, else category indices."""
    import pandas as pd

    if pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values):
        return values.to_numpy(float), None
    cats = list(dict.fromkeys(values))
    return np.array([cats.index(v) for v in values], float), cats


def _spread(ax, table, sweep, axis: str | None, metrics: list[str]) -> None:
    x, cats = _positions(table[axis]) if axis else (np.zeros(len(table)), None)
    for i, m in enumerate(metrics):
        y = table[m].to_numpy(float)
        colour = f"C{i}"
        ax.plot(x, y, "o", color=colour, alpha=0.4, ms=4)
        ux = np.unique(x)
        mean = np.array([np.nanmean(y[x == u]) if np.isfinite(y[x == u]).any() else np.nan for u in ux])
        std = np.array([np.nanstd(y[x == u]) if np.isfinite(y[x == u]).any() else np.nan for u in ux])
        ax.errorbar(ux, mean, yerr=std, color=colour, capsize=4, lw=1.5, marker="s",
                    label=f"{m}: mean ± std")
    if cats is not None:
        ax.set_xticks(range(len(cats)), [str(c) for c in cats])
    others = [k for k in sweep.zip if k != axis and k not in sweep.repeats] if axis in sweep.zip else []
    ax.set_xlabel((axis or "all runs") + (f" (with {', '.join(others)})" if others else ""))
    ax.set_ylabel(", ".join(metrics))
    if all(m.startswith("frac_") for m in metrics):
        ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=7, loc="best")


def _heat(ax, fig, table, axes: list[str], metric: str) -> None:
    grid = table.pivot_table(index=axes[1], columns=axes[0], values=metric, aggfunc="mean")
    spread = table.pivot_table(index=axes[1], columns=axes[0], values=metric, aggfunc="std")
    im = ax.imshow(grid.to_numpy(float), origin="lower", aspect="auto", cmap="viridis")
    fig.colorbar(im, ax=ax, label=f"mean {metric}")
    ax.set_xticks(range(grid.shape[1]), [f"{v:g}" if isinstance(v, float) else str(v) for v in grid.columns],
                  rotation=45, fontsize=7)
    ax.set_yticks(range(grid.shape[0]), [f"{v:g}" if isinstance(v, float) else str(v) for v in grid.index],
                  fontsize=7)
    for (i, j), v in np.ndenumerate(grid.to_numpy(float)):
        s = spread.to_numpy(float)[i, j] if spread.shape == grid.shape else np.nan
        ax.text(j, i, f"{v:.2f}" + (f"\n±{s:.2f}" if np.isfinite(s) else ""), ha="center",
                va="center", fontsize=6, color="w")
    ax.set_xlabel(axes[0])
    ax.set_ylabel(axes[1])
    rest = axes[2:]
    ax.set_title(f"{metric}" + (f" (mean over {', '.join(rest)} and repeats)" if rest else ""), fontsize=9)


def _trajectories(ax, table, sweep, out: Path) -> None:
    import pandas as pd

    from ..flow.plotting import draw_field, draw_mission

    axis = sweep.axes[0] if sweep.axes else None
    paths = {}
    for run in sweep.runs:
        f = out / "runs" / run.run / "trajectory.csv"
        if run.run in set(table["run"]) and f.is_file():
            tr = pd.read_csv(f, usecols=["x", "y"])
            paths[run.run] = (tr["x"].to_numpy(), tr["y"].to_numpy())
    if not paths:
        ax.text(0.5, 0.5, "no trajectories", ha="center", transform=ax.transAxes)
        return
    cfg = sweep.runs[0].config
    if cfg["gait"]["kind"] in ("source_seeking", "path_following"):
        from ..steering.seeking import field_from_config, mission_from_config

        xs = np.concatenate([p[0] for p in paths.values()])
        ys = np.concatenate([p[1] for p in paths.values()])
        field = field_from_config(cfg)
        draw_field(ax, field, xs, ys)
        mission = mission_from_config(cfg, field)
        if mission is not None:  # the waypoints, or the moving source's track over the run
            draw_mission(ax, mission, np.linspace(0.0, cfg["run"]["t_end"], 50))
    values = table.set_index("run")[axis] if axis else None
    levels = list(dict.fromkeys(values)) if axis else [None]
    cmap = plt.get_cmap("viridis" if len(levels) > 10 else "tab10")
    labelled = set()
    for name, (x, y) in paths.items():
        level = values[name] if axis else None
        k = levels.index(level)
        colour = cmap(k / max(1, len(levels) - 1)) if len(levels) > 10 else cmap(k % 10)
        label = f"{axis} = {level}" if axis and level not in labelled and len(levels) <= 10 else None
        labelled.add(level)
        ax.plot(x, y, "-", lw=0.7, color=colour, alpha=0.8, label=label)
        ax.plot(x[0], y[0], "o", ms=3, color=colour)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_title(f"{len(paths)} trajectories (body-frame origin)", fontsize=9)
    if axis and len(levels) <= 10:
        ax.legend(fontsize=6, loc="best")


def plot_sweep(table, sweep, out: str | os.PathLike, path: str | os.PathLike) -> None:
    """Write the sweep figure of ``table`` (:func:`sweep.load`) to ``path`` (PNG)."""
    out = Path(out)
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 5.5), dpi=110)
    metrics = _metrics(table)
    axes = [a for a in sweep.axes if a in table and table[a].nunique() > 1]
    if len(axes) >= 2:
        _heat(left, fig, table, axes, metrics[-1])
    else:
        _spread(left, table, sweep, axes[0] if axes else None, metrics)
        left.set_title(f"{len(table)} runs" + (f", repeats over {', '.join(sweep.repeats)}"
                                               if sweep.repeats else ""), fontsize=9)
    _trajectories(right, table, sweep, out)
    fig.suptitle(f"sweep {sweep.path.name}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, format="png")
    plt.close(fig)
