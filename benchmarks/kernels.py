"""Benchmark of the Cauchy-sum kernels: direct, fast (FMM) and a numpy baseline, in one run.

Reports, for targets = sources (self excluded) on a synthetic wake (a long noisy vortex trail
outside the unit circle plus its images inside):

* pair interactions per second of the direct kernel (N = 1e3, 3e3, 1e4, 3e4);
* seconds per full evaluation vs N for direct (while a run is predicted under ``--direct-max-s``)
  and fast (up to N = 1e6; 1e5 with ``--quick``), with the fast/direct ratio;
* the fast error against direct (all targets while direct is cheap, a random subset beyond),
  both as max |err| / max |S| and in the documented metric max |err_i| / sum_j |w_j|/|t_i-s_j|;
* a chunked numpy broadcast baseline at small N;
* the measured direct/fast crossover (``calibrate_crossover``).

``--json [PATH]`` merges the numbers into PATH (default benchmarks/results.json) under the key
"kernels" (``benchmarks/_results.py``: read, update the key, atomic replace; other benchmarks'
keys are kept).

    python benchmarks/kernels.py --json     # full run (~2 minutes on 2 cores)
    python benchmarks/kernels.py --quick    # ~15 s
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from taichi_fish import summation
from taichi_fish.base import backend

DEFAULT_JSON = Path(__file__).resolve().parent / "results.json"


def synthetic_wake(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n points: n/2 vortices on a 40-long noisy trail outside |zeta| = 1 and their images."""
    rng = np.random.default_rng(seed)
    m = max(n // 2, 1)
    s = np.sort(rng.random(m)) * 40.0
    trail = 1.1 + s + 0.5j * np.sin(0.7 * s) + 0.05 * (rng.standard_normal(m) + 1j * rng.standard_normal(m))
    zeta = np.exp(0.4j) * trail
    gamma = 0.1 * rng.standard_normal(m)
    z = np.concatenate((zeta, 1.0 / np.conj(zeta)))[:n]
    w = np.concatenate((1j * gamma, -1j * gamma))[:n]
    return z, w


def numpy_cauchy(t: np.ndarray, s: np.ndarray, w: np.ndarray, chunk: int = 256) -> np.ndarray:
    """Chunked numpy broadcast reference (exact coincidences skipped)."""
    out = np.empty(t.shape[0], dtype=np.complex128)
    for i0 in range(0, t.shape[0], chunk):
        d = t[i0 : i0 + chunk, None] - s[None, :]
        hit = d != 0
        out[i0 : i0 + chunk] = np.where(hit, w / np.where(hit, d, 1.0), 0.0).sum(1)
    return out


def abs_sum(t: np.ndarray, s: np.ndarray, w: np.ndarray, chunk: int = 256) -> np.ndarray:
    """sum_j |w_j| / |t_i - s_j| (the scale of the documented error metric)."""
    out = np.empty(t.shape[0])
    aw = np.abs(w)
    for i0 in range(0, t.shape[0], chunk):
        d = np.abs(t[i0 : i0 + chunk, None] - s[None, :])
        out[i0 : i0 + chunk] = np.where(d > 0, aw / np.where(d > 0, d, 1.0), 0.0).sum(1)
    return out


def fmt_n(n: int) -> str:
    e = int(math.floor(math.log10(n)))
    m = n / 10**e
    return f"{m:g}e{e}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="small run: fast up to N = 1e5")
    ap.add_argument(
        "--json",
        nargs="?",
        const=str(DEFAULT_JSON),
        default=None,
        metavar="PATH",
        help="merge results into PATH (default benchmarks/results.json), key 'kernels'",
    )
    ap.add_argument("--arch", default="cpu", help="Taichi arch (default cpu)")
    ap.add_argument("--tol", type=float, default=1e-10, help="fast tolerance (default 1e-10)")
    ap.add_argument("--direct-max-s", type=float, default=20.0, help="largest predicted direct run, seconds")
    ap.add_argument("--no-calibrate", action="store_true", help="skip the crossover measurement")
    args = ap.parse_args(argv)

    backend.init(args.arch)
    quick = args.quick
    tol = args.tol
    load0 = os.getloadavg()
    print(
        f"taichi-fish kernel benchmark: arch={args.arch}, {os.cpu_count()} CPUs, tol={tol:g}, "
        f"load average {load0[0]:.2f}"
    )
    res: dict = {
        "arch": args.arch,
        "tol": tol,
        "quick": quick,
        "config": "synthetic wake (trail + images), targets = sources, self excluded",
        "load_average_start": load0[0],
        "time": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }

    # 1. direct pair throughput ---------------------------------------------------------------
    print("\n== direct kernel pair interactions per second ==")
    print(f"{'N':>8} {'seconds':>10} {'pairs/s':>10}")
    direct_rows = []
    for n in (1000, 3000, 10000, 30000):
        z, w = synthetic_wake(n)
        sec = summation.best_time(lambda z=z, w=w: summation.cauchy_sum(z, z, w, "direct"), 2.0, 5)
        rate = n * n / sec
        direct_rows.append({"n": n, "seconds": sec, "pairs_per_s": rate})
        print(f"{fmt_n(n):>8} {sec:10.4g} {rate:10.3g}")
    res["direct_pairs_per_s"] = direct_rows
    rate = max(r["pairs_per_s"] for r in direct_rows)

    # 2. numpy baseline ------------------------------------------------------------------------
    print("\n== numpy broadcast baseline (chunked) vs direct kernel ==")
    print(f"{'N':>8} {'numpy s':>10} {'pairs/s':>10} {'direct s':>10} {'speedup':>8}")
    np_rows = []
    for n in (1000, 3000) if quick else (1000, 3000, 10000):
        z, w = synthetic_wake(n)
        sec = summation.best_time(lambda z=z, w=w: numpy_cauchy(z, z, w), 2.0, 2)
        dsec = next((r["seconds"] for r in direct_rows if r["n"] == n), None)
        if dsec is None:
            dsec = summation.best_time(lambda z=z, w=w: summation.cauchy_sum(z, z, w, "direct"), 1.0, 3)
        np_rows.append(
            {
                "n": n,
                "seconds": sec,
                "pairs_per_s": n * n / sec,
                "direct_seconds": dsec,
                "direct_speedup": sec / dsec,
            }
        )
        print(f"{fmt_n(n):>8} {sec:10.4g} {n * n / sec:10.3g} {dsec:10.4g} {sec / dsec:8.1f}")
    res["numpy_baseline"] = np_rows

    # 3. direct vs fast per full evaluation ---------------------------------------------------
    print("\n== seconds per full evaluation (targets = sources) ==")
    print(
        f"{'N':>8} {'direct s':>10} {'fast s':>10} {'dir/fast':>8} {'rel err':>9} "
        f"{'err/sum|w|/d':>12} {'checked':>8}  fast stages (s)"
    )
    sizes = [1000, 3000, 10000, 30000, 100000]
    if not quick:
        sizes += [300000, 1000000]
    rows = []
    rng = np.random.default_rng(1)
    for n in sizes:
        z, w = synthetic_wake(n)
        predicted = n * n / rate
        dsec = None
        if predicted < args.direct_max_s and (not quick or n <= 30000):
            reps = 3 if predicted < 1.0 else 1
            dsec = summation.best_time(lambda z=z, w=w: summation.cauchy_sum(z, z, w, "direct"), 3.0, reps)
        stages: dict[str, float] = {}
        fsec = summation.best_time(lambda z=z, w=w: summation.cauchy_sum(z, z, w, "fast", tol), 4.0, 3)
        fast = summation.cauchy_sum(z, z, w, "fast", tol)
        summation._fast(z, z, w, True, tol, False, timings=stages)
        # error against the direct kernel on all targets, or a random subset when large
        idx = np.arange(n) if n <= 10000 else np.sort(rng.choice(n, 2000, replace=False))
        ref = summation.cauchy_sum(z[idx], z, w, "direct")
        err = np.abs(fast[idx] - ref)
        rel = float(err.max() / np.abs(ref).max())
        scaled = float(np.max(err / abs_sum(z[idx], z, w)))
        rows.append(
            {
                "n": n,
                "direct_seconds": dsec,
                "direct_predicted_seconds": predicted,
                "fast_seconds": fsec,
                "direct_over_fast": (dsec / fsec) if dsec else None,
                "rel_err_max": rel,
                "err_over_abs_sum": scaled,
                "targets_checked": int(idx.size),
                "fast_stages": stages,
            }
        )
        stage_txt = " ".join(f"{k}={v:.3f}" for k, v in stages.items())
        dtxt = f"{dsec:10.4g}" if dsec else f"{'(' + format(predicted, '.3g') + ')':>10}"
        ratio = f"{dsec / fsec:8.2f}" if dsec else f"{'':>8}"
        print(
            f"{fmt_n(n):>8} {dtxt} {fsec:10.4g} {ratio} {rel:9.2e} {scaled:12.2e} {idx.size:8d}  {stage_txt}"
        )
    res["evaluation"] = rows
    print("(direct times in parentheses are predicted from the pair rate, not run)")

    # 4. crossover -------------------------------------------------------------------------------
    if not args.no_calibrate:
        t0 = time.perf_counter()
        n_x = summation.calibrate_crossover(tol=tol, force=True)
        res["crossover_n"] = n_x
        res["crossover_calibration_seconds"] = time.perf_counter() - t0
        print(
            f"\nmeasured crossover (direct = fast, uniform cloud): N = {n_x} "
            f"({res['crossover_calibration_seconds']:.2f} s to measure)"
        )

    res["load_average_end"] = os.getloadavg()[0]
    if args.json:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _results import merge

        merge("kernels", res, args.json)
        print(f"\nmerged into {args.json} ['kernels']")
    return 0


if __name__ == "__main__":
    sys.exit(main())
