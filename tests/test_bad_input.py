"""Property-based bad input: every broken config stops before any work with an error
naming the key, and leaves no output behind."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taichi_fish.running import config as cfgmod
from taichi_fish.running.cli import main

NUMERIC_RANGE_KEYS = [(s, k) for s, keys in cfgmod.SCHEMA.items() for k, key in keys.items()
                      if key.kind in (float, int) and key.check is not None]
TYPED_KEYS = [(s, k) for s, keys in cfgmod.SCHEMA.items() for k in keys]


def _bad_number(section, key):
    """Values outside the key's allowed range (the key's own check rejects them)."""
    check = cfgmod.SCHEMA[section][key].check
    is_int = cfgmod.SCHEMA[section][key].kind is int
    pool = [-1e9, -1.0, -1e-9, 0.0, 1.0, 1.0 + 1e-12, 1e9] if not is_int else [-5, -1]
    return st.sampled_from([v for v in pool if not check(v)])


def _wrong_type(section, key):
    kind = cfgmod.SCHEMA[section][key].kind
    if kind is float or kind is int:
        return st.sampled_from(["1.0", True, [1.0]])
    if kind is str:
        return st.sampled_from([1.0, True, ["x"]])
    if kind is bool:
        return st.sampled_from([1, "yes", 0.0])
    return st.sampled_from([1.0, "a", [1.0]])  # fixed-length lists: wrong shape or scalar


@st.composite
def broken_configs(draw):
    """(user config dict, key the error must name)."""
    which = draw(st.sampled_from(["range", "type", "unknown", "interval", "grid"]))
    base = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
            "run": {"t_end": 0.01}}
    if which == "range":
        s, k = draw(st.sampled_from(NUMERIC_RANGE_KEYS))
        base.setdefault(s, {})[k] = draw(_bad_number(s, k))
        return base, f"{s}.{k}"
    if which == "type":
        s, k = draw(st.sampled_from(TYPED_KEYS))
        base.setdefault(s, {})[k] = draw(_wrong_type(s, k))
        return base, f"{s}.{k}"
    if which == "unknown":
        s = draw(st.sampled_from(list(cfgmod.SCHEMA)))
        k = draw(st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8))
        if k in cfgmod.SCHEMA[s]:
            k = k + "_x"
        base.setdefault(s, {})[k] = 1.0
        return base, f"{s}.{k}"
    if which == "interval":
        dt = draw(st.sampled_from([0.001, 0.0007, 0.002]))
        k = draw(st.integers(1, 9))
        base["integrator"] = {"dt": dt}
        base["shedding"] = {"interval": dt * k + dt * draw(st.sampled_from([0.3, 0.5, 0.01]))}
        return base, "shedding.interval"
    # grid field: missing key, absent file, or malformed content
    base["field"] = {"kind": "grid", "extent": [0.0, 10.0, 0.0, 10.0]}
    problem = draw(st.sampled_from(["no_file_key", "absent", "text", "1d", "nan"]))
    if problem != "no_file_key":
        base["field"]["file"] = problem + ".npy"
    return base, "field.file", problem


def _write_field_file(tmp, problem):
    path = tmp / (problem + ".npy")
    if problem == "text":
        path.write_text("not an array")
    elif problem == "1d":
        np.save(path, np.arange(5.0))
    elif problem == "nan":
        np.save(path, np.full((4, 4), np.nan))


@settings(max_examples=80, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=broken_configs())
def test_broken_config_names_key_and_leaves_nothing(case, tmp_path_factory, capsys):
    tmp = tmp_path_factory.mktemp("bad")
    user, key = case[0], case[1]
    if len(case) == 3:
        _write_field_file(tmp, case[2])
    path = tmp / "c.toml"
    path.write_text(cfgmod.dumps(user))
    out = tmp / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert key in err, err
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("missing", ["run", "field"])
def test_missing_sections_fall_back_to_documented_defaults(missing, tmp_path):
    """Missing keys are not errors where a default exists: they resolve to the default."""
    user = {"gait": {"kind": "source_seeking", "a": 0.3}, "run": {"t_end": 0.01},
            "field": {"kind": "quadratic"}}
    del user[missing]
    cfg = cfgmod.resolve(user)
    assert cfg[missing] == {**cfgmod.defaults()[missing], **user.get(missing, {})}
