"""Config validation: errors name the key and the allowed range, before any work."""

import pytest

from taichi_fish.running import config as cfgmod
from taichi_fish.running.config import ConfigError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib


def test_defaults_resolve_and_round_trip_through_toml():
    cfg = cfgmod.resolve({})
    text = cfgmod.dumps(cfg)
    assert cfgmod.resolve(tomllib.loads(text)) == cfg
    documented = cfgmod.dumps(cfg, with_docs=True)
    assert cfgmod.resolve(tomllib.loads(documented)) == cfg
    assert cfg["foil"]["mu"] == 0.74 and cfg["integrator"]["dt"] == 0.001
    assert cfg["shedding"]["interval"] == 0.005 and cfg["shedding"]["placement"] == 1.5


@pytest.mark.parametrize("user, match", [
    ({"foil": {"mu": 1.0}}, r"foil\.mu must be in \(0, 1\)"),
    ({"foil": {"mu": 0.0}}, r"foil\.mu must be in \(0, 1\)"),
    ({"foil": {"r_c": -1.0}}, r"foil\.r_c must be > 0"),
    ({"integrator": {"dt": 0.0}}, r"integrator\.dt must be > 0"),
    ({"integrator": {"dt": -0.001}}, r"integrator\.dt must be > 0"),
    ({"integrator": {"dt": 0.003}}, r"shedding\.interval .* whole multiple of integrator\.dt"),
    ({"foil": {"mu": "big"}}, r"foil\.mu must be a number"),
    ({"run": {"t_end": True}}, r"run\.t_end must be a number"),
    ({"foil": {"muu": 0.5}}, r"unknown key foil\.muu"),
    ({"fins": {"n": 2}}, r"unknown section \[fins\]"),
    ({"gait": {"kind": "swim"}}, r"gait\.kind = 'swim' is not allowed"),
    ({"gait": {"kind": "turning", "a": 0.5, "beta": 0.5}}, r"gait\.a \+ \|gait\.beta\| must be < foil\.r_c"),
    ({"gait": {"beta": 0.1}}, r"gait\.beta must be 0 for kind = 'forward'"),
    ({"gait": {"kind": "source_seeking", "a": 0.7}, "controller": {"beta_max": 0.4}},
     r"gait\.a \+ controller\.beta_max must be < foil\.r_c"),
    ({"gait": {"omega": 0.0}}, r"gait\.omega must be > 0"),
    ({"shedding": {"placement": 1.0}}, r"shedding\.placement must be > 1"),
    ({"field": {"target": [1.0]}}, r"field\.target must be a list of 2 numbers"),
    ({"controller": {"seed": 1.5}}, r"controller\.seed must be an integer"),
    ({"run": {"arch": "tpu"}}, r"run\.arch = 'tpu' is not allowed"),
    ({"foil": {"mu": float("nan")}}, r"foil\.mu must be finite"),
])
def test_bad_values_name_key_and_range(user, match):
    with pytest.raises(ConfigError, match=match):
        cfgmod.resolve(user)


def test_load_reports_missing_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        cfgmod.load(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[foil\nmu = ")
    with pytest.raises(ConfigError, match="not valid TOML"):
        cfgmod.load(bad)


def test_scenarios_are_valid():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "scenarios"
    files = sorted(root.glob("*.toml"))
    assert len(files) >= 2
    for f in files:
        cfgmod.load(f)
