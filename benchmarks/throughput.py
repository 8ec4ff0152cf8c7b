"""Whole runs against the machine's own limit: the direct sum's pair rate and the bound it sets.

1. The pair rate: the package's direct velocity kernel (``kernels.wake.wake_velocity_direct``, as
   ``Dynamics`` launches it: N vortex targets x 2N sources, vortices and images) timed at
   N = ``--rate-n`` in its serial and its parallel form, best of ``--rate-reps``; pair terms per
   second = 2 N^2 / time.
2. Runs (``taichi-fish``'s own runner, in this process): each run counts the pair terms of its
   vortex sums (``summary.json``'s ``pair_terms``, refined steps and near sets included) and its
   lower bound is serial / rate_serial + parallel / rate_parallel (+ the fast summation's
   near-field terms at the parallel rate), at the rate measured before the run and again after
   it. Beside the wall time of ``Simulation.run`` it reports where the time went: inside the
   direct kernels (timed at each launch), the fast summation's calls (split into the tree and
   its lists built on the host, the far field, and the evaluation at the targets, whose
   near-field pairs are set against their bound at the parallel direct rate), the loads of the
   recorded rows (``model.loads``), and the rest (host work of the steps: the geometry, the
   balance, the gait, shedding, the RK stages, recording).

   - ``fig4``: scenarios/source_seeking.toml as configured (20 s, 4 000 vortices, dt = 5e-3);
   - ``forward``: scenarios/forward.toml for 30 s at dt = 5e-3 (one shed per step: 6 000
     vortices), direct summation;
   - ``forward_fast``: the same with ``[solver] summation = "fast"``.

``--t-end T`` shortens every run (a quick check: ``--t-end 2``). The full runs take minutes each
on a 2-core machine; the load average is printed beside each.

    python benchmarks/throughput.py --runs fig4,forward,forward_fast [--t-end 2] [--json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _results import cpu_model  # noqa: E402 (benchmarks/ on the path first)


class _Timed:
    """A launcher wrapper that adds the wall time of each launch to ``spent`` (the kernels
    run synchronously on the CPU, so the call's time is the kernel's)."""

    def __init__(self, inner, spent: list[float]):
        self.inner, self.spent = inner, spent

    def __call__(self, *args):
        t0 = time.perf_counter()
        out = self.inner(*args)
        self.spent[0] += time.perf_counter() - t0
        return out


#: The fast summation's stages (``vortex_sums.summation._fast``'s ``timings``) by part: the tree
#: and its lists built on the host, the far field (multipoles up, M2L, locals down) and the
#: evaluation at the targets (the near-field pairs and the local expansions, one kernel).
FAST_PARTS = {"host": ("tree", "traverse", "prepare"), "far": ("upward", "m2l", "downward"),
              "eval": ("eval",)}


class _StageTimes:
    """Wraps ``summation._fast`` so that every call adds its stage times to ``total``."""

    def __init__(self, inner, total: dict[str, float]):
        self.inner, self.total = inner, total

    def __call__(self, *args, **kw):
        times: dict[str, float] = {}
        out = self.inner(*args, timings=times, **kw)
        for k, v in times.items():
            self.total[k] = self.total.get(k, 0.0) + v
        return out


def pair_rate(n: int, reps: int) -> dict[str, float]:
    """Pair terms per second of the direct kernel, serial and parallel, at n vortices."""
    from taichi_fish.model import dynamics as dm
    from taichi_fish.model.dynamics import Dynamics

    dyn = Dynamics()
    rng = np.random.default_rng(0)
    zeta = rng.uniform(1.5, 30.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z = dyn.system(0.1).shape.F(zeta)
    gamma = rng.normal(0, 0.01, n)
    launch = dyn._launch_direct[dm.HOST]
    captured = []

    def capture(*args):
        captured.append(args)
        return launch(*args)

    dyn._launch_direct = (capture,) + tuple(dyn._launch_direct[1:])
    dyn.evaluate(0.2, 0j, 0.1, 0.5, Z, gamma)
    wake, vel, dZ, m, _, blob = captured[-1]
    out = {}
    for label, serial in (("serial", True), ("parallel", False)):
        launch(wake, vel, dZ, m, serial, blob)  # compile
        best = float("inf")
        for _ in range(reps):
            t0 = time.perf_counter()
            launch(wake, vel, dZ, m, serial, blob)
            best = min(best, time.perf_counter() - t0)
        out[label] = 2.0 * m * m / best
    return out


def scenario_config(name: str, t_end: float | None) -> dict:
    from taichi_fish.running import config

    if name == "fig4":
        cfg = config.load(ROOT / "scenarios" / "source_seeking.toml")
    else:
        cfg = config.load(ROOT / "scenarios" / "forward.toml")
        cfg.setdefault("integrator", {})["dt"] = 5e-3
        cfg.setdefault("shedding", {})["interval"] = 5e-3
        cfg.setdefault("run", {})["t_end"] = 30.0
        if name == "forward_fast":
            cfg.setdefault("solver", {})["summation"] = "fast"
    if t_end is not None:
        cfg["run"]["t_end"] = t_end
    return config.resolve(cfg)


def run(name: str, t_end: float | None, rates: dict[str, float]) -> dict:
    """One run in this process, its wall time, pair terms, bound and time split."""
    from taichi_fish.running.runner import build

    cfg = scenario_config(name, t_end)
    sim = build(cfg)
    dyn = sim.dyn
    direct, fast, loads = [0.0], [0.0], [0.0]
    dyn._launch_direct = tuple(_Timed(f, direct) for f in dyn._launch_direct)
    dyn._launch_subset = tuple(_Timed(f, direct) for f in dyn._launch_subset)
    if dyn.cauchy_sum is not None:
        dyn.cauchy_sum = _Timed(dyn.cauchy_sum, fast)
    if sim.loads is not None:
        sim.loads.loads = _Timed(sim.loads.loads, loads)
    from taichi_fish.vortex_sums import summation

    stages: dict[str, float] = {}
    inner_fast = summation._fast
    summation._fast = _StageTimes(inner_fast, stages)
    load0 = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        sim.run(cfg["run"]["t_end"])
    finally:
        summation._fast = inner_fast
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    parts = {part: sum(stages.get(k, 0.0) for k in keys) for part, keys in FAST_PARTS.items()}
    pt = dyn.pair_terms.as_dict()
    bound = pt["serial"] / rates["serial"] + (pt["parallel"] + pt["near"]) / rates["parallel"]
    rest = wall - direct[0] - fast[0] - loads[0]
    return {"t_end": cfg["run"]["t_end"], "dt": cfg["integrator"]["dt"],
            "summation": cfg["solver"]["summation"], "n_vortices": int(sim.state.Z.size),
            "n_refined_steps": sim.n_refined, "wall_s": wall, "cpu_s": cpu, "pair_terms": pt,
            "bound_s": bound, "wall_over_bound": wall / bound if bound else float("nan"),
            "direct_kernels_s": direct[0], "fast_sum_s": fast[0], "loads_s": loads[0],
            "rest_s": rest, "fast_stages_s": stages, "fast_parts_s": parts,
            "load_start": load0, "load_end": os.getloadavg()[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--runs", default="fig4", help="comma-separated: fig4, forward, forward_fast")
    ap.add_argument("--t-end", type=float, default=None, help="shorten every run to T (a quick check)")
    ap.add_argument("--rate-n", type=int, default=3000, help="vortices of the pair-rate measurement")
    ap.add_argument("--rate-reps", type=int, default=5)
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH",
                    help="merge into PATH under 'throughput' (the full runs) or 'throughput_short'")
    args = ap.parse_args(argv)
    from taichi_fish.base import backend

    backend.init("cpu")
    rates = pair_rate(args.rate_n, args.rate_reps)
    print(f"{cpu_model()}, {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f}")
    print(f"direct pair rate at N = {args.rate_n}: serial {rates['serial']:.3g}/s, "
          f"parallel {rates['parallel']:.3g}/s ({rates['parallel'] / rates['serial']:.2f}x)")
    rows = {}
    for name in [r for r in args.runs.split(",") if r]:
        r = rows[name] = run(name, args.t_end, rates)
        # the rate again after the run: on a shared machine the two bracket what it saw
        after = pair_rate(args.rate_n, args.rate_reps)
        r["pair_rate_after_per_s"] = after
        r["bound_after_s"] = (r["pair_terms"]["serial"] / after["serial"]
                              + (r["pair_terms"]["parallel"] + r["pair_terms"]["near"]) / after["parallel"])
        pt = r["pair_terms"]
        print(f"\n{name}: t_end {r['t_end']:g}, dt {r['dt']:g}, {r['summation']}, N = {r['n_vortices']}, "
              f"{r['n_refined_steps']} steps refined (load {r['load_start']:.1f} -> {r['load_end']:.1f})")
        print(f"  pair terms: direct {pt['direct']:.4g} (serial {pt['serial']:.3g}), fast near field "
              f"{pt['near']:.4g}, far-field cell pairs {pt['far']:.3g}")
        print(f"  wall {r['wall_s']:.2f} s (cpu {r['cpu_s']:.2f} s); bound {r['bound_s']:.2f} s "
              f"({r['bound_after_s']:.2f} s at the rate measured after it); wall / bound "
              f"{r['wall_over_bound']:.2f}")
        print(f"  inside the direct kernels {r['direct_kernels_s']:.2f} s, "
              f"fast sums {r['fast_sum_s']:.2f} s, loads {r['loads_s']:.2f} s, rest {r['rest_s']:.2f} s")
        if r["fast_sum_s"] > 0:
            fp = r["fast_parts_s"]
            near_bound = pt["near"] / r["pair_rate_after_per_s"]["parallel"]
            print(f"  fast sums: tree and lists (host) {fp['host']:.2f} s, far field {fp['far']:.2f} s "
                  f"({fp['far'] / r['fast_sum_s']:.0%} of the fast sums), evaluation (near pairs and "
                  f"locals) {fp['eval']:.2f} s against the near pairs' bound {near_bound:.2f} s")
    if args.json:
        from _results import merge

        merge("throughput" if args.t_end is None else "throughput_short",
              {"cpu_model": cpu_model(), "cpus": os.cpu_count(), "rate_n": args.rate_n,
               "pair_rate_per_s": rates, "runs": rows}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
