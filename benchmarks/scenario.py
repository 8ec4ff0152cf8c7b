"""Benchmark: host overhead per RK stage and the wall time of a whole scenario run.

1. Overhead: one right-hand-side evaluation (shape quantities, both kernel launches, the 3x3
   solve, Python) at small N, where the N x 2N arithmetic is negligible.
2. Whole run: the Fig. 4 source-seeking scenario (or --scenario) for --t-end seconds of
   simulated time with the chosen summation, reporting wall time and steps per second.

``--json`` merges the numbers into benchmarks/results.json under "scenario".
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def stage_overhead(ns=(0, 10, 100), repeats=400) -> list[dict]:
    from taichi_fish.model.dynamics import Dynamics

    dyn = Dynamics()
    rng = np.random.default_rng(0)
    rows = []
    for n in ns:
        shape = dyn.system(0.1).shape
        zeta = rng.uniform(1.5, 4, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
        Z, gamma = shape.F(zeta), rng.normal(0, 0.1, n)
        dyn.evaluate(0.2, 0j, 0.1, 0.5, Z, gamma)  # compile / warm up
        best = np.inf
        for _ in range(5):
            t0 = time.perf_counter()
            for i in range(repeats):
                dyn.evaluate(0.2, 0j, 0.1 + 1e-6 * i, 0.5, Z, gamma)
            best = min(best, (time.perf_counter() - t0) / repeats)
        rows.append({"n": n, "ms_per_stage": best * 1e3})
    return rows


def whole_run(scenario: str, t_end: float, summation: str | None) -> dict:
    from taichi_fish.base.progress import ProgressBar
    from taichi_fish.running import config
    from taichi_fish.running.runner import build

    cfg = config.load(scenario)
    cfg["run"]["t_end"] = t_end
    if summation:
        cfg["solver"]["summation"] = summation
    cfg = config.resolve(cfg)
    sim = build(cfg)
    bar = ProgressBar(t_end)
    t0 = time.perf_counter()
    sim.run(t_end, lambda s: bar.update(s.t, s.state.Z.size, s.state.step))
    wall = time.perf_counter() - t0
    bar.close()
    return {"scenario": Path(scenario).name, "t_end": t_end, "summation": cfg["solver"]["summation"],
            "wall_s": wall, "steps_per_s": sim.state.step / wall, "n_vortices": int(sim.state.Z.size)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "source_seeking.toml"))
    p.add_argument("--t-end", type=float, default=20.0)
    p.add_argument("--summation", choices=("direct", "fast", "auto"), default=None)
    p.add_argument("--overhead-only", action="store_true")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"), default=None)
    args = p.parse_args(argv)

    from taichi_fish.base import backend

    backend.init("cpu")
    out: dict = {"overhead": stage_overhead()}
    print("host overhead per RK stage (one right-hand side)")
    print(f"{'N':>6} {'ms/stage':>10}")
    for r in out["overhead"]:
        print(f"{r['n']:>6} {r['ms_per_stage']:>10.3f}")
    if not args.overhead_only:
        out["run"] = whole_run(args.scenario, args.t_end, args.summation)
        r = out["run"]
        print(f"\n{r['scenario']}: t_end = {r['t_end']}, summation = {r['summation']}: "
              f"wall {r['wall_s']:.1f} s, {r['steps_per_s']:.0f} steps/s, N = {r['n_vortices']}")
    if args.json:
        from _results import merge

        merge("scenario", out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
