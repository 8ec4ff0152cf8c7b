"""A run killed at any moment (SIGKILL: no handler runs) or stopped by
a full disk loses at most the steps since its last checkpoint, and ``resume`` then finishes it
with files identical, byte for byte, to an uninterrupted run; memory does not grow with time.

Kills and full disks are injected at named points by ``TAICHI_FISH_FAULT`` (base/faults.py).
"""

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from taichi_fish.base import faults
from taichi_fish.flow.snapshots import snapshot_files
from taichi_fish.running import checkpoint
from taichi_fish.running.cli import main
from taichi_fish.running.config import dumps, resolve
from taichi_fish.running.runner import build, execute

# 200 steps; checkpoints every 30 steps, snapshots every 50, one row per step (about 30 kB of
# trajectory.csv, so buffered rows reach the file between checkpoints).
CFG = resolve({"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
               "controller": {"noise_std": 2.0, "seed": 3},
               "output": {"checkpoint_every": 0.03, "snapshot_every": 0.05}, "run": {"t_end": 0.2}})


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "out"
    assert execute(build(CFG), out, progress=False, plot=False) == 0
    return out


def _assert_same_run(a, b):
    for name in ("trajectory.csv", "diagnostics.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    wa, wb = np.load(a / "wake.npz"), np.load(b / "wake.npz")
    for k in ("x", "y", "gamma", "t_shed"):
        assert np.array_equal(wa[k], wb[k]), k
    sa, sb = snapshot_files(a), snapshot_files(b)
    assert [p.name for p in sa] == [p.name for p in sb]
    for p, q in zip(sa, sb, strict=True):
        x, y = np.load(p), np.load(q)
        assert all(np.array_equal(x[k], y[k]) for k in x.files), p.name
    summary_a, summary_b = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    # wall clock and the pair terms evaluated (the work done: a resumed run repeats the steps
    # after its checkpoint): the fields that may differ
    for key in ("wall_time_s", "wall_s", "pair_terms"):
        summary_a.pop(key), summary_b.pop(key)
    assert summary_a == summary_b
    assert not list(b.glob(".*tmp*")) and not list((b / "snapshots").glob(".*tmp*"))


def _killed_run(tmp_path, fault):
    cfg = tmp_path / "c.toml"
    cfg.write_text(dumps(CFG))
    out = tmp_path / "out"
    env = {**os.environ, faults.ENV: fault}
    r = subprocess.run([sys.executable, "-m", "taichi_fish.running.cli", "run", str(cfg), "--out",
                        str(out), "--quiet", "--no-plot"], env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == -signal.SIGKILL, (r.returncode, r.stderr)
    return out


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("fault, checkpoint_step", [
    ("step:150:kill", 120),       # mid-step, 30 steps after a checkpoint
    ("checkpoint:3:kill", 60),    # inside the checkpoint write at step 90: the one at 60 is kept
    ("snapshot:3:kill", 90),      # inside the snapshot write at step 100
    ("table:3:kill", 30),         # flushing trajectory.csv for the checkpoint at step 60 (2 files each)
])
def test_hard_kill_then_resume_is_bit_identical(reference, tmp_path, capsys, fault, checkpoint_step):
    out = _killed_run(tmp_path, fault)
    assert checkpoint.load(out / checkpoint.NAME)["step"] == checkpoint_step
    # the killed run left rows past the checkpoint (buffered writes), maybe half a line
    ck = checkpoint.load(out / checkpoint.NAME)
    assert (out / "trajectory.csv").stat().st_size >= ck["outputs"]["trajectory.csv"][0]
    assert main(["resume", str(out), "--quiet", "--no-plot"]) == 0, capsys.readouterr().err
    _assert_same_run(reference, out)


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_resume_cuts_off_what_the_killed_run_wrote_past_its_checkpoint(reference, tmp_path, capsys):
    """Killed at step 150 (checkpoint at 120), resumed only to t = 0.125: the rows the killed
    run had written for steps 125-149 must be gone."""
    out = _killed_run(tmp_path, "step:150:kill")
    assert len((out / "trajectory.csv").read_bytes().splitlines()) > 127  # rows past 0.125 on disk
    assert main(["resume", str(out), "--t-end", "0.125", "--quiet", "--no-plot"]) == 0
    for name in ("trajectory.csv", "diagnostics.csv"):
        got = (out / name).read_bytes().splitlines()
        ref = (reference / name).read_bytes().splitlines()
        # header and rows at steps 0-124, then the final record at 0.125 (its noise sample is
        # that of step 124, so J differs from the longer run's row at step 125)
        assert len(got) == 127 and got[:126] == ref[:126], name
        assert got[-1].split(b",")[0] == b"0.125"


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_killed_before_the_first_checkpoint_says_so(tmp_path, capsys):
    out = _killed_run(tmp_path, "step:10:kill")
    assert main(["resume", str(out), "--quiet"]) == 2
    assert "no checkpoint at" in capsys.readouterr().err


@pytest.fixture
def fault(monkeypatch):
    def set_(spec):
        monkeypatch.setenv(faults.ENV, spec)
        faults.reset()
    yield set_
    monkeypatch.delenv(faults.ENV, raising=False)
    faults.reset()


@pytest.mark.parametrize("spec, file, checkpoint_step", [
    ("table:4:enospc", "diagnostics.csv", 30),
    ("checkpoint:3:enospc", "checkpoint.npz", 60),
    ("snapshot:2:enospc", "snap_000000050.npz", 30),
])
def test_disk_full_stops_clearly_and_resumes(reference, tmp_path, capsys, fault, spec, file,
                                             checkpoint_step):
    out = tmp_path / "out"
    fault(spec)
    assert execute(build(CFG), out, progress=False, plot=False) == 4
    err = capsys.readouterr().err
    assert "No space left on device" in err and file in err and "Traceback" not in err
    assert f"checkpoint at t = {checkpoint_step * 1e-3:.6g} is intact" in err
    assert f"taichi-fish resume {out}" in err
    assert checkpoint.load(out / checkpoint.NAME)["step"] == checkpoint_step
    assert json.loads((out / "meta.json").read_text())["status"] == "failed"
    assert not list(out.glob(".*tmp*")) and not list((out / "snapshots").glob(".*tmp*"))
    fault("")  # space is back
    assert main(["resume", str(out), "--quiet", "--no-plot"]) == 0, capsys.readouterr().err
    _assert_same_run(reference, out)


def test_disk_full_while_writing_the_final_outputs(reference, tmp_path, capsys, monkeypatch):
    """The last checkpoint is at t_end, but wake.npz was never written: resume writes it."""
    import errno

    from taichi_fish.running.result import Result

    out = tmp_path / "out"

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(out / "wake.npz"))

    with monkeypatch.context() as m:
        m.setattr(Result, "save", full)
        assert execute(build(CFG), out, progress=False, plot=False) == 4
    assert "wake.npz" in capsys.readouterr().err
    assert checkpoint.load(out / checkpoint.NAME)["step"] == 200
    assert not (out / "wake.npz").exists()
    assert main(["resume", str(out), "--quiet", "--no-plot"]) == 0, capsys.readouterr().err
    _assert_same_run(reference, out)


def test_tables_are_streamed_and_memory_does_not_hold_rows(tmp_path):
    """During a run no row stays in memory past its step, the tables grow on disk, each
    checkpoint holds no rows, and the streamed bytes equal Result.save's (numpy.savetxt)."""
    sim = build(CFG)
    seen = []
    orig = checkpoint.save

    def spy(path, s, outputs=None, **kw):
        seen.append((len(s.rows), (tmp_path / "o" / "trajectory.csv").stat().st_size, outputs))
        return orig(path, s, outputs, **kw)

    checkpoint.save, saved = spy, checkpoint.save
    try:
        assert execute(sim, tmp_path / "o", progress=False, plot=False) == 0
    finally:
        checkpoint.save = saved
    assert [n for n, _, _ in seen] == [0] * len(seen) and len(seen) == 200 // 30 + 1
    sizes = [size for _, size, _ in seen]
    assert sizes == sorted(sizes) and sizes[0] > 0  # flushed at each checkpoint, growing
    assert [o["trajectory.csv"][1] for _, _, o in seen][:3] == [30, 60, 90]  # rows 0..29 at step 30
    assert checkpoint.load(tmp_path / "o" / checkpoint.NAME)["rows"].size == 0
    import taichi_fish

    res = taichi_fish.run(CFG)  # in memory, written at the end by numpy.savetxt
    res.save(tmp_path / "mem", plot=False)
    for name in ("trajectory.csv", "diagnostics.csv"):
        assert (tmp_path / "o" / name).read_bytes() == (tmp_path / "mem" / name).read_bytes()


def test_rows_written_at_once_as_row_by_row(tmp_path):
    """Table.write_rows (one write per drain) writes the bytes, offsets, row counts and
    the position before the last row that row-by-row writes give."""
    from taichi_fish.running.outputs import Table

    rows = [[0.1 * i, 1.0 / (i + 3), -2.5e-7 * i, float(i)] for i in range(7)]
    one, batch = Table(tmp_path / "one.csv"), Table(tmp_path / "batch.csv")
    for chunk in (rows[:1], rows[1:5], rows[5:]):
        for row in chunk:
            one.write("a,b,c,d", row)
        batch.write_rows("a,b,c,d", chunk)
        assert (one.offset, one.rows, one._before) == (batch.offset, batch.rows, batch._before)
    one.close()
    batch.close()
    assert (tmp_path / "one.csv").read_bytes() == (tmp_path / "batch.csv").read_bytes()
