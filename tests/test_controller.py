"""Tests of the extremum-seeking controller (MODEL.md section 8; paper eqs. 31-33)."""

from __future__ import annotations

import gc
import inspect
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_fish.steering.controller import (
    DoubleWashout,
    ExtremumSeeking,
    NoisySensor,
    check_amplitude,
)
from taichi_fish.steering.fields import CallableField, QuadraticField

# --- washout -----------------------------------------------------------------------------------


def _washout_response(rates_fn, x0, J_of_t, dt, n):
    """RK4 of a washout-like system; returns (t, xi) at the step ends."""
    x = np.array(x0, dtype=float)
    ts = np.arange(n + 1) * dt
    xis = np.empty(n + 1)
    xis[0] = rates_fn(0.0, x, J_of_t(0.0))[1]
    for i in range(n):
        t = ts[i]
        k1, _ = rates_fn(t, x, J_of_t(t))
        k2, _ = rates_fn(t + dt / 2, x + dt / 2 * k1, J_of_t(t + dt / 2))
        k3, _ = rates_fn(t + dt / 2, x + dt / 2 * k2, J_of_t(t + dt / 2))
        k4, _ = rates_fn(t + dt, x + dt * k3, J_of_t(t + dt))
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xis[i + 1] = rates_fn(ts[i + 1], x, J_of_t(ts[i + 1]))[1]
    return ts, xis


@pytest.mark.parametrize("ratio", [1 / 3, 1.0, 3.0])
@pytest.mark.parametrize("via", ["washout", "controller"])
def test_washout_matches_double_washout_on_sines(ratio: float, via: str) -> None:
    """Steady-state gain and phase of xi for J = sin(w t) equal H(iw) = (iw/(iw+h))^2."""
    h = 10.0
    w = ratio * h
    dt = 1e-3
    settle = 3.0  # transient ~ t e^{-h t}: < 1e-11 after 3 s
    window = 2.0 * (2 * math.pi / w)
    n = int(round((settle + window) / dt))

    def J_of_t(t: float) -> float:
        return math.sin(w * t)

    if via == "washout":
        wo = DoubleWashout(h)
        x0 = wo.initial_state(J_of_t(0.0))

        def rates_fn(t, x, J):
            return wo.rates(x, J)

        H_exact = complex(wo.frequency_response(w))
    else:  # the controller's own xi, with c = 0 so beta stays put
        es = ExtremumSeeking(a=0.3, omega=20.0, c=0.0, h=h)
        x0 = es.initial_state(J_of_t(0.0))

        def rates_fn(t, x, J):
            return es.rates(t, x, J)[0], es.xi(x, J)

        H_exact = (1j * w / (1j * w + h)) ** 2
    ts, xis = _washout_response(rates_fn, x0, J_of_t, dt, n)
    keep = ts >= settle
    A = np.column_stack([np.sin(w * ts[keep]), np.cos(w * ts[keep])])
    (p, q), *_ = np.linalg.lstsq(A, xis[keep], rcond=None)
    # xi = |H| sin(wt + phi) = |H| cos(phi) sin(wt) + |H| sin(phi) cos(wt)
    H_fit = complex(p, q)
    assert abs(abs(H_fit) - abs(H_exact)) < 1e-3
    assert abs(np.angle(H_fit / H_exact)) < 1e-3


def test_washout_starts_at_rest_and_rejects_ramp() -> None:
    """From rest at J0, J = J0 + r t gives xi(t) = r t e^{-h t} exactly (H(s) r/s^2)."""
    h, J0, r = 10.0, -2000.0, 85.0
    es = ExtremumSeeking(h=h)
    state = es.initial_state(J0)
    np.testing.assert_allclose(state, [J0 / h, 0.0, 0.0])
    assert es.xi(state, J0) == 0.0
    d, psi = es.rates(0.0, state, J0)
    np.testing.assert_array_equal(d, [0.0, 0.0, 0.0])
    assert psi == pytest.approx(es.a * es.omega)
    ts, xis = _washout_response(
        lambda t, x, J: (es.rates(t, x, J)[0], es.xi(x, J)),
        state,
        lambda t: J0 + r * t,
        1e-3,
        1000,
    )
    np.testing.assert_allclose(xis, r * ts * np.exp(-h * ts), atol=1e-8)


def test_frequency_response_formula() -> None:
    wo = DoubleWashout(4.0)
    assert complex(wo.frequency_response(4.0)) == pytest.approx((1j / (1j + 1)) ** 2)
    assert abs(complex(wo.frequency_response(1e6))) == pytest.approx(1.0, abs=1e-10)


# --- saturation --------------------------------------------------------------------------------


def _hostile_run(es: ExtremumSeeking, project: bool, dt: float = 0.01, n: int = 3000):
    """RK4 of the controller alone under huge, noisy square-wave swings of J."""
    rng = np.random.default_rng(1)
    held = 1e5 * rng.standard_normal(n + 1)

    def J_of(t: float, i: int) -> float:
        # resonant with the dither, its sign flipping every ~6 s, plus square swings and noise
        resonant = 1e6 * math.sin(es.omega * t) * math.copysign(1.0, math.sin(0.5 * t))
        return resonant + 1e6 * math.copysign(1.0, math.sin(37.0 * t)) + held[i]

    s = es.initial_state(J_of(0.0, 0))
    betas, rates, psis = [s[2]], [], []
    for i in range(n):
        t = i * dt
        stages = []
        for c_, tt in ((0.0, t), (0.5, t + dt / 2), (0.5, t + dt / 2), (1.0, t + dt)):
            ss = s if not stages else s + c_ * dt * stages[-1]
            d, psi = es.rates(tt, ss, J_of(tt, i))
            stages.append(d)
            rates.append(d[2])
            psis.append(psi - es.a * es.omega * math.cos(es.omega * tt))
        k1, k2, k3, k4 = stages
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if project:
            s = es.project(s)
        betas.append(s[2])
    return np.array(betas), np.array(rates), np.array(psis)


def test_saturation_bounds_hold_on_hostile_input() -> None:
    es = ExtremumSeeking(a=0.3, omega=20.0, c=0.3, h=10.0, beta_max=0.4, beta_rate_max=1.0)
    betas, rates, psi_minus_dither = _hostile_run(es, project=True)
    assert np.all(np.abs(betas) <= es.beta_max)
    assert np.all(np.abs(rates) <= es.beta_rate_max)
    # Psi carries exactly the saturated beta_dot
    np.testing.assert_allclose(psi_minus_dither, rates, atol=1e-12)
    # the input really is hostile: both bounds are reached, on both sides
    assert betas.max() == es.beta_max and betas.min() == -es.beta_max
    assert rates.max() == es.beta_rate_max and rates.min() == -es.beta_rate_max


def test_overshoot_without_projection_is_at_most_one_step_of_max_rate() -> None:
    es = ExtremumSeeking(beta_max=0.4, beta_rate_max=1.0)
    dt = 0.01
    betas, rates, _ = _hostile_run(es, project=False, dt=dt)
    assert np.all(np.abs(rates) <= es.beta_rate_max)
    assert np.all(np.abs(betas) <= es.beta_max + dt * es.beta_rate_max + 1e-15)


def test_outward_rate_zeroed_at_bound_inward_allowed() -> None:
    es = ExtremumSeeking(c=1.0, beta_max=0.4, beta_rate_max=2.0)
    t = math.pi / (2 * es.omega)  # sin(omega t) = 1
    for beta, sign in ((0.4, 1.0), (-0.4, -1.0), (0.5, 1.0), (-0.5, -1.0)):
        # xi = J - h x1 - h x2 with x = 0: xi = J
        out = es.rates(t, np.array([0.0, 0.0, beta]), sign * 1.0)[0][2]
        inward = es.rates(t, np.array([0.0, 0.0, beta]), -sign * 1.0)[0][2]
        assert out == 0.0
        assert inward == pytest.approx(-sign * 1.0)
    # rate clipping away from the bounds
    assert es.rates(t, np.array([0.0, 0.0, 0.0]), 100.0)[0][2] == 2.0
    assert es.rates(t, np.array([0.0, 0.0, 0.0]), -100.0)[0][2] == -2.0


@settings(max_examples=200, deadline=None)
@given(
    t=st.floats(0.0, 100.0),
    x1=st.floats(-1e6, 1e6),
    x2=st.floats(-1e6, 1e6),
    beta=st.floats(-1.0, 1.0),
    J=st.floats(-1e8, 1e8),
)
def test_beta_dot_saturation_property(t: float, x1: float, x2: float, beta: float, J: float):
    es = ExtremumSeeking(c=0.3, beta_max=0.4, beta_rate_max=1.0)
    d, psi = es.rates(t, np.array([x1, x2, beta]), J)
    bd = d[2]
    assert abs(bd) <= es.beta_rate_max
    if beta >= es.beta_max:
        assert bd <= 0.0
    if beta <= -es.beta_max:
        assert bd >= 0.0
    assert psi == pytest.approx(es.a * es.omega * math.cos(es.omega * t) + bd, abs=1e-12)
    assert bd == es.beta_dot(t, np.array([x1, x2, beta]), J)


def test_project_clips_only_beta() -> None:
    es = ExtremumSeeking(beta_max=0.4)
    s = np.array([1.0, 2.0, 0.41])
    p = es.project(s)
    np.testing.assert_array_equal(p, [1.0, 2.0, 0.4])
    assert s[2] == 0.41  # copy, not in place
    np.testing.assert_array_equal(es.project(np.array([1.0, 2.0, -0.1])), [1.0, 2.0, -0.1])


# --- validation --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"h": -1}, "controller.h must be > 0, got -1"),
        ({"h": 0.0}, "controller.h must be > 0"),
        ({"a": 0.0}, "controller.a must be > 0"),
        ({"omega": -20.0}, "controller.omega must be > 0"),
        ({"c": float("nan")}, "controller.c must be finite"),
        ({"beta_max": 0.0}, "controller.beta_max must be > 0"),
        ({"beta_rate_max": -1.0}, "controller.beta_rate_max must be > 0"),
        ({"beta0": 0.5, "beta_max": 0.4}, "controller.beta0"),
        ({"h": "ten"}, "controller.h must be a real number"),
    ],
)
def test_validation_names_the_parameter(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ExtremumSeeking(**kwargs)


def test_check_amplitude() -> None:
    check_amplitude(0.3, 0.4, 1.0)
    ExtremumSeeking(a=0.3, beta_max=0.4).check_amplitude(1.0)
    with pytest.raises(ValueError, match="controller.a \\+ controller.beta_max must be < r_c"):
        check_amplitude(0.3, 0.7, 1.0)
    with pytest.raises(ValueError, match="controller.a \\+ controller.beta_max"):
        ExtremumSeeking(a=0.5, beta_max=0.6).check_amplitude(1.0)
    with pytest.raises(ValueError, match="r_c must be > 0"):
        check_amplitude(0.3, 0.4, 0.0)


def test_non_finite_J_is_rejected() -> None:
    es = ExtremumSeeking()
    s = es.initial_state(1.0)
    with pytest.raises(ValueError, match="not finite"):
        es.rates(0.1, s, float("nan"))
    with pytest.raises(ValueError, match="not finite"):
        es.initial_state(float("inf"))


def test_describe_round_trips() -> None:
    es = ExtremumSeeking(a=0.2, omega=10.0, c=1.5, h=5.0, beta_max=0.3, beta_rate_max=2.0)
    assert ExtremumSeeking(**es.describe()) == es
    assert es.n_states == 3 == len(es.initial_state(0.0))


# --- ES on a stand-in plant --------------------------------------------------------------------

V, K, L_NOSE = 1.0, 5.0, 1.0  # unicycle speed, turn gain (theta' = K zeta_y), sensor offset


def _sensor(p: np.ndarray) -> tuple[float, float]:
    """The nose: f_s = position + L e^{i theta} (paper eq. 35 with a stand-in offset)."""
    return p[0] + L_NOSE * math.cos(p[2]), p[1] + L_NOSE * math.sin(p[2])


def _unicycle_es(es: ExtremumSeeking, field, theta0: float, T: float, dt: float):
    """Unicycle x' = V cos th, y' = V sin th, th' = K zeta_y with ES steering; RK4 together.

    Returns (body positions at step ends, every stage plant state at which J was measured).
    """
    stage_states: list[np.ndarray] = []

    def rhs(t, p, s):
        stage_states.append(p.copy())
        J = float(field(*_sensor(p)))
        ds, _psi = es.rates(t, s, J)
        dp = np.array([V * math.cos(p[2]), V * math.sin(p[2]), K * es.zeta_y(t, s)])
        return dp, ds

    p = np.array([0.0, 0.0, theta0])
    stage_states.append(p.copy())
    s = es.initial_state(float(field(*_sensor(p))))
    n = int(round(T / dt))
    pos = np.empty((n + 1, 2))
    pos[0] = p[:2]
    for i in range(n):
        t = i * dt
        k1p, k1s = rhs(t, p, s)
        k2p, k2s = rhs(t + dt / 2, p + dt / 2 * k1p, s + dt / 2 * k1s)
        k3p, k3s = rhs(t + dt / 2, p + dt / 2 * k2p, s + dt / 2 * k2s)
        k4p, k4s = rhs(t + dt, p + dt * k3p, s + dt * k3s)
        p = p + dt / 6 * (k1p + 2 * k2p + 2 * k3p + k4p)
        s = es.project(s + dt / 6 * (k1s + 2 * k2s + 2 * k3s + k4s))
        assert abs(es.beta(s)) <= es.beta_max
        pos[i + 1] = p[:2]
    return pos, stage_states


def _stand_in_controller() -> ExtremumSeeking:
    return ExtremumSeeking(a=0.3, omega=20.0, c=3.0, h=10.0, beta_max=0.4, beta_rate_max=3.0)


@pytest.mark.parametrize("theta0", [0.0, 0.5 * math.pi, math.pi, -0.5 * math.pi])
def test_es_steers_unicycle_to_quadratic_source(theta0: float) -> None:
    field = QuadraticField(10.2, [10.0, 10.0])
    es = _stand_in_controller()
    dt, T = 0.01, 30.0
    pos, _ = _unicycle_es(es, field, theta0, T, dt)
    d = field.distance(pos[:, 0], pos[:, 1])
    assert d[0] == pytest.approx(math.hypot(10.0, 10.0))
    last = d[-int(10.0 / dt) :]  # last 10 s: orbiting close to the source
    assert last.mean() < 1.5
    assert last.max() < 3.0


def test_controller_sees_only_J_at_the_sensor() -> None:
    """A recording field: every call is at the sensor of the stage being evaluated, and the
    controller holds no reference to the field or its target."""
    quad = QuadraticField(10.2, [10.0, 10.0])
    calls: list[tuple[float, float]] = []

    def recorder(x, y):
        calls.append((float(x), float(y)))
        return quad(x, y)

    field = CallableField(recorder)
    es = _stand_in_controller()
    dt, T = 0.01, 2.0
    _, stage_states = _unicycle_es(es, field, 0.0, T, dt)
    n = int(round(T / dt))
    assert len(calls) == len(stage_states) == 4 * n + 1
    expected = np.array([_sensor(p) for p in stage_states])
    np.testing.assert_array_equal(np.array(calls), expected)

    # The API takes J as a float only ...
    assert list(inspect.signature(es.rates).parameters) == ["t", "state", "J"]
    assert list(inspect.signature(es.initial_state).parameters) == ["J0"]
    # ... and the controller keeps nothing but numbers.
    assert all(isinstance(v, (int, float)) for v in vars(es).values())
    forbidden = {id(field), id(quad), id(recorder), id(quad.target)}
    seen: set[int] = set()
    frontier = [es]
    for _depth in range(4):
        nxt = []
        for obj in frontier:
            for ref in gc.get_referents(obj):
                if id(ref) in seen or isinstance(ref, type):
                    continue
                seen.add(id(ref))
                nxt.append(ref)
        frontier = nxt
    assert not (seen & forbidden)


def test_zeta_y_helper_matches_integrated_psi() -> None:
    """Integrating zeta_y' = Psi with RK4 alongside the state reproduces a sin(wt) + beta."""
    es = ExtremumSeeking(c=0.3, beta_max=0.4, beta_rate_max=1.0)
    dt, n = 0.005, 400
    zy = 0.0
    s = es.initial_state(-2000.0)

    def J_of(t):
        return -2000.0 + 300.0 * math.sin(20.0 * t + 0.3) + 40.0 * t

    for i in range(n):
        t = i * dt
        d1, p1 = es.rates(t, s, J_of(t))
        d2, p2 = es.rates(t + dt / 2, s + dt / 2 * d1, J_of(t + dt / 2))
        d3, p3 = es.rates(t + dt / 2, s + dt / 2 * d2, J_of(t + dt / 2))
        d4, p4 = es.rates(t + dt, s + dt * d3, J_of(t + dt))
        s = s + dt / 6 * (d1 + 2 * d2 + 2 * d3 + d4)
        zy += dt / 6 * (p1 + 2 * p2 + 2 * p3 + p4)
    assert abs(es.beta(s)) > 1e-3  # beta moved
    assert zy == pytest.approx(es.zeta_y(n * dt, s), abs=1e-8)


# --- noise -------------------------------------------------------------------------------------


def _noise_sequence(sensor: NoisySensor, steps: range) -> np.ndarray:
    out = []
    for k in steps:
        sensor.begin_step(k)
        out.append(sensor(0.0, 0.0))
    return np.array(out)


def test_noise_deterministic_per_seed() -> None:
    field = QuadraticField(1.0, [0.0, 0.0])  # J(0, 0) = 0: the reading is the noise
    a = _noise_sequence(NoisySensor(field, 0.5, seed=7), range(200))
    b = _noise_sequence(NoisySensor(field, 0.5, seed=7), range(200))
    c = _noise_sequence(NoisySensor(field, 0.5, seed=8), range(200))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    assert len(np.unique(a)) == 200  # a fresh value every step
    assert abs(a.mean()) < 0.15 and 0.4 < a.std() < 0.6


def test_noise_held_across_stages_of_a_step() -> None:
    field = QuadraticField(2.0, [1.0, -1.0])
    sensor = NoisySensor(field, 3.0, seed=11)
    pts = [(0.0, 0.0), (0.3, 0.1), (0.31, 0.12), (0.7, -0.2)]
    for k in (0, 1, 5):
        sensor.begin_step(k)
        offsets = [sensor(x, y) - field(x, y) for x, y in pts]
        assert np.ptp(offsets) < 1e-12
        assert offsets[0] == pytest.approx(sensor.noise_at(k), abs=1e-12)
        assert offsets[0] != 0.0


def test_noise_restored_from_seed_and_step_index() -> None:
    field = QuadraticField(1.0, [0.0, 0.0])
    full = _noise_sequence(NoisySensor(field, 1.0, seed=3), range(50))
    first = NoisySensor(field, 1.0, seed=3)
    _noise_sequence(first, range(20))
    restored = NoisySensor(field, **first.get_state())
    assert restored.step_index == 19
    assert restored.current_noise == first.current_noise
    np.testing.assert_array_equal(_noise_sequence(restored, range(20, 50)), full[20:])


def test_noise_zero_std_and_validation() -> None:
    field = QuadraticField(1.0, [0.0, 0.0])
    sensor = NoisySensor(field, 0.0, seed=0)
    sensor.begin_step(3)
    assert sensor(1.0, 2.0) == field(1.0, 2.0)
    with pytest.raises(ValueError, match="noise.std must be >= 0"):
        NoisySensor(field, -1.0, seed=0)
    with pytest.raises(ValueError, match="noise.seed"):
        NoisySensor(field, 1.0, seed=-2)
    with pytest.raises(ValueError, match="step_index"):
        sensor.begin_step(-1)
