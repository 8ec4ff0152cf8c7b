"""Whole runs against the machine's own limit: the direct sum's pair rate and the bound it sets.

1. The pair rate: the package's direct velocity kernel (``kernels.wake.wake_velocity_direct``, as
   ``Dynamics`` launches it: N vortex targets x 2N sources, vortices and images) timed at
   N = ``--rate-n`` in its serial and its parallel form, best of ``--rate-reps``; pair terms per
   second = 2 N^2 / time.
2. Runs (``taichi-fish``'s own runner, in this process): each run counts the pair terms of its
   vortex sums (``summary.json``'s ``pair_terms``, refined steps and near sets included) and its
   lower bound is serial / rate_serial + parallel / rate_parallel (+ the fast summation's
   near-field terms at the parallel rate), at the median of the rates sampled before the run,
   every ``--rate-every`` seconds of wall time during it (that time taken out of the run's) and
   after it (a shared machine's rate moves by 2x within minutes), with the range over the
   samples. Beside the wall time of ``Simulation.run`` it reports where the time went: inside the
   direct kernels (timed at each launch), the other kernels (the geometry, the RK stages, the
   edge sums, local refinement's buffers; also timed at each launch), the fast summation's calls
   (split into the tree and its lists built on the host, the far field, and the evaluation at the
   targets, whose near-field pairs are set against their bound at the parallel direct rate), the
   loads of the recorded rows (``model.loads``; their own kernels timed apart too), and the rest
   (host work of the steps: the balance, the gait, shedding, recording). Every kernel's time
   together, less the launches that compiled their kernel, is the run's kernels alone: the wall
   time the run would have with no host work between its launches, also set against the bound.

   - ``fig4``: scenarios/source_seeking.toml as configured (20 s, 4 000 vortices, dt = 5e-3);
   - ``forward``: scenarios/forward.toml for 30 s at dt = 5e-3 (one shed per step: 6 000
     vortices), direct summation;
   - ``forward_fast``: the same with ``[solver] summation = "fast"``;
   - ``forward_auto``: the same with ``[solver] summation = "auto"`` (direct sums below the
     crossover that ``vortex_sums.summation.calibrate_crossover`` measured, fast above).

``--t-end T`` shortens every run (a quick check: ``--t-end 2``). The full runs take minutes each
on a 2-core machine; the load average is printed beside each.

    python benchmarks/throughput.py --runs fig4,forward,forward_fast [--t-end 2] [--rate-every 10] [--json]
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
    """A wrapper that adds the wall time of each call of ``inner`` to ``spent`` (the kernels run
    synchronously on the CPU, so a call's time is its kernels'). ``quiet``: set to ``name``
    during the call, so that the run's per-launch clock counts the kernels inside it apart (the
    loads' own, the fast sums')."""

    def __init__(self, inner, spent: list[float], quiet: list, name: str):
        self.inner, self.spent, self.quiet, self.name = inner, spent, quiet, name

    def __call__(self, *args, **kw):
        self.quiet[0] = self.name
        t0 = time.perf_counter()
        try:
            return self.inner(*args, **kw)
        finally:
            self.spent[0] += time.perf_counter() - t0
            self.quiet[0] = None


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


class PairRate:
    """Pair terms per second of the direct kernel, serial and parallel, at n vortices (a wake of
    its own, prepared once): :meth:`sample` times both again (best of ``reps``) and keeps the
    result, so that a run can be bracketed by samples taken during it."""

    def __init__(self, n: int, reps: int):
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
        self._dyn, self._launch, self._args, self.reps = dyn, launch, captured[-1], reps
        self.samples: list[dict[str, float]] = []

    def sample(self) -> dict[str, float]:
        wake, vel, dZ, m, _, blob = self._args
        out = {}
        for label, serial in (("serial", True), ("parallel", False)):
            self._launch(wake, vel, dZ, m, serial, blob)  # compiled at the first sample
            best = float("inf")
            for _ in range(self.reps):
                t0 = time.perf_counter()
                self._launch(wake, vel, dZ, m, serial, blob)
                best = min(best, time.perf_counter() - t0)
            out[label] = 2.0 * m * m / best
        self.samples.append(out)
        return out


def bound(pair_terms: dict, rates: dict[str, float]) -> float:
    """The pair terms' lower bound at ``rates``: serial at the serial rate, the parallel direct
    terms and the fast summation's near field at the parallel rate."""
    pt = pair_terms
    return pt["serial"] / rates["serial"] + (pt["parallel"] + pt["near"]) / rates["parallel"]


#: the runs ``--runs`` names (module docstring)
RUNS = ("fig4", "forward", "forward_fast", "forward_auto")


def scenario_config(name: str, t_end: float | None) -> dict:
    from taichi_fish.running import config

    if name == "fig4":
        cfg = config.load(ROOT / "scenarios" / "source_seeking.toml")
    else:
        cfg = config.load(ROOT / "scenarios" / "forward.toml")
        cfg.setdefault("integrator", {})["dt"] = 5e-3
        cfg.setdefault("shedding", {})["interval"] = 5e-3
        cfg.setdefault("run", {})["t_end"] = 30.0
        if name in ("forward_fast", "forward_auto"):
            cfg.setdefault("solver", {})["summation"] = name.split("_")[1]
    if t_end is not None:
        cfg["run"]["t_end"] = t_end
    return config.resolve(cfg)


def run(name: str, t_end: float | None, rate: PairRate, every_s: float) -> dict:
    """One run in this process, its wall time, pair terms, bound and time split. The pair rate
    is sampled before the run, every ``every_s`` seconds of wall time during it (the sampling's
    time taken out of the run's wall and CPU time) and after it; the bound is given at the
    median of those samples and at their slowest and fastest."""
    from taichi_fish.running.runner import build

    cfg = scenario_config(name, t_end)
    sim = build(cfg)
    dyn = sim.dyn
    fast, loads = [0.0], [0.0]
    first = len(rate.samples)
    rate.sample()  # before the per-launch clock is on: its launches are not the run's
    # every prepared launch of the run (base.launch.Launcher), by kernel, outside the loads' and
    # the fast sums' own (timed as a whole), a kernel's compilation at its first launch included
    from taichi_fish.base import launch as launch_mod

    # the loads' kernels are timed apart (``inside``: name -> [seconds, launches]), the pair-rate
    # samples' and the fast sums' not at all
    untimed: list = [None]
    by_kernel: dict[str, list[float]] = {}  # name -> [seconds, launches]
    inside: dict[str, dict[str, list[float]]] = {"loads": {}}
    compiled = [0.0]  # the launches that compiled their kernel (a new process's first ones)
    plain_call = launch_mod.Launcher.__call__

    def timed_call(self, *args):
        quiet = untimed[0]
        if quiet is not None and quiet not in inside:
            return plain_call(self, *args)
        known = len(self._instances)
        t0 = time.perf_counter()
        try:
            return plain_call(self, *args)
        finally:
            if len(self._instances) > known:  # this launch compiled (or loaded) its instance
                compiled[0] += time.perf_counter() - t0
            table = by_kernel if quiet is None else inside[quiet]
            entry = table.setdefault(getattr(self.kernel, "__name__", "?"), [0.0, 0])
            entry[0] += time.perf_counter() - t0
            entry[1] += 1

    launch_mod.Launcher.__call__ = timed_call
    direct_names = {f.kernel.__name__ for f in dyn._launch_direct + dyn._launch_subset}
    if dyn.cauchy_sum is not None:
        dyn.cauchy_sum = _Timed(dyn.cauchy_sum, fast, untimed, "fast")
    if sim.loads is not None:
        sim.loads.loads = _Timed(sim.loads.loads, loads, untimed, "loads")
    from taichi_fish.vortex_sums import summation

    stages: dict[str, float] = {}
    inner_fast = summation._fast
    summation._fast = _StageTimes(inner_fast, stages)
    load0 = os.getloadavg()[0]
    paused = [0.0, 0.0]  # wall and CPU time of the samples taken during the run
    next_sample = [time.perf_counter() + every_s]

    def sample_now(_sim) -> None:
        if time.perf_counter() >= next_sample[0]:
            w, c = time.perf_counter(), time.process_time()
            untimed[0] = "sample"
            rate.sample()
            untimed[0] = None
            paused[0] += time.perf_counter() - w
            paused[1] += time.process_time() - c
            next_sample[0] = time.perf_counter() + every_s

    t0, c0 = time.perf_counter(), time.process_time()
    try:
        sim.run(cfg["run"]["t_end"], callback=sample_now)
    finally:
        summation._fast = inner_fast
        launch_mod.Launcher.__call__ = plain_call
    wall = time.perf_counter() - t0 - paused[0]
    cpu = time.process_time() - c0 - paused[1]
    rate.sample()
    samples = rate.samples[first:]
    median = {k: float(np.median([r[k] for r in samples])) for k in ("serial", "parallel")}
    parts = {part: sum(stages.get(k, 0.0) for k in keys) for part, keys in FAST_PARTS.items()}
    pt = dyn.pair_terms.as_dict()
    bounds = sorted(bound(pt, r) for r in samples)
    b = bound(pt, median)
    direct = sum(v[0] for k, v in by_kernel.items() if k in direct_names)
    other_kernels = sum(v[0] for k, v in by_kernel.items() if k not in direct_names)
    loads_kernels = sum(v[0] for v in inside["loads"].values())
    rest = wall - direct - fast[0] - loads[0] - other_kernels
    # the run with no host work at all: every kernel launch as it was (the fast sums' far field
    # and evaluation, not their tree), nothing between them, the kernels' compilation left out
    kernels_only = direct + other_kernels + loads_kernels + parts["far"] + parts["eval"] - compiled[0]
    return {"t_end": cfg["run"]["t_end"], "dt": cfg["integrator"]["dt"],
            "summation": cfg["solver"]["summation"], "n_vortices": int(sim.state.Z.size),
            "n_refined_steps": sim.n_refined, "wall_s": wall, "cpu_s": cpu, "pair_terms": pt,
            "pair_rate_samples_per_s": samples, "pair_rate_median_per_s": median,
            "bound_s": b, "bound_range_s": [bounds[0], bounds[-1]],
            "wall_over_bound": wall / b if b else float("nan"),
            "direct_kernels_over_bound": direct / b if b else float("nan"),
            "direct_kernels_s": direct, "fast_sum_s": fast[0], "loads_s": loads[0],
            "other_kernels_s": other_kernels, "loads_kernels_s": loads_kernels,
            "kernels_only_s": kernels_only, "compile_launches_s": compiled[0],
            "kernels_only_over_bound": kernels_only / b if b else float("nan"),
            "rest_s": rest, "fast_stages_s": stages,
            # the wall time outside the direct kernels: steadier from run to run than the bound,
            # whose pair-rate samples move with the machine
            "besides_pair_terms_s": wall - direct,
            "kernels_by_name": {k: {"s": v[0], "launches": v[1]}
                                for k, v in sorted(by_kernel.items(), key=lambda kv: -kv[1][0])},
            "fast_parts_s": parts,
            "load_start": load0, "load_end": os.getloadavg()[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--runs", default="fig4",
                    help="comma-separated: fig4, forward, forward_fast, forward_auto")
    ap.add_argument("--t-end", type=float, default=None, help="shorten every run to T (a quick check)")
    ap.add_argument("--rate-n", type=int, default=3000, help="vortices of the pair-rate measurement")
    ap.add_argument("--rate-reps", type=int, default=5)
    ap.add_argument("--rate-every", type=float, default=10.0, metavar="S",
                    help="sample the pair rate every S seconds of wall time during a run (default 10)")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH",
                    help="merge into PATH under 'throughput' (the full runs) or 'throughput_short'")
    args = ap.parse_args(argv)
    if args.rate_n < 100 or args.rate_reps < 1 or not args.rate_every > 0:
        ap.error("--rate-n must be >= 100, --rate-reps >= 1 and --rate-every > 0")
    unknown = [r for r in args.runs.split(",") if r and r not in RUNS]
    if unknown:
        ap.error(f"--runs: unknown {', '.join(unknown)}; allowed: {', '.join(RUNS)}")
    from taichi_fish.base import backend

    backend.init("cpu")
    rate = PairRate(args.rate_n, args.rate_reps)
    rates = rate.sample()
    print(f"{cpu_model()}, {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f}")
    print(f"direct pair rate at N = {args.rate_n}: serial {rates['serial']:.3g}/s, "
          f"parallel {rates['parallel']:.3g}/s ({rates['parallel'] / rates['serial']:.2f}x)")
    rows = {}
    for name in [r for r in args.runs.split(",") if r]:
        r = rows[name] = run(name, args.t_end, rate, args.rate_every)
        pt, med = r["pair_terms"], r["pair_rate_median_per_s"]
        print(f"\n{name}: t_end {r['t_end']:g}, dt {r['dt']:g}, {r['summation']}, N = {r['n_vortices']}, "
              f"{r['n_refined_steps']} steps refined (load {r['load_start']:.1f} -> {r['load_end']:.1f})")
        print(f"  pair terms: direct {pt['direct']:.4g} (serial {pt['serial']:.3g}), fast near field "
              f"{pt['near']:.4g}, far-field cell pairs {pt['far']:.3g}")
        print(f"  pair rate over {len(r['pair_rate_samples_per_s'])} samples: median serial "
              f"{med['serial']:.3g}/s, parallel {med['parallel']:.3g}/s")
        print(f"  wall {r['wall_s']:.2f} s (cpu {r['cpu_s']:.2f} s); bound {r['bound_s']:.2f} s at the "
              f"median rate ({r['bound_range_s'][0]:.2f}-{r['bound_range_s'][1]:.2f} s over the samples); "
              f"wall / bound {r['wall_over_bound']:.2f}")
        print(f"  inside the direct kernels {r['direct_kernels_s']:.2f} s "
              f"({r['direct_kernels_over_bound']:.2f}x the bound), other kernels "
              f"{r['other_kernels_s']:.2f} s, fast sums {r['fast_sum_s']:.2f} s, loads "
              f"{r['loads_s']:.2f} s, rest (host) {r['rest_s']:.2f} s")
        print(f"  the kernels alone (direct, other, the loads' {r['loads_kernels_s']:.2f} s, the fast "
              f"sums' far field and evaluation; no host work between them, without the "
              f"{r['compile_launches_s']:.2f} s of the launches that compiled) {r['kernels_only_s']:.2f} s: "
              f"{r['kernels_only_over_bound']:.2f}x the bound")
        print(f"  besides the pair terms (the wall time outside the direct kernels) "
              f"{r['besides_pair_terms_s']:.2f} s")
        top = list(r["kernels_by_name"].items())[:6]
        print("  kernels by time (outside the loads and fast sums): " + ", ".join(
            f"{k} {v['s']:.2f} s / {v['launches']} ({1e3 * v['s'] / v['launches']:.3f} ms)" for k, v in top))
        if r["fast_sum_s"] > 0:
            fp = r["fast_parts_s"]
            near_bound = pt["near"] / med["parallel"]
            print(f"  fast sums: tree and lists (host) {fp['host']:.2f} s, far field {fp['far']:.2f} s "
                  f"({fp['far'] / r['fast_sum_s']:.0%} of the fast sums), evaluation (near pairs and "
                  f"locals) {fp['eval']:.2f} s against the near pairs' bound {near_bound:.2f} s")
    if args.json:
        from _results import merge

        merge("throughput" if args.t_end is None else "throughput_short",
              {"cpu_model": cpu_model(), "cpus": os.cpu_count(), "rate_n": args.rate_n,
               "pair_rate_per_s": rates, "rate_every_s": args.rate_every, "runs": rows}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
