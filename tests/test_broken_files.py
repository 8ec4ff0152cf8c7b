"""Every broken input file gets a clear error naming it (exit 2, no traceback).

Random truncations and byte flips of real checkpoint and snapshot files either load exactly
what was written or are refused with a BadFileError naming the file; never another exception.
"""

import io
import shutil

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taichi_fish.base.errors import BadFileError
from taichi_fish.flow.snapshots import Snapshot, snapshot_files
from taichi_fish.running import checkpoint
from taichi_fish.running.cli import main
from taichi_fish.running.runner import build, execute

CFG = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
       "output": {"checkpoint_every": 0.02, "snapshot_every": 0.02}, "run": {"t_end": 0.06}}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out"
    assert execute(build(CFG), out, progress=False, plot=False) == 0
    return out


@pytest.fixture
def copy(run_dir, tmp_path):
    dst = tmp_path / "copy"
    shutil.copytree(run_dir, dst)
    return dst


def _same(a, b):
    return a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k]) if isinstance(a[k], np.ndarray) else a[k] == b[k]
        for k in a if k != "path")


def _mutations():
    """(kind, position fraction, xor mask)."""
    return st.tuples(st.sampled_from(["truncate", "flip"]), st.floats(0, 1, exclude_max=True),
                     st.integers(1, 255))


def _mutate(raw: bytes, m) -> bytes:
    kind, frac, mask = m
    i = int(frac * len(raw))
    if kind == "truncate":
        return raw[:i]
    b = bytearray(raw)
    b[i] ^= mask
    return bytes(b)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m=_mutations())
def test_damaged_checkpoint_is_refused_or_intact(run_dir, tmp_path, m):
    raw = (run_dir / checkpoint.NAME).read_bytes()
    good = checkpoint.load(run_dir / checkpoint.NAME)
    path = tmp_path / "broken" / checkpoint.NAME
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(_mutate(raw, m))
    try:
        got = checkpoint.load(path)
    except BadFileError as exc:
        assert str(path) in str(exc)
        return
    assert _same(got, good), m  # a flip the file does not depend on (e.g. a zip timestamp)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m=_mutations())
def test_damaged_snapshot_is_refused_or_intact(run_dir, tmp_path, m):
    src = snapshot_files(run_dir)[-1]
    good = Snapshot.load(src)
    path = tmp_path / "broken" / src.name
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(_mutate(src.read_bytes(), m))
    try:
        got = Snapshot.load(path)
    except BadFileError as exc:
        assert str(path) in str(exc)
        return
    for k in ("t", "theta", "z0", "zeta_y", "Omega", "U", "V", "Psi", "step", "n_shed"):
        assert getattr(got, k) == getattr(good, k), (k, m)
    for k in ("Z", "gamma", "t_shed", "ctrl"):
        assert np.array_equal(getattr(got, k), getattr(good, k)), (k, m)


def _cli(args, capsys):
    code = main(args)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


def test_truncated_checkpoint_resume_exit_2(copy, capsys):
    ck = copy / checkpoint.NAME
    ck.write_bytes(ck.read_bytes()[:100])
    code, err = _cli(["resume", str(copy), "--t-end", "0.1", "--quiet"], capsys)
    assert code == 2 and str(ck) in err and "truncated or damaged" in err


def test_foreign_and_old_checkpoints(copy, capsys):
    ck = copy / checkpoint.NAME
    with open(ck, "wb") as f:
        np.savez(f, a=np.arange(3))
    code, err = _cli(["resume", str(copy), "--t-end", "0.1", "--quiet"], capsys)
    assert code == 2 and "is not a taichi-fish checkpoint" in err
    with open(ck, "wb") as f:  # the older layout: format 1, no magic, rows inside
        np.savez_compressed(f, format=1, step=3, rows=np.zeros((3, 10)))
    code, err = _cli(["resume", str(copy), "--t-end", "0.1", "--quiet"], capsys)
    assert code == 2 and "checkpoint of format 1" in err and str(ck) in err
    ck.write_text("not even a zip")
    code, err = _cli(["resume", str(copy), "--t-end", "0.1", "--quiet"], capsys)
    assert code == 2 and str(ck) in err


def test_checkpoint_with_changed_contents_fails_its_checksum(copy):
    d = dict(np.load(copy / checkpoint.NAME))
    d["Z"] = d["Z"] + 1e-12
    buf = io.BytesIO()
    np.savez_compressed(buf, **d)
    (copy / checkpoint.NAME).write_bytes(buf.getvalue())
    with pytest.raises(BadFileError, match="checksum"):
        checkpoint.load(copy / checkpoint.NAME)


@pytest.mark.parametrize("damage", ["short", "edited"])
def test_streamed_table_that_no_longer_matches_the_checkpoint(copy, capsys, damage):
    traj = copy / "trajectory.csv"
    text = traj.read_bytes()
    traj.write_bytes(text[:200] if damage == "short" else text.replace(b"\n", b"\n\n", 3))
    code, err = _cli(["resume", str(copy), "--t-end", "0.1", "--quiet"], capsys)
    assert code == 2 and str(traj) in err and "cannot be resumed" in err


def test_render_of_a_broken_snapshot_exit_2(copy, capsys):
    snap = snapshot_files(copy)[-1]
    snap.write_bytes(snap.read_bytes()[: len(snap.read_bytes()) // 2])
    code, err = _cli(["render", str(copy), "--out", str(copy / "p.png")], capsys)
    assert code == 2 and str(snap) in err
    snap.write_bytes(b"")
    code, err = _cli(["animate", str(copy), "--out", str(copy / "a.gif"), "--quiet"], capsys)
    assert code == 2 and str(snap) in err
    assert not (copy / "p.png").exists() and not (copy / "a.gif").exists()


def test_render_with_a_config_that_is_not_utf8(copy, capsys):
    (copy / "config.toml").write_bytes(b"[run]\narch = \"cpu\" # \xff\n")
    code, err = _cli(["render", str(copy), "--out", str(copy / "p.png")], capsys)
    assert code == 2 and "config.toml" in err and "UTF-8" in err


@pytest.mark.parametrize("values, words", [(np.zeros((3, 1)), "at least 2 x 2"),
                                           (np.zeros(4), "2-D array"),
                                           (np.array([[0.0, 1.0], [np.nan, 2.0]]), "non-finite")])
def test_grid_field_file_named_in_the_error(tmp_path, capsys, values, words):
    np.save(tmp_path / "J.npy", values)
    cfg = tmp_path / "c.toml"
    cfg.write_text('[gait]\nkind = "source_seeking"\na = 0.3\n[field]\nkind = "grid"\nfile = "J.npy"\n'
                   "extent = [0.0, 1.0, 0.0, 1.0]\n[run]\nt_end = 0.01\n")
    code, err = _cli(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet"], capsys)
    assert code == 2 and words in err and str(tmp_path / "J.npy") in err
    assert not (tmp_path / "o").exists()
