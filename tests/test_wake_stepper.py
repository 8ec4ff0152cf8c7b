"""The wake's RK4 half on kernel buffers (``model.wake_stepper``).

The stage kernels against the numpy expressions they replace (bit for bit), the radial tests
against the host's own computation, and whole runs whose every decision the host makes against
runs where the kernels' three numbers decide.
"""

import numpy as np
import pytest

from taichi_fish.model import simulation
from taichi_fish.model.buffers import complex_view
from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.simulation import SimState, Simulation, circle_plane, radial_rate
from taichi_fish.model.wake_stepper import SERIAL_BELOW, WakeStepper
from taichi_fish.steering.gaits import SinusoidalGait


def _complex(rng, n):
    return rng.standard_normal(n) + 1j * rng.standard_normal(n)


def _wake(rng, dyn, zeta_y, theta, z0, n, near=1.01):
    shape = dyn.shape(zeta_y)
    zeta = shape.r_c * rng.uniform(near, 4.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    return zeta, z0 + np.exp(1j * theta) * shape.F(zeta)


def _stepped(rng, n, predict=True):
    """A stepper after begin() on a random wake: (stepper, Dynamics, inputs)."""
    dyn = Dynamics()
    zy, theta, z0, dt, f = 0.2, 0.4, 1.0 - 2.0j, 5e-3, 0.5
    zeta, Z = _wake(rng, dyn, zy, theta, z0, n)
    k1 = (0.3, 0.2 - 0.1j, 0.7, np.zeros(0), 0.5 * _complex(rng, n))
    ws = WakeStepper()
    ws.load(Z)
    complex_view(ws.K1)[:n] = k1[4]  # as k1's evaluation writes them
    ws.wake1[0, :n], ws.wake1[1, :n] = zeta.real, zeta.imag
    first = ws.begin(0.5 * dt, dyn.shape(zy), theta, k1, dt, f, predict)
    return ws, dyn, dict(zy=zy, theta=theta, z0=z0, dt=dt, f=f, zeta=zeta, Z=Z, k1=k1), first


@pytest.mark.parametrize("n", [1, 7, 1000, SERIAL_BELOW + 5])
def test_stage_kernels_equal_the_numpy_rk4_bit_for_bit(n, rng):
    """S = Z + h K per stage and Z + h/6 (K1 + 2 K2 + 2 K3 + K4) at the end, as
    ``rk_state.shifted`` / ``rk4_combine`` write them in numpy (serial and parallel)."""
    ws, dyn, v, _ = _stepped(rng, n)
    Z, k1, dt = v["Z"], v["k1"][4], v["dt"]
    assert np.array_equal(complex_view(ws.S)[:n], Z + 0.5 * dt * k1)
    k2, k3, k4 = (_complex(rng, n) for _ in range(3))
    for h, k in ((0.5 * dt, k2), (dt, k3)):
        complex_view(ws.K)[:n] = k
        ws.next(h)
        assert np.array_equal(complex_view(ws.S)[:n], Z + h * k)
    complex_view(ws.K)[:n] = k4
    Z1, _ = ws.end(dt, dyn.shape(v["zy"]), v["theta"], v["z0"], v["f"])
    ref = Z + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    assert np.array_equal(Z1.view(np.uint64), ref.view(np.uint64))


@pytest.mark.parametrize("n", [9, SERIAL_BELOW + 3])
def test_radial_tests_equal_the_host_computation(n, rng):
    """begin(): the k1 prediction max |d|zeta|/dt| dt / (f (r0 - r_c)); end(): the min gap and
    max | |zeta1| - r0 | / (f (r0 - r_c)) of the new positions; all against numpy
    (radial_rate, circle_plane) to rounding, serial and parallel."""
    ws, dyn, v, (ratio, bad) = _stepped(rng, n)
    zeta, theta, z0, f, dt = v["zeta"], v["theta"], v["z0"], v["f"], v["dt"]
    shape = dyn.shape(v["zy"])
    r0 = np.abs(zeta)
    rate = radial_rate(shape, theta, z0, zeta, v["k1"])
    assert bad == 0
    assert ratio == pytest.approx((np.abs(rate) * dt / (f * (r0 - shape.r_c))).max(), rel=1e-10)
    # new positions (K4 chosen so) at another pose and camber
    zy1, theta1, z01 = 0.25, 0.45, 1.1 - 2.0j
    Z1 = v["Z"] + 0.05 * _complex(rng, n)
    complex_view(ws.acc)[:n] = 0.0
    complex_view(ws.K)[:n] = (Z1 - v["Z"]) / (dt / 6.0)
    Z1, (ratio, gap, bad_Z, bad_ratio) = ws.end(dt, dyn.shape(zy1), theta1, z01, f)
    r1 = np.abs(circle_plane(dyn, theta1, z01, zy1, Z1))
    assert bad_Z == bad_ratio == 0
    assert gap == pytest.approx((r1 - shape.r_c).min(), rel=1e-10, abs=1e-13)
    assert ratio == pytest.approx((np.abs(r1 - r0) / (f * (r0 - shape.r_c))).max(), rel=1e-10)
    # non-finite positions are counted (fast-math cannot hide them), and their ratios
    complex_view(ws.K)[3] = np.nan
    complex_view(ws.K)[n - 1] = complex(np.inf, 0.0)
    _, (_, _, bad_Z, bad_ratio) = ws.end(dt, dyn.shape(zy1), theta1, z01, f)
    assert bad_Z == bad_ratio == 2
    assert ws.end(dt, dyn.shape(zy1), theta1, z01, 0.0)[1][2:] == (2, 0)  # no radial test


def _run(refinement, steps=40):
    """A run with shedding and a strong wake close to the body (steps get refined)."""
    dyn = Dynamics()
    rng = np.random.default_rng(3)
    zeta, Z = _wake(rng, dyn, 0.0, 0.0, 0j, 40, near=1.005)
    state = SimState(zeta_y=0.0, ctrl=np.zeros(0), Z=Z, gamma=rng.normal(0, 0.2, 40),
                     t_shed=np.zeros(40))
    sim = Simulation(dyn, SinusoidalGait(0.3, 20.0), dt=5e-3, shed_interval=1e-2, state=state,
                     refinement=refinement)
    for _ in range(steps):
        sim.step()
    return sim


@pytest.mark.parametrize("refinement", ["local", "full"])
def test_kernel_decisions_are_the_host_decisions(refinement, monkeypatch):
    """The same run with every radial and removal test made by the host (margins so large that
    the kernels' numbers never decide) is bit-identical, refined steps included."""
    fast = _run(refinement)
    with monkeypatch.context() as m:
        m.setattr(simulation, "RATIO_MARGIN", 1e300)
        m.setattr(simulation, "GAP_MARGIN", 1e300)
        host = _run(refinement)
    assert fast.n_refined > 0  # the run exercises refinement
    assert (fast.n_refined, fast.n_local) == (host.n_refined, host.n_local)
    assert fast.state.theta == host.state.theta and fast.state.z0 == host.state.z0
    assert np.array_equal(fast.state.Z, host.state.Z)


def test_wake_row_sums_kernel_equals_numpy(rng):
    """The Taichi-owned layout's impulse sums (blocks in parallel, then serially) against
    numpy's, to rounding, and the same bits on a rerun."""
    from taichi_fish.kernels.buffers import BLOCK, wake_row_sums
    from taichi_fish.model import buffers

    n, cap = 3 * BLOCK + 17, 4 * BLOCK
    host = rng.normal(0, 1, (8, cap))
    wake = buffers.empty((8, cap), True)
    wake.from_numpy(host)
    partial = buffers.empty((3, cap // BLOCK + 1), True)
    out = wake_row_sums(wake, 5, n, partial).to_numpy()
    again = wake_row_sums(wake, 5, n, partial).to_numpy()
    ref = host[5:, :n].sum(axis=1)
    assert np.abs(out - ref).max() < 1e-13 * np.abs(host[5:, :n]).sum(axis=1).max()
    assert np.array_equal(out, again)


def test_taichi_owned_buffers_agree_with_numpy_buffers(monkeypatch):
    """The GPU layout (Taichi ndarrays, impulse sums on the device; the stages and
    Dynamics.evaluate's local-refinement and shedding evaluations), run on the CPU, against
    the default layout: the same steps to rounding (only the impulse sums' order differs)."""
    from taichi_fish.base import backend

    ref = _run("local", steps=32)
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    owned = _run("local", steps=32)
    assert owned.dyn.owned and not isinstance(owned._stepper.S, np.ndarray)
    assert owned.n_local > 0 and not isinstance(owned.dyn._Zv, np.ndarray)  # evaluate() too
    assert (owned.n_refined, owned.state.Z.size) == (ref.n_refined, ref.state.Z.size)
    assert abs(owned.state.theta - ref.state.theta) < 1e-12
    assert abs(owned.state.z0 - ref.state.z0) < 1e-12
    assert np.abs(owned.state.Z - ref.state.Z).max() < 1e-10


def test_k1_on_buffers_is_evaluate_and_survives_the_next_k1(rng):
    """A k1 evaluated into the stepper's buffers reads zeta and dZ lazily: they equal
    Dynamics.evaluate's bit for bit; an evaluation still held when the next k1 takes the
    buffers keeps its own values (materialized first), and another stepper's k1 on the same
    Dynamics does not touch them (each stepper has its own k1 buffers)."""
    dyn = Dynamics()
    ws, other = WakeStepper(), WakeStepper()
    held = []
    for zy, theta in ((0.1, 0.2), (0.3, -0.4)):
        zeta, Z = _wake(rng, dyn, zy, theta, 0.5j, 50)
        gamma = rng.normal(0, 0.1, 50)
        ws.load(Z)
        ev = dyn.evaluate_into(theta, 0.5j, zy, 0.3, ws.Z, ws.n, gamma, ws.K1, ws.wake1)
        ws.keep(ev)
        ref = dyn.evaluate(theta, 0.5j, zy, 0.3, Z, gamma)
        held.append((ev, ref))
        other.load(Z[::-1].copy())
        dyn.evaluate_into(theta, 0.5j, zy, 0.3, other.Z, other.n, gamma, other.K1, other.wake1)
    for ev, ref in held:  # the first was materialized by the second load
        assert np.array_equal(ev.q, ref.q) and (ev.A_v, ev.P_v) == (ref.A_v, ref.P_v)
        assert np.array_equal(ev.zeta, ref.zeta) and np.array_equal(ev.dZ, ref.dZ)
