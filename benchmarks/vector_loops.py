"""Which of Taichi's CPU loops use the vector units: a loop that stores into an ndarray, against
one that only reads and sums, against numpy.

Per element of ``--n`` float64 values in [1, 2), best of ``--rounds`` alternated calls, serial:

- ``numpy 1/x``: ``np.divide(1.0, x, out=y)`` (numpy's SIMD loop);
- ``Taichi sum of 1/x``: a loop that only reads the ndarray and sums (the form of the pair loop of
  ``kernels.wake.pair_sum``);
- ``Taichi map 1/x``: ``y[i] = 1/x[i]`` (the form of ``kernels.wake.wake_geometry``, of the loads'
  vortex pass and of every other per-vortex map);
- ``Taichi map, blocks of 16``: the same with each block of 16 divided into a local vector first
  and stored after, the block's loop of 16 written out (Taichi then keeps the vector in
  registers, and the stores still follow each division);
- ``Taichi map, local block``: each block of 32 divided into a local array in a loop of its own
  whose trip count is known only at run time (so the array stays on the stack, an ``alloca``,
  which no ndarray store can alias), then stored in a second loop: the form of
  ``kernels.wake.wake_geometry`` and of the loads' vortex pass;
- ``Taichi map 1/sqrt(x)`` and ``Taichi map 1/sqrt(x), local block``: the same two forms with a
  square root before each division (a map with more arithmetic per store);
- ``wake_geometry per vortex``: the production map of world positions onto the circle plane, its
  images and impulse contributions (three square roots and six divisions a vortex), N = 4 000.

``--ir`` also compiles the three Taichi loops in a subprocess with
``print_kernel_llvm_ir_optimized`` (offline cache off, in a scratch directory) and counts the
vector (``<N x double>``) divisions in each one's optimized LLVM IR. On Taichi 1.7 a loop whose
body stores into an ndarray reloads the ndarray's pointer from the launch context after every
store (LLVM cannot prove the store leaves it unchanged), so the loop is not vectorised; a loop
that stores nothing, or stores only into a local array on the stack, is. A map written as a
local block then computes on the vector units and pays the scalar stores apart.

    python benchmarks/vector_loops.py [--n 1000000] [--rounds 15] [--ir] [--json [PATH]] [--key KEY]
"""

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import taichi as ti

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))
from _results import cpu_model  # noqa: E402

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)
BLOCK = 16
LOCAL = 32  # the production maps' block (kernels.wake.GEOMETRY_BLOCK, kernels.load_row.BLOCK)


@ti.kernel
def reduce_div(x: F1, n: ti.i32) -> ti.f64:
    """sum_i 1/x_i: reads only."""
    s = 0.0
    ti.loop_config(serialize=True)
    for i in range(n):
        s += 1.0 / x[i]
    return s


@ti.kernel
def map_div(x: F1, y: F1, n: ti.i32):
    """y_i = 1/x_i: a store per element."""
    ti.loop_config(serialize=True)
    for i in range(n):
        y[i] = 1.0 / x[i]


@ti.kernel
def map_div_blocks(x: F1, y: F1, n: ti.i32):
    """y_i = 1/x_i, each block of BLOCK into a local vector before its stores (n % BLOCK == 0)."""
    ti.loop_config(serialize=True)
    for b in range(n // BLOCK):
        tmp = ti.Vector.zero(ti.f64, BLOCK)
        for i in range(BLOCK):
            tmp[i] = 1.0 / x[b * BLOCK + i]
        for i in ti.static(range(BLOCK)):
            y[b * BLOCK + i] = tmp[i]


@ti.func
def _local_block(x: ti.template(), y: ti.template(), n: ti.i32, root: ti.template()):
    ti.loop_config(serialize=True)
    for b in range((n + LOCAL - 1) // LOCAL):
        j0 = b * LOCAL
        nb = ti.min(LOCAL, n - j0)  # a run-time trip count: tmp stays an array on the stack
        tmp = ti.Vector.zero(ti.f64, LOCAL)
        for i in range(nb):
            if ti.static(root):
                tmp[i] = 1.0 / ti.sqrt(x[j0 + i])
            else:
                tmp[i] = 1.0 / x[j0 + i]
        for i in range(nb):
            y[j0 + i] = tmp[i]


@ti.kernel
def map_div_local(x: F1, y: F1, n: ti.i32):
    """y_i = 1/x_i, each block of LOCAL into a local array, then stored in a loop of its own."""
    _local_block(x, y, n, False)


@ti.kernel
def map_rsqrt(x: F1, y: F1, n: ti.i32):
    """y_i = 1/sqrt(x_i): a store per element."""
    ti.loop_config(serialize=True)
    for i in range(n):
        y[i] = 1.0 / ti.sqrt(x[i])


@ti.kernel
def map_rsqrt_local(x: F1, y: F1, n: ti.i32):
    """y_i = 1/sqrt(x_i) as :func:`map_div_local`."""
    _local_block(x, y, n, True)


LOOPS = {"Taichi sum of 1/x": reduce_div, "Taichi map 1/x": map_div,
         "Taichi map, blocks of 16": map_div_blocks, "Taichi map, local block": map_div_local,
         "Taichi map 1/sqrt(x)": map_rsqrt, "Taichi map 1/sqrt(x), local block": map_rsqrt_local}


def _ir_counts() -> dict[str, dict[str, int]]:
    """Per Taichi loop: the divisions in its optimized LLVM IR, and how many are vector ones."""
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, str(Path(__file__).resolve()), "--compile-only"], cwd=tmp,
                       check=True, capture_output=True, env={**os.environ, "PYTHONPATH": str(HERE.parent)})
        out = {}
        files = sorted(Path(tmp).glob("taichi_kernel_cpu_llvm_ir_optimized_*.ll"))
        for name, f in zip(LOOPS, files, strict=True):  # compiled in LOOPS' order, one file each
            text = f.read_text()
            out[name] = {"fdiv": len(re.findall(r"= fdiv ", text)),
                         "vector_fdiv": len(re.findall(r"= fdiv [a-z ]*<\d+ x double>", text))}
        return out


def _compile_only() -> None:
    # a Taichi of its own (not base.backend's): the IR printing is an option of ti.init only
    ti.init(arch=ti.cpu, default_fp=ti.f64, offline_cache=False, log_level=ti.WARN,
            print_kernel_llvm_ir_optimized=True)
    x, y = np.ones(LOCAL), np.zeros(LOCAL)
    for loop in LOOPS.values():  # in LOOPS' order: one IR file each
        if loop is reduce_div:
            loop(x, LOCAL)
        else:
            loop(x, y, LOCAL)


def _version() -> str:
    return ".".join(map(str, ti.__version__))


def _geometry_case(n: int):
    from taichi_fish.base.launch import Launcher
    from taichi_fish.kernels import wake

    rng = np.random.default_rng(1)
    r = 1.5 + 8.0 * rng.random(n)
    ph = 2 * np.pi * rng.random(n)
    Z = np.ascontiguousarray(np.stack([r * np.cos(ph), r * np.sin(ph)], axis=1))
    gamma = rng.standard_normal(n)
    geo = np.array([0.1, -0.2, np.cos(0.3), np.sin(0.3), -0.1, 0.05, 0.9, 1.0, 1.0,
                    0.2, 0.1, -0.3, 0.2, 0.05])
    packed = np.zeros((wake.WAKE_ROWS, n))
    launch = Launcher(wake.wake_geometry)
    return lambda: launch(Z, gamma, geo, packed, n, True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1_000_000, help=f"elements (a multiple of {LOCAL})")
    ap.add_argument("--rounds", type=int, default=15, help="alternated calls of each case")
    ap.add_argument("--ir", action="store_true", help="also count vector divisions in the LLVM IR")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH")
    ap.add_argument("--key", default="vector_loops", help="the results' key in the JSON file")
    ap.add_argument("--compile-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.compile_only:
        _compile_only()
        return 0
    if args.n < LOCAL or args.n % LOCAL or args.rounds < 1:
        ap.error(f"--n must be a positive multiple of {LOCAL}, --rounds >= 1")

    from taichi_fish.base import backend

    backend.init("cpu")
    n = args.n
    x = 1.0 + np.random.default_rng(0).random(n)
    y = np.zeros(n)
    n_geo = 4000
    cases = {"numpy 1/x": (lambda: np.divide(1.0, x, out=y), n),
             "Taichi sum of 1/x": (lambda: reduce_div(x, n), n),
             "Taichi map 1/x": (lambda: map_div(x, y, n), n),
             "Taichi map, blocks of 16": (lambda: map_div_blocks(x, y, n), n),
             "Taichi map, local block": (lambda: map_div_local(x, y, n), n),
             "Taichi map 1/sqrt(x)": (lambda: map_rsqrt(x, y, n), n),
             "Taichi map 1/sqrt(x), local block": (lambda: map_rsqrt_local(x, y, n), n),
             "wake_geometry per vortex": (_geometry_case(n_geo), n_geo)}
    for f, _ in cases.values():
        f()  # compile
    for name, loop, want in (("Taichi map 1/x", map_div, 1.0 / x),
                             ("Taichi map, local block", map_div_local, 1.0 / x),
                             ("Taichi map 1/sqrt(x), local block", map_rsqrt_local, 1.0 / np.sqrt(x))):
        y[:] = 0.0
        loop(x, y, n)
        if not np.array_equal(y, want):
            raise SystemExit(f"{name} differs from numpy's")
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.rounds):
        for name, (f, m) in cases.items():
            calls = max(1, 200_000 // m)
            c0 = time.perf_counter()
            for _ in range(calls):
                f()
            times[name].append((time.perf_counter() - c0) / calls / m)
    ir = _ir_counts() if args.ir else {}
    print(f"ns per element, best / median of {args.rounds} alternated rounds, serial "
          f"({cpu_model()}, {os.cpu_count()} CPUs, Taichi {_version()})")
    print(f"{'case':<34} {'best ns':>8} {'median ns':>10}  vector divisions in the IR")
    res = {}
    for name, t in times.items():
        best, med = 1e9 * min(t), 1e9 * statistics.median(t)
        res[name] = {"best_ns": best, "median_ns": med, **({"ir": ir[name]} if name in ir else {})}
        note = f"{ir[name]['vector_fdiv']} of {ir[name]['fdiv']}" if name in ir else ""
        print(f"{name:<34} {best:>8.2f} {med:>10.2f}  {note}")
    if args.json:
        from _results import merge

        merge(args.key, {"n": n, "rounds": args.rounds, "taichi": _version(), "cases": res},
              args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
