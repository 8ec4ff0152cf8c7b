"""Figures and animations of psi (paper Figs. 3-6): sizes, panels, CLI errors."""

import argparse
import shutil

import numpy as np
import pytest
from PIL import Image

from taichi_fish.flow.render import (
    RenderOptions,
    RunInfo,
    add_render_commands,
    animate_run,
    auto_extent,
    parse_extent,
    render_run,
)
from taichi_fish.flow.snapshots import Snapshot, SnapshotRecorder
from taichi_fish.running import config as config_mod
from taichi_fish.running.config import ConfigError
from taichi_fish.running.runner import build, result_of


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A short real run with snapshots every 10 steps, saved like `taichi-fish run` does."""
    out = tmp_path_factory.mktemp("run")
    sim = build({"run": {"t_end": 0.05}})
    rec = SnapshotRecorder(out, 10)
    rec(sim)
    sim.run(0.05, rec)
    rec.finish(sim)
    result_of(sim).save(out, plot=False)
    return out


def seeking_copy(run_dir, tmp_path, gait_kind, field):
    """The same run folder relabelled as a seeking run (only the figures read the label)."""
    d = tmp_path / gait_kind
    shutil.copytree(run_dir, d)
    cfg = config_mod.load(d / "config.toml")
    cfg["gait"]["kind"] = gait_kind
    cfg["gait"]["a"] = 0.3
    cfg["field"].update(field)
    (d / "config.toml").write_text(config_mod.dumps(cfg))
    return d


def cli(argv):
    p = argparse.ArgumentParser(prog="taichi-fish")
    sub = p.add_subparsers(dest="command", required=True)
    add_render_commands(sub)
    args = p.parse_args(argv)
    return args.func(args)


def png_size(path):
    with Image.open(path) as im:
        assert im.format == "PNG"
        return im.size


def test_render_has_requested_pixel_size(run_dir, tmp_path):
    out = render_run(run_dir, tmp_path / "a.png", [0.02],
                     RenderOptions(nx=60, width=333, height=251))
    assert png_size(out) == (333, 251)
    # two times: one image, one row per time, still the requested size
    out = render_run(run_dir, tmp_path / "b.png", [0.0, 0.05],
                     RenderOptions(nx=40, width=300, height=500))
    assert png_size(out) == (300, 500)


def test_render_cli_defaults_and_options(run_dir, tmp_path):
    assert cli(["render", str(run_dir), "--nx", "50", "--out", str(tmp_path / "c.png"),
                "--extent=-4,2,-2,2", "--vmax", "0.2", "--width", "200", "--height", "160"]) == 0
    assert png_size(tmp_path / "c.png") == (200, 160)
    assert cli(["render", str(run_dir), "--nx", "30", "--t", "0.03,0.01"]) == 0
    assert (run_dir / "psi.png").is_file()
    assert not [p for p in run_dir.iterdir() if p.name.startswith(".")]  # atomic: no leftovers


@pytest.mark.parametrize("gait_kind, field", [
    ("source_seeking", {"kind": "quadratic", "target": [5.0, 5.0]}),
    ("path_following", {"kind": "path"}),
])
def test_seeking_run_gets_the_field_panel(run_dir, tmp_path, gait_kind, field):
    d = seeking_copy(run_dir, tmp_path, gait_kind, field)
    info = RunInfo.load(d)
    assert info.seeking and info.signal_field() is not None
    out = render_run(d, tmp_path / "s.png", [0.05],
                     RenderOptions(nx=40, width=500, height=220))
    assert png_size(out) == (500, 220)
    with Image.open(out) as im:  # the right half holds the J panel: grey levels, not white
        right = np.asarray(im.convert("L"))[:, 300:]
    assert right.std() > 5


def test_animation_gif(run_dir, tmp_path):
    out = animate_run(run_dir, tmp_path / "a.gif", RenderOptions(nx=30, width=160, height=120),
                      fps=5, every=2, progress=False)
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.size == (160, 120)
        assert im.n_frames == 3  # steps 0, 20, 40 of 0, 10, ..., 50


def test_mp4_without_ffmpeg_says_what_to_install(run_dir, tmp_path):
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        with pytest.raises(ConfigError, match="pip install imageio-ffmpeg"):
            animate_run(run_dir, tmp_path / "a.mp4", RenderOptions(nx=20), progress=False)
    else:
        pytest.skip("imageio-ffmpeg is installed")


@pytest.mark.parametrize("argv, match", [
    (["render", "{run}", "--nx", "0"], "--nx must be a positive integer"),
    (["render", "{run}", "--ny", "-3"], "--ny must be a positive integer"),
    (["render", "{run}", "--extent", "1,2,3"], "--extent must be xmin,xmax,ymin,ymax"),
    (["render", "{run}", "--extent", "0,1,a,2"], "--extent must be xmin,xmax,ymin,ymax"),
    (["render", "{run}", "--extent", "1,0,0,1"], "--extent needs xmin < xmax"),
    (["render", "{run}", "--vmax", "0"], "--vmax must be a positive number"),
    (["render", "{run}", "--width", "0"], "--width must be a positive integer"),
    (["render", "{run}", "--t", "9.0"], r"--t 9 is outside the run's snapshots \(t from 0 to "),
    (["render", "{run}", "--t", "-1"], "--t -1 is outside"),
    (["render", "{run}", "--t", "x,1"], "--t must be a comma-separated list"),
    (["render", "{run}", "--out", "{tmp}/fig.xyz"], "--out .*must end in one of"),
    (["render", "{empty}"], "no snapshots in .*snapshot_every"),
    (["render", "{tmp}/missing"], "does not exist"),
    (["render", "{run}", "--arch", "abacus"], "--arch"),
    (["animate", "{run}", "--out", "{tmp}/a.avi"], r"--out .*must end in one of \.gif, \.mp4"),
    (["animate", "{run}", "--out", "{tmp}/a.gif", "--fps", "0"], "--fps must be a positive"),
    (["animate", "{run}", "--out", "{tmp}/a.gif", "--every", "0"], "--every must be a positive"),
])
def test_bad_options_raise_config_error_naming_the_option(run_dir, tmp_path, argv, match):
    empty = tmp_path / "empty"
    empty.mkdir()
    argv = [a.format(run=run_dir, tmp=tmp_path, empty=empty) for a in argv]
    with pytest.raises(ConfigError, match=match):
        cli(argv)


def test_parse_extent_and_auto_extent(run_dir):
    assert parse_extent("-1, 2, -3, 4.5") == (-1.0, 2.0, -3.0, 4.5)
    snap = Snapshot.load(RunInfo.load(run_dir).files[-1])
    xmin, xmax, ymin, ymax = auto_extent(snap, aspect=2.0)
    assert (xmax - xmin) == pytest.approx(2 * (ymax - ymin))
    assert xmin < snap.z0.real < xmax and ymin < snap.z0.imag < ymax
    Z = snap.Z  # the young wake is in the box
    assert np.all((Z.real > xmin) & (Z.real < xmax) & (Z.imag > ymin) & (Z.imag < ymax))
