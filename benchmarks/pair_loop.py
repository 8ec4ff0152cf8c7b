"""What bounds the direct pair loop: variants of
``kernels.wake.pair_sum`` on one packed wake, timed alternately in one process.

Every row is N targets x N (vortex + image) sources, serial, best of ``--rounds`` alternated
calls, ns per pair term:

- ``production``: ``kernels.wake.wake_velocity_direct``'s pair loop as it is (point vortices);
- ``with blob adds``: the loop before the blob switch, delta^2 added at run time (0 here);
- ``no division``: the division replaced by a multiplication (wrong values: a bound only);
- ``2 targets / division``, ``4 targets / division``: one division (and each source load) shared
  by 2 or 4 targets, the products of their squared distances divided once (rounding differs);
- ``vortices only``: the image terms left out (wrong values: a bound only);
- ``divisions only``: the loop's one division per pair with almost nothing else (wrong
  values): the divider's rate. Near ``production`` it is what bounds the loop.

If removing the division or sharing the loads does not speed the loop up, it is bound by its
arithmetic (about 16 vector operations per 4 pairs), and only fewer pair terms would.
``--threads`` also times ``wake_velocity_direct`` serial against parallel (all CPU threads);
``--near`` a near-set evaluation of local refinement at N = 4 000 and its two kernels apart.

    python benchmarks/pair_loop.py [--n 3000] [--rounds 30] [--threads] [--near] [--json] [--key K]
"""


import argparse
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=3000, help="vortices (targets and sources)")
    ap.add_argument("--rounds", type=int, default=30, help="alternated calls of each variant")
    ap.add_argument("--threads", action="store_true", help="also serial vs parallel, N = 1e3-4e3")
    ap.add_argument("--near", action="store_true",
                    help="also a near-set evaluation at N = 4 000 (80 targets) and its two kernels")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH")
    ap.add_argument("--key", default="pair_loop", help="results.json key (default pair_loop)")
    args = ap.parse_args(argv)

    from taichi_fish.base import backend

    backend.init("cpu")
    import taichi as ti

    from taichi_fish.kernels import wake

    F2 = wake.F2
    vec2 = ti.math.vec2
    vec4 = ti.math.vec4

    @ti.func
    def pair_variant(t: vec2, w: ti.template(), n: ti.i32, delta2: ti.f64, kind: ti.template()) -> vec2:
        acc_re = 0.0
        acc_im = 0.0
        for j in range(n):
            g = w[4, j]
            dx1 = t[0] - w[0, j]
            dy1 = t[1] - w[1, j]
            if ti.static(kind == "divisions"):
                # the loop's one division per pair and little else: the divider's own rate
                acc_re += w[4, j] / (dx1 * dx1 + 1e-200)
                acc_im += dy1
            elif ti.static(kind == "vortices"):
                r1 = dx1 * dx1 + dy1 * dy1 + 1e-200
                q = g / r1
                acc_re += q * dy1
                acc_im += q * dx1
            else:
                dx2 = t[0] - w[2, j]
                dy2 = t[1] - w[3, j]
                r1 = dx1 * dx1 + dy1 * dy1 + delta2 + 1e-200
                r2 = dx2 * dx2 + dy2 * dy2 + delta2
                q = g / (r1 * r2)
                if ti.static(kind == "nodiv"):
                    q = g * (r1 * r2)
                acc_re += q * (dy1 * r2 - dy2 * r1)
                acc_im += q * (dx1 * r2 - dx2 * r1)
        return vec2(acc_re, acc_im)

    @ti.kernel
    def one_target(w: F2, out: F2, n: ti.i32, delta2: ti.f64, kind: ti.template()):
        ti.loop_config(serialize=True)
        for k in range(n):
            s = pair_variant(vec2(w[0, k], w[1, k]), w, n, delta2, kind)
            out[0, k] = s[0]
            out[1, k] = s[1]

    @ti.kernel
    def shared(w: F2, out: F2, n: ti.i32, lanes: ti.template()):
        """``lanes`` (2 or 4) targets per pass over the sources, one division per source."""
        ti.loop_config(serialize=True)
        for b in range((n + lanes - 1) // lanes):
            k0 = lanes * b
            tx = vec4(0.0)
            ty = vec4(0.0)
            for m in ti.static(range(lanes)):
                kk = ti.min(k0 + m, n - 1)
                tx[m] = w[0, kk]
                ty[m] = w[1, kk]
            ar = vec4(0.0)
            ai = vec4(0.0)
            for j in range(n):
                g = w[4, j]
                dx1 = tx - w[0, j]
                dy1 = ty - w[1, j]
                dx2 = tx - w[2, j]
                dy2 = ty - w[3, j]
                r1 = dx1 * dx1 + dy1 * dy1 + 1e-200
                r2 = dx2 * dx2 + dy2 * dy2
                p = r1 * r2
                qv = vec4(0.0)
                if ti.static(lanes == 2):
                    q = g / (p[0] * p[1])
                    qv = vec4(q * p[1], q * p[0], 0.0, 0.0)
                else:
                    ab = p[0] * p[1]
                    cd = p[2] * p[3]
                    q = g / (ab * cd)
                    qv = vec4(q * cd * p[1], q * cd * p[0], q * ab * p[3], q * ab * p[2])
                ar += qv * (dy1 * r2 - dy2 * r1)
                ai += qv * (dx1 * r2 - dx2 * r1)
            for m in ti.static(range(lanes)):
                if m == 0 or k0 + m < n:
                    out[0, k0 + m] = ar[m]
                    out[1, k0 + m] = ai[m]

    n = args.n
    rng = np.random.default_rng(1)
    zeta = (1.0 + rng.exponential(1.0, n)) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    image = 1.0 / np.conj(zeta)
    packed = np.zeros((wake.WAKE_ROWS, n))
    packed[0], packed[1], packed[2], packed[3] = zeta.real, zeta.imag, image.real, image.imag
    packed[4] = rng.normal(0, 0.01, n)
    vel = np.zeros(12)
    vel[[8, 9]] = 1.0  # alpha = 1, cos(theta) = 1: the Routh and body terms, as in a run
    dZ = np.zeros((n, 2))
    out = np.zeros((2, n))
    variants = {
        "production": lambda: wake.wake_velocity_direct(packed, vel, dZ, n, True, False),
        "with blob adds": lambda: one_target(packed, out, n, 0.0, "pair"),
        "no division": lambda: one_target(packed, out, n, 0.0, "nodiv"),
        "2 targets / division": lambda: shared(packed, out, n, 2),
        "4 targets / division": lambda: shared(packed, out, n, 4),
        "vortices only": lambda: one_target(packed, out, n, 0.0, "vortices"),
        "divisions only": lambda: one_target(packed, out, n, 0.0, "divisions"),
    }
    for f in variants.values():
        f()
    best = dict.fromkeys(variants, float("inf"))
    for _ in range(args.rounds):
        for name, f in variants.items():
            t0 = time.perf_counter()
            f()
            best[name] = min(best[name], time.perf_counter() - t0)
    ref = best["production"]
    print(f"pair loop, N = {n} targets x {n} vortices + images, serial, best of {args.rounds} "
          "alternated calls")
    print(f"{'variant':>22} {'ms':>8} {'ns/pair':>8} {'vs production':>14}")
    rows = {}
    for name, b in best.items():
        rows[name] = {"s": b, "ns_per_pair": b / n / n * 1e9}
        print(f"{name:>22} {b * 1e3:8.3f} {b / n / n * 1e9:8.3f} {ref / b:13.2f}x")
    threads = {}
    if args.threads:
        print(f"\n{'N':>6} {'serial ms':>10} {'parallel ms':>12} {'speed-up':>9}")
        for m in (1000, 2000, 4000):
            z = (1.2 + rng.exponential(1.0, m)) * np.exp(1j * rng.uniform(0, 2 * np.pi, m))
            w = np.zeros((wake.WAKE_ROWS, m))
            w[0], w[1] = z.real, z.imag
            w[2], w[3] = (1 / np.conj(z)).real, (1 / np.conj(z)).imag
            w[4] = rng.normal(0, 0.01, m)
            d = np.zeros((m, 2))
            res = []
            for serial in (True, False):
                wake.wake_velocity_direct(w, vel, d, m, serial, False)
                b = float("inf")
                for _ in range(max(3, args.rounds // 3)):
                    t0 = time.perf_counter()
                    wake.wake_velocity_direct(w, vel, d, m, serial, False)
                    b = min(b, time.perf_counter() - t0)
                res.append(b)
            threads[m] = {"serial_s": res[0], "parallel_s": res[1]}
            print(f"{m:6d} {res[0] * 1e3:10.3f} {res[1] * 1e3:12.3f} {res[0] / res[1]:8.2f}x")
    near = {}
    if args.near:
        near = near_parts(args.rounds)
        print(f"\nnear-set evaluation, N = 4 000, 80 targets, best of {args.rounds} rounds (ms)")
        for k, v in near.items():
            print(f"{k:>34} {v * 1e3:8.4f}")
    if args.json:
        from _results import merge

        merge(args.key, {"n": n, "rounds": args.rounds, "variants": rows,
                            "threads": {str(k): v for k, v in threads.items()},
                            "near_s": near}, args.json)
    return 0


def near_parts(rounds: int) -> dict[str, float]:
    """Seconds of one near-set evaluation of local refinement (``model.local_wake``'s buffers,
    as ``host_vs_commit.py --cases near``) and of its two kernels alone: the geometry of all
    N vortices (serial, as a run launches it, and parallel) and the subset velocities of the 80
    near ones (every vortex a source)."""
    from taichi_fish.model import dynamics
    from taichi_fish.model.local_wake import LocalWake

    rng = np.random.default_rng(0)
    dyn = dynamics.Dynamics()
    n = 4000
    shape = dyn.shape(0.1)
    zeta = shape.r_c * rng.uniform(1.01, 6.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z = np.exp(0.2j) * shape.F(zeta)
    gamma = rng.normal(0, 0.1, n)
    targets = np.flatnonzero(np.abs(zeta) < 2.0).astype(np.int32)[:80]
    lw = LocalWake()
    lw.start(Z, np.zeros_like(Z), targets, np.setdiff1d(np.arange(n), targets).astype(np.int32),
             np.abs(zeta))
    lw.far_line(0.0)
    ZC = Z[targets]
    system = dyn.system(0.1)

    def evaluation():
        lw.near(ZC)
        dyn.evaluate_into(0.2, 0j, 0.1, 0.5, lw.P, n, gamma, lw.VC, targets=targets)
        return lw.near_rates()

    def geometry():
        return dyn._geometry(system, 0.2, 0j, lw.P, n, gamma, dynamics.STAGE)

    def geometry_parallel():  # the same launch as a parallel loop (serial below 20 000 in a run)
        kept, dyn._serial_geometry = dyn._serial_geometry, 0
        try:
            return geometry()
        finally:
            dyn._serial_geometry = kept

    evaluation()  # the near positions into P first
    wake, A_v, P_v = geometry()
    q = system.solve(0.5, A_v, P_v)

    def velocities():
        dyn._velocities(system, wake, n, q, 0.5, 0.2, targets, lw.VC, dynamics.STAGE)

    parts = {"evaluation (host included)": evaluation, "geometry kernel, 4 000 vortices": geometry,
             "the same, parallel": geometry_parallel, "subset velocities, 80 targets": velocities}
    best = dict.fromkeys(parts, float("inf"))
    for _ in range(rounds):
        for name, f in parts.items():
            t0 = time.perf_counter()
            for _ in range(20):
                f()
            best[name] = min(best[name], (time.perf_counter() - t0) / 20)
    return best


if __name__ == "__main__":
    sys.exit(main())
