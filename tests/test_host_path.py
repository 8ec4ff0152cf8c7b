"""The prepared kernel launches and the shape caches of the host path."""

import numpy as np
import pytest

from taichi_fish.base.launch import Launcher
from taichi_fish.model.dynamics import RECENT_CAMBERS, Dynamics
from taichi_fish.model.momentum import MomentumSystem
from taichi_fish.model.shape import Shape


def _wake_inputs(rng, n):
    Z = rng.normal(0, 3, n) + 1j * rng.normal(0, 3, n) + 4.0
    gamma = rng.normal(0, 0.2, n)
    dyn = Dynamics()
    system = dyn.system(0.15)
    sh, wO = system.shape, system.w_Omega
    geo = np.array([0.3, -0.2, np.cos(0.4), np.sin(0.4), sh.zeta_c.real, sh.zeta_c.imag, sh.alpha,
                    sh.r_c, 1.0, wO.a.real, wO.a.imag, wO.b.real, wO.b.imag, wO.const.imag])
    return Z.view(np.float64).reshape(n, 2), gamma, geo


def test_launcher_matches_the_public_call_bit_for_bit(rng):
    from taichi_fish.kernels import wake

    Zv, gamma, geo = _wake_inputs(rng, 57)
    launch = Launcher(wake.wake_geometry)
    assert launch.fast  # CPU: the prepared path is the one under test
    for serial in (True, False):
        ref, out = np.empty((8, 57)), np.empty((8, 57))
        wake.wake_geometry(Zv, gamma, geo, ref, 57, serial)
        launch(Zv, gamma, geo, out, 57, serial)
        assert np.array_equal(ref, out)
        # the bound parameter array is read again at each launch, not copied once
        geo[0] += 0.25
        wake.wake_geometry(Zv, gamma, geo, ref, 57, serial)
        launch(Zv, gamma, geo, out, 57, serial)
        assert np.array_equal(ref, out)


def test_relaunch_runs_the_last_call_again_on_its_arrays_as_they_are_now(rng):
    from taichi_fish.kernels import buffers, wake

    Zv, gamma, geo = _wake_inputs(rng, 23)
    launch = Launcher(wake.wake_geometry)
    assert not launch.relaunch()  # no call yet: nothing to run again
    ref, out = np.empty((8, 23)), np.empty((8, 23))
    launch(Zv, gamma, geo, out, 23, True)
    geo[0] += 0.25  # the bound arrays changed in place: the relaunch reads them anew
    gamma *= 2.0
    assert launch.relaunch(Zv, gamma)
    wake.wake_geometry(Zv, gamma, geo, ref, 23, True)
    assert np.array_equal(ref, out)
    # another object where the bound one was: nothing runs (the caller must call and rebind)
    out[:] = 0.0
    assert not launch.relaunch(Zv, gamma.copy())
    assert not out.any()
    # a kernel that returns values is synchronised and read by a call, never relaunched
    read = Launcher(buffers.read_results)
    read(np.zeros(buffers.RESULTS_MAX))
    assert not read.relaunch()


def test_launcher_rebinds_a_new_array_of_another_length(rng):
    from taichi_fish.kernels import wake

    launch = Launcher(wake.wake_geometry)
    for n in (5, 40, 5):
        Zv, gamma, geo = _wake_inputs(rng, n)
        ref, out = np.empty((8, n)), np.empty((8, n))
        wake.wake_geometry(Zv, gamma, geo, ref, n, True)
        launch(Zv, gamma, geo, out, n, True)
        assert np.array_equal(ref, out)


def test_launcher_refuses_what_a_raw_pointer_cannot_take(rng):
    from taichi_fish.kernels import wake

    Zv, gamma, geo = _wake_inputs(rng, 8)
    launch = Launcher(wake.wake_geometry)
    out = np.empty((8, 8))
    launch(Zv, gamma, geo, out, 8, True)  # compiled; later calls bypass Taichi's own checks
    with pytest.raises(TypeError, match="dtype"):
        launch(Zv, gamma.astype(np.float32), geo, out, 8, True)
    with pytest.raises(TypeError, match="contiguous"):
        launch(Zv, np.repeat(gamma, 2)[::2], geo, out, 8, True)
    with pytest.raises(TypeError, match="ndim"):
        launch(Zv, gamma, geo, out.ravel(), 8, True)
    # a refused call with one good new array leaves the binding as it was: the next launch with
    # the bound arrays reads those, not the array of the refused call
    Zv_new, _, _ = _wake_inputs(rng, 8)
    with pytest.raises(TypeError, match="dtype"):
        launch(Zv_new, gamma.astype(np.float32), geo, out, 8, True)
    del Zv_new
    ref = np.empty((8, 8))
    wake.wake_geometry(Zv, gamma, geo, ref, 8, True)
    launch(Zv, gamma, geo, out, 8, True)
    assert np.array_equal(out, ref)


def test_launcher_binds_taichi_ndarrays_as_the_public_call_does(rng):
    """The GPU layout's buffers (``model.buffers``, Taichi ndarrays) mixed with numpy arrays:
    the same bits as Taichi's own call, a new ndarray object re-bound, a wrong one refused."""
    from taichi_fish.kernels import wake
    from taichi_fish.model import buffers

    launch = Launcher(wake.wake_geometry)
    assert launch.fast
    for n in (13, 40):
        Zv, gamma, geo = _wake_inputs(rng, n)
        Zd = buffers.empty_vec2(n, True)
        Zd.from_numpy(Zv)
        out_d = buffers.empty((8, n), True)
        ref = np.empty((8, n))
        wake.wake_geometry(Zv, gamma, geo, ref, n, True)
        for _ in range(3):  # the same ndarrays again (a launch consumes an ndarray argument)
            launch(Zd, gamma, geo, out_d, n, True)
            assert np.array_equal(out_d.to_numpy(), ref)
    with pytest.raises(TypeError, match="dtype"):
        launch(Zd, gamma, geo, buffers.empty_index(8 * n, True), n, True)
    with pytest.raises(TypeError, match="ndim"):  # an (n, 2) array of floats, not n vec2's
        launch(buffers.empty((n, 2), True), gamma, geo, out_d, n, True)


def test_launcher_public_fallback(rng):
    from taichi_fish.kernels import wake

    Zv, gamma, geo = _wake_inputs(rng, 9)
    launch = Launcher(wake.wake_geometry)
    launch.fast = False  # what a GPU arch gets: Taichi's own call
    ref, out = np.empty((8, 9)), np.empty((8, 9))
    wake.wake_geometry(Zv, gamma, geo, ref, 9, True)
    launch(Zv, gamma, geo, out, 9, True)
    assert np.array_equal(ref, out)


def test_systems_are_kept_per_distinct_camber():
    dyn = Dynamics()
    a = dyn.system(0.1)
    assert dyn.system(0.1) is a
    assert dyn.shape(0.1) is a.shape
    fresh = MomentumSystem(Shape(0.1))
    assert np.array_equal(a.I, fresh.I) and np.array_equal(a.b, fresh.b)
    assert dyn.system(-0.0) is not dyn.system(0.0)  # the sign of a zero camber is kept apart
    for k in range(RECENT_CAMBERS):
        dyn.system(0.2 + 1e-3 * k)
    assert dyn.system(0.1) is not a  # evicted: the cache stays small
    with pytest.raises(ValueError):
        a.I[0, 0] = 1.0  # shared by every evaluation at that camber: read-only


def test_evaluations_do_not_share_output_buffers(rng):
    """The wake buffers are reused across evaluations; what an Evaluation returns is its own."""
    dyn = Dynamics()
    shape = dyn.shape(0.1)
    zeta = rng.uniform(1.5, 4, 30) * np.exp(1j * rng.uniform(0, 2 * np.pi, 30))
    Z, gamma = shape.F(zeta), rng.normal(0, 0.1, 30)
    first = dyn.evaluate(0.2, 0j, 0.1, 0.5, Z, gamma)
    dZ, zeta1 = first.dZ.copy(), first.zeta.copy()
    dyn.evaluate(0.3, 1j, 0.12, -0.5, Z[::-1].copy(), gamma[::-1].copy())
    assert np.array_equal(first.dZ, dZ) and np.array_equal(first.zeta, zeta1)
    wake, _, _ = dyn.geometry(dyn.system(0.1), 0.2, 0j, Z, gamma)
    dyn.evaluate(0.3, 1j, 0.12, -0.5, Z, gamma)
    wake2, _, _ = dyn.geometry(dyn.system(0.1), 0.2, 0j, Z, gamma)
    assert np.array_equal(wake, wake2)


def test_circle_plane_memo_sees_a_state_edited_in_place(rng):
    from taichi_fish.model.simulation import SimState, Simulation, circle_plane
    from taichi_fish.steering.gaits import SinusoidalGait

    dyn = Dynamics()
    zeta = rng.uniform(1.5, 4, 20) * np.exp(1j * rng.uniform(0, 2 * np.pi, 20))
    state = SimState(Z=dyn.shape(0.0).F(zeta), gamma=rng.normal(0, 0.1, 20), t_shed=np.zeros(20))
    sim = Simulation(dyn, SinusoidalGait(0.3, 20.0), shed_interval=None, state=state)
    first = sim._circle_plane()
    assert sim._circle_plane() is first  # the same state: kept
    assert not first.flags.writeable
    sim.state.Z[3] += 0.5  # edited in place, as a user may
    again = sim._circle_plane()
    s = sim.state
    assert np.array_equal(again, circle_plane(dyn, s.theta, s.z0, s.zeta_y, s.Z))
    assert not np.array_equal(again, first)


def test_evaluation_without_zeta_is_the_same_evaluation(rng):
    """evaluate(..., with_zeta=False), as the RK stages after k1 call it, leaves out only zeta."""
    dyn = Dynamics()
    zeta = rng.uniform(1.05, 6, 200) * np.exp(1j * rng.uniform(0, 2 * np.pi, 200))
    Z, gamma = dyn.shape(0.1).F(zeta), rng.normal(0, 0.1, 200)
    near = np.flatnonzero(np.abs(zeta) < 2.0).astype(np.int32)
    for targets in (None, near):
        a = dyn.evaluate(0.2, 0.3j, 0.1, 0.5, Z, gamma, targets)
        b = dyn.evaluate(0.2, 0.3j, 0.1, 0.5, Z, gamma, targets, with_zeta=False)
        assert b.zeta is None and a.zeta.shape == (200,)
        assert np.array_equal(a.q, b.q) and np.array_equal(a.dZ, b.dZ) and (a.A_v, a.P_v) == (b.A_v, b.P_v)


def test_circle_radius_is_kept_with_the_map(rng):
    from taichi_fish.model.simulation import SimState, Simulation
    from taichi_fish.steering.gaits import SinusoidalGait

    dyn = Dynamics()
    zeta = rng.uniform(1.5, 4, 20) * np.exp(1j * rng.uniform(0, 2 * np.pi, 20))
    state = SimState(Z=dyn.shape(0.0).F(zeta), gamma=rng.normal(0, 0.1, 20), t_shed=np.zeros(20))
    sim = Simulation(dyn, SinusoidalGait(0.3, 20.0), shed_interval=None, state=state)
    z1, r1 = sim._circle_radius()
    z2, r2 = sim._circle_radius()
    assert z1 is z2 and r1 is r2 and np.array_equal(r1, np.abs(z1)) and not r1.flags.writeable
    sim.state.Z[0] += 0.5  # a new state: a new map and new radii
    z3, r3 = sim._circle_radius()
    assert r3 is not r1 and np.array_equal(r3, np.abs(z3)) and r3[0] != r1[0]
