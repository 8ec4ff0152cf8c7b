"""Parameter sweeps and ensembles on Dask, with real worker processes (no mocks).

Every Dask process listens on 127.0.0.1 only. Runs are tiny (t_end 0.1 s of the Fig. 4
scenario at dt = 0.005) except where a run must last long enough to be killed or interrupted.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import taichi_fish
from taichi_fish.running import config as config_mod
from taichi_fish.running.cli import main
from taichi_fish.running.metrics import TABLE_NAMES as METRICS
from taichi_fish.running.sweep import load_sweep, run_sweep

ROOT = Path(__file__).resolve().parents[1]
SEEKING = ROOT / "scenarios" / "source_seeking.toml"

SMALL = f"""
base = "{SEEKING}"
[set]
"run.t_end" = 0.1
"output.every" = 0.005
[grid]
"start.theta" = [0.0, 2.0]
"wake.blob" = [0.0, 0.1]
"""


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory):
    """The SMALL sweep on a 2-process LocalCluster, run once for the module."""
    d = tmp_path_factory.mktemp("local")
    sweep_file = _write(d / "small.toml", SMALL)
    code = main(["sweep", str(sweep_file), "--out", str(d / "out"), "--workers", "2", "--quiet"])
    return sweep_file, d / "out", code


def test_local_cluster_sweep_writes_every_output(local_sweep):
    sweep_file, out, code = local_sweep
    assert code == 0
    table = taichi_fish.sweep.load(out)
    assert isinstance(table, pd.DataFrame)
    assert list(table.columns) == (["run", "start.theta", "wake.blob", "status", "error"]
                                   + list(METRICS))
    assert list(table["run"]) == ["r0000", "r0001", "r0002", "r0003"]  # grid order, stable ids
    assert list(table["start.theta"]) == [0.0, 0.0, 2.0, 2.0]
    assert list(table["wake.blob"]) == [0.0, 0.1, 0.0, 0.1]
    assert set(table["status"]) == {"complete"} and set(table["error"]) == {""}
    for row in table.itertuples():
        run_dir = out / "runs" / row.run
        assert {p.name for p in run_dir.iterdir()} == {"trajectory.csv", "summary.json",
                                                      "config.toml", "wake.npz"}
        summary = json.loads((run_dir / "summary.json").read_text())
        cfg = config_mod.load(run_dir / "config.toml")
        assert cfg["start"]["theta"] == row._2 and cfg["wake"]["blob"] == row._3
        assert cfg["run"]["t_end"] == 0.1
        for m in METRICS:  # the table holds each run's own summary metrics
            s, t = summary[m], getattr(row, m)
            assert (s is None and math.isnan(t)) or s == pytest.approx(t, rel=1e-12), m
        assert summary["n_vortices"] == 20 and summary["path_length"] > 0
    # the heading changes the run: the start pose reaches the simulation
    assert table["final_distance"][0] != table["final_distance"][2]
    assert (out / "sweep.png").stat().st_size > 10_000
    assert load_sweep(out / "sweep.toml").dumps() == (out / "sweep.toml").read_text()


def test_sweep_run_is_bit_identical_to_taichi_fish_run(local_sweep, tmp_path):
    _, out, _ = local_sweep
    run_dir = out / "runs" / "r0003"
    result = taichi_fish.run(run_dir / "config.toml")
    result.save(tmp_path, plot=False)
    assert (tmp_path / "trajectory.csv").read_bytes() == (run_dir / "trajectory.csv").read_bytes()
    wake = np.load(run_dir / "wake.npz")
    assert np.array_equal(wake["x"], result.wake_Z.real) and np.array_equal(wake["y"], result.wake_Z.imag)
    assert np.array_equal(wake["gamma"], result.wake_gamma)


def test_dask_scheduler_and_worker_subprocesses(local_sweep, tmp_path):
    """The same sweep on a `dask scheduler` + `dask worker` cluster gives the same files."""
    sweep_file, local_out, _ = local_sweep
    def dask(command: str) -> list[str]:  # `dask scheduler` / `dask worker`, this interpreter's
        return [sys.executable, "-m", f"distributed.cli.dask_{command}"]

    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen(dask("scheduler") + ["--host", "127.0.0.1", "--port", "0",
                                      "--no-dashboard", "--scheduler-file", str(sched_file)],
                              env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        assert sched_file.exists(), "dask scheduler did not start"
        assert json.loads(sched_file.read_text())["address"].startswith("tcp://127.0.0.1:")
        procs.append(subprocess.Popen(dask("worker") + ["--scheduler-file", str(sched_file),
                                              "--nthreads", "1", "--host", "127.0.0.1",
                                              "--no-dashboard", "--no-nanny"],
                                      env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        out = tmp_path / "out"
        # the scheduler file here; run_sweep(scheduler=<tcp address>) in the SIGKILL test
        code = subprocess.run([sys.executable, "-m", "taichi_fish.running.cli", "sweep", str(sweep_file),
                               "--out", str(out), "--scheduler", str(sched_file), "--quiet"],
                              env=_env(), capture_output=True, text=True, timeout=240)
        assert code.returncode == 0, code.stderr
        for run in ("r0000", "r0001", "r0002", "r0003"):
            for name in ("trajectory.csv", "config.toml"):
                assert ((out / "runs" / run / name).read_bytes()
                        == (local_out / "runs" / run / name).read_bytes()), (run, name)
        assert set(taichi_fish.sweep.load(out)["status"]) == {"complete"}
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


def _taichi_setup() -> tuple[int | None, str | None]:
    from taichi_fish.base import backend

    return backend._cpu_threads, backend.current_arch()


@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")
def test_worker_killed_mid_run_restarts_the_run(tmp_path):
    from distributed import Client, LocalCluster

    sweep_file = _write(tmp_path / "kill.toml", f"""
base = "{SEEKING}"
[set]
"run.t_end" = 1.5
[grid]
"start.theta" = [0.0, 1.0, 2.0]
""")
    sweep = load_sweep(sweep_file)
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None)
    killed: list[tuple[int, list[str]]] = []

    def killer() -> None:
        with Client(cluster.scheduler_address) as client:
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                busy = {w: keys for w, keys in client.processing().items()
                        if any("taichi-fish-r" in str(k) for k in keys)}
                if busy:
                    worker, keys = next(iter(busy.items()))
                    time.sleep(1.0)  # well into the run (Taichi started, steps going)
                    pid = client.run(os.getpid, workers=[worker])[worker]
                    os.kill(pid, signal.SIGKILL)
                    killed.append((pid, [str(k) for k in keys]))
                    return
                time.sleep(0.05)

    thread = threading.Thread(target=killer)
    try:
        thread.start()
        code = run_sweep(sweep, tmp_path / "out", scheduler=cluster.scheduler_address,
                         progress=False, plot=False)
        thread.join()
        with Client(cluster.scheduler_address) as client:  # what each worker process set up
            # the killed worker's restart may still be registering when the sweep ends (a
            # 1.5 s run can finish first): wait for it, so that its setup is read too
            client.wait_for_workers(2, timeout=60)
            setup = client.run(_taichi_setup)
    finally:
        cluster.close()
    assert killed, "no worker was seen running a task"
    # Taichi's CPU threads capped at cores / workers in every worker, the restarted one too
    expected = max(1, (os.cpu_count() or 1) // 2)
    assert len(setup) == 2 and {threads for threads, _ in setup.values()} == {expected}
    assert "cpu" in {arch for _, arch in setup.values()}  # Taichi started once, in the process
    pid, keys = killed[0]
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
    assert code == 0
    table = taichi_fish.sweep.load(tmp_path / "out")
    assert list(table["status"]) == ["complete"] * 3
    # the killed run was restarted from t = 0 on another worker and finished
    killed_run = keys[0].split("-")[2]
    summary = json.loads((tmp_path / "out" / "runs" / killed_run / "summary.json").read_text())
    assert summary["t_end"] == pytest.approx(1.5)


def test_interrupt_then_resume(tmp_path):
    # runs long enough that the sweep is still going when the first one's summary appears (at
    # 0.4 s simulated all five could finish before the signal arrived once the host path got fast)
    sweep_file = _write(tmp_path / "int.toml", f"""
base = "{SEEKING}"
[set]
"run.t_end" = 1.5
[grid]
"start.theta" = [0.0, 1.0, 2.0, 3.0, 4.0]
""")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "taichi_fish.running.cli", "sweep", str(sweep_file), "--out", str(out),
           "--workers", "1", "--quiet"]
    proc = subprocess.Popen(cmd, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = out / "runs" / "r0000" / "summary.json"
    deadline = time.monotonic() + 120
    while not first.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    assert first.exists(), proc.communicate()[1]
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    done = taichi_fish.sweep.load(out)
    assert 1 <= len(done) < 5 and set(done["status"]) == {"complete"}
    assert "--resume" in err
    stamps = {r: (out / "runs" / r / "trajectory.csv").stat().st_mtime_ns for r in done["run"]}
    # without --resume or --force the directory is refused
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 2
    res = subprocess.run(cmd + ["--resume"], env=_env(), capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    table = taichi_fish.sweep.load(out)
    assert list(table["run"]) == [f"r{i:04d}" for i in range(5)]
    assert set(table["status"]) == {"complete"}
    for r, stamp in stamps.items():  # finished runs were skipped, not redone
        assert (out / "runs" / r / "trajectory.csv").stat().st_mtime_ns == stamp


def test_fault_and_failed_runs_do_not_stop_the_sweep(tmp_path):
    corrupt = tmp_path / "corrupt.npy"
    corrupt.write_text("not an array")
    # run 0 is healthy; run 1 faults at once (RK4 overshoots |zeta_y| < r_c at this dt and
    # omega); run 2 raises on the worker (its field file is not an array)
    sweep_file = _write(tmp_path / "faults.toml", f"""
[set]
"run.t_end" = 0.1
"field.extent" = [-5.0, 5.0, -5.0, 5.0]
[zip]
"gait.kind" = ["forward", "forward", "source_seeking"]
"gait.a" = [0.1, 0.99, 0.3]
"gait.omega" = [15.0, 2000.0, 20.0]
"integrator.dt" = [0.005, 0.05, 0.005]
"shedding.interval" = [0.005, 0.05, 0.005]
"field.kind" = ["quadratic", "quadratic", "grid"]
"field.file" = ["", "", "{corrupt}"]
""")
    out = tmp_path / "out"
    code = main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1", "--quiet"])
    assert code == 1  # a failed run: the exit status says so, after the whole sweep
    table = taichi_fish.sweep.load(out)
    assert list(table["status"]) == ["complete", "fault", "failed"]
    assert "zeta_y" in table["error"][1]
    assert "corrupt.npy" in table["error"][2] or "array" in table["error"][2]
    fault_dir = out / "runs" / "r0001"
    assert (fault_dir / "trajectory.csv").is_file() and (fault_dir / "wake.npz").is_file()
    assert json.loads((fault_dir / "summary.json").read_text())["status"] == "fault"
    failed = json.loads((out / "runs" / "r0002" / "summary.json").read_text())
    assert failed["status"] == "failed" and failed["error"]
    assert (out / "runs" / "r0002" / "config.toml").is_file()
    # --resume keeps the complete and the faulted run and retries only the failed one
    stamp = (out / "runs" / "r0001" / "summary.json").stat().st_mtime_ns
    assert main(["sweep", str(sweep_file), "--out", str(out), "--workers", "1", "--quiet",
                 "--resume"]) == 1
    assert (out / "runs" / "r0001" / "summary.json").stat().st_mtime_ns == stamp


BAD = {
    "unknown top-level key": ("bogus = 1\n", "bogus"),
    "unknown config key in [grid]": ('[grid]\n"start.phi" = [0.0, 1.0]\n', "start.phi"),
    "unknown section in [set]": ('[set]\n"begin.x" = 1.0\n', "[begin]"),
    "key without a section": ('[set]\n"t_end" = 1.0\n', "t_end"),
    "empty list": ('[grid]\n"start.theta" = []\n', "start.theta"),
    "not a list": ('[grid]\n"start.theta" = 1.0\n', "start.theta"),
    "value out of range in one combination": ('[grid]\n"start.theta" = [0.0, 1.0]\n'
                                              '"wake.blob" = [0.0, -0.1]\n', "wake.blob"),
    "wrong type": ('[grid]\n"start.x" = [0.0, "left"]\n', "start.x"),
    "cross-key rule in a combination": ('[zip]\n"gait.a" = [0.3, 0.8]\n'
                                        '"controller.beta_max" = [0.25, 0.25]\n',
                                        "gait.a + controller.beta_max"),
    "unequal zip lengths": ('[zip]\n"start.x" = [0.0, 1.0]\n"start.y" = [0.0]\n', "start.y: 1"),
    "key in two tables": ('[set]\n"start.x" = 1.0\n[grid]\n"start.x" = [0.0]\n', "start.x"),
    "missing base": ('base = "nowhere.toml"\n', "nowhere.toml"),
    "repeats not swept": ('repeats = ["controller.seed"]\n', "repeats"),
    "not TOML": ("[grid\n", "not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_file_is_refused_before_anything_starts(case, tmp_path, capsys):
    text, named = BAD[case]
    head = "" if "base" in text else f'base = "{SEEKING}"\n'
    sweep_file = _write(tmp_path / "bad.toml", head + text)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep_file), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
    assert not out.exists()  # nothing started, nothing written


def test_start_pose_turns_and_moves_a_forward_run():
    """A forward run started at (x, y, theta) is the default run rotated by theta and shifted."""
    base = {"gait": {"kind": "forward", "a": 0.2, "omega": 20.0}, "integrator": {"dt": 0.005},
            "run": {"t_end": 0.2}}
    ref = taichi_fish.run(base)
    x0, y0, th = 2.0, -1.0, 1.1
    moved = taichi_fish.run({**base, "start": {"x": x0, "y": y0, "theta": th}})
    z_ref = (ref.x + 1j * ref.y) * np.exp(1j * th) + complex(x0, y0)
    np.testing.assert_allclose(moved.x + 1j * moved.y, z_ref, atol=1e-10)
    np.testing.assert_allclose(moved.theta, ref.theta + th, atol=1e-10)
    np.testing.assert_allclose(moved.wake_Z, ref.wake_Z * np.exp(1j * th) + complex(x0, y0), atol=1e-10)


def test_start_keys_are_validated():
    with pytest.raises(taichi_fish.ConfigError, match="start.theta must be a number"):
        config_mod.resolve({"start": {"theta": "north"}})
    with pytest.raises(taichi_fish.ConfigError, match="start.x must be finite"):
        config_mod.resolve({"start": {"x": float("inf")}})


def test_metrics_of_a_known_trajectory():
    from taichi_fish.running.metrics import run_metrics

    t = np.linspace(0.0, 1.0, 11)
    x, y = 3.0 * t, 4.0 * t  # straight line, speed 5
    d = np.array([5, 4.5, 3.9, 3, 2.5, 1.9, 1.0, 1.5, 2.1, 3.5, 4.1])
    m = run_metrics({"t": t, "x": x, "y": y, "distance": d}, 7, 2, 1.5)
    assert m["path_length"] == pytest.approx(5.0) and m["mean_speed"] == pytest.approx(5.0)
    assert m["final_distance"] == 4.1 and m["min_distance"] == 1.0
    assert m["t_first_within_2"] == pytest.approx(0.5)
    assert m["frac_within_2"] == pytest.approx(3 / 11) and m["frac_within_4"] == pytest.approx(8 / 11)
    assert (m["n_vortices"], m["n_refined_steps"], m["wall_s"]) == (7, 2, 1.5)
    open_loop = run_metrics({"t": t, "x": x, "y": y}, 0, 0, 0.0)
    assert open_loop["final_distance"] is None and open_loop["t_first_within_2"] is None


def test_interrupt_keeps_a_run_written_before_its_row(tmp_path, monkeypatch):
    """Ctrl-C that lands after a run's files are on disk but before the client kept its row:
    runs.csv still lists it (the interrupt's table takes every finished run directory)."""
    from taichi_fish.running import sweep as sweep_mod
    from taichi_fish.running.sweep_worker import run_on_worker

    sweep = load_sweep(_write(tmp_path / "s.toml", SMALL))

    def interrupted(todo, out, rows, *args):
        first = todo[0]
        sweep_mod._save_run(out / "runs" / first.run, first, run_on_worker(first.config, False))
        raise KeyboardInterrupt  # before rows[first.run] is set

    monkeypatch.setattr(sweep_mod, "_run_all", interrupted)
    code = run_sweep(sweep, tmp_path / "out", progress=False)
    assert code == sweep_mod.EXIT_SIGINT
    table = taichi_fish.sweep.load(tmp_path / "out")
    assert list(table["run"]) == [sweep.runs[0].run] and list(table["status"]) == ["complete"]
