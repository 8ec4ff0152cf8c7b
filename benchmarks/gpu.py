"""GPU check: the 0.5 s turning scenario and direct/fast evaluations, on a GPU
arch against the CPU, each arch in its own process (Taichi starts one arch per process).

1. Pose agreement: ``scenarios/turning.toml`` to t = 0.5 on both archs (f64 everywhere); prints the
   final (x, y, theta, zeta_y) of each and their largest difference.
2. Timings: one right-hand side on a synthetic wake of N vortices (a noisy trail outside the
   circle), direct (the fused N x 2N kernel) and fast (treecode), best of a few calls after a
   warm-up, for N in ``--sizes``; direct only up to ``--max-direct``. ``evaluate`` rows: the
   host-array path (``Dynamics.evaluate``: k1 of a step, records, local refinement), whose
   numpy arguments a GPU arch copies at every launch; ``stage`` rows: an RK stage as a step
   runs it (``Dynamics.evaluate_into`` on the buffers of ``model.buffers``, Taichi ndarrays on a
   GPU arch: only the impulse sums and a few parameters cross); ``near`` rows: a near-set
   evaluation of local refinement (80 targets, all N sources) on ``model.local_wake``'s buffers
   (the 80 positions in, their rates out).

Not part of the tests or CI: run it by hand whenever a GPU machine is available, e.g.

    python benchmarks/gpu.py --arch cuda [--json]
    python benchmarks/gpu.py --arch cpu --sizes 2000,5000 --max-direct 5000   # smoke check

``--fast-launch`` runs the GPU's kernels through ``base.launch.Launcher``'s fast path (the CPU
always uses it; off the CPU it has not run yet): compare its timings and pose with a run without.

With ``--arch cpu`` both runs are CPU runs (they must agree exactly); ``--owned`` gives the
second run the GPU layout (Taichi ndarrays) on whatever arch it names, e.g. ``--arch cpu --owned``
to check that layout without a GPU (it then agrees to rounding: the impulse sums' order differs).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

WORKER = r"""
import json, sys, time
import numpy as np
arch, root, sizes, max_direct = sys.argv[1], sys.argv[2], json.loads(sys.argv[3]), int(sys.argv[4])
from taichi_fish.base import backend
from taichi_fish.model import buffers
backend.init(arch)
if sys.argv[5] == "owned":
    backend.TAICHI_OWNED = True
if sys.argv[6] == "fast":
    from taichi_fish.base import launch
    launch.FAST_OFF_CPU = True
from taichi_fish.model.local_wake import LocalWake
from taichi_fish.model.wake_stepper import WakeStepper
from taichi_fish.running import config
from taichi_fish.running.runner import build
from taichi_fish.model.dynamics import Dynamics
from taichi_fish.vortex_sums.summation import make_cauchy_sum

out = {"arch": arch}
cfg = config.load(root + "/scenarios/turning.toml")
cfg["run"]["t_end"] = 0.5
cfg["run"]["arch"] = arch
sim = build(config.resolve(cfg))
t0 = time.perf_counter()
sim.run(0.5)
s = sim.state
out["turning_wall_s"] = time.perf_counter() - t0
out["pose"] = [s.z0.real, s.z0.imag, s.theta, s.zeta_y]
out["n_vortices"] = int(s.Z.size)

rng = np.random.default_rng(0)
out["evaluate_s"] = {}
for n in sizes:
    arc = np.sort(rng.random(n)) * 40.0
    zeta = np.exp(0.4j) * (1.2 + arc + 0.5j * np.sin(0.7 * arc)
                           + 0.05 * (rng.standard_normal(n) + 1j * rng.standard_normal(n)))
    for method in ("direct", "fast"):
        if method == "direct" and n > max_direct:
            continue
        dyn = Dynamics(cauchy_sum=None if method == "direct" else make_cauchy_sum("fast", 1e-10))
        Z = dyn.shape(0.1).F(zeta)
        gamma = 0.1 * rng.standard_normal(n) / np.sqrt(n)
        ws = WakeStepper(dyn.owned)
        ws.reserve(n)
        buffers.load(ws.S, Z, n)
        near = np.argsort(np.abs(zeta))[:80].astype(np.int32)  # a near set of local refinement
        lw = LocalWake(dyn.owned)
        lw.start(Z, np.zeros_like(Z), near, np.setdiff1d(np.arange(n), near).astype(np.int32),
                 np.abs(zeta))
        lw.far_line(0.0)

        def near_set():
            lw.near(Z[near])
            dyn.evaluate_into(0.3, 0.5 + 0.2j, 0.1, 0.4, lw.P, n, gamma, lw.VC, targets=near)
            return lw.near_rates()

        calls = {"evaluate": lambda: dyn.evaluate(0.3, 0.5 + 0.2j, 0.1, 0.4, Z, gamma),
                 "stage": lambda: dyn.evaluate_into(0.3, 0.5 + 0.2j, 0.1, 0.4, ws.S, n, gamma, ws.K),
                 "near": near_set}
        for kind, f in calls.items():
            f()
            best, reps, t_start = float("inf"), 0, time.perf_counter()
            while reps < 5 and (reps < 2 or time.perf_counter() - t_start < 20.0):
                t0 = time.perf_counter()
                f()
                best = min(best, time.perf_counter() - t0)
                reps += 1
            out["evaluate_s"][f"{kind} {method} N={n}"] = best
        if method == "direct":  # the two paths run the same kernels: the same velocities
            out.setdefault("stage_vs_evaluate", {})[f"N={n}"] = float(np.abs(
                buffers.to_complex(ws.K, n) - dyn.evaluate(0.3, 0.5 + 0.2j, 0.1, 0.4, Z, gamma).dZ).max())
print(json.dumps(out))
"""


def run_arch(arch: str, sizes: list[int], max_direct: int, timeout: float, owned: bool = False,
             fast_launch: bool = False) -> dict:
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-c", WORKER, arch, str(ROOT), json.dumps(sizes), str(max_direct),
                        "owned" if owned else "auto", "fast" if fast_launch else "public"],
                       capture_output=True, text=True, env=env, cwd=tempfile.gettempdir(), timeout=timeout)
    if r.returncode:
        raise RuntimeError(f"{arch} worker failed:\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--arch", default="cuda", help="the arch to compare with cpu (default cuda)")
    ap.add_argument("--sizes", default="10000,100000,1000000", help="N of the timed evaluations")
    ap.add_argument("--max-direct", type=int, default=1_000_000, help="largest N timed with direct sums")
    ap.add_argument("--cpu-max-direct", type=int, default=100_000,
                    help="largest N timed with direct sums on the cpu (1e6 takes minutes there)")
    ap.add_argument("--timeout", type=float, default=540.0, help="seconds per arch")
    ap.add_argument("--owned", action="store_true",
                    help="the --arch run uses Taichi-owned buffers even on a CPU arch")
    ap.add_argument("--fast-launch", action="store_true",
                    help="the --arch run launches kernels through base.launch's fast path even off "
                         "the CPU (launch.FAST_OFF_CPU; its pose must still agree)")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH",
                    help="merge results into PATH under 'gpu'")
    args = ap.parse_args(argv)
    sizes = [int(float(v)) for v in args.sizes.split(",")]
    res = {"cpu": run_arch("cpu", sizes, min(args.max_direct, args.cpu_max_direct), args.timeout)}
    other = run_arch(args.arch, sizes, args.max_direct, args.timeout, args.owned, args.fast_launch)
    cpu = res["cpu"]
    diff = max(abs(a - b) for a, b in zip(cpu["pose"], other["pose"], strict=True))
    print(f"turning, t = 0.5 (f64): N = {cpu['n_vortices']} / {other['n_vortices']} vortices")
    print(f"  cpu  pose (x, y, theta, zeta_y) = {cpu['pose']}  ({cpu['turning_wall_s']:.1f} s)")
    print(f"  {args.arch:<4} pose (x, y, theta, zeta_y) = {other['pose']}  ({other['turning_wall_s']:.1f} s)")
    print(f"  largest difference {diff:.3g}")
    print(f"  stage vs evaluate, largest |dZ| difference: {other.get('stage_vs_evaluate')}")
    print(f"\n{'evaluation':>26} {'cpu ms':>10} {args.arch + ' ms':>10} {'speed-up':>9}")
    for key in other["evaluate_s"]:
        g = other["evaluate_s"][key]
        c = cpu["evaluate_s"].get(key)
        cs = f"{c * 1e3:10.2f}" if c is not None else f"{'-':>10}"
        sp = f"{c / g:8.1f}x" if c is not None else f"{'-':>9}"
        print(f"{key:>26} {cs} {g * 1e3:10.2f} {sp}")
    if args.json:
        sys.path.insert(0, str(HERE))
        from _results import merge

        merge("gpu", {"arch": args.arch, "cpu": cpu, args.arch: other, "pose_diff": diff}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
