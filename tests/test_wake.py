"""Wake management: Krasny blob regularisation and far-wake merging."""

import numpy as np
import pytest

from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.momentum import MomentumSystem, vortex_impulse
from taichi_fish.model.shape import Shape
from taichi_fish.running.runner import build
from taichi_fish.vortex_sums.wake_management import merge_bound, merge_far_wake


def test_blob_kernel_matches_numpy(rng):
    delta = 0.07
    dyn = Dynamics(blob=delta)
    system = dyn.system(0.1)
    shape = system.shape
    zeta = 1.2 * np.exp(1j * rng.uniform(0, 2 * np.pi, 50)) * rng.uniform(1, 3, 50)
    gamma = rng.normal(0, 0.2, 50)
    Z = shape.F(zeta)
    ev = dyn.evaluate(0.0, 0j, 0.1, 0.3, Z, gamma)
    img = 1 / np.conj(zeta)
    d1 = zeta[:, None] - zeta[None, :]
    d2 = zeta[:, None] - img[None, :]
    k1 = np.conj(d1) / (np.abs(d1) ** 2 + delta**2)
    np.fill_diagonal(k1, 0)
    k2 = np.conj(d2) / (np.abs(d2) ** 2 + delta**2)
    S = (1j * gamma[None, :] * (k1 - k2)).sum(1)
    body = system.body_potential(*ev.q, 0.3).derivative(zeta)
    u_iv = (body + S) / shape.dF(zeta) - 0.5j * gamma * shape.d2F(zeta) / shape.dF(zeta) ** 2
    assert np.abs(ev.dZ - np.conj(u_iv)).max() < 1e-12 * np.abs(u_iv).max()
    point = Dynamics().evaluate(0.0, 0j, 0.1, 0.3, Z, gamma)
    assert np.abs(point.dZ - ev.dZ).max() > 1e-4  # the blob changes the answer


def test_blob_restores_fourth_order_convergence_of_the_whole_wake():
    """Point vortices: new vortices orbit the starting vortex faster than dt resolves. With a
    blob (delta = 0.1) the full state, every vortex included, converges at fourth order."""
    finals = []
    for dt in (0.001, 0.0005, 0.00025):
        sim = build({"integrator": {"dt": dt}, "run": {"t_end": 0.1}, "gait": {"a": 0.2},
                     "wake": {"blob": 0.1}})
        sim.run(0.1)
        s = sim.state
        finals.append(np.array([s.z0.real, s.z0.imag, s.theta, *s.Z.real, *s.Z.imag]))
    d1 = np.abs(finals[0] - finals[1]).max()
    d2 = np.abs(finals[1] - finals[2]).max()
    assert 12 < d1 / d2 < 20


def _far_wake(rng, n=400):
    centres = 25 + 10 * rng.random(20) + 0j
    centres = centres * np.exp(1j * rng.uniform(0, 2 * np.pi, 20))
    zeta = np.repeat(centres, n // 20) + 0.002 * (rng.normal(size=n) + 1j * rng.normal(size=n))
    gamma = np.repeat(rng.choice([-1, 1], 20) * rng.uniform(0.01, 0.05, 20), n // 20)
    near = 1.5 * np.exp(1j * rng.uniform(0, 2 * np.pi, 10))
    return np.concatenate([zeta, near]), np.concatenate([gamma, rng.normal(0, 0.05, 10)])


def test_merge_conserves_circulation_and_linear_impulse(rng):
    zeta, gamma = _far_wake(rng)
    zn, gn, keep, rep = merge_far_wake(zeta, gamma, 1.0, 20.0, 1e-6)
    assert rep.n_after < rep.n_before / 4
    assert np.all(np.abs(zeta[keep][np.abs(zn) < 20]) < 20)  # near wake untouched
    assert gn.sum() == pytest.approx(gamma.sum(), abs=1e-14)
    sysm = MomentumSystem(Shape(0.0))
    _, P0 = vortex_impulse(sysm, zeta, gamma)
    _, P1 = vortex_impulse(sysm, zn, gn)
    assert abs(P1 - P0) < 1e-11 * max(1.0, abs(P0))


def test_merge_bound_holds_on_the_body(rng):
    zeta, gamma = _far_wake(rng)
    zn, gn, _, rep = merge_far_wake(zeta, gamma, 1.0, 20.0, 1e-6)
    t = np.exp(2j * np.pi * np.arange(512) / 512) * (1 + 1e-12)

    def wprime(z, g):
        img = 1 / np.conj(z)
        return (1j * g[None, :] * (1 / (t[:, None] - z[None, :]) - 1 / (t[:, None] - img[None, :]))).sum(1)

    err = np.abs(wprime(zn, gn) - wprime(zeta, gamma)).max()
    assert 0 < rep.max_bound < 1e-6
    assert err <= rep.n_before * rep.max_bound  # each merge's change is within its bound
    # and a single group's bound is a true bound of its own change:
    grp = slice(0, 20)
    g_m = gamma[grp].sum()
    from taichi_fish.vortex_sums.wake_management import _g, _g_inverse

    z_m = _g_inverse(np.sum(gamma[grp] * _g(zeta[grp], 1.0)) / g_m, 1.0)
    b = merge_bound(zeta[grp], gamma[grp], z_m, 1.0)
    actual = np.abs(wprime(np.array([z_m]), np.array([g_m])) - wprime(zeta[grp], gamma[grp])).max()
    assert actual <= b


def test_merging_in_a_run_keeps_momentum_balance():
    sim = build({"run": {"t_end": 0.6}, "gait": {"kind": "turning", "a": 0.2, "beta": 0.1},
                 "wake": {"merge": True, "merge_distance": 1.6, "merge_tolerance": 1e-3}})
    sim.run(0.6)
    assert sim.n_merged > 0
    assert sim.state.Z.size + sim.n_merged + sim.state.n_removed == sim.state.n_shed
    assert sim.max_residual < 1e-12
