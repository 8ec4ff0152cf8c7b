"""Loads from the surface pressure (docs/forces.md) against independent computations:
the rate of the fluid impulse, d'Alembert, the fluid's kinetic energy, Newton on the simulated
trajectory, and the momentum jump across a shed."""

import numpy as np
import pytest

from taichi_fish.model import loads as ld
from taichi_fish.model.basis import combine_rates
from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.momentum import MomentumSystem
from taichi_fish.model.shape import Shape
from taichi_fish.model.simulation import BASE_COLUMNS, Simulation
from taichi_fish.running.runner import build
from taichi_fish.steering.gaits import SinusoidalGait


def free_velocity(system, q, zeta, gamma):
    """dZ/dt (world frame, theta = 0) of free vortices for body motion q, straight from MODEL.md
    section 5 (pair loops in numpy: an independent implementation of the Routh velocity)."""
    sh = system.shape
    image = sh.r_c**2 / np.conj(zeta)
    body = system.body_potential(*q)
    out = np.empty(zeta.size, complex)
    for k in range(zeta.size):
        w = body.derivative(zeta[k]) - np.sum(1j * gamma / (zeta[k] - image))
        others = np.arange(zeta.size) != k
        w += np.sum(1j * gamma[others] / (zeta[k] - zeta[others]))
        uv = w / sh.dF(zeta[k]) - 0.5j * gamma[k] * sh.d2F(zeta[k]) / sh.dF(zeta[k]) ** 2
        out[k] = np.conj(uv)
    return out


def no_wake():
    e = np.zeros(0, complex)
    return ld.Wake(e, np.zeros(0), e, e, e)


def free_wake(system, theta, q, zeta, gamma):
    """A wake of free vortices (MODEL.md section 5) for body motion q."""
    dZ = np.exp(1j * theta) * free_velocity(system, q, zeta, gamma)
    return ld.wake_rates(system.shape, theta, q, zeta, gamma, dZ)


@pytest.mark.parametrize("zeta_y, n_vortices, gap", [(0.0, 0, 1.0), (0.2, 0, 1.0), (-0.15, 4, 0.3),
                                                     (0.1, 3, 0.02), (0.3, 5, 1e-4),
                                                     (-0.2, 12, 1e-5)])
def test_pressure_force_equals_impulse_rate(rng, zeta_y, n_vortices, gap):
    """Any body motion (q, q'), free vortices: i closed-int p dz = -d/dt (P_f + P_v), and the
    moments agree; vortices down to 1e-5 r_c from the body (integrated as poles; closer ones the
    run removes) among them. Below 1e-4 r_c the tolerance grows like (1e-4 r_c / gap)^2: the
    pressure under such a vortex peaks at ~gamma^2/gap^2, which both sides cancel in rounding."""
    system = MomentumSystem(Shape(zeta_y))
    q, dq = rng.normal(size=4), rng.normal(size=4)
    radius = 1.0 + gap + np.append(0.0, 2 * rng.random(n_vortices - 1)) if n_vortices else []
    zeta = radius * np.exp(2j * np.pi * rng.random(n_vortices))
    gamma = rng.normal(size=n_vortices)
    theta = 0.7
    wake = free_wake(system, theta, q, zeta, gamma)
    loads = ld.pressure_loads(system, theta, q, dq, wake)
    force, torque = ld.impulse_loads(system, theta, q, dq, wake)
    scale = 1.0 + abs(force)
    tol = 1e-9 * max(1.0, 1e-4 / gap) ** 2
    assert abs(loads.force - force) < tol * scale
    assert abs(loads.torque - torque) < tol * (1.0 + abs(torque))
    assert abs(loads.suction) > 1e-3 * scale  # the edge term matters: without it this fails
    assert loads.n_nodes == ld.smooth_nodes(system.shape)
    assert (loads.n_poles > 0) == (2 * ld.NODE_DIGITS / np.log1p(gap) > loads.n_nodes)


@pytest.mark.parametrize("mu, zeta_y", [(0.3, 0.5), (0.2, -0.6), (0.1, 0.3)])
def test_pressure_force_equals_impulse_rate_thick_foils(rng, mu, zeta_y):
    """As above for small mu, where the body potentials' singularity at -zeta_c lies farther
    out than the zero of F' (node_count must follow it: 1e-6 errors otherwise)."""
    system = MomentumSystem(Shape(zeta_y, 1.0, mu))
    assert abs(system.shape.zeta_c) > abs(system.shape.zeta_c + system.shape.alpha)
    q, dq = rng.normal(size=4), rng.normal(size=4)
    zeta = np.array([1.02, 1.5, 2.5]) * np.exp(2j * np.pi * rng.random(3))
    wake = free_wake(system, 0.7, q, zeta, rng.normal(size=3))
    loads = ld.pressure_loads(system, 0.7, q, dq, wake)
    force, torque = ld.impulse_loads(system, 0.7, q, dq, wake)
    assert abs(loads.force - force) < 1e-9 * (1.0 + abs(force))
    assert abs(loads.torque - torque) < 1e-9 * (1.0 + abs(torque))


@pytest.mark.parametrize("zeta_y, edge_gap, offset", [(0.0, 3e-3, 0.0), (0.25, 5e-3, 2e-3),
                                                      (-0.3, 0.02, 0.4)])
def test_near_poles_equal_the_quadrature(rng, zeta_y, edge_gap, offset):
    """Vortices close to the body (one near the trailing edge, at angle ``offset`` from it)
    integrated as poles on 256 nodes give the loads of the plain trapezoidal rule on every vortex
    with the many nodes that closeness needs: two independent computations, power included."""
    system = MomentumSystem(Shape(zeta_y))
    th_te = np.angle(system.shape.zeta_te)
    q, dq = rng.normal(size=4), rng.normal(size=4)
    zeta = np.concatenate([[(1 + edge_gap) * np.exp(1j * (th_te + offset))],
                           (1.004 + 0.2 * rng.random(5)) * np.exp(2j * np.pi * rng.random(5)),
                           (1.5 + 5 * rng.random(20)) * np.exp(2j * np.pi * rng.random(20))])
    gamma = rng.normal(size=zeta.size)
    wake = free_wake(system, 0.2, q, zeta, gamma)
    poles = ld.pressure_loads(system, 0.2, q, dq, wake)
    n_ref = ld.node_count(system.shape, zeta)
    assert poles.n_poles == 12 and n_ref > 4 * poles.n_nodes
    ref = ld.pressure_loads(system, 0.2, q, dq, wake, n_nodes=n_ref)
    for got, want in ((poles.force, ref.force), (poles.torque, ref.torque),
                      (poles.power, ref.power)):
        assert abs(got - want) < 1e-10 * (1.0 + abs(want))


def test_pole_moments_against_the_trapezoidal_rule(rng):
    """_PoleMoments: weighted means of G/(zeta - a) and G/(zeta - a)^2 over the circle for poles
    just outside it and their reflections inside, from the FFT of G on 128 nodes, against 2^17
    nodes."""
    th0, r = 0.9, 1.3

    def G(zeta):  # two groups of two smooth rows (singular at 0.5 r and 3 r, and conj)
        return np.array([[1 / (zeta - 0.5 * r), zeta**2], [np.conj(zeta) ** 3, 1 / (zeta - 3j * r)]])

    outside = r * np.array([1 + 1e-3, 1.2]) * np.exp(2j * np.pi * rng.random(2))
    a = np.concatenate([outside, r**2 / np.conj(outside)])  # poles, then their reflections
    weights = rng.normal(size=(2, 4)) + 1j * rng.normal(size=(2, 4))
    weights2 = rng.normal(size=4) + 1j * rng.normal(size=4)
    got = ld._PoleMoments(G(ld.circle_nodes(128, th0, r)), th0, r).sums(a, weights, weights2, 1)
    zb = ld.circle_nodes(2**17, th0, r)
    Gb = G(zb)
    first = np.array([[np.mean(Gb[g] / (zb - ai), axis=1) for ai in a] for g in range(2)])
    want = (np.einsum("gi,gir->r", weights, first)
            + sum(w * np.mean(Gb[1] / (zb - ai) ** 2, axis=1) for w, ai in zip(weights2, a, strict=True)))
    assert np.max(np.abs(got - want)) < 1e-11 * np.max(np.abs(want))


def test_dalembert_rigid_foil():
    """Rigid foil (Psi = 0), no vortices: steady translation feels no force (only the Munk
    moment); an accelerating one feels minus its added mass times the acceleration."""
    system = MomentumSystem(Shape(0.25))
    M = system.M
    for U, V in [(1.0, 0.0), (0.6, -0.8)]:
        q = np.array([0.0, U, V, 0.0])
        loads = ld.pressure_loads(system, 0.3, q, np.zeros(4), no_wake())
        assert abs(loads.force) < 1e-11
        P = complex(M[1] @ q, M[2] @ q)
        assert loads.torque == pytest.approx(-np.imag(np.conj(complex(U, V)) * P), abs=1e-11)
    a = np.array([0.0, 0.8, 0.3, 0.0])  # (Omega, U, V, Psi)' from rest
    theta = -0.4
    loads = ld.pressure_loads(system, theta, np.zeros(4), a, no_wake())
    expected = -np.exp(1j * theta) * complex(M[1] @ a, M[2] @ a)
    assert abs(loads.force - expected) < 1e-11
    assert abs(loads.force) > 0.1


def test_power_is_rate_of_fluid_kinetic_energy(rng):
    """No vortices, any motion of the deforming foil: closed-int p u_s.n ds = d/dt (q^T M q / 2),
    the rate taken by a central difference along (zeta_y + Psi t, q + q' t)."""
    for zeta_y in (0.0, 0.3):
        q, dq = rng.normal(size=4), rng.normal(size=4)
        loads = ld.pressure_loads(MomentumSystem(Shape(zeta_y)), 0.0, q, dq, no_wake())
        h = 1e-4

        def energy(s, q=q, dq=dq, zeta_y=zeta_y):
            qs = q + s * dq
            return 0.5 * qs @ MomentumSystem(Shape(zeta_y + s * q[3])).M @ qs

        rate = (energy(-2 * h) - 8 * energy(-h) + 8 * energy(h) - energy(2 * h)) / (12 * h)
        assert loads.power == pytest.approx(rate, rel=1e-9)


def _run(dt, t_end=0.2, shed=0.01, **kw):
    sim = Simulation(Dynamics(), SinusoidalGait(0.2, 15.0), dt=dt,
                     shed_interval=shed, forces=True, **kw)
    sim.run(t_end)
    return sim, sim.trajectory()


def _newton_errors(dt):
    """Max |F - m_b a_cm| and |torque - d(I_cm Omega)/dt| between sheds, the accelerations by
    central differences of the recorded trajectory inside each shed interval."""
    sim, tr = _run(dt)
    k = int(round(0.01 / dt))
    X = ld.centroid_path(tr, 1.0, 0.74)
    m_b = Shape(0.0).area
    spin = np.array([Shape(z).I_cm() for z in tr["zeta_y"]]) * tr["Omega"]
    F = tr["Fx"] + 1j * tr["Fy"]
    i = np.arange(1, len(tr["t"]) - 1)
    i = i[i % k != 0]  # positions are continuous across a shed, velocities are not
    a_cm = (X[i + 1] - 2 * X[i] + X[i - 1]) / dt**2
    j = i[(i + 1) % k != 0]  # the row at a shed holds the velocity after it
    d_spin = (spin[j + 1] - spin[j - 1]) / (2 * dt)
    return (np.max(np.abs(F[i] - m_b * a_cm)) / np.max(np.abs(F)),
            np.max(np.abs(tr["torque"][j] - d_spin)) / np.max(np.abs(tr["torque"])))


def test_newton_between_sheds():
    """The pressure force moves the centroid as m_b a_cm and the pressure torque turns the body
    as d(I_cm Omega)/dt, to the error of the differences, which falls as dt^2."""
    coarse, fine = _newton_errors(2e-3), _newton_errors(1e-3)
    for c, f in zip(coarse, fine, strict=True):
        assert f < 1e-3
        assert f < c / 3


def test_shed_impulse_is_jump_of_body_momentum():
    """The shed impulse (from the fluid side: -(M dq + gamma_n (P_n, A_n))) equals the jump of
    the body's momentum m_b v_cm and spin I_cm Omega across the shed (from two evaluations)."""
    sim = Simulation(Dynamics(), SinusoidalGait(0.2, 15.0), dt=1e-3, shed_interval=5e-3,
                     forces=True)
    dyn = sim.dyn
    for m in range(1, 6):
        while sim.state.step < 5 * m:
            sim.step()  # the fifth step ends with a shed
        s = sim.state
        J = sim.loads.pending.copy()
        Psi = 0.2 * 15.0 * np.cos(15.0 * sim.t)
        after = dyn.evaluate(s.theta, s.z0, s.zeta_y, Psi, s.Z, s.gamma)
        before = dyn.evaluate(s.theta, s.z0, s.zeta_y, Psi, s.Z[:-1], s.gamma[:-1])
        body = after.system.body
        rot = np.exp(1j * s.theta)

        def v_cm(ev, body=body, Psi=Psi):
            return complex(ev.U, ev.V) + 1j * ev.Omega * body.z_cm + body.dz_cm * Psi

        jump = rot * body.m_b * (v_cm(after) - v_cm(before))
        assert abs(complex(J[0], J[1]) - jump) < 1e-10 * (1 + abs(jump))
        assert J[2] == pytest.approx(body.I_cm * (after.Omega - before.Omega), abs=1e-10)
        assert abs(jump) > 1e-4
        sim.step()  # records the pending impulse in the next row
        assert sim.trajectory()["shed_impulse_x"][-1] == J[0] and sim.loads.pending[0] == 0.0


def test_energy_without_shedding():
    """No shedding: int power dt equals the change of the fluid's kinetic energy q^T M q / 2 at
    every instant (trapezoidal rule, O(dt^2)), so the work over a shape cycle is zero."""
    omega = 15.0
    period = 2 * np.pi / omega
    sim, tr = _run(period / 200, t_end=period, shed=None)
    q = np.column_stack([tr["Omega"], tr["U"], tr["V"], 0.2 * omega * np.cos(omega * tr["t"])])
    T_f = np.array([0.5 * qi @ MomentumSystem(Shape(z)).M @ qi
                    for qi, z in zip(q, tr["zeta_y"], strict=True)])
    work = np.concatenate([[0.0], np.cumsum(0.5 * (tr["power"][1:] + tr["power"][:-1])
                                            * np.diff(tr["t"]))])
    scale = np.max(np.abs(tr["power"])) * period
    assert np.max(np.abs(work - (T_f - T_f[0]))) < 2e-4 * scale
    assert abs(work[-1]) < 2e-4 * scale
    assert np.max(np.abs(work)) > 0.05 * scale  # energy leaves the fluid and comes back


def test_loads_do_not_change_the_trajectory():
    """The loads are diagnostics: forward and source-seeking runs are bit for bit the same."""
    for cfg in ({"gait": {"kind": "forward", "a": 0.2}, "run": {"t_end": 0.1}},
                {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
                 "controller": {"noise_std": 1e-3}, "integrator": {"dt": 5e-3},
                 "run": {"t_end": 0.3}}):
        runs = []
        for forces in (False, True):
            sim = build({**cfg, "output": {"forces": forces}})
            sim.run(cfg["run"]["t_end"])
            tr = sim.trajectory()
            runs.append((np.column_stack([tr[c] for c in BASE_COLUMNS]), sim.state.Z.copy(),
                         "power" in tr))
        assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])
        assert (runs[0][2], runs[1][2]) == (False, True)


def direct_sums(targets, sources, *weights):
    """sum_j w_j / (t_i - s_j) for each weight set, by a dense numpy matrix (the reference)."""
    inv = 1.0 / (targets[:, None] - sources[None, :])
    return [inv @ w for w in weights]


def test_series_kernel_equals_numpy(rng):
    """kernels.loads.circle_series: G_k = -sum_j g_j r^k / s_j^(k+1) (and H_k) over the sources
    with k < terms[j], as numpy computes it from explicit powers; the kernel runs four sources
    at a time to the group's longest series, whose extra terms are below the series' tail."""
    m, r = 301, 1.3
    s = r * (1.05 + 5 * rng.random(m)) * np.exp(2j * np.pi * rng.random(m))
    g = rng.normal(size=m)
    h = rng.normal(size=m) + 1j * rng.normal(size=m)
    terms = np.ceil(40.0 / np.log(np.abs(s) / r)).astype(np.int32)  # (r/|s|)^terms ~ exp(-40)
    G, H = ld._series(s, g, h, terms, r)
    k = np.arange(terms.max())
    powers = -((r / s[:, None]) ** k[None, :]) / s[:, None] * (k[None, :] < terms[:, None])
    assert G.shape == H.shape == k.shape
    for got, w in ((G, g), (H, h)):
        want = w @ powers
        assert np.max(np.abs(got - want)) < 1e-13 * np.max(np.abs(want))


@pytest.mark.parametrize("n", [192, 1024])
def test_circle_node_sums_equal_the_direct_sums(rng, n):
    """w' and dw/dt of vortices and their images summed as series on the circle
    (circle_node_sums; the images' series from the vortices') equal the direct sums of
    wake_sources on every node and at the point r_c e^{i th0}, with vortices 1e-3 r_c from the
    body among them (summed directly: their series would need more than n/2 terms) and the
    wave coefficients of other samples added."""
    m, r_c = 600, 1.2
    zk = r_c * (1.3 + 20 * rng.random(m)) * np.exp(2j * np.pi * rng.random(m))
    zk[:4] = r_c * (1.001 + 0.01 * rng.random(4)) * np.exp(2j * np.pi * rng.random(4))
    zk[4:30] = r_c * (1.02 + 0.3 * rng.random(26)) * np.exp(2j * np.pi * rng.random(26))
    gamma = rng.normal(size=m)
    zd = rng.normal(size=m) + 1j * rng.normal(size=m)
    th0 = 2.7
    nodes = ld.circle_nodes(n, th0, r_c)
    need = ld._node_need(np.abs(zk) / r_c)
    assert (need > n).any() and (need <= n // 2).mean() > 0.9
    other = rng.normal(size=(2, n)) + 1j * rng.normal(size=(2, n))
    # the wave coefficients of the other samples (node_values' inverse)
    waves = np.fft.fftfreq(n, 1.0 / n)
    coeffs = np.fft.fft(other, axis=1) / (n * np.exp(1j * (th0 + np.pi / n) * waves))
    got, at = ld.circle_node_sums(nodes, th0, r_c, zk, gamma, zd, others=coeffs)
    sources, wa, wb = ld.wake_sources(zk, gamma, zd, r_c)
    targets = np.append(nodes, r_c * np.exp(1j * th0))
    direct = direct_sums(targets, sources, wa, wb)
    for g, g_at, ref, extra in zip(got, at, direct, other, strict=True):
        assert np.max(np.abs(g - extra - ref[:n])) < 1e-12 * np.max(np.abs(ref))
        assert abs(g_at - ref[n]) < 1e-12 * np.max(np.abs(ref))


@pytest.mark.parametrize("zeta_y", [0.0, 0.2, -0.5])
def test_body_spectrum_equals_the_values(rng, zeta_y):
    """body_spectrum, the closed-form series of the body's terms on the circle, transformed to
    the quadrature's nodes equals the Laurent forms evaluated there: w' of a body potential,
    and a potential plus a shape rate (with its 1/s^2 term) as pressure_loads forms dw/dt."""
    shape = Shape(zeta_y, 1.3, 0.74)
    system = MomentumSystem(shape, 1.2, 2.5)
    q, dq = rng.normal(size=(2, 4))
    body, w_t = system.body_potential(*q), system.body_potential(*dq)
    rate = combine_rates(q, ld.ShapeRates(system).basis)
    n, th0 = ld.smooth_nodes(shape), float(np.angle(shape.zeta_te))
    nodes = ld.circle_nodes(n, th0, shape.r_c)
    coeffs = ld.body_spectrum(n, shape.r_c, shape.zeta_c, ld.body_terms(body, w_t, rate, q[3]))
    got = ld.node_values(coeffs, th0)
    for g, want in zip(got, (body.derivative(nodes), w_t(nodes) + q[3] * rate(nodes)), strict=True):
        assert np.max(np.abs(g - want)) < 1e-12 * np.max(np.abs(want))


def test_body_inertia_does_not_depend_on_camber():
    """I_cm is the same for every zeta_y (ShapeRates relies on it), and the closed-form shape rate
    of the balance matrix T = [I | b] matches a central difference of MomentumSystem."""
    for mu, r_c in [(0.3, 1.0), (0.74, 1.0), (0.9, 2.0)]:
        inertia = [Shape(z * r_c, r_c, mu).I_cm() for z in (0.0, 0.2, -0.5, 0.8)]
        assert np.ptp(inertia) < 1e-13 * inertia[0]
    for zeta_y in (0.0, 0.3, -0.5):
        system = MomentumSystem(Shape(zeta_y, 1.3, 0.6), 1.2, 2.5)
        h = 1e-5

        def T(z):
            s = MomentumSystem(Shape(z, 1.3, 0.6), 1.2, 2.5)
            return np.column_stack([s.I, s.b])

        fd = (T(zeta_y + h) - T(zeta_y - h)) / (2 * h)
        assert np.max(np.abs(ld.ShapeRates(system).total - fd)) < 1e-8 * np.max(np.abs(fd))


def central_difference(f, zeta_y: float, h: float):
    """5-point central difference of f(zeta_y) (error ~ h^4)."""
    return (f(zeta_y - 2 * h) - 8 * f(zeta_y - h) + 8 * f(zeta_y + h) - f(zeta_y + 2 * h)) / (12 * h)


@pytest.mark.parametrize("mu, r_c, zeta_y", [(0.74, 1.0, 0.0), (0.74, 1.0, 0.3), (0.74, 1.0, -0.5),
                                             (0.3, 1.3, 0.2), (0.9, 2.0, -1.4)])
def test_shape_rates_equal_central_differences(rng, mu, r_c, zeta_y):
    """The closed-form zeta_y-rates of the basis potentials (at fixed zeta, on and off the circle)
    and of the added mass equal 5-point central differences of the closed forms themselves."""
    system = MomentumSystem(Shape(zeta_y, r_c, mu), 1.2, 2.5)
    rates = ld.ShapeRates(system)

    def at(z):
        return MomentumSystem(Shape(z, r_c, mu), 1.2, 2.5)

    zeta = r_c * (1.0 + 0.5 * rng.random(64)) * np.exp(2j * np.pi * rng.random(64))
    zeta[:16] = r_c * np.exp(2j * np.pi * np.arange(16) / 16)
    q = rng.normal(size=4)
    h = 1e-3  # truncation ~1e-12, rounding ~1e-13 of the values
    ref = central_difference(lambda z: at(z).body_potential(*q)(zeta), zeta_y, h)
    assert np.max(np.abs(rates.potential_values(q, zeta) - ref)) < 1e-9 * np.max(np.abs(ref))
    ref = central_difference(lambda z: at(z).w_Omega(zeta), zeta_y, h)
    assert np.max(np.abs(rates.omega_values(zeta) - ref)) < 1e-9 * np.max(np.abs(ref))
    ref = central_difference(lambda z: at(z).M, zeta_y, h)
    assert np.max(np.abs(rates.added_mass - ref)) < 1e-9 * np.max(np.abs(at(zeta_y).M))
    assert np.max(np.abs(rates.added_mass - rates.added_mass.T)) < 1e-12 * np.max(np.abs(ref))


def test_resume_keeps_the_shed_impulses(tmp_path):
    """A run stopped right after a shed and resumed writes the same diagnostics (shed impulses)
    and trajectory (loads) as an uninterrupted one, bit for bit."""
    from taichi_fish.running.runner import execute, resume

    cfg = {"gait": {"a": 0.2}, "run": {"t_end": 0.08},
           "output": {"every": 0.005, "checkpoint_every": 0.0, "snapshot_every": 0.0}}
    a, b = tmp_path / "a", tmp_path / "b"
    assert execute(build(cfg), a, progress=False, plot=False) == 0
    sim = build(cfg)
    orig = sim.step

    def step():
        orig()
        if sim.state.step == 55:  # the step that ends with the shed at t = 0.055
            sim.stop_requested = True

    sim.step = step
    assert execute(sim, b, progress=False, plot=False) == 130
    again = resume(b)
    assert again.loads.pending[0] != 0.0  # the shed impulse of the dropped final row
    assert execute(again, b, progress=False, plot=False, resumed=True) == 0
    for name in ("diagnostics.csv", "trajectory.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name

