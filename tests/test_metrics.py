"""The arrival metrics of running/metrics.py on trajectories with hand-computable answers, and the
streamed (row by row, checkpointed midway) and whole-trajectory computations agreeing bit for bit."""

import json

import numpy as np
import pytest

import taichi_fish
from taichi_fish.model.loads import load_summary
from taichi_fish.model.simulation import BASE_COLUMNS
from taichi_fish.running.config import resolve
from taichi_fish.running.metrics import NAMES, TABLE_NAMES, RowTotals, run_metrics
from taichi_fish.running.runner import build, execute

T = np.linspace(0.0, 1.0, 11)
D = np.array([5, 4.5, 3.9, 3, 2.5, 1.9, 1.0, 1.5, 2.1, 3.5, 4.1])  # first within 2 at t = 0.5


def _traj(**cols):
    return {"t": T, "x": 3.0 * T, "y": 4.0 * T, **cols}


def test_arrival_metrics_of_a_known_trajectory():
    m = run_metrics(_traj(distance=D, power=2.0 * T), 0, 0, 0.0)
    assert m["reached"] == 1 and m["t_first_within_2"] == pytest.approx(0.5)
    # rows from t = 0.5 on: 1.9, 1.0, 1.5, 2.1, 3.5, 4.1
    assert m["frac_within_2_after_arrival"] == pytest.approx(3 / 6)
    assert m["frac_within_4_after_arrival"] == pytest.approx(5 / 6)
    # power 2t: the trapezoid is exact, work to t = 0.5 is 0.5^2
    assert m["work_to_arrival"] == pytest.approx(0.25, rel=1e-14)
    assert m["waypoints_reached"] is None and "waypoint_arrival_times" not in m


def test_arrival_metrics_without_arrival_or_loads():
    never = run_metrics(_traj(distance=D + 1.0, power=2.0 * T), 0, 0, 0.0)
    assert never["reached"] == 0 and never["frac_within_2"] == 0.0
    assert never["t_first_within_2"] is None and never["work_to_arrival"] is None
    assert never["frac_within_2_after_arrival"] is None and never["frac_within_4_after_arrival"] is None
    no_loads = run_metrics(_traj(distance=D), 0, 0, 0.0)
    assert no_loads["reached"] == 1 and no_loads["work_to_arrival"] is None
    at_start = run_metrics(_traj(distance=D - 3.5, power=2.0 * T), 0, 0, 0.0)  # 1.5 at t = 0
    assert at_start["work_to_arrival"] == 0.0 and at_start["frac_within_2_after_arrival"] == pytest.approx(
        np.mean(D - 3.5 < 2))
    open_loop = run_metrics(_traj(power=2.0 * T), 0, 0, 0.0)
    assert all(open_loop[k] is None for k in ("reached", "work_to_arrival", "frac_within_4_after_arrival"))


def test_waypoint_arrival_times_from_the_waypoint_column():
    wp = np.array([0, 0, 0, 1, 1, 1, 3, 3, 3, 3, 3], dtype=float)  # two reached between rows 5 and 6
    m = run_metrics(_traj(distance=D, waypoint=wp), 0, 0, 0.0, n_waypoints=4)
    assert m["waypoints_reached"] == 3
    assert m["waypoint_arrival_times"] == [T[3], T[6], T[6], None]
    none = run_metrics(_traj(distance=D, waypoint=0 * wp), 0, 0, 0.0, 2)
    assert none["waypoint_arrival_times"] == [None, None] and none["waypoints_reached"] == 0


def test_work_to_arrival_is_the_load_work_up_to_the_arrival_row():
    rng = np.random.default_rng(1)
    n, k = 40, 23  # first within 2 at row k
    traj = {"t": np.cumsum(rng.uniform(0.01, 0.02, n)), "x": rng.normal(size=n), "y": rng.normal(size=n),
            "theta": rng.normal(size=n), "zeta_y": rng.uniform(-0.3, 0.3, n), "power": rng.normal(0, 50, n),
            "distance": np.r_[rng.uniform(2.5, 9, k), rng.uniform(0, 5, n - k)]}
    traj["distance"][k] = 1.0
    upto = {c: v[:k + 1] for c, v in traj.items()}
    assert run_metrics(traj, 0, 0, 0.0)["work_to_arrival"] == load_summary(upto, 1.0, 0.74)["work"]


def test_streamed_rows_with_a_checkpoint_midway_give_the_whole_trajectory_metrics_bit_for_bit():
    rng = np.random.default_rng(7)
    n = 57
    extras = ["J", "distance", "waypoint", "Fx", "power"]
    names = list(BASE_COLUMNS) + ["residual"] + extras
    rows = rng.normal(size=(n, len(names)))
    ix = {c: i for i, c in enumerate(names)}
    rows[:, ix["t"]] = np.cumsum(rng.uniform(0.005, 0.01, n))
    rows[:, ix["distance"]] = np.abs(rng.normal(3.0, 2.0, n))
    rows[:, ix["waypoint"]] = np.minimum(np.arange(n) // 15, 3)
    rows[:, ix["zeta_y"]] = rng.uniform(-0.5, 0.5, n)
    whole = {c: rows[:, i] for c, i in ix.items()}
    expected = run_metrics(whole, 5, 2, 1.0, 4) | load_summary(whole, 1.0, 0.74)
    first = RowTotals(names, 1.0, 0.74)
    for row in rows[:30].tolist():
        first.add(row)
    resumed = RowTotals(names, 1.0, 0.74)  # a resumed run: the sums through a JSON checkpoint
    resumed.restore(json.loads(json.dumps(first.state())))
    for row in rows[30:].tolist():
        resumed.add(row)
    got = resumed.summary(5, 2, 1.0, 4)
    assert got.keys() == expected.keys() and set(TABLE_NAMES) <= set(got)
    assert json.dumps(got) == json.dumps(expected)  # every float to the bit (NaN-safe)
    assert got["waypoint_arrival_times"] == [rows[15, 0], rows[30, 0], rows[45, 0], None]


def test_a_streamed_run_and_an_in_memory_run_write_the_same_summary(tmp_path):
    cfg = resolve({"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0}, "integrator": {"dt": 0.005},
                   "mission": {"kind": "waypoints", "waypoints": [[4.0, 0.3], [3.0, -2.0]], "radius": 1.0},
                   "output": {"every": 0.01, "checkpoint_every": 0.1}, "run": {"t_end": 0.6}})
    assert execute(build(cfg), tmp_path / "o", progress=False, plot=False) == 0
    streamed = json.loads((tmp_path / "o" / "summary.json").read_text())
    in_memory = json.loads(json.dumps(taichi_fish.run(cfg).summary()))
    for s in (streamed, in_memory):  # the cost, not the result: snapshots add evaluations
        s.pop("wall_time_s"), s.pop("wall_s"), s.pop("pair_terms")
    assert streamed == in_memory
    assert streamed["reached"] == 1 and 0 < streamed["work_to_arrival"] < streamed["work"]
    assert set(NAMES) - {"wall_s"} <= set(streamed) and len(streamed["waypoint_arrival_times"]) == 2
