"""Steering laws behind one interface (taichi_fish.steering.law): a user's law defined here runs
through ``taichi-fish run``, a Dask sweep and a killed-and-resumed run; the laws' errors are one
line; each built-in law's rates match a hand computation.

The laws below are imported by name (``law = "test_laws:Class"``) in subprocesses and sweep
workers, which get this directory on PYTHONPATH.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import taichi_fish
from taichi_fish.base import faults
from taichi_fish.base.errors import ConfigError
from taichi_fish.running import checkpoint
from taichi_fish.running import config as config_mod
from taichi_fish.running.cli import main
from taichi_fish.running.runner import build, execute
from taichi_fish.steering.controller import ExtremumSeeking
from taichi_fish.steering.law import Param, SteeringLaw, positive
from taichi_fish.steering.laws import BUILTIN, AttenuatingLaw, LeakyLaw, PaperLaw, PhaseLaw, SpeedLaw

TESTS = Path(__file__).resolve().parent
ROOT = TESTS.parent
SEEKING = ROOT / "scenarios" / "source_seeking.toml"


# --- user laws, as a researcher would write them --------------------------------------------

class OpenLoopLaw(SteeringLaw):
    """Psi = a omega cos(omega t), zeta_y(0) = 0: the forward gait written as a law."""

    gait_keys = ("a", "omega")
    n_states = 0

    def initial_state(self, J0):
        return np.zeros(0)

    def rates(self, t, state, J):
        return np.zeros(0), self.a * self.omega * math.cos(self.omega * t)

    @property
    def zeta_y_max(self):
        return self.a


class TurnDampingLaw(SteeringLaw):
    """Reads its own motion: the paper's dither plus beta_dot = -k (Omega - Omega_ref) + c xi
    sin(omega t) (one washout stage), beta clipped to +-beta_max."""

    reads_motion = True
    gait_keys = ("a", "omega")
    params = {"k": Param(0.05, "turn-rate gain"), "omega_ref": Param(0.5, "wanted turn rate"),
              "c": Param(1e-3, "ES gain"), "h": positive("washout corner", 10.0),
              "beta_max": positive("bound on |beta|", 0.2)}
    n_states = 2  # (x1, beta)

    def initial_state(self, J0):
        return np.array([J0 / self.h, 0.0])

    def rates(self, t, state, J, motion):
        U, V, Omega = motion
        x1, beta = state
        y1 = J - self.h * x1
        beta_dot = -self.k * (Omega - self.omega_ref) + self.c * y1 * math.sin(self.omega * t)
        return np.array([y1, beta_dot]), self.a * self.omega * math.cos(self.omega * t) + beta_dot

    @property
    def zeta_y_max(self):
        return self.a + self.beta_max

    def project(self, t, zeta_y, state):
        new = state.copy()
        new[1] = min(max(new[1], -self.beta_max), self.beta_max)
        return zeta_y + (new[1] - state[1]), new

    def outputs(self, t, state, J):
        return {"beta": float(state[1])}


class WideLaw(OpenLoopLaw):
    """Claims a camber bound beyond the circle (r_c = 1)."""

    @property
    def zeta_y_max(self):
        return 1.0


class NotALaw:
    pass


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(TESTS), str(ROOT), env.get("PYTHONPATH", "")])
    return env


def _cfg(law: str, **controller) -> dict:
    """A short Fig. 4 run (dt = 0.005) with ``law``."""
    return {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
            "controller": {"law": law, **controller}, "field": {"target": [10.0, 10.0]},
            "integrator": {"dt": 0.005}, "run": {"t_end": 0.05}}


# --- the contract: CLI, sweep, resume ---------------------------------------------------------

def test_user_law_runs_through_the_cli_and_matches_the_python_run(tmp_path):
    cfg = config_mod.resolve(_cfg("test_laws:TurnDampingLaw", k=0.1))
    path = tmp_path / "c.toml"
    path.write_text(config_mod.dumps(cfg))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "taichi_fish.running.cli", "run", str(path), "--out",
                        str(out), "--quiet", "--no-plot"], env=_env(), capture_output=True,
                       text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert "beta" in header and "xi" not in header  # the law's own columns
    result = taichi_fish.run(cfg)
    result.save(tmp_path / "py", plot=False)
    assert (tmp_path / "py" / "trajectory.csv").read_bytes() == (out / "trajectory.csv").read_bytes()
    assert config_mod.load(out / "config.toml")["controller"]["law"] == "test_laws:TurnDampingLaw"


def test_user_law_runs_on_dask_sweep_workers(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", _env()["PYTHONPATH"])  # the worker processes import it
    base = tmp_path / "base.toml"
    base.write_text(config_mod.dumps(config_mod.resolve(_cfg("test_laws:TurnDampingLaw"))))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'base = "{base}"\n[grid]\n"controller.k" = [0.0, 0.2]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    table = taichi_fish.sweep.load(out)
    assert list(table["status"]) == ["complete", "complete"], table["error"].tolist()
    finals = []
    for run in table["run"]:
        tr = np.genfromtxt(out / "runs" / run / "trajectory.csv", delimiter=",", names=True)
        finals.append(tr["beta"][-1])
    assert finals[0] != finals[1]  # k reached the law on the worker


def _killed_run(tmp_path, cfg):
    path = tmp_path / "c.toml"
    path.write_text(config_mod.dumps(cfg))
    out = tmp_path / "out"
    env = {**_env(), faults.ENV: "step:150:kill"}
    r = subprocess.run([sys.executable, "-m", "taichi_fish.running.cli", "run", str(path), "--out",
                        str(out), "--quiet", "--no-plot"], env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == -signal.SIGKILL, (r.returncode, r.stderr)
    return out


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
@pytest.mark.parametrize("law", ["test_laws:TurnDampingLaw", "speed", "attenuating"])
def test_kill_then_resume_is_bit_identical_with_a_law(tmp_path, law):
    """200 steps with noise on J, checkpoints every 30; killed at step 150, resumed from 120."""
    cfg = config_mod.resolve({"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
                              "controller": {"law": law, "noise_std": 2.0, "seed": 3},
                              "output": {"checkpoint_every": 0.03, "snapshot_every": 0.0},
                              "run": {"t_end": 0.2}})
    ref = tmp_path / "ref"
    assert execute(build(cfg), ref, progress=False, plot=False) == 0
    out = _killed_run(tmp_path, cfg)
    ck = checkpoint.load(out / checkpoint.NAME)
    assert ck["step"] == 120
    n_law = {"test_laws:TurnDampingLaw": 2 + 7, "speed": 4, "attenuating": 4}[law]
    assert ck["ctrl"].size == n_law  # the law's states (and the held motion) are checkpointed
    assert main(["resume", str(out), "--quiet", "--no-plot"]) == 0
    for name in ("trajectory.csv", "diagnostics.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name


def test_held_motion_is_the_mean_body_velocity_over_the_last_step():
    """What a reads_motion law is handed, from pose differences, against the dynamics' own
    (U, V, Omega) averaged over the same step: two computations of one quantity, O(dt^2) apart
    (steps that end in a shed are left out: the shed changes the body's velocity at once, after
    the step, so the row there is not the step's end velocity)."""
    cfg = _cfg("test_laws:TurnDampingLaw")
    cfg["integrator"] = {"dt": 0.001}
    sim = build(cfg)
    held = []
    sim.run(0.05, lambda s: held.append(s.state.ctrl[-3:].copy()))
    tr = sim.trajectory()
    held = np.array(held)
    steps = np.arange(1, len(held) + 1)
    keep = steps % sim.shed_every != 0
    assert len(tr["t"]) == len(held) + 1 and keep.sum() == 40
    for j, col in enumerate(("U", "V", "Omega")):
        mid = 0.5 * (tr[col][:-1] + tr[col][1:])  # step n's mean, trapezoid
        scale = np.abs(tr[col]).max()
        assert scale > 0.1
        np.testing.assert_allclose(held[keep, j], mid[keep], atol=5e-3 * scale)
    assert np.all(held[0] != 0.0)


# --- errors -----------------------------------------------------------------------------------

@pytest.mark.parametrize("law, words", [
    ("not a law!", "is neither a built-in law"),
    ("no_such_module_xyz:Law", "cannot import module 'no_such_module_xyz'"),
    ("test_laws:Missing", "has no class 'Missing'"),
    ("test_laws:NotALaw", "is not a steering law"),
    ("test_laws:WideLaw", "zeta_y_max of law 'test_laws:WideLaw' must be < foil.r_c"),
])
def test_a_bad_law_is_one_line_and_exit_2(tmp_path, capsys, law, words):
    path = tmp_path / "c.toml"
    path.write_text(f'[gait]\nkind = "source_seeking"\na = 0.3\n[controller]\nlaw = "{law}"\n')
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and words in err and "Traceback" not in err, err
    assert not out.exists()


def test_law_keys_are_checked_with_the_law_named():
    _, problems = config_mod.validate(_cfg("speed", k_v=1e-3, a_min=-0.1, foo=1.0))
    assert problems == ["controller.a_min must be > 0 for law 'speed', got -0.1",
                        "unknown key controller.foo for law 'speed'; allowed in [controller]: law, c, "
                        "h, beta_max, beta_rate_max, k_v, a_min, a_max, tau_a, noise_std, seed"]
    _, problems = config_mod.validate(_cfg("phase", beta_leak=1.0))
    assert len(problems) == 1 and "controller.beta_leak for law 'phase'" in problems[0]
    _, problems = config_mod.validate(_cfg("speed", a_max=0.8))  # 0.8 + 0.25 >= 1
    assert problems == ["controller.a_max + controller.beta_max must be < foil.r_c = 1.0 so "
                        "|zeta_y| < r_c, got 1.05"]


def test_law_objects_from_python():
    law = WideLaw(a=0.3, omega=20.0)
    with pytest.raises(ConfigError, match="must be < foil.r_c"):
        taichi_fish.run(_cfg("paper"), law=law)
    with pytest.raises(ConfigError, match="not a steering law"):
        build(_cfg("paper"), law=NotALaw())
    law = SpeedLaw(a=0.25, omega=18.0, k_v=1e-3)
    sim = build(_cfg("paper"), law=law)
    assert sim.state.ctrl.size == 4
    # the run's config names the law with its values, so resume rebuilds the same one
    again = build(config_mod.resolve(config_mod.tomllib.loads(config_mod.dumps(sim.config))))
    assert again.gait.law.describe() == law.describe() == {
        "law": "speed", "a": 0.25, "omega": 18.0, "c": 0.3, "h": 10.0, "beta_max": 0.25,
        "beta_rate_max": 0.5, "k_v": 1e-3, "a_min": 0.15, "a_max": 0.35, "tau_a": 0.5}
    # an ExtremumSeeking built by hand is the paper's (here leaky) law, recorded as such
    es = ExtremumSeeking(a=0.3, omega=20.0, c=0.3, h=10.0, beta_max=0.25, beta_rate_max=0.5,
                         beta_leak=0.7)
    assert build(_cfg("paper"), law=es).config["controller"]["law"] == "leaky"
    a, b = taichi_fish.run(_cfg("paper"), law=es), taichi_fish.run(_cfg("leaky", beta_leak=0.7))
    assert all(np.array_equal(a.trajectory[k], b.trajectory[k]) for k in a.trajectory)
    with pytest.raises(ConfigError, match="unknown key controller.k_v for law 'phase'"):
        PhaseLaw(a=0.3, omega=20.0, k_v=1.0)


def test_config_defaults_list_every_builtin_laws_keys(capsys):
    assert main(["config", "--defaults"]) == 0
    text = capsys.readouterr().out
    for name, cls in BUILTIN.items():
        assert f"law = {name!r}" in text or name == "paper"
        for key in cls.params:
            assert key in text


# --- selection keeps the old law's bits ---------------------------------------------------------

def test_paper_with_beta_leak_is_the_leaky_law_bit_for_bit():
    a = taichi_fish.run(_cfg("paper", beta_leak=1.5, noise_std=1.0))
    b = taichi_fish.run(_cfg("leaky", beta_leak=1.5, noise_std=1.0))
    c = taichi_fish.run(_cfg("paper", noise_std=1.0))
    for k in ("x", "y", "theta", "zeta_y", "beta"):
        assert np.array_equal(a.trajectory[k], b.trajectory[k]), k
    assert not np.array_equal(a.trajectory["beta"], c.trajectory["beta"])


def test_paper_law_is_extremum_seeking_bit_for_bit():
    law = PaperLaw(a=0.3, omega=20.0, c=0.3, h=10.0, beta_max=0.25, beta_rate_max=0.5)
    es = ExtremumSeeking(a=0.3, omega=20.0, c=0.3, h=10.0, beta_max=0.25, beta_rate_max=0.5)
    rng = np.random.default_rng(1)
    for _ in range(50):
        s, t, J = rng.normal(size=3), rng.uniform(0, 5), rng.normal() * 10
        d1, p1 = law.rates(t, s, J)
        d2, p2 = es.rates(t, s, J)
        assert np.array_equal(d1, d2) and p1 == p2


def test_open_loop_law_reproduces_the_forward_gait():
    """Psi = a omega cos(omega t), zeta_y0 = 0 through the law interface over 0.5 s against the
    forward gait (the same equations, computed by another path)."""
    fwd = {"gait": {"kind": "forward", "a": 0.3, "omega": 20.0}, "integrator": {"dt": 0.005},
           "run": {"t_end": 0.5}}
    seek = {**fwd, "gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
            "controller": {"law": "test_laws:OpenLoopLaw"}}
    a, b = taichi_fish.run(fwd).trajectory, taichi_fish.run(seek).trajectory
    assert len(a["t"]) == len(b["t"]) == 101
    for k in ("x", "y", "theta", "zeta_y", "U", "V", "Omega"):
        scale = max(np.abs(a[k]).max(), 1.0)
        np.testing.assert_allclose(b[k], a[k], rtol=0, atol=1e-12 * scale, err_msg=k)
    assert np.abs(a["x"]).max() > 0.5  # it swam


# --- each built-in law's rates against a hand computation -----------------------------------------

A, W, C, H, BMAX, BRATE = 0.3, 20.0, 0.3, 10.0, 0.25, 0.5


def _hand_washout(x1, x2, J):
    y1 = J - H * x1
    return y1, y1 - H * x2


def test_paper_and_leaky_rates_by_hand():
    t, J = 0.0123, -40.0
    x1, x2, beta = -3.9, 0.01, 0.1
    y1, xi = -1.0, -1.1  # J - h x1 = -40 + 39, y1 - h x2
    raw = C * xi * math.sin(W * t)  # small: not saturated
    for law, leak in ((PaperLaw(a=A, omega=W), 0.0), (LeakyLaw(a=A, omega=W, beta_leak=2.0), 2.0)):
        d, psi = law.rates(t, np.array([x1, x2, beta]), J)
        bd = raw - leak * beta
        assert d == pytest.approx([y1, xi, bd], rel=1e-15, abs=1e-15)
        assert psi == pytest.approx(A * W * math.cos(W * t) + bd, rel=1e-15)
    # saturated rate and the bound: at beta = beta_max an outward rate is zeroed
    d, psi = PaperLaw(a=A, omega=W).rates(math.pi / 40, np.array([0.0, 0.0, BMAX]), 100.0)
    assert d[2] == 0.0 and psi == pytest.approx(A * W * math.cos(math.pi / 2), abs=1e-15)
    d, _ = PaperLaw(a=A, omega=W).rates(math.pi / 40, np.array([0.0, 0.0, 0.0]), 100.0)
    assert d[2] == BRATE  # c xi sin = 0.3 * 100 * 1 clipped to beta_rate_max


def test_phase_rates_by_hand():
    law = PhaseLaw(a=A, omega=W, phi=0.7)
    t, J, s = 0.05, 3.0, np.array([0.2, 0.05, -0.1])
    y1, xi = _hand_washout(0.2, 0.05, J)  # 1.0, 0.5
    bd = C * xi * math.sin(W * t + 0.7)
    assert abs(bd) < BRATE
    d, psi = law.rates(t, s, J)
    assert d == pytest.approx([1.0, 0.5, bd], rel=1e-15)
    assert psi == pytest.approx(A * W * math.cos(W * t) + bd, rel=1e-15)
    # phi = 0 is the paper's law, bit for bit on the same inputs
    d0, p0 = PhaseLaw(a=A, omega=W, phi=0.0).rates(t, s, J)
    d1, p1 = PaperLaw(a=A, omega=W).rates(t, s, J)
    assert np.array_equal(d0, d1) and p0 == p1
    assert law.project(t, 0.5, np.array([0.0, 0.0, 0.3])) == (pytest.approx(0.45),
                                                            pytest.approx([0.0, 0.0, 0.25]))


def test_speed_rates_by_hand():
    law = SpeedLaw(a=A, omega=W, k_v=1e-3, a_min=0.15, a_max=0.35, tau_a=0.5)
    t, J, s = 0.1, 120.0, np.array([2.0, 0.5, 0.05, 0.28])
    y1, xi = _hand_washout(2.0, 0.5, J)  # 100, 95
    cmd = max(0.15, min(0.35, A - 1e-3 * y1))  # 0.2: J rises, the amplitude is cut
    amp_dot = (cmd - 0.28) / 0.5
    bd = max(-BRATE, min(BRATE, C * xi * math.sin(W * t)))
    d, psi = law.rates(t, s, J)
    assert d == pytest.approx([100.0, 95.0, bd, amp_dot], rel=1e-14)
    assert psi == pytest.approx(0.28 * W * math.cos(W * t) + amp_dot * math.sin(W * t) + bd, rel=1e-14)
    assert law.zeta_y_max == pytest.approx(0.6)
    # the projection holds A in [a_min, a_max], moving zeta_y by (A' - A) sin(omega t)
    z, new = law.project(t, 0.1, np.array([0.0, 0.0, 0.0, 0.4]))
    assert new[3] == 0.35 and z == pytest.approx(0.1 - 0.05 * math.sin(W * t), rel=1e-14)


def test_attenuating_rates_by_hand():
    law = AttenuatingLaw(a=A, omega=W, a_min=0.1, g0=20.0, tau_g=0.5)
    t, J, s = 0.2, 12.0, np.array([1.0, 0.1, 0.0, 10.0])
    y1, xi = _hand_washout(1.0, 0.1, J)  # 2, 1
    sn, cs = math.sin(W * t), math.cos(W * t)
    amp = 0.1 + 0.2 * 100.0 / (100.0 + 400.0)  # A(10) = 0.14
    dA = 2 * 0.2 * 10.0 * 400.0 / 500.0 ** 2
    g_dot = (xi * sn / amp - 10.0) / 0.5
    bd = C * xi * sn
    d, psi = law.rates(t, s, J)
    assert d == pytest.approx([2.0, 1.0, bd, g_dot], rel=1e-14)
    assert psi == pytest.approx(amp * W * cs + dA * g_dot * sn + bd, rel=1e-14)
    assert law.outputs(t, s, J)["amplitude"] == pytest.approx(0.14)
    assert law.initial_state(5.0)[3] == 60.0 and law.amplitude(60.0) == pytest.approx(0.28)


@pytest.mark.parametrize("law", [SpeedLaw(a=A, omega=W, k_v=2e-3),
                                 AttenuatingLaw(a=A, omega=W, g0=0.5)])
def test_psi_is_the_exact_rate_of_the_laws_camber(law):
    """RK4 of (zeta_y, state) with a synthetic J(t): the integrated zeta_y stays the camber the
    state describes, A sin(omega t) + beta, to the integrator's order (dt vs dt/2: ~16x)."""
    def camber(t, s):
        amp = s[3] if isinstance(law, SpeedLaw) else law.amplitude(s[3])
        return amp * math.sin(W * t) + s[2]

    def J_of(t):
        return 50.0 * math.sin(1.3 * t) + 20.0 * t

    def error(dt):
        s = law.initial_state(J_of(0.0))
        z, t = law.zeta_y0, 0.0
        for _ in range(int(round(1.0 / dt))):
            def f(tt, zz, ss):
                d, psi = law.rates(tt, ss, J_of(tt))
                return psi, d
            k1 = f(t, z, s)
            k2 = f(t + dt / 2, z + dt / 2 * k1[0], s + dt / 2 * k1[1])
            k3 = f(t + dt / 2, z + dt / 2 * k2[0], s + dt / 2 * k2[1])
            k4 = f(t + dt, z + dt * k3[0], s + dt * k3[1])
            z = z + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            s = s + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
            t += dt
        return abs(z - camber(t, s)), s

    e1, s1 = error(0.002)
    e2, _ = error(0.001)
    assert abs(s1[3] - law.initial_state(0.0)[3]) > 1e-3  # the amplitude's state moved
    assert e1 < 1e-8 and e2 < e1 / 8
