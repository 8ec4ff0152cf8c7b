"""Missions beyond one static source (steering/missions.py, docs/missions.md): waypoints switched
at a radius after accepted steps, a source moving at constant velocity, the Gaussian plume, their
config keys, and a killed waypoint run resumed bit for bit."""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

import taichi_fish
from taichi_fish.base import faults
from taichi_fish.base.errors import BadFileError, ConfigError
from taichi_fish.model.inputs import Pose
from taichi_fish.running import checkpoint
from taichi_fish.running.cli import main
from taichi_fish.running.config import dumps, resolve
from taichi_fish.running.runner import build, execute
from taichi_fish.steering.fields import GaussianField, PathField, QuadraticField
from taichi_fish.steering.missions import MovingSource, Waypoints
from taichi_fish.steering.seeking import make_seeking_gait

SEEK = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0}, "integrator": {"dt": 0.005}}
# the nose starts 0.78 from the first waypoint and comes within 0.5 of it at t ~ 0.31
WAYPOINTS = {**SEEK, "mission": {"kind": "waypoints", "waypoints": [[2.5, -0.3], [3.0, 0.0]],
                                 "radius": 0.5}}


def _nose(traj, p):
    return np.hypot(traj["sensor_x"] - p[0], traj["sensor_y"] - p[1])


# --- waypoints ----------------------------------------------------------------------------------


def test_waypoints_switch_at_the_radius_along_a_synthetic_path():
    """Nose positions marching along x: waypoint k becomes reached at the first position strictly
    within the radius, the field moves to the next one, and the last one stays active."""
    wp = Waypoints(QuadraticField(2.0, [0.0, 0.0]), [[5.0, 0.0], [5.0, 3.0]], radius=1.5)
    assert (wp.active, wp.columns()) == (0, {"waypoint": 0.0})
    for x, reached in [(0.0, 0), (3.4, 0), (3.5, 0), (3.6, 1), (6.0, 1)]:  # |x - 5| < 1.5 from 3.6
        wp.after_step(0.0, complex(x, 0.0))
        assert wp.reached == reached, x
    assert wp.field_at(0.0).target == 5 + 3j
    assert wp.field_at(0.0).value(5.0, 1.0) == QuadraticField(2.0, [5.0, 3.0]).value(5.0, 1.0)
    wp.after_step(0.0, complex(5.0, 1.6))  # 1.4 from the last: reached, and it stays active
    assert (wp.reached, wp.active, wp.field_at(9.0).target) == (2, 1, 5 + 3j)
    restored = Waypoints(QuadraticField(2.0, [0.0, 0.0]), [[5.0, 0.0], [5.0, 3.0]], radius=1.5)
    restored.restore(json.loads(json.dumps(wp.state())))
    assert restored.reached == 2


def test_waypoints_reached_together_when_the_next_is_also_within_the_radius():
    wp = Waypoints(QuadraticField(1.0, [0.0, 0.0]), [[1.0, 0.0], [1.5, 0.0], [9.0, 0.0]], radius=1.0)
    wp.after_step(0.0, complex(1.2, 0.0))
    assert wp.reached == 2


def test_seeking_gait_measures_the_active_waypoint_and_switches_only_after_a_step():
    cfg = resolve(WAYPOINTS)
    gait = make_seeking_gait(cfg)
    wp0, wp1 = (QuadraticField(cfg["field"]["q_r"], p) for p in cfg["mission"]["waypoints"])
    near = Pose(0.1, 0.0, complex(2.5 - gait.x_nose - 0.2, -0.3), 0.0)  # nose 0.2 from wp0
    fs = gait.sensor_position(near)
    # measuring (an RK stage) never switches; after_step (an accepted step) does
    assert gait.measure(near) == wp0.value(fs.real, fs.imag)
    assert gait.measure(near) == wp0.value(fs.real, fs.imag) and gait.mission.reached == 0
    gait.after_step(near)
    assert gait.measure(near) == wp1.value(fs.real, fs.imag)
    out = gait.outputs(near, np.zeros(3))
    assert out["waypoint"] == 1.0 and out["distance"] == float(wp1.distance(fs.real, fs.imag))


@pytest.fixture(scope="module")
def waypoint_run():
    """A real run with a row per step (the waypoint column and the field every stage read)."""
    cfg = resolve({**WAYPOINTS, "run": {"t_end": 0.4}})
    sim = build(cfg)
    seen: dict[int, set[int]] = {}
    field_at = sim.gait.mission.field_at

    def spy(t):
        seen.setdefault(sim.state.step, set()).add(sim.gait.mission.active)
        return field_at(t)

    sim.gait.mission.field_at = spy
    sim.run(cfg["run"]["t_end"])
    return cfg, sim, seen


def test_a_real_run_switches_at_the_radius_and_reports_the_arrival(waypoint_run):
    cfg, sim, seen = waypoint_run
    traj = sim.trajectory()
    (p0, p1), radius = cfg["mission"]["waypoints"], cfg["mission"]["radius"]
    d0, d1 = _nose(traj, p0), _nose(traj, p1)
    k = int(np.argmax(traj["waypoint"] >= 1))
    assert 0 < k < len(traj["t"]) and set(traj["waypoint"]) == {0.0, 1.0}
    # one row per step: the switch follows the first step that ends within the radius
    assert d0[k] < radius and (d0[:k] >= radius).all()
    assert np.array_equal(traj["distance"][:k], d0[:k]) and np.array_equal(traj["distance"][k:], d1[k:])
    # every RK stage of a step (and its shed) read the same waypoint
    assert all(len(active) == 1 for active in seen.values())
    summary = taichi_fish.running.runner.result_of(sim).summary()
    assert summary["waypoint_arrival_times"] == [traj["t"][k], None]
    assert summary["waypoints_reached"] == 1


# --- a moving source and the plume ---------------------------------------------------------------


@pytest.mark.parametrize("field", [QuadraticField(10.2, [10.0, 10.0]),
                                   GaussianField(50.0, [10.0, 10.0], 4.0)])
def test_a_moving_source_is_the_static_field_at_the_shifted_target(field):
    mission = MovingSource(field, [0.7, -1.3])
    x, y = np.array([0.5, 9.0, 12.25]), np.array([-2.0, 10.5, 3.0])
    for t in (0.0, 0.37, 4.0):
        shifted = _at(field, [10.0 + 0.7 * t, 10.0 - 1.3 * t])  # built afresh at p*(t)
        moved = mission.field_at(t)
        assert np.array_equal(moved(x, y), shifted(x, y)) and moved.value(1.5, 2.5) == shifted.value(1.5, 2.5)
        assert np.array_equal(moved.distance(x, y), shifted.distance(x, y))
    assert field.target == 10 + 10j  # the mission's field itself is not moved


def _at(field, target):
    p = {k: v for k, v in field.describe().items() if k != "kind"}
    return type(field)(**{**p, "target": target})


def test_a_moving_source_run_measures_each_stage_at_its_own_time():
    cfg = resolve({**SEEK, "mission": {"kind": "moving", "velocity": [-3.0, 2.0]},
                   "controller": {"noise_std": 0.5, "seed": 4}, "run": {"t_end": 0.1}})
    sim = build(cfg)
    calls = []
    measure = sim.gait.measure

    def spy(pose):
        J = measure(pose)
        calls.append((pose, J, sim.gait.sensor.current_noise))
        return J

    sim.gait.measure = spy
    sim.run(cfg["run"]["t_end"])
    assert len({pose.t for pose, _, _ in calls}) > 30  # stages at t, t + dt/2, t + dt
    for pose, J, noise in calls:
        fs = sim.gait.sensor_position(pose)
        static = QuadraticField(10.2, [10.0 - 3.0 * pose.t, 10.0 + 2.0 * pose.t])
        assert J == static.value(fs.real, fs.imag) + noise
    traj = sim.trajectory()
    target = (10.0 - 3.0 * traj["t"], 10.0 + 2.0 * traj["t"])
    d = np.hypot(traj["sensor_x"] - target[0], traj["sensor_y"] - target[1])
    assert np.array_equal(traj["distance"], d)


def test_the_gaussian_plume_is_a_seeking_target_with_a_distance():
    cfg = resolve({**SEEK, "field": {"kind": "gaussian", "peak": 50.0, "sigma": 6.0, "target": [8.0, 3.0]},
                   "run": {"t_end": 0.05}})
    traj = taichi_fish.run(cfg).trajectory
    d = _nose(traj, (8.0, 3.0))
    assert np.array_equal(traj["distance"], d)
    assert np.allclose(traj["J"], 50.0 * np.exp(-d ** 2 / 36.0), rtol=1e-13, atol=0)


def test_a_path_has_no_source_to_move():
    with pytest.raises(ValueError, match="field kind 'path' has no source to move"):
        PathField().with_target(1j)
    with pytest.raises(ValueError, match="mission.kind = 'moving' needs a field with a source"):
        MovingSource(PathField(), [1.0, 0.0])


# --- config -------------------------------------------------------------------------------------


@pytest.mark.parametrize("mission, extra, message", [
    ({"kind": "orbit"}, {}, "mission.kind = 'orbit' is not allowed; choose one of: static, waypoints"),
    ({"kind": "waypoints"}, {}, "mission.waypoints must hold at least one"),
    ({"kind": "waypoints", "waypoints": [[1.0, 2.0], [3.0]]}, {}, r"mission.waypoints\[1\] must be a list"),
    ({"kind": "waypoints", "waypoints": [[1.0, "x"]]}, {}, r"mission.waypoints\[0\]\[1\] must be a number"),
    ({"kind": "waypoints", "waypoints": 3.0}, {}, "mission.waypoints must be a list of"),
    ({"kind": "waypoints", "waypoints": [[1.0, 2.0]], "radius": 0.0}, {}, "mission.radius must be > 0"),
    ({"kind": "moving", "velocity": [1.0]}, {}, "mission.velocity must be a list of 2 numbers"),
    ({"waypoints": [[1.0, 2.0]]}, {}, "mission.waypoints is set but mission.kind = 'static'"),
    ({"velocity": [0.0, 1.0]}, {}, "mission.velocity is set but mission.kind = 'static'"),
    ({"kind": "moving", "velocity": [0.0, 1.0]}, {"gait": {"kind": "forward"}},
     "mission.kind = 'moving' needs gait.kind = 'source_seeking', got 'forward'"),
    ({"kind": "moving", "velocity": [0.0, 1.0]}, {"field": {"kind": "grid", "file": "j.npy"}},
     "mission.kind = 'moving' needs field.kind = 'quadratic' or 'gaussian'"),
    ({"speed": 1.0}, {}, "unknown key mission.speed"),
])
def test_bad_mission_keys_are_named(mission, extra, message):
    with pytest.raises(ConfigError, match=message):
        resolve({**SEEK, **extra, "mission": mission})


def test_a_bad_mission_key_exits_2_with_one_line(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[gait]\nkind = "source_seeking"\n[mission]\nkind = "waypoints"\n'
                   'waypoints = [[1, 2, 3]]\n')
    assert main(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any("mission.waypoints[0] must be a list of 2 numbers" in line for line in err), err
    assert not (tmp_path / "o" / "summary.json").exists()


def test_the_mission_round_trips_through_toml():
    cfg = resolve(WAYPOINTS)
    import tomllib

    assert resolve(tomllib.loads(dumps(cfg))) == cfg


# --- durability ---------------------------------------------------------------------------------

# 90 steps, a checkpoint every 35: the one at step 70 is after the switch (step ~63)
DURABLE = resolve({**WAYPOINTS, "controller": {"noise_std": 1.0, "seed": 5},
                   "output": {"checkpoint_every": 0.175, "snapshot_every": 0.1}, "run": {"t_end": 0.45}})


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_a_killed_waypoint_run_resumes_bit_identical(tmp_path, capsys):
    ref = tmp_path / "ref"
    assert execute(build(DURABLE), ref, progress=False, plot=False) == 0
    cfg = tmp_path / "c.toml"
    cfg.write_text(dumps(DURABLE))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "taichi_fish.running.cli", "run", str(cfg), "--out", str(out),
                        "--quiet", "--no-plot"], env={**os.environ, faults.ENV: "step:80:kill"},
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == -signal.SIGKILL, r.stderr
    ck = checkpoint.load(out / checkpoint.NAME)
    assert ck["step"] == 70 and ck["mission"] == {"kind": "waypoints", "reached": 1}
    assert main(["resume", str(out), "--quiet", "--no-plot"]) == 0, capsys.readouterr().err
    for name in ("trajectory.csv", "diagnostics.csv"):
        assert (ref / name).read_bytes() == (out / name).read_bytes(), name
    a, b = (json.loads((d / "summary.json").read_text()) for d in (ref, out))
    for s in (a, b):
        s.pop("wall_time_s"), s.pop("wall_s")
    assert a == b and a["waypoints_reached"] == 1


def test_a_waypoint_checkpoint_without_its_mission_state_is_refused(tmp_path):
    out = tmp_path / "o"
    assert execute(build(DURABLE), out, progress=False, plot=False) == 0
    path = out / checkpoint.NAME
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files if k not in ("magic", "format", "checksum", "mission")}
    np.savez(path, magic=np.asarray(checkpoint.MAGIC), format=np.asarray(checkpoint.FORMAT),
             checksum=np.asarray(checkpoint._digest(arrays)), **arrays)
    ck = checkpoint.load(path)  # still a valid checkpoint (as for a static source) ...
    assert "mission" not in ck
    with pytest.raises(BadFileError, match="holds no state of the config's mission.kind = 'waypoints'"):
        checkpoint.restore(build(DURABLE), ck)  # ... but not of this waypoint run


def test_a_checkpoint_whose_row_totals_lack_a_sum_is_refused(tmp_path):
    """An older release's checkpoint had no after-arrival counters: resuming it would count
    from zero and write a wrong summary, so it is refused, naming what is missing."""
    out = tmp_path / "o"
    assert execute(build(DURABLE), out, progress=False, plot=False) == 0
    ck = checkpoint.load(out / checkpoint.NAME)
    checkpoint.restore(build(DURABLE), ck)  # as written: accepted
    for key in ("n_after", "n_close_after", "work_to_arrival"):
        del ck["outputs"]["totals"]["metrics"][key]
    with pytest.raises(BadFileError, match="without n_after, n_close_after, work_to_arrival"):
        checkpoint.restore(build(DURABLE), ck)


def test_the_trajectory_figure_draws_the_waypoints_and_the_field_of_the_last_active_one(tmp_path,
                                                                                      monkeypatch):
    from taichi_fish.flow import plotting

    drawn = {}
    monkeypatch.setattr(plotting, "draw_mission", lambda ax, mission, t: drawn.update(mission=mission))
    cfg = resolve({**WAYPOINTS, "run": {"t_end": 0.4}})
    taichi_fish.run(cfg).save(tmp_path, plot=True)
    assert (tmp_path / "trajectory.png").stat().st_size > 0
    mission = drawn["mission"]
    assert mission.points == [2.5 - 0.3j, 3.0 + 0j] and mission.reached == 1  # from the waypoint column
    assert mission.field_at(0.4).target == 3.0 + 0j


def test_snapshot_images_draw_the_field_the_run_read_at_their_time(tmp_path, monkeypatch):
    """A moving source's J panel is centred where the source was at each snapshot; a waypoint
    run's on the waypoint active then (the trajectory's column)."""
    from taichi_fish.flow import render

    drawn = []
    monkeypatch.setattr(render, "draw_field_panel",
                        lambda ax, snap, sig, *a: drawn.append((snap.t, sig.target)))
    moving = resolve({**SEEK, "mission": {"kind": "moving", "velocity": [-3.0, 2.0]},
                      "output": {"snapshot_every": 0.1}, "run": {"t_end": 0.2}})
    waypoints = resolve({**WAYPOINTS, "output": {"snapshot_every": 0.1}, "run": {"t_end": 0.4}})
    for name, cfg in (("moving", moving), ("waypoints", waypoints)):
        assert execute(build(cfg), tmp_path / name, progress=False, plot=False) == 0
    render.render_run(tmp_path / "moving", tmp_path / "m.png", times=[0.1, 0.2])
    assert drawn == [(pytest.approx(0.1), complex(10.0 - 0.3, 10.0 + 0.2)),
                     (pytest.approx(0.2), complex(10.0 - 0.6, 10.0 + 0.4))]
    drawn.clear()
    render.render_run(tmp_path / "waypoints", tmp_path / "w.png", times=[0.1, 0.4])
    assert drawn == [(pytest.approx(0.1), 2.5 - 0.3j), (pytest.approx(0.4), 3.0 + 0j)]
