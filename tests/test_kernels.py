"""Taichi kernels against small numpy references of the same sums (MODEL.md sections 4-5)."""

import numpy as np
import pytest

from taichi_fish.base.arrays import as_vec2, from_vec2
from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.momentum import MomentumSystem, vortex_impulse
from taichi_fish.model.shape import Shape


def world_wake(rng, shape, theta, z0, n):
    r = shape.r_c * rng.uniform(1.05, 5.0, n)
    zeta = r * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z = z0 + np.exp(1j * theta) * shape.F(zeta)
    return zeta, Z, rng.normal(0, 0.3, n)


def numpy_velocities(system, theta, Z, z0, gamma, q, Psi):
    """Reference of MODEL.md section 5: w~'(zeta_k)/F' - (i gamma_k/2) F''/F'^2, world frame."""
    shape = system.shape
    zeta = shape.F_inv(np.exp(-1j * theta) * (Z - z0))
    img = shape.r_c**2 / np.conj(zeta)
    d = zeta[:, None] - zeta[None, :]
    np.fill_diagonal(d, np.inf)
    S = (1j * gamma / d).sum(1) - (1j * gamma / (zeta[:, None] - img[None, :])).sum(1)
    body = system.body_potential(*q, Psi).derivative(zeta)
    dF, d2F = shape.dF(zeta), shape.d2F(zeta)
    u_iv = (body + S) / dF - 0.5j * gamma * d2F / dF**2
    return zeta, np.exp(1j * theta) * np.conj(u_iv)


@pytest.mark.parametrize("n", [1, 7, 300])
@pytest.mark.parametrize("zy", [0.0, 0.45])
def test_kernel_matches_numpy(n, zy, rng):
    dyn = Dynamics(r_c=1.2, mu=0.7, fluid_density=1.1, body_density=0.9)
    theta, z0, Psi = 0.7, 2.0 - 1.0j, 0.35
    system = dyn.system(zy)
    zeta_true, Z, gamma = world_wake(rng, system.shape, theta, z0, n)
    ev = dyn.evaluate(theta, z0, zy, Psi, Z, gamma)
    assert np.abs(ev.zeta - zeta_true).max() < 1e-12
    A_ref, P_ref = vortex_impulse(system, zeta_true, gamma)
    scale = np.abs(gamma).sum() * 30
    assert abs(ev.A_v - A_ref) < 1e-12 * scale
    assert abs(ev.P_v - P_ref) < 1e-12 * scale
    q_ref = system.solve(Psi, A_ref, P_ref)
    assert np.abs(ev.q - q_ref).max() < 1e-12 * max(1.0, np.abs(q_ref).max())
    _, dZ_ref = numpy_velocities(system, theta, Z, z0, gamma, ev.q, Psi)
    assert np.abs(ev.dZ - dZ_ref).max() < 1e-12 * max(1.0, np.abs(dZ_ref).max())


def test_parallel_and_serial_loops_agree(rng):
    """The kernel switches to a parallel loop at large N; both paths give the same numbers."""
    from taichi_fish.kernels import wake

    dyn = Dynamics()
    system = dyn.system(0.2)
    _, Z, gamma = world_wake(rng, system.shape, 0.1, 0j, 400)
    packed, _, _ = dyn.geometry(system, 0.1, 0j, Z, gamma)
    vel = dyn.velocity_params(system, np.array([0.1, 0.2, 0.3]), 0.4, 0.1)
    outs = []
    for serial in (True, False):
        out = np.empty((400, 2))
        wake.wake_velocity_direct(packed, vel, out, 400, serial, False)
        outs.append(out)
    assert np.abs(outs[0] - outs[1]).max() < 1e-13


def test_routh_term_is_the_regular_part_of_dW_dz(rng):
    """u - iv at a vortex equals the regular part of dW/dz there: the mean of
    dW/dz - i gamma_k/(z - z_k) over a small circle around z_k (mean-value property)."""
    dyn = Dynamics()
    theta, z0, Psi, zy = 0.0, 0j, 0.5, 0.3
    system = dyn.system(zy)
    shape = system.shape
    zeta_k, Z, gamma = world_wake(rng, shape, theta, z0, 4)
    ev = dyn.evaluate(theta, z0, zy, Psi, Z, gamma)
    body = system.body_potential(*ev.q, Psi)
    img = shape.r_c**2 / np.conj(zeta_k)

    def dW_dz(z):
        zeta = shape.F_inv(z)
        wp = body.derivative(zeta) + (1j * gamma[None, :] * (
            1 / (zeta[:, None] - zeta_k[None, :]) - 1 / (zeta[:, None] - img[None, :]))).sum(1)
        return wp / shape.dF(zeta)

    for k in range(4):
        zk = shape.F(zeta_k[k])
        eps = 1e-3 * abs(shape.dF(zeta_k[k]))
        z = zk + eps * np.exp(2j * np.pi * np.arange(64) / 64)
        regular = np.mean(dW_dz(z) - 1j * gamma[k] / (z - zk))
        u_iv = np.conj(ev.dZ[k])  # theta = 0: dZ/dt = conj(u - iv)
        assert abs(regular - u_iv) < 1e-9 * max(1.0, abs(u_iv))
        # the other sign of the Routh term is rejected
        wrong = u_iv + 1j * gamma[k] * shape.d2F(zeta_k[k]) / shape.dF(zeta_k[k]) ** 2
        assert abs(regular - wrong) > 1e-4


def test_cauchy_kernel_matches_numpy(rng):
    from taichi_fish.kernels import cauchy

    t = rng.normal(size=50) + 1j * rng.normal(size=50)
    s = np.concatenate([t, rng.normal(size=30) + 1j * rng.normal(size=30)])
    w = rng.normal(size=80) + 1j * rng.normal(size=80)
    out = np.empty((50, 2))
    cauchy.cauchy_sum_direct(as_vec2(t), as_vec2(s), as_vec2(w), out)
    d = t[:, None] - s[None, :]
    d[np.arange(50), np.arange(50)] = np.inf  # coincident: skipped
    ref = (w[None, :] / d).sum(1)
    assert np.abs(from_vec2(out) - ref).max() < 1e-12 * np.abs(ref).max()


def test_fast_path_matches_fused_kernel(rng):
    """The pluggable Cauchy-sum path (used by fast summation) equals the fused direct kernel."""
    from taichi_fish.kernels import cauchy

    def direct(t, s, w):
        out = np.empty((t.size, 2))
        cauchy.cauchy_sum_direct(as_vec2(t), as_vec2(s), as_vec2(w), out)
        return from_vec2(out)

    fused, plugged = Dynamics(), Dynamics(cauchy_sum=direct)
    system = fused.system(0.3)
    _, Z, gamma = world_wake(rng, system.shape, -0.4, 1j, 120)
    a = fused.evaluate(-0.4, 1j, 0.3, 0.2, Z, gamma)
    b = plugged.evaluate(-0.4, 1j, 0.3, 0.2, Z, gamma)
    assert np.abs(a.dZ - b.dZ).max() < 1e-12 * np.abs(a.dZ).max()


def test_auto_summation_uses_the_fused_kernel_below_its_crossover(rng, monkeypatch):
    """``summation = "auto"`` sums a wake below the crossover with the fused direct kernel (the
    same bits as "direct"), not with its own direct sum of the 2N sources; above it, with the
    fast sum, to its tolerance."""
    from taichi_fish.vortex_sums import summation

    auto = summation.make_cauchy_sum("auto", 1e-10)
    calls = []
    inner = summation.cauchy_sum
    monkeypatch.setattr(summation, "cauchy_sum",
                        lambda *a, **kw: calls.append(kw["method"]) or inner(*a, **kw))
    fused, plugged = Dynamics(), Dynamics(cauchy_sum=auto)
    system = fused.system(0.3)
    _, Z, gamma = world_wake(rng, system.shape, -0.4, 1j, 300)  # 300 x 600 pairs: direct
    assert not auto.uses_fast(300, 600)
    a = fused.evaluate(-0.4, 1j, 0.3, 0.2, Z, gamma)
    b = plugged.evaluate(-0.4, 1j, 0.3, 0.2, Z, gamma)
    assert calls == [] and np.array_equal(a.dZ, b.dZ)
    # a crossover of 100 (as if measured so): the same wake goes to the fast sum
    monkeypatch.setattr(summation, "calibrate_crossover", lambda tol: 100)
    monkeypatch.setattr(summation, "_ALWAYS_DIRECT_PAIRS", 0)
    assert auto.uses_fast(300, 600)
    c = plugged.evaluate(-0.4, 1j, 0.3, 0.2, Z, gamma)
    assert calls == ["auto"] and not np.array_equal(a.dZ, c.dZ)
    assert np.abs(a.dZ - c.dZ).max() < 1e-8 * np.abs(a.dZ).max()
    assert summation.make_cauchy_sum("fast").uses_fast(1, 1)
    assert not summation.make_cauchy_sum("direct").uses_fast(10**6, 10**6)


def test_momentum_system_shared_by_kernel_and_reference():
    """Sanity: the shape-only system the kernels use is the one of MODEL.md section 4."""
    sysm = Dynamics().system(0.0)
    assert isinstance(sysm, MomentumSystem)
    assert sysm.shape == Shape(0.0)
