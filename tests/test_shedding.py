"""MODEL.md section 6: Kutta condition, momentum conservation and Kelvin at each shed."""

import numpy as np
import pytest

from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.shedding import shed_vortex
from taichi_fish.running.runner import build


@pytest.fixture(scope="module")
def short_run():
    # two steps past the 20th shed, so the edge velocity is no longer zero
    sim = build({"run": {"t_end": 0.102}, "gait": {"kind": "turning", "beta": 0.1}})
    sim.run(0.102)
    return sim


def _edge_velocity(dyn, sim, extra=None):
    """Full w'(zeta_te) with every vortex, by numpy (independent of the kernels)."""
    s = sim.state
    system = dyn.system(s.zeta_y)
    shape = system.shape
    Z, gamma = s.Z, s.gamma
    if extra is not None:
        Z, gamma = np.append(Z, extra.Z), np.append(gamma, extra.gamma)
    zeta = shape.F_inv(np.exp(-1j * s.theta) * (Z - s.z0))
    img = shape.r_c**2 / np.conj(zeta)
    from taichi_fish.model.momentum import vortex_impulse

    A_v, P_v = vortex_impulse(system, zeta, gamma)
    Psi, _ = sim.gait.rates(_pose(sim), s.ctrl)
    q = system.solve(Psi, A_v, P_v)
    zte = shape.zeta_te
    wp = system.body_potential(*q, Psi).derivative(zte) + np.sum(
        1j * gamma * (1 / (zte - zeta) - 1 / (zte - img)))
    return wp, q, system, A_v, P_v, Psi


def _pose(sim):
    from taichi_fish.steering.gaits import Pose

    s = sim.state
    return Pose(sim.t, s.theta, s.z0, s.zeta_y)


def test_edge_velocity_vanishes_after_shed(short_run):
    sim = short_run
    s = sim.state
    Psi, _ = sim.gait.rates(_pose(sim), s.ctrl)
    new = shed_vortex(sim.dyn, s.theta, s.z0, s.zeta_y, Psi, s.Z, s.gamma, 1.5)
    wp_before, *_ = _edge_velocity(sim.dyn, sim)
    wp_after, q, *_ = _edge_velocity(sim.dyn, sim, new)
    assert abs(wp_before) > 1e-3  # the shed has work to do
    assert abs(wp_after) < 1e-10  # both tangential and normal parts vanish
    assert abs(new.edge_velocity) < 1e-10
    assert np.abs(q - new.q).max() < 1e-10  # momentum solve with the new vortex included
    assert sim.max_edge_velocity < 1e-10  # every shed of the run


def test_normal_edge_velocity_is_zero_by_construction(short_run):
    """Re(zeta_te w'(zeta_te)) = 0 for any state, before the Kutta condition is imposed."""
    wp, *_ = _edge_velocity(short_run.dyn, short_run)
    zte = short_run.dyn.system(short_run.state.zeta_y).shape.zeta_te
    assert abs(np.real(zte * wp)) < 1e-11
    assert abs(np.imag(zte * wp)) > 1e-4


def test_kelvin_total_circulation_zero(short_run):
    """Circulation around a contour enclosing body and wake is zero; around the body alone
    it is +2 pi sum(gamma) (the images), so that plus the vortices' -2 pi gamma sums to zero."""
    sim = short_run
    s = sim.state
    wp_fn, system = _wprime(sim)
    shape = system.shape
    zeta_k = shape.F_inv(np.exp(-1j * s.theta) * (s.Z - s.z0))
    n = 8192
    for R, expected in ((np.abs(zeta_k).max() * 1.5, 0.0),
                        (0.5 * (shape.r_c + np.abs(zeta_k).min()), 2 * np.pi * s.gamma.sum())):
        zeta = R * np.exp(2j * np.pi * np.arange(n) / n)
        circ = np.real(np.mean(wp_fn(zeta) * 1j * zeta) * 2 * np.pi)  # Re closed-int w' dzeta
        assert abs(circ - expected) < 1e-9 * max(1.0, abs(s.gamma).sum())
    assert s.gamma.size == 20 and abs(s.gamma.sum()) > 1e-6


def _wprime(sim):
    s = sim.state
    system = sim.dyn.system(s.zeta_y)
    shape = system.shape
    zeta_k = shape.F_inv(np.exp(-1j * s.theta) * (s.Z - s.z0))
    img = shape.r_c**2 / np.conj(zeta_k)
    ev = sim.dyn.evaluate(s.theta, s.z0, s.zeta_y, sim.gait.rates(_pose(sim), s.ctrl)[0], s.Z,
                          s.gamma)
    body = system.body_potential(*ev.q, ev.Psi)

    def wp(zeta):
        return body.derivative(zeta) + (1j * s.gamma[None, :] * (
            1 / (zeta[:, None] - zeta_k[None, :]) - 1 / (zeta[:, None] - img[None, :]))).sum(1)

    return wp, system


def test_momentum_residual_stays_at_rounding(short_run):
    tr = short_run.trajectory()
    assert tr["residual"].max() < 1e-12
    assert short_run.max_residual < 1e-12


def test_shed_count_and_times(short_run):
    s = short_run.state
    assert s.n_shed == 20
    assert np.allclose(s.t_shed, 0.005 * np.arange(1, 21))


def test_placement_is_lambda_times_edge():
    dyn = Dynamics()
    new = shed_vortex(dyn, 0.3, 1 + 1j, 0.2, 0.5, np.zeros(0, complex), np.zeros(0), 1.7)
    shape = dyn.system(0.2).shape
    assert abs(new.zeta - 1.7 * shape.zeta_te) < 1e-15
    assert abs(new.Z - (1 + 1j + np.exp(0.3j) * shape.F(new.zeta))) < 1e-14
