"""Extremum seeking on the full swimmer (MODEL.md section 8, paper eqs. 31-36)."""

import numpy as np
import pytest

import taichi_fish
from taichi_fish.model.shape import nose_x
from taichi_fish.running.runner import build
from taichi_fish.steering.fields import CallableField, QuadraticField
from taichi_fish.steering.seeking import make_seeking_gait

SEEK = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
        "controller": {"c": 0.3, "h": 10.0, "beta_max": 0.1, "beta_rate_max": 0.5},
        "field": {"kind": "quadratic", "q_r": 10.2, "target": [10.0, 10.0]},
        "output": {"every": 0.01}}


def test_full_model_seeking_beats_open_loop():
    """Within 1 s the ES fish turns toward the target: it ends nearer than with c = 0."""
    es = taichi_fish.run({**SEEK, "run": {"t_end": 1.0}})
    open_loop = taichi_fish.run({**SEEK, "run": {"t_end": 1.0},
                                 "controller": {**SEEK["controller"], "c": 0.0}})
    d_es, d_ol = es.trajectory["distance"], open_loop.trajectory["distance"]
    assert d_es[0] == pytest.approx(d_ol[0]) and d_es[0] > 12.9
    assert d_es[-1] < d_ol[-1] - 0.5
    assert d_es[-1] < d_es[0] - 2.0
    beta = es.trajectory["beta"]
    assert np.abs(beta).max() <= 0.1 + 1e-12  # saturation holds on the full model
    assert beta[-1] < 0  # target on the left: beta < 0 turns counter-clockwise
    assert es.extra_columns == ["J", "xi", "beta", "sensor_x", "sensor_y", "distance",
                                "Fx", "Fy", "torque", "power", "shed_impulse_x", "shed_impulse_y",
                                "shed_angular_impulse"]  # the gait's columns, then the loads


def test_controller_sees_only_J_at_the_nose():
    calls = []
    target = QuadraticField(10.2, [10.0, 10.0])

    def record(x, y):
        calls.append(complex(float(x), float(y)))
        return target(x, y)

    cfg = taichi_fish.running.runner.resolve_config({**SEEK, "run": {"t_end": 0.01}})
    gait = make_seeking_gait(cfg, field=CallableField(record))
    sim = build(cfg, gait=gait)
    poses = []
    orig = gait.rates

    def spy(pose, ctrl):
        poses.append(pose)
        return orig(pose, ctrl)

    gait.rates = spy
    sim.run(0.01)
    x_n = nose_x(1.0, 0.74)
    sensors = [p.z0 + np.exp(1j * p.theta) * x_n for p in poses]
    assert len(sensors) >= 40
    for s in sensors:  # every stage's measurement was at that stage's nose
        assert min(abs(c - s) for c in calls) < 1e-14
    assert not any(isinstance(v, (QuadraticField, CallableField))
                   for v in vars(gait.controller).values())


def test_noise_is_reproducible_per_seed():
    cfg = {**SEEK, "run": {"t_end": 0.02}, "controller": {**SEEK["controller"],
                                                          "noise_std": 5.0, "seed": 3}}
    a = taichi_fish.run(cfg)
    b = taichi_fish.run(cfg)
    c = taichi_fish.run({**cfg, "controller": {**cfg["controller"], "seed": 4}})
    assert np.array_equal(a.trajectory["J"], b.trajectory["J"])
    assert not np.array_equal(a.trajectory["J"], c.trajectory["J"])


def test_beta_leak_extension_decays_beta():
    """beta_leak (not in the paper; 0 by default) makes beta relax at rate lambda."""
    from taichi_fish.steering.controller import ExtremumSeeking

    es = ExtremumSeeking(a=0.3, omega=20, c=0.0, h=10, beta_max=0.3, beta_rate_max=1.0,
                         beta0=0.2, beta_leak=3.0)
    state = es.initial_state(5.0)
    dt, t = 1e-3, 0.0
    for _ in range(1000):  # RK4 on beta alone (c = 0: no gradient term)
        k1, _ = es.rates(t, state, 5.0)
        k2, _ = es.rates(t + dt / 2, state + dt / 2 * k1, 5.0)
        k3, _ = es.rates(t + dt / 2, state + dt / 2 * k2, 5.0)
        k4, _ = es.rates(t + dt, state + dt * k3, 5.0)
        state = state + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    assert es.beta(state) == pytest.approx(0.2 * np.exp(-3.0), rel=1e-9)
    with pytest.raises(ValueError, match="controller.beta_leak must be >= 0"):
        ExtremumSeeking(beta_leak=-1.0)
    paper = ExtremumSeeking(beta0=0.2, c=0.0)
    assert paper.rates(0.1, paper.initial_state(1.0), 1.0)[0][2] == 0.0
