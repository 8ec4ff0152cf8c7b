"""The command line: run writes every output with the documented header; errors are clear."""

import json

import numpy as np
import pytest

from taichi_fish.running.cli import main

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


@pytest.fixture
def tiny_config(tmp_path):
    p = tmp_path / "tiny.toml"
    p.write_text('[gait]\nkind = "turning"\nbeta = 0.1\n[run]\nt_end = 0.05\n')
    return p


def test_run_writes_outputs(tiny_config, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(tiny_config), "--out", str(out), "--quiet"]) == 0
    header = (out / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,x,y,theta,zeta_y,U,V,Omega,n_vortices,Fx,Fy,torque,power"
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert data.shape == (51, 13)
    diag = (out / "diagnostics.csv").read_text().splitlines()[0]
    assert diag == "t,momentum_residual,shed_impulse_x,shed_impulse_y,shed_angular_impulse"
    assert data[-1, 0] == pytest.approx(0.05)
    wake = np.load(out / "wake.npz")
    assert set(wake.files) == {"x", "y", "gamma", "t_shed"}
    assert wake["x"].size == 10 and np.allclose(wake["t_shed"], 0.005 * np.arange(1, 11))
    with open(out / "config.toml", "rb") as f:
        resolved = tomllib.load(f)
    assert resolved["gait"]["beta"] == 0.1 and resolved["foil"]["mu"] == 0.74  # defaults filled
    for png in ("trajectory.png", "forces.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_shed"] == 10 and summary["max_momentum_residual"] < 1e-12
    assert np.isfinite([summary["work"], summary["mean_power"], summary["energy_per_distance"]]).all()
    assert not list(out.glob(".*tmp*"))  # no temporary files left behind


def test_output_every_thins_rows(tiny_config, tmp_path):
    tiny_config.write_text(tiny_config.read_text() + "[output]\nevery = 0.01\n")
    out = tmp_path / "o"
    assert main(["run", str(tiny_config), "--out", str(out), "--quiet", "--no-plot"]) == 0
    data = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.allclose(data[:, 0], np.linspace(0, 0.05, 6))


def test_existing_output_needs_force(tiny_config, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["run", str(tiny_config), "--out", str(out), "--quiet"]) == 2
    assert "--force" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_bad_config_fails_before_work(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text("[foil]\nmu = 1.5\n")
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out)]) == 2
    assert "foil.mu must be in (0, 1)" in capsys.readouterr().err
    assert not out.exists()


def test_help_and_defaults(capsys):
    with pytest.raises(SystemExit) as e:
        main(["run", "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert "foil.mu" in text and "shedding.interval" in text
    assert main(["config", "--defaults"]) == 0
    cfg = tomllib.loads(capsys.readouterr().out)
    assert cfg["integrator"]["dt"] == 0.001
