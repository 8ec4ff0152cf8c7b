"""Benchmark: how late the body answers the camber dither, and the demodulation phase it calls for.

On the Fig. 4 gait (scenarios/source_seeking.toml: a = 0.3, omega = 20, h = 10, dt = 0.005) the
swimmer flaps open loop (the paper's law with c = 0, so beta stays 0 and zeta_y = a sin(omega t))
in the linear field J = y, the lateral coordinate of the nose (the start heading is +x). Over
the window [--t0, --t1] each signal s(t) is fitted by least squares to
``p sin(omega t) + q cos(omega t) + (a cubic in t)`` (the cubic takes the slow drift of the path),
so ``s ~ B sin(omega t + phase)`` with ``phase = atan2(q, p)``. Printed, in degrees:

- theta: the heading's phase (its lag behind the dither is ``-phase``);
- nose y: the nose's lateral swing;
- xi: the washout output the law demodulates, ``H(s)[J]``; with J = y this is the nose swing
  through the washout, whose own phase at omega is ``arg H(i omega)`` (printed too);
- the turn direction of beta > 0 (from a short run of the turning gait, beta = +0.1): the sign of
  the mean turn rate.

The law ``phase`` averages ``c xi sin(omega t + phi)``, which is ``c B cos(psi - phi) / 2`` with psi
the phase of xi: with beta > 0 turning toward +y the best phi is psi (toward -y: psi + pi). That
phi, wrapped into (-pi, pi], is the measured default of ``PhaseLaw`` (MEASURED_PHI in
taichi_fish/steering/laws/phase.py). ``--json`` merges the numbers into benchmarks/results.json
(key "yaw_lag"). Size: one run of t1 s and one of 1 s, about 5 s wall on 2 vCPUs (AMD EPYC).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def phase_at(t: np.ndarray, s: np.ndarray, omega: float) -> tuple[float, float]:
    """(amplitude B, phase) of the omega-component of ``s(t)`` (least squares with a cubic)."""
    tc = (t - t.mean()) / max(np.ptp(t), 1e-300)
    A = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t), tc, tc**2, tc**3])
    coef, *_ = np.linalg.lstsq(A, s, rcond=None)
    p, q = coef[0], coef[1]
    return float(math.hypot(p, q)), float(math.atan2(q, p))


def wrap(x: float) -> float:
    """``x`` in (-pi, pi]."""
    return float(math.pi - (math.pi - x) % (2 * math.pi))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "source_seeking.toml"))
    p.add_argument("--t0", type=float, default=2.0, help="start of the fitted window")
    p.add_argument("--t1", type=float, default=6.0, help="end of the fitted window (and the run)")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"),
                   default=None, help="merge results into this JSON file")
    args = p.parse_args(argv)

    from taichi_fish.fields import CallableField
    from taichi_fish.running import config
    from taichi_fish.running.runner import build
    from taichi_fish.steering.laws import PaperLaw
    from taichi_fish.steering.seeking import make_seeking_gait

    cfg = config.load(args.scenario)
    cfg["run"]["t_end"] = args.t1
    cfg["output"]["every"] = 0.0  # every step: the fit wants the whole oscillation
    cfg = config.resolve(cfg)
    g, c = cfg["gait"], cfg["controller"]
    omega, h = g["omega"], c["h"]
    law = PaperLaw(a=g["a"], omega=omega, c=0.0, h=h, beta_max=c["beta_max"],
                   beta_rate_max=c["beta_rate_max"])
    gait = make_seeking_gait(cfg, field=CallableField(lambda x, y: y), law=law)
    sim = build(cfg, gait=gait)
    sim.run(args.t1)
    tr = sim.trajectory()
    t = np.asarray(tr["t"])
    win = (t >= args.t0) & (t <= args.t1)
    rows = {}
    for name, col in (("theta", "theta"), ("nose y", "sensor_y"), ("xi", "xi")):
        rows[name] = phase_at(t[win], np.asarray(tr[col])[win], omega)
    z = np.asarray(tr["x"])[win] + 1j * np.asarray(tr["y"])[win]
    speed = float(abs(z[-1] - z[0]) / (t[win][-1] - t[win][0]))  # mean over the window
    H = (1j * omega / (1j * omega + h)) ** 2
    arg_H = float(np.angle(H))

    # which way beta > 0 turns: the turning gait, beta = +0.1, 1 s
    turn = config.resolve({**{k: v for k, v in cfg.items()},
                           "gait": {"kind": "turning", "a": g["a"], "omega": omega, "beta": 0.1},
                           "run": {**cfg["run"], "t_end": 1.0}})
    ts = build(turn)
    ts.run(1.0)
    th = np.asarray(ts.trajectory()["theta"])
    turn_sign = 1 if th[-1] > th[0] else -1
    psi = rows["xi"][1]
    phi = wrap(psi if turn_sign > 0 else psi + math.pi)

    print(f"yaw lag on the gait of {Path(args.scenario).name} (a = {g['a']}, omega = {omega}, "
          f"h = {h}, dt = {cfg['integrator']['dt']}), fit over t in [{args.t0}, {args.t1}], "
          f"mean speed there {speed:.3g}")
    print(f"{'signal':<10} {'amplitude':>12} {'phase (deg)':>12}")
    for name, (B, ph) in rows.items():
        print(f"{name:<10} {B:12.4g} {math.degrees(ph):12.2f}")
    print(f"{'arg H(iw)':<10} {abs(H):12.4g} {math.degrees(arg_H):12.2f}")
    print(f"beta > 0 turns toward {'+' if turn_sign > 0 else '-'}y "
          f"(theta {th[0]:.4g} -> {th[-1]:.4g} in 1 s)")
    print(f"demodulation phase phi = {phi:.4f} rad ({math.degrees(phi):.1f} deg); the paper's law "
          f"(phi = 0) keeps cos(phi) = {math.cos(phi):.3f} of the best average")
    if args.json:
        from _results import merge

        merge("yaw_lag", {
            "scenario": Path(args.scenario).name, "window": [args.t0, args.t1], "speed": speed,
            "phase_deg": {k: math.degrees(v[1]) for k, v in rows.items()},
            "amplitude": {k: v[0] for k, v in rows.items()},
            "arg_H_deg": math.degrees(arg_H), "beta_positive_turns": "+y" if turn_sign > 0 else "-y",
            "phi_rad": phi}, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
