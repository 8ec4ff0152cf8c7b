"""scenarios/laws_report.py: the steering-law benchmark's table, from sweep directories."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd

from taichi_fish.running import config

ROOT = Path(__file__).resolve().parents[1]


def _report():
    spec = importlib.util.spec_from_file_location("laws_report", ROOT / "scenarios" / "laws_report.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _sweep_dir(tmp: Path, name: str, runs: list[tuple[dict, dict]]) -> Path:
    """A sweep directory as ``taichi-fish sweep`` leaves it: runs.csv and each run's config.toml."""
    out = tmp / name
    rows = []
    for i, (user, metrics) in enumerate(runs):
        run = f"r{i:04d}"
        (out / "runs" / run).mkdir(parents=True)
        (out / "runs" / run / "config.toml").write_text(config.dumps(config.resolve(user)))
        rows.append({"run": run, "status": "complete", "error": "", **metrics})
    pd.DataFrame(rows).to_csv(out / "runs.csv", index=False)
    return out


def test_groups_count_arrivals_and_average_over_the_arrived_runs(tmp_path):
    seek = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0}}
    drag = {**seek, "drag": {"c_t": 0.2}}
    phase = {**seek, "controller": {"law": "phase", "phi": -0.8}}
    arrived = {"reached": 1, "t_first_within_2": 1.0, "frac_within_2_after_arrival": 0.2,
               "frac_within_4_after_arrival": 0.5, "work_to_arrival": 100.0, "mean_speed": 10.0}
    late = {**arrived, "t_first_within_2": 3.0, "frac_within_4_after_arrival": 0.7, "mean_speed": 12.0}
    never = {"reached": 0, "t_first_within_2": None, "frac_within_2_after_arrival": None,
             "frac_within_4_after_arrival": None, "work_to_arrival": None, "mean_speed": 20.0}
    d = _sweep_dir(tmp_path, "s", [(seek, arrived), (seek, late), (seek, never), (drag, arrived),
                                   (phase, never)])
    rep = _report()
    runs = rep.collect([d])
    text = rep.table_md(runs)
    rows = {line.split(" | ")[0].lstrip("| ") + " / " + line.split(" | ")[3]: line
            for line in text.splitlines()[2:]}
    assert len(rows) == 3  # the drag run and the phase law's run are groups of their own
    ideal = rows["ideal / paper (beta_max 0.25, beta_rate_max 0.5)"]
    # two of three arrived; times and fractions over those two, speed over all three
    assert "2 of 3" in ideal and "2.00 ± 1.41" in ideal and "0.60 ± 0.14" in ideal
    assert ideal.split(" | ")[6] == "3.00"  # the latest arrival
    assert "14.00 ± 5.29" in ideal
    assert ideal.rstrip(" |").split(" | ")[-1] == "2 of 3"  # both arrivals by 4 s (1.0 and 3.0)
    assert "1 of 1" in rows["drag c_t 0.2 / paper (beta_max 0.25, beta_rate_max 0.5)"]
    assert "0 of 1" in rows["ideal / phase (phi -0.8, beta_max 0.25, beta_rate_max 0.5)"]


def test_a_directory_without_runs_csv_is_exit_2(tmp_path, capsys):
    assert _report().main([str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "no runs.csv" in capsys.readouterr().err


def test_the_longest_runs_come_first_and_the_figure_draws_them(tmp_path):
    seek = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0}}
    short, long_ = ({**seek, "run": {"t_end": t}} for t in (6.0, 15.0))
    m = {"reached": 1, "t_first_within_2": 1.0, "frac_within_2_after_arrival": 0.2,
         "frac_within_4_after_arrival": 0.5, "work_to_arrival": 100.0, "mean_speed": 10.0}
    d = _sweep_dir(tmp_path, "s", [(short, m), (long_, m), (short, m)])
    for run, x in (("r0000", 1.0), ("r0001", 2.0), ("r0002", 1.0)):  # each run's sensor path
        (d / "runs" / run / "trajectory.csv").write_text(f"t,sensor_x,sensor_y\n0,0,0\n1,{x},1\n")
    rep = _report()
    runs = rep.collect([d])
    lengths = [line.split(" | ")[2] for line in rep.table_md(runs).splitlines()[2:]]
    assert lengths == ["15", "6"]
    drawn = []
    import matplotlib.axes

    plot = matplotlib.axes.Axes.plot

    def spy(ax, *args, **kw):
        drawn.append(np.asarray(args[0]).tolist() if args else None)
        return plot(ax, *args, **kw)

    matplotlib.axes.Axes.plot = spy
    try:
        rep.figure(runs, {"s": d}, tmp_path / "f.png")
    finally:
        matplotlib.axes.Axes.plot = plot
    assert (tmp_path / "f.png").is_file()
    assert [0.0, 2.0] in drawn and [0.0, 1.0] not in drawn  # the 15 s run's path only


def test_arrivals_after_the_goal_time_count_as_reached_but_not_by_it(tmp_path):
    seek = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0}}
    m = {"reached": 1, "frac_within_2_after_arrival": 0.2, "frac_within_4_after_arrival": 0.5,
         "work_to_arrival": 100.0, "mean_speed": 10.0}
    d = _sweep_dir(tmp_path, "s", [(seek, {**m, "t_first_within_2": 1.0}),
                                   (seek, {**m, "t_first_within_2": 5.0})])
    rep = _report()
    row = rep.table_md(rep.collect([d])).splitlines()[2].rstrip(" |").split(" | ")
    assert row[4] == "2 of 2" and row[-1] == "1 of 2"
