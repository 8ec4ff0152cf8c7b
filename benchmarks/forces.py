"""Benchmark and study of the loads from the surface pressure (docs/forces.md).

Cost in a real run (``--seeking-cost T0 WINDOW``): the Fig. 4 scenario from its state at T0 (N ~
2000 at t = 8, vortices sliding along the body), a window with the loads off and on, alternated.

Cost (default): the same steps of a run at N vortices with ``[output] forces`` off and on, every
step recorded (the most expensive setting), from the same state; prints the wall time per step,
the time of the loads per recorded row (measured inside the run), the same for the step-by-step
reference (``LoadRecorder.reference``, a third run alternated with the two), the loads' time
against a step without them, and their share of the run.
The wake is a synthetic staggered street of N vortices 3-40 r_c behind the body (strengths
+-0.01): the cost depends on N, not on where the vortices are.

Study (``--study``): the forward gait over a small grid of (a, omega): mean power and energy per
distance of the centroid over whole shape cycles after a start-up time, and (``--seeking``) the
Fig. 4 source-seeking scenario. ``--figure PATH`` draws the loads over two forward-gait cycles.
The (a, omega) study over whole runs, with realizations, is the sweep file
``scenarios/sweeps/forward_power.toml`` (README "Forces, torque and power"); this one measures
over whole cycles of a window instead.

    python benchmarks/forces.py                       # cost at N = 2000
    python benchmarks/forces.py --no-cost --seeking-cost 8 2 --repeat 3   # in the Fig. 4 run
    python benchmarks/forces.py --n 500 2000 --json   # merge into benchmarks/results.json
    python benchmarks/forces.py --study --seeking --figure docs/forces_forward.png
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def synthetic_state(sim, n: int) -> None:
    """Put a staggered street of n vortices behind the body (world frame, body at rest pose)."""
    rng = np.random.default_rng(0)
    x = -np.linspace(3.0, 40.0, n)
    y = np.where(np.arange(n) % 2 == 0, 0.5, -0.5) + 0.05 * rng.standard_normal(n)
    s = sim.state
    s.Z = x + 1j * y
    s.gamma = np.where(np.arange(n) % 2 == 0, 0.01, -0.01)
    s.t_shed = np.zeros(n)


def cost(n: int, steps: int, repeat: int) -> dict:
    from taichi_fish.model.load_recorder import LoadRecorder
    from taichi_fish.running.runner import build

    walls: dict[bool, list[float]] = {False: [], True: []}
    loads: list[float] = []
    reference: list[float] = []
    for _ in range(repeat):  # off, on and the reference alternated: the machine's drift hits all
        for forces in (False, True, "reference"):
            sim = build({"gait": {"a": 0.2}, "output": {"forces": bool(forces), "every": 0.0}})
            synthetic_state(sim, n)
            if forces == "reference":  # LoadRecorder.reference, the step-by-step path
                sim.loads.loads = LoadRecorder.reference
            sim.step()  # compile and warm up
            spent = [0.0]
            if forces:
                inner = sim.loads.columns

                def timed(*a, inner=inner, spent=spent):
                    t0 = time.perf_counter()
                    r = inner(*a)
                    spent[0] += time.perf_counter() - t0
                    return r

                sim.loads.columns = timed
            t0 = time.perf_counter()
            for _ in range(steps):
                sim.step()
            wall = (time.perf_counter() - t0) / steps
            if forces == "reference":
                reference.append(spent[0] / steps)
                continue
            walls[forces].append(wall)
            if forces:
                loads.append(spent[0] / steps)
    off, on, per_row = min(walls[False]), min(walls[True]), min(loads)
    shares = [lo / w for lo, w in zip(loads, walls[True], strict=True)]  # each run's own share
    return {"n": n, "step_off_ms": 1e3 * off, "step_on_ms": 1e3 * on, "loads_per_row_ms": 1e3 * per_row,
            "reference_per_row_ms": 1e3 * min(reference), "loads_share_of_step": per_row / off,
            "overhead_measured": on / off - 1.0, "loads_share_of_run": min(shares),
            "loads_shares": shares}


def seeking_cost(t0: float, window: float, repeat: int) -> dict:
    """The loads' cost in the Fig. 4 run, where vortices slide along the body: run with the loads
    off to ``t0`` (N ~ 2000 at t = 8), then from that state ``window`` seconds with the loads off
    and on, alternated ``repeat`` times (rows every 0.01 as the scenario records)."""
    from taichi_fish.model.load_recorder import LoadRecorder
    from taichi_fish.running import config
    from taichi_fish.running.runner import build

    cfg = config.load(ROOT / "scenarios" / "source_seeking.toml")
    dt = cfg["integrator"]["dt"]
    sim = build(cfg)
    sim.loads = None
    while sim.state.step * dt < t0 - 1e-9:
        sim.step()
    start = sim.state.copy()
    walls: dict[bool, list[float]] = {False: [], True: []}
    cpus: dict[bool, list[float]] = {False: [], True: []}  # process CPU time, all threads
    inside, rows, n_poles = [], [], []
    for _ in range(repeat):
        for forces in (False, True):
            sim.state = start.copy()
            sim._zeta_memo = None
            sim.loads = LoadRecorder() if forces else None
            spent: list[float] = []
            if forces:
                inner = sim.loads.loads

                def timed(*a, inner=inner, spent=spent):
                    t = time.perf_counter()
                    r = inner(*a)
                    spent.append(time.perf_counter() - t)
                    n_poles.append(r.n_poles)
                    return r

                sim.loads.loads = timed
            t, c = time.perf_counter(), time.process_time()
            n0 = sim.state.step
            while (sim.state.step - n0) * dt < window - 1e-9:
                sim.step()
            walls[forces].append(time.perf_counter() - t)
            cpus[forces].append(time.process_time() - c)
            if forces:
                inside.append(sum(spent) / walls[True][-1])
                rows.append(len(spent))
    off, on = min(walls[False]), min(walls[True])
    return {"t0": t0, "window": window, "n_vortices": int(sim.state.Z.size), "rows": rows[0],
            "wall_off_s": off, "wall_on_s": on, "walls_off_s": walls[False], "walls_on_s": walls[True],
            "share_by_wall": (on - off) / on, "share_inside": min(inside),
            "cpu_off_s": cpus[False], "cpu_on_s": cpus[True],
            "share_by_cpu": (min(cpus[True]) - min(cpus[False])) / min(cpus[True]),
            "shares_inside": inside, "mean_poles": float(np.mean(n_poles))}


def forward_run(a: float, omega: float, t_end: float, dt: float):
    from taichi_fish.running.runner import run

    return run({"gait": {"kind": "forward", "a": a, "omega": omega}, "integrator": {"dt": dt},
                "run": {"t_end": t_end}, "output": {"every": 0.0}})


def cycle_means(res, t_start: float, period: float) -> dict:
    """Work, mean power and energy per distance over the whole cycles after t_start."""
    from taichi_fish.model.loads import load_summary

    tr = res.trajectory
    t = tr["t"]
    n_cycles = int((t[-1] - t_start) / period + 1e-9)
    keep = (t >= t_start - 1e-12) & (t <= t_start + n_cycles * period + 1e-12)
    part = {k: v[keep] for k, v in tr.items()}
    s = load_summary(part, 1.0, 0.74)
    x = part["x"]
    return {"cycles": n_cycles, "mean_power": s["mean_power"],
            "energy_per_distance": s["energy_per_distance"],
            "speed": float((x[-1] - x[0]) / (part["t"][-1] - part["t"][0]))}


def study(amplitudes, omegas, t_end: float, dt: float) -> list[dict]:
    rows = []
    for a in amplitudes:
        for omega in omegas:
            period = 2 * np.pi / omega
            t0 = time.perf_counter()
            res = forward_run(a, omega, t_end, dt)
            m = cycle_means(res, t_start=max(period, 0.5 * t_end - period), period=period)
            rows.append({"a": a, "omega": omega, **m, "n_vortices": int(res.wake_Z.size),
                         "wall_s": time.perf_counter() - t0})
            print(f"  a = {a:4.2f} omega = {omega:5.1f}: mean power {m['mean_power']:9.4f}, "
                  f"energy/distance {m['energy_per_distance']:9.4f}, speed {m['speed']:7.4f} "
                  f"({m['cycles']} cycles, {rows[-1]['wall_s']:.0f} s)", flush=True)
    return rows


def seeking(t_end: float) -> dict:
    from taichi_fish.model.loads import load_summary
    from taichi_fish.running import config
    from taichi_fish.running.runner import run

    cfg = config.load(ROOT / "scenarios" / "source_seeking.toml")
    cfg["run"]["t_end"] = t_end
    cfg["output"]["every"] = 0.0
    t0 = time.perf_counter()
    res = run(cfg)
    s = load_summary(res.trajectory, 1.0, 0.74)
    return {"t_end": t_end, **s, "wall_s": time.perf_counter() - t0}


def figure(path: str, a: float = 0.1, omega: float = 15.0) -> None:
    from taichi_fish.flow.plotting import plot_forces

    period = 2 * np.pi / omega
    res = forward_run(a, omega, 4.0, 1e-3)
    plot_forces(res, path, t_range=(4.0 - 2 * period, 4.0))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, nargs="+", default=[2000], help="wake sizes of the cost table")
    p.add_argument("--steps", type=int, default=20, help="timed steps per configuration")
    p.add_argument("--repeat", type=int, default=2, help="best of this many repetitions")
    p.add_argument("--study", action="store_true", help="forward gait over (a, omega)")
    p.add_argument("--a", type=float, nargs="+", default=[0.1, 0.2, 0.3])
    p.add_argument("--omega", type=float, nargs="+", default=[10.0, 15.0, 20.0])
    p.add_argument("--t", type=float, default=3.0, help="simulated time of each study run")
    p.add_argument("--dt", type=float, default=1e-3)
    p.add_argument("--seeking", type=float, nargs="?", const=4.0, default=None,
                   help="also the Fig. 4 source-seeking scenario for this long (default 4)")
    p.add_argument("--figure", default=None, help="draw the loads of two forward-gait cycles")
    p.add_argument("--no-cost", action="store_true")
    p.add_argument("--seeking-cost", type=float, nargs=2, metavar=("T0", "WINDOW"), default=None,
                   help="cost in the Fig. 4 run: WINDOW seconds from its state at T0 (8 2: N ~ 2000)")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"), default=None)
    args = p.parse_args(argv)

    from taichi_fish.base import backend

    backend.init("cpu")
    data: dict = {}
    if not args.no_cost:
        print("loads cost, every step recorded (shared machine: take the ratio, not the times)")
        print(f"{'N':>6} {'step off ms':>12} {'step on ms':>11} {'loads/row ms':>13} "
              f"{'reference ms':>13} {'of a step':>10} {'overhead':>9} {'loads share':>12}")
        data["cost"] = []
        for n in args.n:
            r = cost(n, args.steps, args.repeat)
            data["cost"].append(r)
            print(f"{n:6d} {r['step_off_ms']:12.2f} {r['step_on_ms']:11.2f} "
                  f"{r['loads_per_row_ms']:13.3f} {r['reference_per_row_ms']:13.3f} "
                  f"{100 * r['loads_share_of_step']:9.1f}% {100 * r['overhead_measured']:8.1f}% "
                  f"{100 * r['loads_share_of_run']:11.1f}%", flush=True)
    if args.seeking_cost:
        r = seeking_cost(*args.seeking_cost, args.repeat)
        data["seeking_cost"] = r
        print(f"Fig. 4 run from t = {r['t0']} for {r['window']} s (N = {r['n_vortices']}, "
              f"{r['rows']} rows, {r['mean_poles']:.0f} near poles per row on average):")
        print(f"  wall off {r['wall_off_s']:.2f} s, on {r['wall_on_s']:.2f} s (best of {args.repeat}); "
              f"loads' share: {100 * r['share_inside']:.1f}% timed inside the run, "
              f"{100 * r['share_by_wall']:.1f}% by wall difference, "
              f"{100 * r['share_by_cpu']:.1f}% by CPU-time difference", flush=True)
    if args.study:
        print(f"forward gait, t = {args.t}, dt = {args.dt}: means over whole cycles in the second half")
        data["study"] = study(args.a, args.omega, args.t, args.dt)
    if args.seeking is not None:
        data["seeking"] = seeking(args.seeking)
        s = data["seeking"]
        print(f"source seeking (Fig. 4), t = {s['t_end']}: work {s['work']:.4f}, mean power "
              f"{s['mean_power']:.4f}, energy/distance {s['energy_per_distance']:.4f}")
    if args.figure:
        figure(args.figure)
        print(f"figure: {args.figure}")
    if args.json:  # the cost table and the study under their own keys (each run may do one)
        from _results import merge

        if "cost" in data:
            merge("forces", {"cost": data["cost"]}, args.json)
        if "seeking_cost" in data:
            r = data["seeking_cost"]  # one key per window: a whole run and a window both kept
            merge(f"forces_seeking_cost_t{r['t0']:g}_{r['window']:g}s", r, args.json)
        study_part = {k: data[k] for k in ("study", "seeking") if k in data}
        if study_part:
            merge("forces_study", {**study_part, "t": args.t, "dt": args.dt}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
