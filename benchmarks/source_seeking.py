"""Benchmark: the paper's Fig. 4 source-seeking scenario (or any ES scenario), end to end.

Prints minimum and final nose-to-target distance, the first time within 2 units, the fraction
of the run spent within 2 and 4 units and the longest stretch within 2, the vortex count and
the wall time. For the path field "distance" is the nose's distance to the path, so
``--scenario scenarios/path_following.toml`` measures path following the same way.
``--json`` merges the numbers into benchmarks/results.json (key: the scenario's name).
``--kernels`` adds where the time goes: each prepared kernel's total and the rest (host work).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--scenario", default=str(ROOT / "scenarios" / "source_seeking.toml"))
    p.add_argument("--t-end", type=float, default=None, help="override run.t_end (default 20)")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"),
                   default=None, help="merge results into this JSON file")
    p.add_argument("--summation", choices=("direct", "fast", "auto"), default=None)
    p.add_argument("--kernels", action="store_true",
                   help="also time every prepared kernel launch (base.launch.Launcher) and print "
                        "where the run's time goes, kernel by kernel and the rest (host)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override a config key (TOML value), e.g. controller.seed=2; repeatable")
    args = p.parse_args(argv)

    from taichi_fish.base.progress import ProgressBar
    from taichi_fish.running import config
    from taichi_fish.running.runner import build, result_of

    cfg = config.load(args.scenario)
    if args.t_end is not None:
        cfg["run"]["t_end"] = args.t_end
    if args.summation is not None:
        cfg["solver"]["summation"] = args.summation
    for item in args.set:
        key, sep, value = item.partition("=")
        section, dot, name = key.partition(".")
        if not (sep and dot):
            p.error(f"--set needs SECTION.KEY=VALUE, got {item!r}")
        try:  # a TOML value (numbers, true/false, lists); anything else is a bare string
            parsed = config.tomllib.loads(f"v = {value}")["v"]
        except config.tomllib.TOMLDecodeError:
            parsed = value
        cfg.setdefault(section, {})[name] = parsed
    cfg = config.resolve(cfg)
    kernel_times = _time_launches() if args.kernels else None
    sim = build(cfg)
    bar = ProgressBar(cfg["run"]["t_end"])
    start = time.perf_counter()
    sim.run(cfg["run"]["t_end"], lambda s: bar.update(s.t, s.state.Z.size, s.state.step))
    wall = time.perf_counter() - start
    bar.close()
    res = result_of(sim, wall)
    t, d = res.trajectory["t"], res.trajectory["distance"]
    within = np.nonzero(d < 2.0)[0]
    near = d < 2.0
    # longest run of consecutive rows within 2 units, in simulated seconds
    edges = np.diff(np.concatenate(([0], near.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    longest = float((t[ends - 1] - t[starts]).max()) if starts.size else 0.0
    row = {
        "scenario": Path(args.scenario).name,
        "t_end": float(t[-1]),
        "min_distance": float(np.nanmin(d)),
        "t_min_distance": float(t[np.nanargmin(d)]),
        "final_distance": float(d[-1]),
        "first_within_2": float(t[within[0]]) if within.size else None,
        "fraction_within_2": float(near.mean()),
        "fraction_within_4": float((d < 4.0).mean()),
        "longest_within_2_s": longest,
        "n_vortices": int(res.wake_Z.size),
        "n_removed": res.n_removed,
        "n_refined_steps": sim.n_refined,
        "n_locally_refined_steps": sim.n_local,
        "dt": cfg["integrator"]["dt"],
        "wall_s": wall,
        "steps_per_s": sim.state.step / wall,
        "summation": cfg["solver"]["summation"],
    }
    if kernel_times is not None:
        row["kernels_s"] = {k: v[0] for k, v in sorted(kernel_times.items(), key=lambda kv: -kv[1][0])}
        row["kernel_launches"] = {k: kernel_times[k][1] for k in row["kernels_s"]}
    w = max(len(k) for k in row)
    for k, v in row.items():
        if isinstance(v, dict):
            continue
        print(f"{k:<{w}}  {v:.4g}" if isinstance(v, float) else f"{k:<{w}}  {v}")
    if kernel_times is not None:
        total = sum(row["kernels_s"].values())
        print(f"\n{'kernel':<28} {'s':>8} {'launches':>9} {'us each':>9}")
        for k, v in row["kernels_s"].items():
            n = row["kernel_launches"][k]
            print(f"{k:<28} {v:8.2f} {n:9d} {1e6 * v / n:9.1f}")
        print(f"{'all kernels':<28} {total:8.2f}\n{'the rest (host)':<28} {wall - total:8.2f}")
    if args.json:
        from _results import merge

        stem = Path(args.scenario).stem
        merge("source_seeking" if stem == "source_seeking" else f"seeking:{stem}", row, args.json)
    return 0


def _time_launches() -> dict[str, list]:
    """Wrap every prepared kernel launch with a timer: {kernel name: [seconds, launches]}
    (launches of the public path, e.g. one-off kernels, are not counted)."""
    from taichi_fish.base import launch

    times: dict[str, list] = {}
    call = launch.Launcher.__call__

    def timed(self, *args):
        t0 = time.perf_counter()
        call(self, *args)
        entry = times.setdefault(getattr(self.kernel, "__name__", str(self.kernel)), [0.0, 0])
        entry[0] += time.perf_counter() - t0
        entry[1] += 1

    launch.Launcher.__call__ = timed
    return times


if __name__ == "__main__":
    sys.exit(main())
