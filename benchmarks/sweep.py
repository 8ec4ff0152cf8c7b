"""Benchmark: the same sweep of short runs on a LocalCluster of 1 and of 2 worker processes.

Eight runs of the Fig. 4 scenario (``--t-end`` seconds each, eight starting headings) go
through :func:`taichi_fish.running.sweep.run_sweep` on warm workers: each cluster first runs a
one-run sweep, so process start, imports and Taichi's start-up are not timed. Reports runs per
minute, the speed-up of 2 workers over 1, and the per-run overhead of the sweep machinery:
(workers x sweep wall time - sum of the runs' own wall_s) / runs, the worker time not spent
stepping (building each run, writing and sending its files, scheduling, the client writing
them and runs.csv). ``--json`` merges the numbers into benchmarks/results.json (key: sweep).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

HEADINGS = [0.0, 0.785, 1.571, 2.356, 3.142, 3.927, 4.712, 5.498]


def _sweep_file(folder: Path, t_end: float, thetas: list[float]) -> Path:
    path = folder / f"bench_{len(thetas)}.toml"
    path.write_text(f'base = "{ROOT / "scenarios" / "source_seeking.toml"}"\n'
                    f'[set]\n"run.t_end" = {t_end!r}\n'
                    f'[grid]\n"start.theta" = {thetas!r}\n')
    return path


def measure(workers: int, t_end: float, folder: Path, threads: int | None = None) -> dict[str, float]:
    from distributed import LocalCluster

    from taichi_fish.running.sweep import load, load_sweep, run_sweep

    # quiet: a worker's heartbeat racing the shutdown logs a harmless error
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.CRITICAL)
    try:
        warm = load_sweep(_sweep_file(folder, 0.05, HEADINGS[:workers]))
        run_sweep(warm, folder / f"warm{workers}", scheduler=cluster.scheduler_address,
                  progress=False, plot=False, force=True, taichi_threads=threads)
        sweep = load_sweep(_sweep_file(folder, t_end, HEADINGS))
        out = folder / f"w{workers}"
        start = time.perf_counter()
        code = run_sweep(sweep, out, scheduler=cluster.scheduler_address, progress=False, plot=False,
                         force=True, taichi_threads=threads)
        wall = time.perf_counter() - start
    finally:
        cluster.close()
    table = load(out)
    assert code == 0 and set(table["status"]) == {"complete"}, table[["run", "status", "error"]]
    n = len(table)
    busy = float(table["wall_s"].sum())
    threads = threads or max(1, (os.cpu_count() or 1) // workers)
    return {"workers": workers, "taichi_threads": threads, "runs": n, "wall_s": wall,
            "runs_per_min": 60.0 * n / wall, "sum_run_wall_s": busy,
            "overhead_per_run_s": (workers * wall - busy) / n}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--t-end", type=float, default=1.0, help="simulated seconds per run (default 1)")
    p.add_argument("--repeat", type=int, default=3,
                   help="rounds, interleaved; each row reports its fastest round (default 3)")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"),
                   default=None, help="merge results into this JSON file")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="taichi-fish-bench-sweep-") as tmp:
        # 1 worker as the CLI sets it (Taichi on every core), 2 workers (one thread each), and
        # 1 worker with one Taichi thread, which tells the parallel speed-up from the effect of
        # Taichi's thread count on these small-N runs
        setups = [(1, None), (2, None), (1, 1)]
        rounds = [[measure(w, args.t_end, Path(tmp), threads=t) for w, t in setups]
                  for _ in range(max(1, args.repeat))]
    # the fastest round of each setup: the other users of a shared machine only ever slow it
    rows = []
    for i in range(len(setups)):
        walls = sorted(r[i]["wall_s"] for r in rounds)
        best = min((r[i] for r in rounds), key=lambda row: row["wall_s"])
        rows.append({**best, "all_wall_s": walls})
    speedup = rows[1]["runs_per_min"] / rows[0]["runs_per_min"]
    print(f"8 runs of the Fig. 4 scenario, t_end = {args.t_end:g} s each; {os.cpu_count()} CPUs")
    print(f"{'workers':>7}  {'Taichi threads':>14}  {'wall s':>7}  {'runs/min':>8}  "
          f"{'sum of run wall_s':>17}  {'overhead/run s':>14}")
    for r in rows:
        print(f"{r['workers']:>7}  {r['taichi_threads']:>14}  {r['wall_s']:>7.2f}  "
              f"{r['runs_per_min']:>8.1f}  {r['sum_run_wall_s']:>17.2f}  {r['overhead_per_run_s']:>14.3f}"
              f"   (rounds: {', '.join(f'{w:.2f}' for w in r['all_wall_s'])} s)")
    same = rows[1]["runs_per_min"] / rows[2]["runs_per_min"]
    print(f"speed-up, 2 workers over 1: {speedup:.2f}x (over 1 worker with 1 Taichi thread: {same:.2f}x)")
    if args.json:
        from _results import merge

        merge("sweep", {"t_end": args.t_end, "rows": rows, "speedup_2_over_1": speedup,
                        "speedup_2_over_1_same_threads": same}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
