"""Whole-run invariants of MODEL.md section 9: locomotion, holonomy, convergence, removal."""

import numpy as np
import pytest

import taichi_fish
from taichi_fish.running.runner import build
from taichi_fish.steering.gaits import CallableGait


def test_forward_gait_swims_toward_nose_and_stays_near_axis():
    res = taichi_fish.run({"run": {"t_end": 1.5}, "output": {"every": 0.01}})
    x, y, th = res.trajectory["x"], res.trajectory["y"], res.trajectory["theta"]
    assert x[-1] > 0.3  # toward +x, the nose
    assert np.all(np.diff(x[::20]) > 0)  # steadily forward, sampled over the flapping period
    assert np.abs(y).max() < 0.25 and np.abs(th).max() < 0.1
    assert res.n_shed == 300 and res.wake_Z.size + res.n_removed == 300
    assert res.max_residual < 1e-12


def test_turning_gait_turns_clockwise():
    """beta > 0: the heading drifts clockwise (paper Fig. 2), ~ -0.3 rad by t = 3.5.

    The mean over the last half second is used: the wake is chaotic (rounding-level changes
    reach ~0.05 rad by t = 2.5), the drift is not."""
    res = taichi_fish.run({"run": {"t_end": 3.5}, "gait": {"kind": "turning", "beta": 0.1}})
    t, th = res.trajectory["t"], res.trajectory["theta"]
    assert th[t > 3.0].mean() < -0.12


def test_mirror_gait_gives_mirror_path():
    """The reflection y -> -y maps zeta_y -> -zeta_y: the gait -a sin(wt) - beta is the mirror
    image of a sin(wt) + beta and must give the mirrored path (a check of every sign).

    Kept short: rounding-level asymmetries grow fast in the tight orbits of new vortices
    around the starting vortex (chaotic point-vortex dynamics): about 1e-9 by t = 0.3."""
    cfg = {"run": {"t_end": 0.25}, "output": {"every": 0.01}}
    res = taichi_fish.run({**cfg, "gait": {"kind": "turning", "a": 0.1, "beta": 0.1}})
    th = res.trajectory["theta"]
    mirror_gait = CallableGait(lambda t, pose: -0.1 * 15 * np.cos(15 * t), zeta_y0=-0.1)
    mirror = taichi_fish.run(cfg, gait=mirror_gait)
    assert np.abs(th).max() > 0.01
    assert mirror.trajectory["theta"] == pytest.approx(-th, abs=1e-8)
    assert mirror.trajectory["y"] == pytest.approx(-res.trajectory["y"], abs=1e-8)
    assert mirror.trajectory["x"] == pytest.approx(res.trajectory["x"], abs=1e-8)
    assert mirror.wake_gamma == pytest.approx(-res.wake_gamma, abs=1e-8)


@pytest.mark.parametrize("beta", [0.0, 0.15])
def test_no_shedding_cycle_returns_to_pose(beta):
    """One shape variable encloses no area: without vortices a whole cycle gives no net motion."""
    omega = 15.0
    period = 2 * np.pi / omega
    cfg = {"shedding": {"enabled": False}, "integrator": {"dt": period / 400},
           "gait": {"kind": "turning" if beta else "forward", "a": 0.3, "omega": omega,
                    "beta": beta}, "run": {"t_end": period}}
    res = taichi_fish.run(cfg)
    tr = res.trajectory
    excursion = max(np.abs(tr["x"]).max(), np.abs(tr["y"]).max(), np.abs(tr["theta"]).max())
    assert excursion > 0.01  # the body does move during the cycle
    for k in ("x", "y", "theta"):
        assert abs(tr[k][-1] - tr[k][0]) < 1e-9, k
    assert tr["zeta_y"][-1] == pytest.approx(beta, abs=1e-10)


def _final_states(cfg, dts, T, setup=None):
    finals = []
    for dt in dts:
        sim = build({**cfg, "integrator": {"dt": dt}, "run": {"t_end": T}})
        if setup is not None:
            setup(sim)
        sim.run(T)
        s = sim.state
        finals.append(np.array([s.z0.real, s.z0.imag, s.theta, *s.Z.real, *s.Z.imag]))
    return [np.abs(finals[i] - finals[i + 1]).max() for i in range(len(dts) - 1)]


def test_rk4_fourth_order_with_a_wake():
    """Body and a given wake of well-separated vortices (no shedding): the whole state
    converges at fourth order, successive differences shrink ~16x per halving of dt."""

    def setup(sim):
        shape = sim.dyn.system(0.0).shape
        zeta = np.array([1.6 * np.exp(2.9j), 2.2 * np.exp(-2.5j), 3.0 * np.exp(2.2j)])
        sim.state.Z = shape.F(zeta)
        sim.state.gamma = np.array([0.2, -0.15, 0.1])

    d = _final_states({"shedding": {"enabled": False}, "gait": {"a": 0.2}},
                      (0.002, 0.001, 0.0005), 0.2, setup)
    assert d[1] > 0
    assert 12 < d[0] / d[1] < 20


def test_rk4_pose_converges_with_shedding():
    """With shedding the pose still converges at (at least) fourth order over a short run.

    Vortex positions are left out: weak new vortices orbit the strong starting vortex with a
    period of a few dt, which dt = 1e-3 does not resolve (see docs/running.md, 'Accuracy in time')."""
    finals = []
    for dt in (0.001, 0.0005, 0.00025):
        sim = build({"integrator": {"dt": dt}, "run": {"t_end": 0.02}, "gait": {"a": 0.2}})
        sim.run(0.02)
        finals.append(np.array([sim.state.z0.real, sim.state.z0.imag, sim.state.theta]))
    d1 = np.abs(finals[0] - finals[1]).max()
    d2 = np.abs(finals[1] - finals[2]).max()
    assert 0 < d2 < d1 / 12


def test_callable_gait_and_removal_counting():
    """A user Psi(t, pose); vortices that reach the body are removed and counted."""
    gait = CallableGait(lambda t, pose: 0.3 * 15 * np.cos(15 * t), zeta_y0=0.0)
    sim = build({"run": {"t_end": 0.05}}, gait=gait)
    sim.run(0.05)
    assert sim.state.n_shed == 10
    # push one vortex onto the body: it must be removed at the next step
    s = sim.state
    shape = sim.dyn.system(s.zeta_y).shape
    s.Z[0] = s.z0 + np.exp(1j * s.theta) * shape.F(shape.r_c * (1 + 1e-7) * 1j)
    sim.step()
    assert s.n_removed == 1 and s.Z.size == 9
    assert np.isfinite(s.Z).all() and np.abs(s.z0) < 1.0  # removed before it acted on the body


def test_shedding_interval_must_be_multiple_of_dt():
    with pytest.raises(ValueError, match="whole multiple"):
        build({"integrator": {"dt": 0.003}})


def test_failed_step_is_redone_in_substeps():
    """A step whose full-dt RK4 fails is redone as two dt/2 substeps: the result is exactly two
    steps of a dt/2 run from the same state, and the step is counted in n_refined."""
    import types

    from taichi_fish.model.simulation import Simulation

    base = build({"run": {"t_end": 0.05}, "integrator": {"dt": 0.0025}})
    base.run(0.05)  # a state with a wake (10 vortices)
    state = base.state.copy()
    sim = Simulation(base.dyn, base.gait, dt=0.0025, shed_interval=None, state=state.copy())
    ref = Simulation(base.dyn, base.gait, dt=0.00125, shed_interval=None, state=state.copy())
    ref.state.step = 2 * state.step  # the same time on the finer grid
    full = sim._rk4

    def flaky(self, t, dt, record, predict=False):
        if dt == self.dt:
            raise FloatingPointError("injected failure of the full step")
        return full(t, dt, record, predict)

    sim._rk4 = types.MethodType(flaky, sim)
    sim.step()
    ref.step()
    ref.step()
    assert sim.n_refined == 1 and sim.state.step == state.step + 1
    assert sim.t == pytest.approx(ref.t)
    assert sim.state.theta == ref.state.theta and sim.state.z0 == ref.state.z0
    assert np.array_equal(sim.state.Z, ref.state.Z) and sim.state.Z.size == 10


def test_step_that_fails_at_every_refinement_raises_with_state_unchanged():
    from taichi_fish.model.simulation import MAX_SUBSTEPS, SimulationFault

    sim = build({"run": {"t_end": 0.01}})
    sim.run(0.01)
    before = sim.state.copy()
    calls = []

    def broken(t, dt, record, predict=False):
        calls.append(dt)
        raise FloatingPointError("always")

    sim._rk4 = broken
    with pytest.raises(SimulationFault):
        sim.step()
    assert calls[-1] == pytest.approx(sim.dt / MAX_SUBSTEPS)
    assert sim.state.step == before.step and np.array_equal(sim.state.Z, before.Z)


def test_unresolved_step_is_refined():
    """A step that moves a vortex radially by more than RESOLVE_FRACTION of its gap to the body
    is redone in substeps: forcing the test to fail always gives MAX_SUBSTEPS substeps, i.e. the
    same state as MAX_SUBSTEPS steps of dt / MAX_SUBSTEPS."""
    from taichi_fish.model.simulation import MAX_SUBSTEPS, Simulation

    base = build({"run": {"t_end": 0.05}, "integrator": {"dt": 0.0025}})
    base.run(0.05)
    state = base.state.copy()
    sim = Simulation(base.dyn, base.gait, dt=0.0025, shed_interval=None, state=state.copy(),
                     resolve_fraction=1e-300)
    sim.step()
    assert sim.n_refined == 1
    ref = Simulation(base.dyn, base.gait, dt=0.0025 / MAX_SUBSTEPS, shed_interval=None,
                     state=state.copy())
    ref.state.step = MAX_SUBSTEPS * state.step
    for _ in range(MAX_SUBSTEPS):
        ref.step()
    assert ref.n_refined == 0
    assert abs(sim.state.theta - ref.state.theta) < 1e-13
    assert np.abs(sim.state.Z - ref.state.Z).max() < 1e-12
    # and a normal step of the same state needs no refinement
    again = Simulation(base.dyn, base.gait, dt=0.0025, shed_interval=None, state=state.copy())
    again.step()
    assert again.n_refined == 0


def test_resolve_fraction_from_config_and_off():
    """integrator.resolve_fraction reaches the Simulation; 0 turns the radial check off (a step
    that always looks unresolved is then taken as is)."""
    from taichi_fish.running.config import ConfigError

    sim = build({"run": {"t_end": 0.05}, "integrator": {"resolve_fraction": 1e-300}})
    sim.run(0.05)
    assert sim.resolve_fraction == 1e-300 and sim.n_refined > 0
    off = build({"run": {"t_end": 0.05}, "integrator": {"resolve_fraction": 0.0}})
    off.run(0.05)
    assert off.n_refined == 0 and off.state.n_shed == 10
    with pytest.raises(ConfigError, match="integrator.resolve_fraction"):
        build({"integrator": {"resolve_fraction": -1.0}})
