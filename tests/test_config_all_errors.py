"""Validation reports every problem of a config at once, one line each."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_fish.running import config as cfgmod
from taichi_fish.running.cli import main
from taichi_fish.running.config import ConfigError

# Independent mistakes: (section, key, bad value, words the line must hold).
MISTAKES = [
    ("foil", "mu", 1.5, "foil.mu must be in (0, 1), got 1.5"),
    ("foil", "fluid_density", -2.0, "foil.fluid_density must be > 0, got -2.0"),
    ("integrator", "resolve_fraction", -0.5, "integrator.resolve_fraction must be >= 0, got -0.5"),
    ("integrator", "refinement", "partial", "integrator.refinement = 'partial' is not allowed"),
    ("controller", "seed", 1.5, "controller.seed must be an integer"),
    ("field", "target", [1.0], "field.target must be a list of 2 numbers"),
    ("output", "every", "often", "output.every must be a number"),
    ("wake", "merge", "yes", "wake.merge must be true or false"),
    ("run", "arch", "tpu", "run.arch = 'tpu' is not allowed"),
    ("foil", "fins", 2, "unknown key foil.fins"),
]


def test_three_mistakes_three_lines():
    user = {"foil": {"mu": 1.5}, "integrator": {"dt": 0.003}, "fins": {"n": 2}}
    with pytest.raises(ConfigError) as e:
        cfgmod.resolve(user)
    assert len(e.value.problems) == 3
    lines = str(e.value).splitlines()
    assert lines[0] == "3 problems:"
    assert any("foil.mu must be in (0, 1), got 1.5" in ln for ln in lines)
    assert any("shedding.interval" in ln and "whole multiple of integrator.dt = 0.003" in ln for ln in lines)
    assert any("unknown section [fins]" in ln for ln in lines)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.sampled_from(range(len(MISTAKES))), min_size=1, max_size=len(MISTAKES), unique=True))
def test_every_mistake_is_reported(chosen):
    user: dict = {}
    for i in chosen:
        section, key, value, _ = MISTAKES[i]
        user.setdefault(section, {})[key] = value
    cfg, problems = cfgmod.validate(user)
    assert len(problems) == len(chosen), problems
    for i in chosen:
        assert sum(MISTAKES[i][3] in p for p in problems) == 1, (MISTAKES[i], problems)
    with pytest.raises(ConfigError) as e:
        cfgmod.resolve(user)
    assert e.value.problems == problems


def test_a_bad_key_does_not_set_off_the_rules_that_use_it():
    """gait.a = -1 is one problem, not also 'a + beta_max < r_c' (the rule is skipped)."""
    _, problems = cfgmod.validate({"gait": {"kind": "turning", "a": "big", "beta": 0.1}})
    assert problems == ["gait.a must be a number, got str 'big'"]
    _, problems = cfgmod.validate({"gait": {"kind": "turning", "a": 0.5, "beta": 0.6}, "foil": {"mu": 2.0}})
    assert len(problems) == 2 and "gait.a + |gait.beta| must be < foil.r_c" in problems[1]


def test_cli_prints_each_problem_on_its_own_line_before_any_work(tmp_path, capsys):
    p = tmp_path / "bad.toml"
    p.write_text('[foil]\nmu = 1.5\nr_c = -1\n[gait]\nkind = "swim"\n[run]\nt_end = 0\n')
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{p}: 4 problems:" in err and "Traceback" not in err
    for words in ("foil.mu", "foil.r_c", "gait.kind", "run.t_end"):
        assert sum(words in line for line in err.splitlines()) == 1, (words, err)
    assert not out.exists()


def test_config_that_is_not_utf8(tmp_path, capsys):
    p = tmp_path / "latin1.toml"
    p.write_bytes("[foil]\nmu = 0.5  # café\n".encode("latin-1"))
    assert main(["config", "--check", str(p)]) == 2
    err = capsys.readouterr().err
    assert str(p) in err and "not UTF-8" in err and "Traceback" not in err
