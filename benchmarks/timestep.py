"""Benchmark: what the RK4 step buys in accuracy, and what it costs (the choice of integrator.dt).

Runs one scenario from rest to ``--t`` at each step in ``--dts`` and at a fine reference step, and
prints per step: the body-pose error against the reference (|d theta|, |d z0|), the largest
vortex-position difference, how many vortices were removed for touching the body, how many steps
had to be refined into substeps (``simulation.RESOLVE_FRACTION``), and the wall time per
simulated second. Every step must divide the shedding interval (MODEL.md section 6).

With point vortices the wake does not converge at any practical step: newly shed vortices pass
close to strong older ones, and such encounters are unresolved at every dt tried. The pose error
then stops falling with dt (see docs/performance.md, "Time step"), which is what lets a scenario use
the cheapest step whose error is no worse than the finer ones.

    python benchmarks/timestep.py                        # Fig. 4 scenario, t = 0.5
    python benchmarks/timestep.py --t 0.25 --blob 0.1    # the same with a Krasny blob
    python benchmarks/timestep.py --json                 # merge into benchmarks/results.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

DEFAULT_DTS = (5e-3, 2.5e-3, 1.25e-3, 1e-3, 6.25e-4)


def run_once(scenario: str, t_end: float, dt: float, blob: float) -> dict:
    from taichi_fish.running import config
    from taichi_fish.running.runner import build

    cfg = config.load(scenario)
    cfg["run"]["t_end"] = t_end
    cfg.setdefault("integrator", {})["dt"] = dt
    if blob > 0:
        cfg.setdefault("wake", {})["blob"] = blob
    cfg = config.resolve(cfg)
    sim = build(cfg)
    start = time.perf_counter()
    sim.run(t_end)
    wall = time.perf_counter() - start
    s = sim.state
    return {"theta": s.theta, "z0": s.z0, "Z": s.Z.copy(), "t_shed": s.t_shed.copy(),
            "n_removed": s.n_removed, "n_refined": sim.n_refined, "wall_s": wall}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "source_seeking.toml"))
    p.add_argument("--t", type=float, default=0.5, help="simulated time of each run (default 0.5)")
    p.add_argument("--dts", type=float, nargs="+", default=list(DEFAULT_DTS))
    p.add_argument("--ref-dt", type=float, default=3.125e-4, help="reference step (default 3.125e-4)")
    p.add_argument("--blob", type=float, default=0.0, help="wake.blob for every run (default 0)")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"),
                   default=None, help="merge results into this JSON file")
    args = p.parse_args(argv)
    if args.t <= 0:
        p.error(f"--t must be > 0, got {args.t}")

    ref = run_once(args.scenario, args.t, args.ref_dt, args.blob)
    rows = []
    for dt in args.dts:
        r = run_once(args.scenario, args.t, dt, args.blob)
        # Compare the vortices both runs still have (same shedding times; removals may differ).
        common, ia, ib = np.intersect1d(np.round(r["t_shed"], 9), np.round(ref["t_shed"], 9),
                                        return_indices=True)
        dZ = float(np.abs(r["Z"][ia] - ref["Z"][ib]).max()) if common.size else float("nan")
        rows.append({
            "dt": dt,
            "d_theta": abs(r["theta"] - ref["theta"]),
            "d_z0": abs(r["z0"] - ref["z0"]),
            "max_d_vortex": dZ,
            "n_removed": r["n_removed"],
            "n_refined": r["n_refined"],
            "wall_per_sim_s": r["wall_s"] / args.t,
        })
    print(f"scenario {Path(args.scenario).name}, t = {args.t:g}, blob = {args.blob:g}, "
          f"reference dt = {args.ref_dt:g} ({ref['n_removed']} removed)")
    print(f"{'dt':>10} {'|d theta|':>10} {'|d z0|':>10} {'max|dZ_k|':>10} {'removed':>8} "
          f"{'refined':>8} {'wall/sim s':>11}")
    for r in rows:
        print(f"{r['dt']:>10.4g} {r['d_theta']:>10.2e} {r['d_z0']:>10.2e} {r['max_d_vortex']:>10.2e} "
              f"{r['n_removed']:>8d} {r['n_refined']:>8d} {r['wall_per_sim_s']:>11.2f}")
    if args.json:
        from _results import merge

        key = f"timestep:{Path(args.scenario).stem}:t={args.t:g}:blob={args.blob:g}"
        merge(key, {"reference_dt": args.ref_dt, "rows": rows}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
