"""Benchmark: local against full step refinement, step by step on a real wake.

Runs a scenario (default: Fig. 4) to ``--t`` and then on, until ``--steps`` steps have needed
refinement. Each of those steps is redone from its start state four ways: unrefined (one RK4
step, what the step would be without refinement), fully refined with m substeps, locally
refined with m substeps (``simulation.Simulation._step_local``), and fully refined with
MAX_SUBSTEPS (the reference). Printed per step and m: the body-pose error (|d theta| + |d z0|)
and the largest error of the near (|zeta| < LOCAL_RADIUS r_c) and far vortices against the
reference, and the wall time of each refinement.

    python benchmarks/refinement.py                 # Fig. 4, 4 refined steps after t = 8
    python benchmarks/refinement.py --dt 0.0025     # the same at half the scenario's step
    python benchmarks/refinement.py --json          # merge into benchmarks/results.json
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def _errors(a, ref, near: np.ndarray) -> tuple[float, float, float]:
    body = abs(a.theta - ref.theta) + abs(a.z0 - ref.z0)
    if a.Z.size != ref.Z.size:  # a vortex was removed in one of them
        return body, float("nan"), float("nan")
    n = near.size  # a vortex shed at the end of the step is appended after these
    d = np.abs(a.Z[:n] - ref.Z[:n])
    return body, float(d[near].max(initial=0.0)), float(d[~near].max(initial=0.0))


def compare(sim, m_values=(2, 4, 8)) -> list[dict]:
    """The four ways of one step from the simulation's current state (left unchanged)."""
    from taichi_fish.model.simulation import LOCAL_RADIUS, MAX_SUBSTEPS, _LocalFailed, _Unresolved

    good = sim.state.copy()
    near = np.abs(sim._circle_plane()) < LOCAL_RADIUS * sim.dyn.r_c

    fraction = sim.resolve_fraction

    def redo(method: str, m: int, check: bool = True):
        """The step by ``method`` with m substeps (``check=False``: no radial check)."""
        sim.state = good.copy()
        sim._k1 = None
        sim.resolve_fraction = fraction if check else 0.0
        start = time.perf_counter()
        try:
            getattr(sim, method)(m)
        except (_Unresolved, _LocalFailed) as exc:
            return None, type(exc).__name__
        finally:
            sim.resolve_fraction = fraction
        return sim.state.copy(), time.perf_counter() - start

    ref, _ = redo("_step", MAX_SUBSTEPS)
    plain, _ = redo("_step", 1, check=False)  # the unrefined step, resolved or not
    rows = []
    for m in m_values:
        full, t_full = redo("_step", m)
        local, t_local = redo("_step_local", m)
        row = {"t": good.step * sim.dt, "n": int(good.Z.size), "n_near": int(near.sum()), "m": m,
               "plain": _errors(plain, ref, near)}
        row["full"] = _errors(full, ref, near) if full is not None else t_full
        row["local"] = _errors(local, ref, near) if local is not None else t_local
        row["wall_full_s"] = t_full if full is not None else None
        row["wall_local_s"] = t_local if local is not None else None
        rows.append(row)
    sim.state = good
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "source_seeking.toml"))
    p.add_argument("--t", type=float, default=8.0, help="run to this time first (default 8)")
    p.add_argument("--steps", type=int, default=4, help="refined steps to compare (default 4)")
    p.add_argument("--dt", type=float, default=None, help="override integrator.dt")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"), default=None)
    args = p.parse_args(argv)

    from taichi_fish.base import backend
    from taichi_fish.base.progress import ProgressBar
    from taichi_fish.running import config
    from taichi_fish.running.runner import build

    backend.init("cpu")
    cfg = config.load(args.scenario)
    cfg["run"]["t_end"] = args.t
    if args.dt is not None:
        cfg["integrator"]["dt"] = args.dt
    sim = build(config.resolve(cfg))
    bar = ProgressBar(args.t)
    sim.run(args.t, lambda s: bar.update(s.t, s.state.Z.size, s.state.step))
    bar.close()
    rows: list[dict] = []
    found = 0
    while found < args.steps:
        good, refined = sim.state.copy(), sim.n_refined
        sim.step()
        if sim.n_refined > refined:
            found += 1
            after = sim.state
            sim.state = good
            rows += compare(sim)
            sim.state = after

    def fmt(e) -> str:
        return f"{e[0]:9.1e} {e[1]:9.1e} {e[2]:9.1e}" if isinstance(e, tuple) else f"{e:>29s}"

    print("errors against the MAX_SUBSTEPS reference: body |dtheta|+|dz0|, near max |dZ|, far max |dZ|")
    print(f"{'t':>8} {'N':>5} {'near':>4} {'m':>2} | {'unrefined':>29} | {'full m':>29} | "
          f"{'local m':>29} | {'ms full':>7} {'ms local':>8}")
    for r in rows:
        wf = f"{1e3 * r['wall_full_s']:7.1f}" if r["wall_full_s"] else f"{'-':>7}"
        wl = f"{1e3 * r['wall_local_s']:8.1f}" if r["wall_local_s"] else f"{'-':>8}"
        print(f"{r['t']:8.4f} {r['n']:5d} {r['n_near']:4d} {r['m']:2d} | {fmt(r['plain'])} | "
              f"{fmt(r['full'])} | {fmt(r['local'])} | {wf} {wl}")
    if args.json:
        from _results import merge

        merge("refinement", {"scenario": Path(args.scenario).name, "dt": sim.dt, "rows": rows}, args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
