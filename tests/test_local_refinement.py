"""Local step refinement (simulation.REFINEMENTS): only the body and the near wake substepped.

Checks: velocities for a subset of targets equal the full evaluation's rows; a locally refined
step agrees with full refinement for the body and the near wake, and is no worse than an
unrefined step for the far wake; step() takes local refinement for unresolved steps and falls
back to full refinement when local refinement does not apply.
"""

import types
from collections.abc import Callable

import numpy as np
import pytest

from taichi_fish.model.simulation import (
    LOCAL_RADIUS,
    Simulation,
    _LocalFailed,
    _Unresolved,
    circle_plane,
    radial_rate,
)
from taichi_fish.running.config import ConfigError
from taichi_fish.running.runner import build

SEEKING = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
           "controller": {"c": 0.3, "h": 10.0, "beta_max": 0.25, "beta_rate_max": 0.5},
           "field": {"kind": "quadratic", "q_r": 10.2, "target": [10.0, 10.0]},
           "integrator": {"dt": 0.0025}}


@pytest.fixture(scope="module")
def wake_state():
    """The Fig. 4 swimmer after 1.5 s: 300 vortices, some near the body and most beyond
    LOCAL_RADIUS."""
    sim = build({**SEEKING, "run": {"t_end": 1.5}})
    sim.run(1.5)
    return sim


def _copy(sim: Simulation, **kw) -> Simulation:
    new = Simulation(sim.dyn, sim.gait, dt=sim.dt, shed_interval=None, state=sim.state.copy(), **kw)
    return new


def test_subset_targets_match_full_evaluation(wake_state, rng):
    s = wake_state.state
    full = wake_state.dyn.evaluate(s.theta, s.z0, s.zeta_y, 0.4, s.Z, s.gamma)
    idx = np.sort(rng.choice(s.Z.size, 37, replace=False))
    sub = wake_state.dyn.evaluate(s.theta, s.z0, s.zeta_y, 0.4, s.Z, s.gamma, idx)
    assert sub.dZ.shape == (37,)
    np.testing.assert_allclose(sub.dZ, full.dZ[idx], rtol=1e-13, atol=0)
    np.testing.assert_array_equal(sub.q, full.q)  # every vortex still enters the impulse

    from taichi_fish.model.dynamics import SUBSET_DIRECT_MAX, Dynamics
    from taichi_fish.vortex_sums.summation import make_cauchy_sum

    # with fast summation: a few targets are summed directly (exactly), many through the FMM
    fast = Dynamics(cauchy_sum=make_cauchy_sum("fast", 1e-12))
    sub_fast = fast.evaluate(s.theta, s.z0, s.zeta_y, 0.4, s.Z, s.gamma, idx)
    np.testing.assert_array_equal(sub_fast.dZ, sub.dZ)
    many = np.arange(SUBSET_DIRECT_MAX + 1)
    sub_many = fast.evaluate(s.theta, s.z0, s.zeta_y, 0.4, s.Z, s.gamma, many)
    np.testing.assert_allclose(sub_many.dZ, full.dZ[many], rtol=1e-9, atol=0)
    assert not np.array_equal(sub_many.dZ, full.dZ[many])  # the FMM path, not the direct one


def test_local_step_agrees_with_full_refinement(wake_state):
    """Body and near wake: as close to a 16-substep reference as full refinement's own
    discretisation error allows; far wake: no worse than the unrefined step it takes."""
    base = wake_state
    zeta = base._circle_plane()
    near = np.abs(zeta) < LOCAL_RADIUS * base.dyn.r_c
    assert 5 < near.sum() < near.size - 100  # both sets are populated

    def after(method, m):
        sim = _copy(base)
        getattr(sim, method)(m)
        return sim.state

    ref, full2 = after("_step", 16), after("_step", 2)
    plain, local2 = after("_step", 1), after("_step_local", 2)
    for a in (full2, plain, local2):
        assert a.Z.size == ref.Z.size and a.step == ref.step

    def err(a, mask):
        return abs(a.theta - ref.theta) + abs(a.z0 - ref.z0), np.abs(a.Z - ref.Z)[mask].max()

    body_local, near_local = err(local2, near)
    body_plain, near_plain = err(plain, near)
    body_full, near_full = err(full2, near)
    far_local = err(local2, ~near)[1]
    far_plain = err(plain, ~near)[1]
    assert body_local < 1e-7 and body_local < max(10 * body_full, 1e-9)
    assert near_local < 10 * near_full + 1e-9
    assert far_local < 2 * far_plain + 1e-12  # the far wake takes the unrefined step's accuracy
    # typical far vortices: RK4-accurate motion (the largest errors are tight vortex pairs)
    moved = np.median(np.abs(ref.Z - base.state.Z)[~near])
    assert np.median(np.abs(local2.Z - ref.Z)[~near]) < 1e-4 * moved


def test_radial_rate_is_the_derivative_of_the_circle_plane_radius(wake_state):
    """radial_rate (closed form, MODEL.md section 5) against a central difference of
    |F^-1(e^{-i theta}(Z - z0))| along the rates of the state."""
    sim = _copy(wake_state)
    s = sim.state
    y = (s.theta, s.z0, s.zeta_y, s.ctrl, s.Z)
    k, ev, _ = sim._rhs(sim.t, *y)
    rate = radial_rate(sim.dyn.system(s.zeta_y).shape, s.theta, s.z0, ev.zeta, k)
    eps = 1e-6

    def radius(sign):
        th, z0, zy, _, Z = (yi + sign * eps * ki for yi, ki in zip(y, k, strict=True))
        return np.abs(circle_plane(sim.dyn, th, z0, zy, Z))

    fd = (radius(1) - radius(-1)) / (2 * eps)
    np.testing.assert_allclose(rate, fd, rtol=0, atol=1e-6 * np.abs(fd).max())
    assert np.abs(rate).max() > 0.1  # the wake moves: the comparison is not 0 = 0


def test_predicted_unresolved_step_skips_to_local_refinement(wake_state, monkeypatch):
    """With refinement = "local", a k1 that already moves a vortex by too much of its gap goes
    to local refinement without stages 2-4 (k1 kept: one all-target evaluation in all)."""
    from taichi_fish.model import simulation

    sim = _copy(wake_state)
    near = np.flatnonzero(np.abs(sim._circle_plane()) < LOCAL_RADIUS)

    def alarming(shape, theta, z0, zeta, k):  # one near vortex seems to rush at the body
        rate = np.zeros(zeta.size)
        rate[near[0]] = -1.5 * sim.resolve_fraction * (abs(zeta[near[0]]) - 1.0) / sim.dt
        return rate

    monkeypatch.setattr(simulation, "radial_rate", alarming)
    begin = simulation.WakeStepper.begin

    def alarmed(self, *args):  # the kernel's prediction too
        ratio, bad = begin(self, *args)
        return (1.5 if args[-1] else ratio), bad

    monkeypatch.setattr(simulation.WakeStepper, "begin", alarmed)
    calls = []
    evaluate, evaluate_into = sim.dyn.evaluate, sim.dyn.evaluate_into

    def counting(*args):
        calls.append(args[6] is None)
        return evaluate(*args)

    def counting_into(*args, **kw):  # the RK stages on the stepper's buffers (k1 among them)
        if kw.get("targets") is not None:  # the local step's subset evaluations (model.local_wake)
            calls.append(False)
        else:
            calls.append("k1" if kw.get("first_wake") is not None else "stage")
        return evaluate_into(*args, **kw)

    monkeypatch.setattr(sim.dyn, "evaluate", counting)
    monkeypatch.setattr(sim.dyn, "evaluate_into", counting_into)
    sim.step()
    assert sim.n_refined == 1 and sim.n_local == 1
    # k1 once (kept), no stages 2-4, then the far stages and the two passes' near sets
    assert calls.count("k1") == 1 and "stage" not in calls and True not in calls
    assert len(calls) == 1 + 3 + 2 * (4 * 2 - 1)


def test_step_refines_locally_then_falls_back_to_full(wake_state):
    """An unresolved plain step is redone by _step_local; if that does not apply
    (_LocalFailed), by full refinement with the same number of substeps."""
    plain_step = Simulation._step

    def unresolved_once(self, substeps=1):
        if substeps == 1:
            raise _Unresolved(1.5)
        return plain_step(self, substeps)

    def local_fails(self, substeps):
        raise _LocalFailed

    def never_called(self, substeps):
        raise AssertionError("refinement = 'full' must not try local refinement")

    def stepped(local: Callable | None, **kw) -> Simulation:
        sim = _copy(wake_state, **kw)
        sim._step = types.MethodType(unresolved_once, sim)
        if local is not None:
            sim._step_local = types.MethodType(local, sim)
        sim.step()
        assert sim.n_refined == 1
        return sim

    def directly(method: str) -> Simulation:
        sim = _copy(wake_state)
        getattr(sim, method)(2)
        return sim

    for sim, ref, n_local in ((stepped(None), directly("_step_local"), 1),
                              (stepped(local_fails), directly("_step"), 0),
                              (stepped(never_called, refinement="full"), directly("_step"), 0)):
        assert sim.n_local == n_local
        assert sim.state.theta == ref.state.theta and np.array_equal(sim.state.Z, ref.state.Z)


def test_local_refinement_with_only_near_vortices_is_full_refinement():
    """With every vortex near the body there is no far wake to leave unrefined."""
    sim = build({"run": {"t_end": 0.05}, "integrator": {"dt": 0.0025}})
    sim.run(0.05)
    assert (np.abs(sim._circle_plane()) < LOCAL_RADIUS).all()
    with pytest.raises(_LocalFailed):
        _copy(sim)._step_local(2)


def test_refinement_config():
    assert build({"integrator": {"refinement": "full"}}).refinement == "full"
    assert build({}).refinement == "local"
    with pytest.raises(ConfigError, match="integrator.refinement"):
        build({"integrator": {"refinement": "partial"}})
    with pytest.raises(ValueError, match="integrator.refinement"):
        Simulation(build({}).dyn, build({}).gait, refinement="partial")
