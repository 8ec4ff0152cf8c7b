"""Checkpoint/resume, signals, numerical faults, bad input, run metadata."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from taichi_fish.model import simulation
from taichi_fish.running.runner import build, execute, resume
from taichi_fish.steering.gaits import CallableGait

SEEK = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
        "controller": {"noise_std": 2.0, "seed": 7},
        "output": {"checkpoint_every": 0.02, "snapshot_every": 0.05, "every": 0.005},
        "run": {"t_end": 0.12}}


def test_resume_is_bit_identical(tmp_path, stop_at):
    a, b = tmp_path / "a", tmp_path / "b"
    assert execute(build(SEEK), a, progress=False, plot=False) == 0
    sim = build(SEEK)
    stop_at(sim, 53)  # between checkpoints: resume restarts from the final one at step 53
    assert execute(sim, b, progress=False, plot=False) == 130
    meta = json.loads((b / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["step"] == 53
    partial = np.loadtxt(b / "trajectory.csv", delimiter=",", skiprows=1)
    assert partial[-1, 0] == pytest.approx(0.053)
    sim2 = resume(b)
    assert sim2.state.step == 53
    assert execute(sim2, b, progress=False, plot=False, resumed=True) == 0
    assert (a / "trajectory.csv").read_bytes() == (b / "trajectory.csv").read_bytes()
    wa, wb = np.load(a / "wake.npz"), np.load(b / "wake.npz")
    for k in ("x", "y", "gamma", "t_shed"):
        assert np.array_equal(wa[k], wb[k]), k
    snaps_a = {p.name for p in (a / "snapshots").iterdir()}
    snaps_b = {p.name for p in (b / "snapshots").iterdir()}
    assert snaps_b - snaps_a == {"snap_000000053.npz"}  # the interrupted run's final state
    assert snaps_a <= snaps_b


def test_checkpoint_keeps_the_step_counters(tmp_path):
    """Refined, locally refined and merged counts survive a checkpoint (the summary of a
    resumed run counts the whole run)."""
    from taichi_fish.running import checkpoint

    sim = build(SEEK)
    sim.run(0.01)
    sim.n_refined, sim.n_local, sim.n_merged = 5, 3, 2
    checkpoint.save(tmp_path / checkpoint.NAME, sim)
    again = build(SEEK)
    checkpoint.restore(again, checkpoint.load(tmp_path / checkpoint.NAME))
    assert (again.n_refined, again.n_local, again.n_merged) == (5, 3, 2)
    assert again.state.step == sim.state.step


def test_meta_records_version_config_seed_platform(tmp_path):
    assert execute(build(SEEK), tmp_path, progress=False, plot=False) == 0
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["version"]
    assert meta["seed"] == 7 and meta["config"]["controller"]["noise_std"] == 2.0
    assert meta["platform"] and meta["taichi"].startswith("1.")


def test_nan_fault_stops_with_last_good_state(tmp_path, capsys):
    def psi(t, pose):
        return float("nan") if t > 0.0305 else 1.5 * np.cos(15 * t)

    sim = build({"run": {"t_end": 0.1}}, gait=CallableGait(psi))
    assert execute(sim, tmp_path, progress=False, plot=False) == 3
    err = capsys.readouterr().err
    assert "Psi" in err and "t = 0.03" in err and "taichi-fish resume" in err
    meta = json.loads((tmp_path / "meta.json").read_text())
    assert meta["status"] == "failed" and meta["step"] == 30
    ck = np.load(tmp_path / "checkpoint.npz")
    assert int(ck["step"]) == 30 and np.isfinite(ck["Z"]).all()
    rows = np.loadtxt(tmp_path / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.isfinite(rows).all() and rows[-1, 0] == pytest.approx(0.03)


def test_momentum_residual_fault(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(simulation, "RESIDUAL_TOLERANCE", -1.0)
    sim = build({"run": {"t_end": 0.01}})
    assert execute(sim, tmp_path, progress=False, plot=False) == 3
    assert "momentum-balance residual" in capsys.readouterr().err


def test_shape_out_of_range_is_a_fault_not_a_nan(tmp_path, capsys):
    sim = build({"run": {"t_end": 0.5}}, gait=CallableGait(lambda t, pose: 10.0))
    assert execute(sim, tmp_path, progress=False, plot=False) == 3
    assert "zeta_y" in capsys.readouterr().err
    assert json.loads((tmp_path / "meta.json").read_text())["status"] == "failed"


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigterm_writes_outputs_and_resume_finishes(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[run]\nt_end = 3.0\n[output]\ncheckpoint_every = 0.01\nsnapshot_every = 0\n")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    cmd = [sys.executable, "-m", "taichi_fish.running.cli"]
    proc = subprocess.Popen(cmd + ["run", str(cfg), "--out", str(out), "--quiet", "--no-plot"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    deadline = time.time() + 120
    while not (out / "checkpoint.npz").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "taichi-fish resume" in err
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "interrupted"
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert rows[-1, 0] < 3.0 and np.isfinite(rows).all()
    done = subprocess.run(cmd + ["resume", str(out), "--t-end", str(rows[-1, 0] + 0.02),
                                 "--quiet", "--no-plot"], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    rows2 = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert rows2[-1, 0] == pytest.approx(rows[-1, 0] + 0.02)
    assert np.array_equal(rows2[: len(rows) - 1], rows[:-1])


def test_resume_needs_a_run_directory(tmp_path, capsys):
    from taichi_fish.running.cli import main

    assert main(["resume", str(tmp_path)]) == 2
    assert "not a run directory" in capsys.readouterr().err


def test_cli_fault_exit_code_via_module(tmp_path):
    """The console entry point maps bad input to exit 2 without a traceback."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[integrator]\ndt = 0.003\n")
    r = subprocess.run([sys.executable, "-m", "taichi_fish.running.cli", "run", str(bad), "--out",
                        str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "whole multiple" in r.stderr and not (tmp_path / "o").exists()
    assert Path(bad).exists()
