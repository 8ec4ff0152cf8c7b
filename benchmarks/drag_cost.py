"""What the drag on the body (MODEL.md section 10, ``model.drag``) costs per step, in one run.

Three simulations start from the same state, a forward-gait swimmer holding ``--n`` vortices
(default 400; a random wake 2-5 r_c from the body, shedding off so N stays fixed), and take
whole RK4 steps in alternating rounds, so that all three see the same load on a shared machine:

- ``off``: no ``[drag]`` (every coefficient 0), the paper's model: the step computes nothing
  of the drag (its trajectory is the drag-free code's, bit for bit: tests/test_drag.py);
- ``zero law, forced``: the drag code path with every coefficient 0 (six-slot RK tuples, the
  balance with its external impulse at every stage): what the plumbing alone costs;
- ``on``: a drag law with every coefficient non-zero.

Prints per step the best wall and CPU time (this process) over ``--rounds`` rounds of
``--steps`` steps, and each case's ratio to ``off``. The drag-off step against the code before
the drag existed is ``benchmarks/host_vs_commit.py --rev REV --cases step,seeking``.

    python benchmarks/drag_cost.py [--n 400] [--steps 20] [--rounds 5] [--json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _results import cpu_model  # noqa: E402 (benchmarks/ on the path first)


def make_cases(n: int) -> dict:
    from taichi_fish.base import backend

    backend.init("cpu")
    from taichi_fish.model.drag import Drag, DragLaw
    from taichi_fish.model.dynamics import Dynamics
    from taichi_fish.model.simulation import SimState, Simulation
    from taichi_fish.steering.gaits import SinusoidalGait

    rng = np.random.default_rng(0)
    dyn = Dynamics()
    zeta = rng.uniform(2.0, 5.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z = dyn.shape(0.0).F(zeta).astype(np.complex128)
    gamma = rng.normal(0, 0.1, n)
    law = DragLaw(k_t=0.4, k_n=3.0, c_t=0.3, c_n=1.5, k_r=0.5, c_r=0.2)

    def sim(drag, forced=False):
        state = SimState(zeta_y=0.0, ctrl=np.zeros(0), Z=Z.copy(), gamma=gamma.copy(),
                         t_shed=np.zeros(n))
        s = Simulation(Dynamics(), SinusoidalGait(0.3, 20.0), dt=1e-3, shed_interval=None,
                       state=state, record_every=10, drag=drag)
        if forced:
            s.drag = Drag(DragLaw())
        for _ in range(3):  # warm-up: kernels compiled, buffers sized
            s.step()
        return s

    return {"off": sim(None), "zero law, forced": sim(None, forced=True), "on": sim(law)}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, default=400, help="vortices in the wake (default 400)")
    p.add_argument("--steps", type=int, default=20, help="steps per case and round (default 20)")
    p.add_argument("--rounds", type=int, default=5, help="alternating rounds (default 5)")
    p.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None,
                   help="merge results into this JSON file")
    args = p.parse_args(argv)
    if args.n < 0 or args.steps < 1 or args.rounds < 1:
        p.error("--n must be >= 0, --steps and --rounds >= 1")
    cases = make_cases(args.n)
    best = {name: [float("inf"), float("inf")] for name in cases}
    for _ in range(args.rounds):
        for name, sim in cases.items():
            t0, c0 = time.perf_counter(), time.process_time()
            for _ in range(args.steps):
                sim.step()
            wall = (time.perf_counter() - t0) / args.steps
            cpu = (time.process_time() - c0) / args.steps
            best[name] = [min(best[name][0], wall), min(best[name][1], cpu)]
    print(f"drag cost per RK4 step, N = {args.n} vortices, best of {args.rounds} x {args.steps} steps "
          f"({cpu_model()}, {os.cpu_count()} CPUs)")
    print(f"{'case':<20} {'wall ms':>9} {'cpu ms':>9} {'wall/off':>9} {'cpu/off':>9}")
    w0, c0 = best["off"]
    rows = []
    for name, (w, c) in best.items():
        rows.append({"case": name, "wall_s": w, "cpu_s": c, "wall_ratio": w / w0, "cpu_ratio": c / c0})
        print(f"{name:<20} {1e3 * w:>9.3f} {1e3 * c:>9.3f} {w / w0:>9.3f} {c / c0:>9.3f}")
    if args.json:
        from _results import merge

        merge(f"drag_cost:N={args.n}", {"steps": args.steps, "rounds": args.rounds, "rows": rows},
              args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
