"""What a GPU arch would copy per step: kernel launches with numpy
arguments in the Taichi-owned layout, counted on the CPU.

On a GPU arch Taichi copies every numpy argument of a launch to the device and back, with a
device allocation and two stream synchronisations (its CUDA kernel launcher); Taichi ndarrays,
scalar arguments and return values cross without that. The Taichi-owned layout
(``model.buffers``, forced here with ``backend.TAICHI_OWNED``) is the one a GPU arch runs, and
it runs on the CPU too, so the launches it makes can be counted without a GPU (with the loops
a GPU arch would not serialise, ``base.backend.serial_loops`` False). For each
scenario (``--scenarios``, run to ``--t-end``, as configured but the arch) this prints per
step: all launches, the launches of compute kernels that take a numpy array (each a per-launch
copy on a GPU; the goal is none), the launches of the transfer kernels
(``kernels.buffers.copy_*``, Taichi's ``from_numpy`` / ``to_numpy``: the data that must cross)
and the bytes of numpy arguments. ``--rev REV`` counts the same for an earlier commit (exported
as ``host_vs_commit.py`` does) and says whether both end in the same state bit for bit (the
pose and a hash of the positions and strengths).

    python benchmarks/transfers.py [--rev c539a8a] [--scenarios turning,source_seeking] [--t-end 6]
                                   [--summation fast] [--json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

#: Kernels through which host arrays meet Taichi-owned buffers (as in tests/test_transfers.py).
TRANSFERS = ("copy_vec2", "copy_1d", "copy_columns", "load_f1", "load_i1", "head", "ext_arr_to_ndarray",
             "ext_arr_to_ndarray_matrix", "ndarray_to_ext_arr", "ndarray_matrix_to_ext_arr")

WORKER = r"""
import collections, json, sys
import numpy as np
root, scenario, t_end, summation = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
from taichi_fish.base import backend, launch
from taichi_fish.model import buffers
backend.init("cpu")
backend.TAICHI_OWNED = True
buffers.TAICHI_OWNED = True  # where the flag was, up to c539a8a
if hasattr(backend, "serial_loops"):  # as on a GPU arch: no serial loops (none before 2287f03)
    backend.serial_loops = lambda: False
from taichi.lang import kernel_impl
launches, numpy_launches, numpy_bytes = collections.Counter(), collections.Counter(), collections.Counter()
def note(name, args):
    launches[name] += 1
    arrays = [a for a in args if isinstance(a, np.ndarray)]
    if arrays:
        numpy_launches[name] += 1
        numpy_bytes[name] += sum(a.nbytes for a in arrays)
prepared, public = launch.Launcher.__call__, kernel_impl.Kernel.__call__
def prepared_call(self, *args):
    if self.fast:  # else the public call below sees it
        note(self.kernel.__name__, args)
    return prepared(self, *args)
def public_call(self, *args, **kwargs):
    note(self.func.__name__, args)
    return public(self, *args, **kwargs)
launch.Launcher.__call__ = prepared_call
kernel_impl.Kernel.__call__ = public_call
from taichi_fish.running import config
from taichi_fish.running.runner import build
cfg = config.load(root + "/scenarios/" + scenario + ".toml")
cfg["run"]["t_end"] = t_end
if summation != "config":
    cfg.setdefault("solver", {})["summation"] = summation
sim = build(config.resolve(cfg))
sim.run(t_end)
import hashlib
st = sim.state
print(json.dumps({"steps": round(t_end / sim.dt), "n_vortices": int(st.Z.size),
                  "n_refined": int(getattr(sim, "n_refined", 0)),
                  "final state": [st.z0.real, st.z0.imag, st.theta, st.zeta_y,
                                  hashlib.sha1(np.ascontiguousarray(st.Z).tobytes()
                                               + np.ascontiguousarray(st.gamma).tobytes()).hexdigest()],
                  "launches": launches, "numpy_launches": numpy_launches, "numpy_bytes": numpy_bytes}))
"""


def count(pythonpath: str | None, scenario: str, t_end: float, summation: str) -> dict:
    """The worker's counts for one code (None: this checkout) and scenario."""
    from host_vs_commit import _env

    r = subprocess.run([sys.executable, "-c", WORKER, str(ROOT), scenario, str(t_end), summation],
                       capture_output=True, text=True, env=_env(pythonpath or str(ROOT)),
                       cwd=tempfile.gettempdir())
    if r.returncode:
        raise SystemExit(f"worker failed ({scenario}):\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def summary(c: dict) -> dict:
    """Per step: launches, compute launches with numpy arguments, transfer launches, bytes."""
    steps = max(c["steps"], 1)
    compute = {k: v for k, v in c["numpy_launches"].items() if k not in TRANSFERS}
    transfers = {k: v for k, v in c["numpy_launches"].items() if k in TRANSFERS}
    return {
        "steps": c["steps"], "n_vortices": c["n_vortices"], "n_refined": c["n_refined"],
        "final state": c.get("final state"),
        "launches per step": sum(c["launches"].values()) / steps,
        "compute launches with numpy arguments per step": sum(compute.values()) / steps,
        "transfer launches per step": sum(transfers.values()) / steps,
        "numpy bytes per step": sum(c["numpy_bytes"].values()) / steps,
        "compute kernels with numpy arguments": {k: v / steps for k, v in sorted(compute.items())},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--rev", default=None, help="also count an earlier commit")
    ap.add_argument("--scenarios", default="turning,source_seeking",
                    help="scenario files of scenarios/ (default turning,source_seeking)")
    ap.add_argument("--t-end", type=float, default=6.0, help="simulated time (default 6: "
                    "source_seeking's locally refined steps start after t = 3)")
    ap.add_argument("--summation", default="config", choices=("config", "direct", "fast"),
                    help="solver.summation of every run (default: as the scenario has it)")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH")
    args = ap.parse_args(argv)

    codes = [("this checkout", None)]
    tmp = None
    if args.rev:
        from host_vs_commit import export

        tmp = tempfile.TemporaryDirectory()
        codes.insert(0, (args.rev, str(export(args.rev, Path(tmp.name) / "old"))))
    results: dict = {}
    for scenario in args.scenarios.split(","):
        for name, path in codes:
            results.setdefault(scenario, {})[name] = s = summary(count(path, scenario, args.t_end,
                                                                   args.summation))
            print(f"{scenario:16s} {name:14s} steps {s['steps']:5d} ({s['n_refined']} refined)  "
                  f"N {s['n_vortices']:5d}  "
                  f"launches/step {s['launches per step']:7.1f}  compute with numpy/step "
                  f"{s['compute launches with numpy arguments per step']:6.1f}  transfers/step "
                  f"{s['transfer launches per step']:6.1f}  numpy kB/step "
                  f"{s['numpy bytes per step'] / 1e3:8.1f}")
            for k, v in s["compute kernels with numpy arguments"].items():
                print(f"{'':32s}{k:36s} {v:6.2f} per step")
        if len(codes) > 1:  # the same realization? (the owned layout's own bits, both codes)
            same = len({str(r["final state"]) for r in results[scenario].values()}) == 1
            print(f"{scenario:16s} final state (pose, sha1 of Z and gamma) "
                  f"{'bit-identical' if same else 'DIFFERS'} across the codes")
            results[scenario]["same final state"] = same
    if args.json:
        from _results import merge

        # one key per comparison, so a later one does not overwrite it
        key = "transfers" if args.summation == "config" else f"transfers_{args.summation}"
        if args.rev:
            key += f"_vs_{args.rev}"
        merge(key, {"t_end": args.t_end, "rev": args.rev, "results": results}, args.json)
        print("wrote", args.json)
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
