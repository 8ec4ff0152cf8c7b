"""Drag on the body (MODEL.md section 10, docs/drag.md): the drag-off model is the paper's bit for
bit, Newton holds with the drag added to the pressure loads, the impulse is the time integral of
the drag, the dissipation is never negative, a coast decays as the drag law says, and a run with
drag resumes from its checkpoint bit for bit."""

import math

import numpy as np
import pytest

from taichi_fish.base.errors import BadFileError, ConfigError
from taichi_fish.model import loads as ld
from taichi_fish.model.drag import Drag, DragLaw, centroid_velocity, dissipation
from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.momentum import MomentumSystem, vortex_impulse
from taichi_fish.model.shape import Shape
from taichi_fish.model.simulation import BASE_COLUMNS, SimState, Simulation
from taichi_fish.running import config
from taichi_fish.running.runner import build
from taichi_fish.steering.gaits import CallableGait, SinusoidalGait

#: A drag strong enough to matter within a few tenths of a time unit at the gaits' speeds.
LAW = DragLaw(k_t=0.4, k_n=3.0, c_t=0.3, c_n=1.5, k_r=0.5, c_r=0.2)


def _run(dt, law=LAW, t_end=0.2, shed=0.01, a=0.2, **kw):
    sim = Simulation(Dynamics(), SinusoidalGait(a, 15.0), dt=dt, shed_interval=shed, forces=True,
                     drag=law, **kw)
    sim.run(t_end)
    return sim, sim.trajectory()


def _base(sim):
    tr = sim.trajectory()
    return np.column_stack([tr[c] for c in BASE_COLUMNS]), sim.state.Z.copy()


def test_zero_drag_is_off():
    """Every coefficient 0 (the default, or a [drag] section of zeros) builds no drag at all."""
    assert not DragLaw().active and LAW.active
    sim = build({"drag": {"k_t": 0.0, "c_r": 0.0}, "run": {"t_end": 0.01}})
    assert sim.drag is None and build({"run": {"t_end": 0.01}}).drag is None
    assert build({"drag": {"c_n": 0.1}, "run": {"t_end": 0.01}}).drag is not None


@pytest.mark.parametrize("refinement", ["local", "full"])
def test_drag_path_with_zero_law_equals_the_paper_model(refinement):
    """The drag code path itself (six-slot RK tuples, the balance with its external impulse in
    every stage, sheds and refined steps), forced on with a zero law, gives the drag-off
    trajectory and wake bit for bit: the plumbing adds nothing."""
    runs = []
    for forced in (False, True):
        sim = Simulation(Dynamics(), SinusoidalGait(0.3, 20.0), dt=5e-3, shed_interval=5e-3,
                         refinement=refinement, resolve_fraction=0.1)  # many refined steps
        if forced:
            sim.drag = Drag(DragLaw())
        sim.run(0.4)
        runs.append((_base(sim), sim.n_refined, sim.n_local, sim.state.Pi, sim.state.Lam))
    (off, n_ref, n_loc, _, _), (on, n_ref2, n_loc2, Pi, Lam) = runs
    assert np.array_equal(off[0], on[0]) and np.array_equal(off[1], on[1])
    assert (n_ref, n_loc) == (n_ref2, n_loc2) and n_ref > 0  # refined steps are exercised
    assert refinement == "full" or n_loc > 0
    assert Pi == 0 and Lam == 0


def test_drag_changes_the_trajectory():
    """With drag on the same gait swims slower (the comparison above is not vacuous)."""
    _, off = _run(2e-3, law=None, t_end=0.3)
    sim, on = _run(2e-3, t_end=0.3)
    assert on["x"][-1] < off["x"][-1] - 1e-4
    assert sim.max_residual < 1e-12


def _newton_errors(dt, with_drag=True):
    """Max |F_p + F_d - m_b a_cm| and |tau_p + tau_d - d(I_cm Omega)/dt| between sheds (relative),
    the accelerations by central differences of the recorded trajectory inside each shed interval
    (as tests/test_loads.py's check of the pressure loads alone)."""
    sim, tr = _run(dt)
    k = int(round(0.01 / dt))
    X = ld.centroid_path(tr, 1.0, 0.74)
    m_b = Shape(0.0).area
    spin = Shape(0.0).I_cm() * tr["Omega"]  # I_cm does not depend on the camber
    F = tr["Fx"] + 1j * tr["Fy"] + with_drag * (tr["drag_x"] + 1j * tr["drag_y"])
    tau = tr["torque"] + with_drag * tr["drag_torque"]
    i = np.arange(1, len(tr["t"]) - 1)
    i = i[i % k != 0]  # positions are continuous across a shed, velocities are not
    a_cm = (X[i + 1] - 2 * X[i] + X[i - 1]) / dt**2
    j = i[(i + 1) % k != 0]  # the row at a shed holds the velocity after it
    d_spin = (spin[j + 1] - spin[j - 1]) / (2 * dt)
    return (np.max(np.abs(F[i] - m_b * a_cm)) / np.max(np.abs(F)),
            np.max(np.abs(tau[j] - d_spin)) / np.max(np.abs(tau)))


def test_newton_with_drag_between_sheds():
    """m_b dv_cm/dt = F_pressure + F_drag and I_cm dOmega/dt = tau_pressure + tau_drag (world
    frame), to the error of the differences, which falls as dt^2; the pressure loads alone miss
    by the drag."""
    coarse, fine = _newton_errors(2e-3), _newton_errors(1e-3)
    for c, f in zip(coarse, fine, strict=True):
        assert f < 1e-3
        assert f < c / 3
    assert min(_newton_errors(1e-3, with_drag=False)) > 30 * max(fine)


def _total_impulse(dyn, s, tr_row_q, Psi):
    """Linear (world) and angular (about the world origin) impulse of body and fluid, from the
    added mass, the numpy vortex impulse and the body's impulse rows (MODEL.md section 4)."""
    system = MomentumSystem(Shape(s.zeta_y))
    zeta = dyn.shape(s.zeta_y).F_inv(np.exp(-1j * s.theta) * (s.Z - s.z0))
    A_v, P_v = vortex_impulse(system, zeta, s.gamma)
    q = np.append(tr_row_q, Psi)
    T = system.M[:3] + system.body.impulse_matrix()
    A, Px, Py = T @ q
    P_body = complex(Px, Py) + P_v
    A_body = A + A_v
    Pi = np.exp(1j * s.theta) * P_body
    return Pi, A_body + (s.z0.conjugate() * Pi).imag


def _trapezoid_between_sheds(f, t, dt, interval=0.01):
    """Trapezoidal integral of rows f(t) recorded every step, whose row at a shed holds the value
    after it: the value before it is extrapolated (quadratic) from the three rows before."""
    k = int(round(interval / dt))
    left = f[:-1].copy()
    right = f[1:].copy()
    i = np.arange(1, len(t))
    at_shed = (i % k == 0) & (i >= 3)
    right[at_shed] = 3 * f[i[at_shed] - 1] - 3 * f[i[at_shed] - 2] + f[i[at_shed] - 3]
    return np.sum(0.5 * (left + right) * np.diff(t))


def test_impulse_is_the_time_integral_of_the_drag():
    """Pi(t) (the state) equals the trapezoidal integral of the recorded drag F_w, and Lambda that
    of tau + Im(conj(Z_cm) F_w), to O(dt^2); and the impulse of body and fluid computed afresh
    (added mass, vortex impulse, body rows) equals (Pi, Lambda) to rounding."""
    errors = []
    for dt in (2e-3, 1e-3):
        sim, tr = _run(dt, t_end=0.3)
        F = tr["drag_x"] + 1j * tr["drag_y"]
        Z_cm = ld.centroid_path(tr, 1.0, 0.74)
        dL = tr["drag_torque"] + (np.conj(Z_cm) * F).imag
        t = tr["t"]
        Pi, Lam = _trapezoid_between_sheds(F, t, dt), _trapezoid_between_sheds(dL, t, dt)
        s = sim.state
        scale = abs(s.Pi) + abs(s.Lam)
        assert scale > 1e-2
        errors.append(max(abs(Pi - s.Pi), abs(Lam - s.Lam)) / scale)
        Psi = 0.2 * 15.0 * math.cos(15.0 * sim.t)
        q = np.array([tr["Omega"][-1], tr["U"][-1], tr["V"][-1]])
        P_tot, A_tot = _total_impulse(sim.dyn, s, q, Psi)
        assert abs(P_tot - s.Pi) < 1e-12 * (1 + abs(s.Pi)) and abs(A_tot - s.Lam) < 1e-12 * (1 + abs(s.Lam))
        assert sim.max_residual < 1e-13
    assert errors[1] < 1e-4 and errors[1] < errors[0] / 3


def test_dissipation_is_never_negative(rng):
    """D = -Re(conj(F_b) v_cm) - tau Omega >= 0 for any velocities and any non-negative law, and
    along a run (where it is positive)."""
    for _ in range(200):
        law = DragLaw(*rng.random(6) * rng.integers(0, 2, 6))
        v, Om = complex(*rng.normal(size=2)), float(rng.normal())
        F_b, tau = law.body_loads(v, Om)
        assert dissipation(F_b, tau, v, Om) >= 0.0
    _, tr = _run(2e-3, t_end=0.2)
    assert tr["dissipation"].min() >= 0.0 and tr["dissipation"].max() > 1e-3


def _coast(law, dt, U0=1.5, t_end=2.0):
    """A rigid foil (Psi = 0, zeta_y = 0), no wake, set moving along its chord: the start-up
    leaves impulse Pi = m_eff U0 (an impulsive start), then only drag acts."""
    system = MomentumSystem(Shape(0.0))
    m_eff = system.body.m_b + system.M[1, 1]  # surge is decoupled from sway and yaw at zeta_y = 0
    state = SimState(Pi=complex(m_eff * U0, 0.0))
    sim = Simulation(Dynamics(), CallableGait(lambda t, pose: 0.0), dt=dt, shed_interval=None,
                     drag=law, state=state)
    sim.run(t_end)
    return sim.trajectory(), m_eff


def test_coast_decays_as_the_linear_law_says():
    """Linear surge drag: m_eff dU/dt = -k_t U, U = U0 exp(-k_t t / m_eff), m_eff = m_b + M_UU
    (body plus added mass along the chord); V, Omega stay zero."""
    k_t = 0.8
    tr, m_eff = _coast(DragLaw(k_t=k_t), 0.02)
    exact = 1.5 * np.exp(-k_t * tr["t"] / m_eff)
    assert np.max(np.abs(tr["U"] - exact)) < 1e-8
    assert tr["U"][-1] < 0.5 * 1.5  # it did decay
    assert np.max(np.abs(tr["V"])) + np.max(np.abs(tr["Omega"])) < 1e-14
    x_exact = 1.5 * m_eff / k_t * (1 - np.exp(-k_t * tr["t"] / m_eff))
    assert np.max(np.abs(tr["x"] - x_exact)) < 1e-8


def test_coast_decays_as_the_quadratic_law_says():
    """Quadratic surge drag: m_eff dU/dt = -c_t U^2, U = U0 / (1 + c_t U0 t / m_eff); a wrong
    effective mass (the body's alone) misses by far more than the tolerance."""
    c_t = 0.6
    tr, m_eff = _coast(DragLaw(c_t=c_t), 0.02)
    t = tr["t"]
    exact = 1.5 / (1 + c_t * 1.5 * t / m_eff)
    assert np.max(np.abs(tr["U"] - exact)) < 1e-7
    wrong = 1.5 / (1 + c_t * 1.5 * t / Shape(0.0).area)
    assert np.max(np.abs(tr["U"] - wrong)) > 1e-2


def test_drag_law_values():
    """F_b and tau straight from MODEL.md section 10 for one velocity."""
    law = DragLaw(k_t=1.0, k_n=2.0, c_t=3.0, c_n=4.0, k_r=5.0, c_r=6.0)
    F_b, tau = law.body_loads(3 + 4j, -2.0)
    assert F_b == complex(-(1 + 3 * 5) * 3, -(2 + 4 * 5) * 4)
    assert tau == -(5 + 6 * 2) * -2.0
    system = MomentumSystem(Shape(0.2))
    body = system.body
    q = np.array([0.3, 1.1, -0.4])
    v = centroid_velocity(system, q, 0.7)
    assert v == pytest.approx(complex(1.1, -0.4) + 0.3j * body.z_cm + body.dz_cm * 0.7, abs=1e-15)


@pytest.mark.parametrize("value, words", [(-0.1, ">= 0"), (float("nan"), "finite"),
                                          (float("inf"), "finite"), ("x", "number")])
def test_bad_drag_coefficient_is_a_config_error(value, words):
    with pytest.raises(ConfigError) as err:
        config.resolve({"drag": {"k_n": value}})
    assert "drag.k_n" in str(err.value) and words in str(err.value)
    with pytest.raises(ConfigError, match="unknown key drag.k_x"):
        config.resolve({"drag": {"k_x": 1.0}})
    with pytest.raises(ValueError, match="drag.c_r"):
        DragLaw(c_r=-1.0)


def test_cli_rejects_a_negative_coefficient(tmp_path):
    from taichi_fish.running.cli import main

    cfg = tmp_path / "bad.toml"
    cfg.write_text("[drag]\nc_t = -1.0\n")
    assert main(["run", str(cfg), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert not (tmp_path / "out" / "trajectory.csv").exists()


DRAG_CFG = {"gait": {"a": 0.2}, "drag": {"k_t": 0.4, "k_n": 3.0, "c_t": 0.3, "k_r": 0.5},
            "run": {"t_end": 0.08},
            "output": {"every": 0.005, "checkpoint_every": 0.03, "snapshot_every": 0.0}}


def test_resume_with_drag_is_bit_for_bit(tmp_path, stop_at):
    """A run with drag stopped mid-way and resumed writes the same trajectory (drag columns
    included) and drag_work as an uninterrupted one."""
    import json

    from taichi_fish.running.runner import execute, resume

    a, b = tmp_path / "a", tmp_path / "b"
    assert execute(build(DRAG_CFG), a, progress=False, plot=False) == 0
    sim = build(DRAG_CFG)
    stop_at(sim, 47)
    assert execute(sim, b, progress=False, plot=False) == 130
    again = resume(b)
    assert again.state.Pi != 0
    assert execute(again, b, progress=False, plot=False, resumed=True) == 0
    for name in ("diagnostics.csv", "trajectory.csv"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    assert sa["drag_work"] == sb["drag_work"] > 0
    header = (a / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert {"drag_x", "drag_y", "drag_torque", "dissipation"} <= set(header)


def test_checkpoint_without_impulse_is_refused_with_drag(tmp_path):
    """A checkpoint written without drag (no impulse in it) resumes a run without drag, but a
    config with drag is told which format the file is and why it cannot continue."""
    from taichi_fish.running import checkpoint
    from taichi_fish.running.runner import execute

    cfg = {**DRAG_CFG, "drag": {}}
    out = tmp_path / "a"
    assert execute(build(cfg), out, progress=False, plot=False) == 0
    ckpt = checkpoint.load(out / checkpoint.NAME)
    assert "impulse" not in ckpt
    checkpoint.restore(build(cfg), ckpt)  # the drag-off run continues
    with pytest.raises(BadFileError, match="format 2 written without drag"):
        checkpoint.restore(build(DRAG_CFG), ckpt)


def test_drag_work_is_the_integral_of_the_dissipation(tmp_path):
    """summary.json's drag_work of a streamed run equals the trapezoid of its dissipation column,
    and that of the in-memory Result; forces.png is drawn with the drag."""
    import json

    from taichi_fish.running.runner import execute, run

    out = tmp_path / "r"
    assert execute(build(DRAG_CFG), out, progress=False, plot=True) == 0
    data = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    expect = np.sum(0.5 * (data["dissipation"][1:] + data["dissipation"][:-1]) * np.diff(data["t"]))
    got = json.loads((out / "summary.json").read_text())["drag_work"]
    assert got == pytest.approx(expect, rel=1e-8) and got > 0
    assert run(DRAG_CFG).summary()["drag_work"] == pytest.approx(got, rel=1e-8)
    assert (out / "forces.png").stat().st_size > 1000


def test_drag_in_the_taichi_owned_layout(monkeypatch):
    """The layout a GPU arch runs (kernel-buffer stages, held positions, sheds reading them where
    they are), forced on the CPU: a run with drag agrees with the host layout's."""
    from taichi_fish.base import backend

    ref, _ = _run(2e-3, t_end=0.1)
    monkeypatch.setattr(backend, "TAICHI_OWNED", True)
    got, _ = _run(2e-3, t_end=0.1)
    assert got.dyn.owned and got.state.n_shed == ref.state.n_shed > 0
    assert abs(got.state.Pi - ref.state.Pi) < 1e-12 and abs(got.state.Lam - ref.state.Lam) < 1e-12
    assert abs(got.state.z0 - ref.state.z0) < 1e-12 and abs(got.state.theta - ref.state.theta) < 1e-12
