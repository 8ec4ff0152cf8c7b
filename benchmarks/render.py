"""Benchmark: psi = Im W on an nx x ny grid with N vortices, Taichi kernel against numpy.

    python benchmarks/render.py [--nx 1024 --ny 1024 --n 2000] [--arch cpu] [--json PATH]

Both evaluate the same synthetic snapshot (MODEL.md sections 1-3): the Taichi kernel
(``taichi_fish.flow.stream.stream_function``, one launch, compile time excluded and reported
separately) and a chunked numpy evaluation written for speed (real arithmetic, one log per
vortex pair, the same formula as the kernel). ``--numpy-rows K`` times numpy on K grid rows only
and scales linearly to the full grid (marked "extrapolated"). The two results are compared on
the rows numpy computed. ``--json [PATH]`` merges the numbers into PATH (default
benchmarks/results.json) under the key "render" (``benchmarks/_results.py``: read, update the
key, write atomically with os.replace).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from taichi_fish.base import backend
from taichi_fish.flow.snapshots import Snapshot
from taichi_fish.flow.stream import body_laurent, circle_coordinates, stream_function
from taichi_fish.model.shape import Shape

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))


def synthetic_snapshot(n: int, seed: int = 1) -> Snapshot:
    """A swimming-like state: n vortices in a band behind the foil, strengths ~ N(0, 0.05)."""
    rng = np.random.default_rng(seed)
    sh = Shape(0.08)
    zeta = rng.uniform(1.05, 5.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z = sh.F(zeta) - rng.uniform(0.0, 6.0, n)  # wake trailing toward -x
    return Snapshot(t=1.0, theta=0.1, z0=0.0, zeta_y=0.08, Omega=0.3, U=0.8, V=-0.2, Psi=0.5,
                    Z=Z, gamma=rng.normal(0, 0.05, n))


def grid(nx: int, ny: int) -> tuple[np.ndarray, np.ndarray]:
    return np.linspace(-10.0, 6.0, nx), np.linspace(-8.0, 8.0, ny)


def numpy_psi(snap: Snapshot, x: np.ndarray, y: np.ndarray, chunk: int = 2048) -> np.ndarray:
    """psi on the grid by vectorised numpy, ``chunk`` grid points at a time."""
    X, Y = np.meshgrid(x, y)
    P = (X + 1j * Y).ravel()
    zeta = circle_coordinates(snap, P)
    out = np.full(P.size, np.nan)
    ok = np.flatnonzero(np.abs(zeta) > snap.r_c)
    w = body_laurent(snap)
    zk = circle_coordinates(snap, snap.Z)
    img = snap.r_c**2 / np.conj(zk)
    ax, ay, bx, by = zk.real, zk.imag, img.real, img.imag
    g = 0.5 * snap.gamma
    for s in range(0, ok.size, chunk):
        idx = ok[s:s + chunk]
        zt = zeta[idx]
        tx, ty = zt.real[:, None], zt.imag[:, None]
        r1 = (tx - ax) ** 2 + (ty - ay) ** 2
        r2 = (tx - bx) ** 2 + (ty - by) ** 2
        out[idx] = np.imag(w(zt)) + np.log(r1 / r2) @ g
    return out.reshape(X.shape)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--nx", type=int, default=1024)
    p.add_argument("--ny", type=int, default=1024)
    p.add_argument("--n", type=int, default=2000, help="number of vortices")
    p.add_argument("--arch", default="cpu")
    p.add_argument("--repeat", type=int, default=3, help="Taichi timings (best is reported)")
    p.add_argument("--numpy-rows", type=int, default=None,
                   help="time numpy on this many rows and scale up (default: the whole grid)")
    p.add_argument("--json", nargs="?", const=str(ROOT / "benchmarks" / "results.json"),
                   default=None, metavar="PATH",
                   help="merge results into PATH (default benchmarks/results.json), key 'render'")
    args = p.parse_args(argv)
    for name in ("nx", "ny", "n", "repeat"):
        if getattr(args, name) <= 0:
            p.error(f"--{name} must be > 0")
    if args.numpy_rows is not None and not 0 < args.numpy_rows <= args.ny:
        p.error("--numpy-rows must be in 1..ny")

    backend.init(args.arch)
    snap = synthetic_snapshot(args.n)
    x, y = grid(args.nx, args.ny)

    t0 = time.perf_counter()
    stream_function(snap, x[:4], y[:4])  # compile (or load from the offline cache)
    t_compile = time.perf_counter() - t0
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        psi = stream_function(snap, x, y)
        times.append(time.perf_counter() - t0)
    t_taichi = min(times)

    rows = args.ny if args.numpy_rows is None else args.numpy_rows
    sel = np.linspace(0, args.ny - 1, rows).round().astype(int) if rows < args.ny else slice(None)
    t0 = time.perf_counter()
    ref = numpy_psi(snap, x, y[sel])
    t_numpy_part = time.perf_counter() - t0
    t_numpy = t_numpy_part * args.ny / rows
    diff = float(np.nanmax(np.abs(psi[sel] - ref)))
    same_mask = bool(np.array_equal(np.isnan(psi[sel]), np.isnan(ref)))
    pairs = args.nx * args.ny * args.n

    res = {
        "grid": [args.nx, args.ny],
        "n_vortices": args.n,
        "arch": args.arch,
        "taichi_s": t_taichi,
        "taichi_compile_s": t_compile,
        "numpy_s": t_numpy,
        "numpy_extrapolated": rows < args.ny,
        "speedup": t_numpy / t_taichi,
        "taichi_ns_per_pair": 1e9 * t_taichi / pairs,
        "max_abs_diff": diff,
        "same_mask": same_mask,
    }
    if hasattr(os, "getloadavg"):
        res["load_avg_1min"] = os.getloadavg()[0]
    note = f" (extrapolated from {rows} rows)" if rows < args.ny else ""
    print(f"psi on {args.nx} x {args.ny} grid, N = {args.n} vortices, arch {args.arch}, "
          f"{os.cpu_count()} cores")
    print(f"{'method':<10} {'seconds':>10} {'ns/pair':>9}")
    print(f"{'taichi':<10} {t_taichi:>10.3f} {1e9 * t_taichi / pairs:>9.2f}"
          f"   (compile {t_compile:.2f} s, best of {args.repeat})")
    print(f"{'numpy':<10} {t_numpy:>10.3f} {1e9 * t_numpy / pairs:>9.2f}{note}")
    print(f"speed-up {res['speedup']:.1f}x; max |psi_taichi - psi_numpy| = {diff:.2e}, "
          f"masks {'equal' if same_mask else 'DIFFER'}")
    if args.json:
        from _results import merge

        merge("render", res, args.json)
        print(f"merged into {args.json} ['render']")
    return 0 if same_mask and diff < 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main())
