"""What a process pays before its first steps run: Taichi's start and its kernels' front-end.

Each kernel a process launches is first built from its Python source into Taichi's front-end IR,
and only then is its compiled code read from the offline cache; that build is done again in
every process. This script starts fresh processes, alternated, each of which builds a scenario
(``--scenario``, default ``row_cost.py``'s seeking run: the Fig. 4 scenario at dt = 1e-3 with a
row every step, the loads on) and runs its first steps (``--t-end``, every kernel of a step and a
recorded row launched), with the memos of ``taichi_fish.base.frontend`` (the default) and without
them (``frontend.uninstall()`` right after Taichi starts). Prints per case the median over
``--runs`` processes of:

- ``Taichi start``: ``backend.init`` (importing and starting Taichi);
- ``first steps``: the first ``--t-end`` of the run, nearly all of it the kernels' front-end
  (and the offline cache's reads), of which ``row kernel`` is the loads' one kernel;
- ``process``: the whole process, start to exit.

The offline cache is warmed by one process first, so no case compiles.

    python benchmarks/startup.py [--runs 7] [--t-end 0.003] [--scenario PATH] [--json] [--key K]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _results import cpu_model  # noqa: E402

CASES = ("with the memos", "Taichi's own front-end")
#: the default --scenario: row_cost.py's seeking run (the Fig. 4 scenario at dt = 1e-3, a row
#: every step, the loads on)
SEEKING = "seeking"


def child(memo: bool, scenario: str, t_end: float) -> dict[str, float]:
    """One process's figures (run in the child): seconds for each stage."""
    t0 = time.perf_counter()
    from taichi_fish.base import backend, frontend

    backend.init("cpu")
    if not memo:
        frontend.uninstall()
    t1 = time.perf_counter()
    from taichi_fish.base import launch
    from taichi_fish.running import config
    from taichi_fish.running.runner import build

    row = [0.0]
    prepare = launch.Launcher._prepare

    def timed_prepare(self, args):
        c0 = time.perf_counter()
        try:
            return prepare(self, args)
        finally:
            if getattr(self.kernel, "__name__", "") == "row_loads":
                row[0] += time.perf_counter() - c0

    launch.Launcher._prepare = timed_prepare
    if scenario == SEEKING:
        from row_cost import seeking_run  # the loads' benchmarks' run (benchmarks/ on the path)

        sim = seeking_run()
    else:
        sim = build(config.resolve(config.load(Path(scenario))))
    t2 = time.perf_counter()
    sim.run(t_end)
    t3 = time.perf_counter()
    return {"Taichi start": t1 - t0, "build": t2 - t1, "first steps": t3 - t2, "row kernel": row[0]}


def _name(scenario: str) -> str:
    return "source_seeking.toml, dt = 1e-3, a row every step" if scenario == SEEKING else Path(scenario).name


def run_child(memo: bool, scenario: str, t_end: float) -> dict[str, float]:
    c0 = time.perf_counter()
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child",
                          "memo" if memo else "plain", "--scenario", scenario, "--t-end", str(t_end)],
                         check=True, capture_output=True, text=True, cwd=ROOT,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["process"] = time.perf_counter() - c0
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=7, help="processes per case, alternated (default 7)")
    ap.add_argument("--t-end", type=float, default=0.003, help="simulated time of each process's run")
    ap.add_argument("--scenario", default=SEEKING,
                    help=f"a scenario file, or {SEEKING!r} (default): row_cost.py's seeking run")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH")
    ap.add_argument("--key", default="startup", help="results.json key (default startup)")
    ap.add_argument("--child", choices=("memo", "plain"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.child == "memo", args.scenario, args.t_end)))
        return 0
    if args.runs < 1 or not args.t_end > 0:
        ap.error("--runs must be >= 1 and --t-end > 0")
    run_child(True, args.scenario, args.t_end)  # warm the offline cache
    per: dict[str, list[dict[str, float]]] = {c: [] for c in CASES}
    for _ in range(args.runs):
        for case in CASES:
            per[case].append(run_child(case == CASES[0], args.scenario, args.t_end))
    keys = ("Taichi start", "first steps", "row kernel", "process")
    med = {c: {k: statistics.median(r[k] for r in rs) for k in keys} for c, rs in per.items()}
    print(f"{_name(args.scenario)}, first {args.t_end:g} s of the run, median of {args.runs} "
          f"processes per case, alternated ({cpu_model()}, {os.cpu_count()} CPUs)")
    print(f"{'case':<24}" + "".join(f"{k:>15}" for k in keys))
    for c in CASES:
        print(f"{c:<24}" + "".join(f"{med[c][k]:>14.2f}s" for k in keys))
    if args.json:
        from _results import merge

        merge(args.key, {"scenario": _name(args.scenario), "t_end": args.t_end, "runs": args.runs,
                          "median_s": med, "per_process_s": per}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
