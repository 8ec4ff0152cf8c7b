"""The steering-law benchmark's table and figure, from the sweeps of ``scenarios/sweeps/laws_*.toml``.

Run the sweeps first (each writes a sweep directory), then this script on their directories::

    for f in scenarios/sweeps/laws_*.toml; do
        taichi-fish sweep "$f" --out "out/$(basename "$f" .toml)" --workers 2
    done
    python scenarios/laws_report.py out/laws_quadratic out/laws_plume out/laws_bounds out/laws_robust \
        out/laws_quadratic_6s out/laws_plume_6s out/laws_bounds_6s out/laws_robust_6s --out docs/ensembles

It groups the runs by law (with the parameters it sets and its saturation bounds), field and
target, run length and model (ideal fluid, or with the
drag of MODEL.md section 10), each group one ensemble of starting headings x noise realizations,
and writes

- ``laws.md``: per group, ``reached`` (nose within 2 at some time) as n of N, the latest arrival,
  and mean +- std of ``t_first_within_2``, ``frac_within_2_after_arrival``,
  ``frac_within_4_after_arrival`` and ``work_to_arrival`` over the runs that arrived, with
  ``mean_speed`` over all, and the runs that arrived by 4 s (the goal's time); a law that reads
  the swimmer's own motion is marked;
- ``laws_runs.csv``: every run's row (the sweeps' runs.csv rows with the group's labels);
- ``laws_trajectories.png`` (next to ``--figures``): one panel per law and model, every run's
  path on the quadratic source (the longest runs of each).

Each run's group comes from its own ``config.toml``, so the table says what ran.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

try:  # Python 3.11+
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

from taichi_fish.running import sweep as sweep_mod

#: The benchmark's goal for arrival (docs/steering.md): within 2 units by this time.
GOAL_TIME = 4.0

METRICS = ("t_first_within_2", "frac_within_2_after_arrival", "frac_within_4_after_arrival",
           "work_to_arrival")


def _law_label(cfg: dict) -> tuple[str, bool]:
    """(label, reads_motion) of a run's law: its name, the parameters it sets away from the law's
    defaults, and the saturation bounds."""
    from taichi_fish.steering.law import law_params, resolve_law

    c = cfg["controller"]
    law = c.get("law", "paper")
    if law == "paper" and c.get("beta_leak", 0.0) > 0:
        law = "leaky"
    try:
        cls = resolve_law(law)
        reads = bool(getattr(cls, "reads_motion", False))
        params = law_params(cls)
    except Exception:  # a law not importable here still gets its row
        reads, params = False, {}
    bounds = ("beta_max", "beta_rate_max")
    changed = [f"{k} {c[k]:g}" for k, p in params.items()
               if k not in bounds and k in c and c[k] != p.default]
    shown = ", ".join(changed + [f"{k} {c.get(k, '?')}" for k in bounds])
    return f"{law} ({shown})", reads


def _model(cfg: dict) -> str:
    d = cfg.get("drag", {})
    if not any(float(v) for v in d.values()):
        return "ideal"
    return "drag " + ", ".join(f"{k} {v:g}" for k, v in d.items() if float(v))


def collect(dirs: list[Path]):
    """Every run of the sweep directories with its group labels (a pandas DataFrame)."""
    import pandas as pd

    frames = []
    for d in dirs:
        table = sweep_mod.load(d)
        labels = []
        for run in table["run"]:
            cfg = tomllib.loads((d / "runs" / run / "config.toml").read_text())
            law, reads = _law_label(cfg)
            field = cfg["field"]["kind"]
            labels.append({"sweep": d.name, "law": law, "reads_motion": reads,
                           "field": "plume" if field == "gaussian" else field,
                           "model": _model(cfg), "target_x": cfg["field"]["target"][0],
                           "target_y": cfg["field"]["target"][1],
                           "target": "({:g}, {:g})".format(*cfg["field"]["target"]),
                           "t_end": cfg["run"]["t_end"]})
        frames.append(pd.concat([pd.DataFrame(labels), table], axis=1))
    return pd.concat(frames, ignore_index=True)


def _mean_std(values) -> str:
    v = np.asarray([x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))],
                   dtype=float)
    if v.size == 0:
        return "-"
    fmt = "{:.2f}" if np.max(np.abs(v)) < 100 else "{:.0f}"
    return (fmt + " ± " + fmt).format(v.mean(), v.std(ddof=1) if v.size > 1 else 0.0)


def table_md(runs) -> str:
    """The markdown table: one row per (model, field and target, run length, law), the longest
    runs first (the benchmark's horizon, then the shorter ensembles)."""
    head = ("| model | field, target | run (s) | law | reached | first within 2 (s) | latest arrival (s) | "
            "within 2 after arrival | within 4 after arrival | work to arrival | mean speed | "
            f"reached by {GOAL_TIME:g} s |")
    lines = [head, "|" + "---|" * 12]
    groups = runs.groupby(["t_end", "model", "field", "target", "law"], sort=True)
    for (t_end, model, field, target, law), g in sorted(groups, key=lambda kg: (-kg[0][0], kg[0][1:])):
        done = g[g["status"] == "complete"]
        arrived = done[done["reached"].astype(float) > 0]
        mark = " (reads own motion)" if bool(g["reads_motion"].iloc[0]) else ""
        cells = [model, f"{field} {target}", f"{t_end:g}", law + mark, f"{len(arrived)} of {len(g)}"]
        cells += [_mean_std(arrived[m]) for m in METRICS]
        latest = arrived["t_first_within_2"].astype(float).max() if len(arrived) else math.nan
        cells.insert(6, "-" if math.isnan(latest) else f"{latest:.2f}")
        cells.append(_mean_std(done["mean_speed"]))
        early = int((arrived["t_first_within_2"].astype(float) <= GOAL_TIME).sum())
        cells.append(f"{early} of {len(g)}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def figure(runs, dirs: dict[str, Path], path: Path) -> None:
    """One panel per (law, model): every run's sensor path on the quadratic source, of the
    longest runs that (law, model) has."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    quad = runs[runs["field"] == "quadratic"]
    longest = quad.groupby(["law", "model"])["t_end"].transform("max")
    quad = quad[quad["t_end"] == longest]
    keys = sorted(set(zip(quad["law"], quad["model"], strict=True)))
    if not keys:
        return
    ncol = min(4, len(keys))
    nrow = math.ceil(len(keys) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4 * ncol, 4 * nrow), squeeze=False)
    for ax, (law, model) in zip(axes.flat, keys, strict=False):
        g = quad[(quad["law"] == law) & (quad["model"] == model)]
        for _, r in g.iterrows():
            f = dirs[r["sweep"]] / "runs" / r["run"] / "trajectory.csv"
            if not f.is_file():
                continue
            with open(f) as fh:
                names = fh.readline().strip().split(",")
            data = np.loadtxt(f, delimiter=",", skiprows=1, ndmin=2)
            x = data[:, names.index("sensor_x" if "sensor_x" in names else "x")]
            y = data[:, names.index("sensor_y" if "sensor_y" in names else "y")]
            ax.plot(x, y, lw=0.6, color="C0" if r["reached"] else "C3", alpha=0.8)
        tx, ty = g["target_x"].iloc[0], g["target_y"].iloc[0]
        ax.add_patch(plt.Circle((tx, ty), 2.0, fill=False, ls="--", color="k"))
        ax.plot([tx], [ty], "k*", ms=10)
        ax.plot([0], [0], "ko", ms=4)
        ax.set_aspect("equal")
        ax.set_title(f"{law}\n{model}, {g['t_end'].iloc[0]:g} s: "
                     f"{int(g['reached'].astype(float).sum())} of {len(g)} reach", fontsize=8)
    for ax in list(axes.flat)[len(keys):]:
        ax.axis("off")
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=72)
    tmp.replace(path)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dirs", nargs="+", type=Path, help="sweep output directories (laws_*.toml)")
    ap.add_argument("--out", type=Path, default=Path("docs/ensembles"),
                    help="where laws.md and laws_runs.csv go")
    ap.add_argument("--figures", type=Path, default=Path("docs"),
                    help="where laws_trajectories.png goes")
    args = ap.parse_args(argv)
    missing = [d for d in args.dirs if not (d / "runs.csv").is_file()]
    if missing:
        print("not sweep directories (no runs.csv): " + ", ".join(map(str, missing)), file=sys.stderr)
        return 2
    runs = collect(args.dirs)
    args.out.mkdir(parents=True, exist_ok=True)
    text = table_md(runs)
    (args.out / "laws.md").write_text(text)
    runs.to_csv(args.out / "laws_runs.csv", index=False)
    figure(runs, {d.name: d for d in args.dirs}, args.figures / "laws_trajectories.png")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
