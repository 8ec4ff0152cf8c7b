"""Cauchy and log sums of this checkout against an earlier commit, in one run.

Checks out REV into a temporary git worktree, then alternates the two codes (one subprocess
each, ``--repeat`` rounds, so both see the same load) on the same synthetic wakes
(``benchmarks/kernels.py``): direct Cauchy sums at N = 3e3, 1e4 and fast (FMM) Cauchy and log
sums at N = 2e4, 1e5. Prints the best time of each code over all rounds, the ratio and whether
the outputs are bit-identical. Made for kernel refactors (made when the code folded the 4-lane pair loop of
``kernels/cauchy.py`` and ``kernels/treecode.py`` into one ``ti.func``).

    python benchmarks/sums_vs_commit.py --rev HEAD~1 [--repeat 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CASES = [("direct", 3000), ("direct", 10000), ("fast", 20000), ("fast", 100000), ("log", 20000),
         ("log", 100000)]

WORKER = r"""
import json, sys, time
import numpy as np
from taichi_fish.base import backend
backend.init("cpu")
from taichi_fish import summation
sys.path.insert(0, sys.argv[1])
from kernels import synthetic_wake
out_dir = sys.argv[2]
times = {}
for method, n in json.loads(sys.argv[3]):
    z, w = synthetic_wake(n)
    if method == "log":
        w = w.imag.astype(complex)
        f = lambda z=z, w=w: summation.log_abs_sum(z, z, w, "fast")
    else:
        f = lambda z=z, w=w, m=method: summation.cauchy_sum(z, z, w, m)
    np.save(f"{out_dir}/{method}_{n}.npy", f())
    times[f"{method}_{n}"] = summation.best_time(f, 1.0, 5)
print(json.dumps(times))
"""


def run_code(pythonpath: str | None, out_dir: str) -> dict[str, float]:
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    # run outside the checkout so that the repository's own taichi_fish is not on sys.path first
    r = subprocess.run([sys.executable, "-c", WORKER, str(HERE), out_dir, json.dumps(CASES)],
                       capture_output=True, text=True, env=env, cwd=tempfile.gettempdir(), check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--rev", required=True, help="the earlier commit to compare against")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of old/new (default 3)")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH",
                    help="merge results into PATH under 'sums_vs_commit'")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "old"
        subprocess.run(["git", "worktree", "add", "-q", "--detach", str(old), args.rev], cwd=ROOT, check=True)
        try:
            # kernels/ installs as taichi_fish.kernels: make the old tree importable the same way
            (old / "taichi_fish" / "kernels").symlink_to(old / "kernels")
            best: dict[str, dict[str, float]] = {"old": {}, "new": {}}
            for _ in range(args.repeat):
                for tag, path in (("old", str(old)), ("new", None)):
                    d = Path(tmp) / tag
                    d.mkdir(exist_ok=True)
                    for k, v in run_code(path, str(d)).items():
                        best[tag][k] = min(v, best[tag].get(k, float("inf")))
            rows = []
            print(f"{'case':>14} {'old ms':>9} {'new ms':>9} {'new/old':>8}  identical")
            for method, n in CASES:
                k = f"{method}_{n}"
                same = bool(np.array_equal(np.load(Path(tmp) / "old" / f"{k}.npy"),
                                           np.load(Path(tmp) / "new" / f"{k}.npy")))
                o, nw = best["old"][k], best["new"][k]
                rows.append({"case": k, "old_s": o, "new_s": nw, "ratio": nw / o, "identical": same})
                print(f"{k:>14} {o * 1e3:9.3f} {nw * 1e3:9.3f} {nw / o:8.3f}  {same}")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT, check=False)
    if args.json:
        sys.path.insert(0, str(HERE))
        from _results import merge

        merge("sums_vs_commit", {"rev": args.rev, "repeat": args.repeat, "rows": rows}, args.json)
    return 0 if all(r["identical"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
