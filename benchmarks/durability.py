"""Benchmark: memory and checkpoint cost of a long small-N run against simulated time.

Runs a forward gait with far-wake merging (``wake.merge = true``) for ``--t-end`` seconds of
simulated time through the same path as ``taichi-fish run`` (:func:`runner.execute`, no plot)
and, at each checkpoint, records the simulated time, the number of vortices N, the resident
and peak memory of the process (``/proc/self/status``: VmRSS, VmHWM), the wall time of that
checkpoint (flushing the tables and writing ``checkpoint.npz``) and the sizes of the checkpoint
and of ``trajectory.csv``. With the streamed tables the memory and the checkpoint follow N;
when every row stayed in memory and every checkpoint rewrote all of them.

The package imported is whichever ``taichi_fish`` is first on the path, so the same script
measures an older checkout too: ``PYTHONPATH=/path/to/old/checkout python benchmarks/durability.py``.

``--json`` merges the numbers into benchmarks/results.json under "durability" (``--key``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def _status_kib(field: str) -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return float(line.split()[1])
    return float("nan")


def measure(t_end: float, dt: float, checkpoint_every: float, merge_distance: float,
            shed_interval: float, live: bool = False) -> list[dict]:
    """One row per checkpoint (see the module docstring); ``live``: print each as it comes.
    ``shed_interval = 0``: no shedding (N = 0, the time dependence alone)."""
    from taichi_fish.running import checkpoint, runner

    cfg = {"integrator": {"dt": dt},
           "shedding": {"interval": shed_interval} if shed_interval > 0 else {"enabled": False},
           "wake": {"merge": True, "merge_distance": merge_distance},
           "output": {"checkpoint_every": checkpoint_every, "snapshot_every": 0.0},
           "run": {"t_end": t_end}}
    rows: list[dict] = []
    save = checkpoint.save
    with tempfile.TemporaryDirectory(prefix="durability-") as tmp:
        out = Path(tmp) / "run"

        def timed(path, sim, *args, **kwargs):
            t0 = time.perf_counter()
            result = save(path, sim, *args, **kwargs)
            ck_s = time.perf_counter() - t0
            traj = out / "trajectory.csv"
            rows.append({"t": sim.t, "N": int(sim.state.Z.size), "rows_in_memory": len(sim.rows),
                         "rss_mib": _status_kib("VmRSS") / 1024, "peak_mib": _status_kib("VmHWM") / 1024,
                         "checkpoint_ms": 1e3 * ck_s, "checkpoint_kib": Path(path).stat().st_size / 1024,
                         "trajectory_mib": traj.stat().st_size / 2**20 if traj.exists() else 0.0,
                         "wall_s": time.perf_counter() - start})
            if live:
                print(_line(rows[-1]), flush=True)
            return result

        checkpoint.save = timed
        try:
            sim = runner.build(cfg)
            start = time.perf_counter()
            code = runner.execute(sim, out, progress=False, plot=False)
        finally:
            checkpoint.save = save
        if code != 0:
            raise SystemExit(f"run failed with exit code {code}")
    return rows


HEAD = (f"{'t [s]':>7} {'N':>6} {'rows held':>9} {'RSS MiB':>8} {'peak MiB':>8} {'ckpt ms':>8} "
        f"{'ckpt KiB':>8} {'csv MiB':>8} {'wall s':>7}")


def _line(r: dict) -> str:
    return (f"{r['t']:7.1f} {r['N']:6d} {r['rows_in_memory']:9d} {r['rss_mib']:8.1f} "
            f"{r['peak_mib']:8.1f} {r['checkpoint_ms']:8.2f} {r['checkpoint_kib']:8.1f} "
            f"{r['trajectory_mib']:8.2f} {r['wall_s']:7.1f}")


def table(rows: list[dict], every: int) -> str:
    picked = [r for i, r in enumerate(rows) if (i + 1) % every == 0 or i == len(rows) - 1]
    return "\n".join([HEAD] + [_line(r) for r in picked])


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--t-end", type=float, default=200.0, help="simulated seconds (default 200)")
    p.add_argument("--dt", type=float, default=0.005, help="time step (default 5e-3, one step per shed)")
    p.add_argument("--checkpoint-every", type=float, default=5.0, help="simulated seconds (default 5)")
    p.add_argument("--merge-distance", type=float, default=20.0, help="wake.merge_distance (default 20)")
    p.add_argument("--shed-interval", type=float, default=0.005,
                   help="shedding.interval (default 0.005; 0: no shedding, N = 0)")
    p.add_argument("--live", action="store_true", help="print every checkpoint as it is written")
    p.add_argument("--print-every", type=int, default=4, help="print every k-th checkpoint")
    p.add_argument("--json", action="store_true", help="merge into benchmarks/results.json")
    p.add_argument("--key", default="durability", help="key in results.json (default durability)")
    args = p.parse_args(argv)
    import taichi_fish

    print(f"taichi_fish from {Path(taichi_fish.__file__).parent}")
    if args.live:
        print(HEAD, flush=True)
    rows = measure(args.t_end, args.dt, args.checkpoint_every, args.merge_distance,
                   args.shed_interval, args.live)
    print(table(rows, args.print_every))
    if args.json:
        from _results import merge

        merge(args.key, {"t_end": args.t_end, "dt": args.dt, "shed_interval": args.shed_interval,
                             "checkpoint_every": args.checkpoint_every,
                             "merge_distance": args.merge_distance,
                             "package": str(Path(taichi_fish.__file__).parent), "checkpoints": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
