"""Host-path timings of this checkout against an earlier commit, in one run.

Exports REV with ``git archive`` into a temporary folder (``kernels/`` linked in as
``taichi_fish/kernels``, as the package installs it), then alternates the two codes, one
subprocess each per round, so that both see the same load on this shared machine:

Times are per call (per RK stage for ``step``), wall clock and this process's CPU time; on a
shared machine the CPU time is the steadier one (all these cases run their kernels serially).

- ``launch`` (``--cases launch,...``): one prepared kernel launch (``base.launch.Launcher``) of a
  4-argument kernel with nothing to do, best of 5 x 2 000 calls;
- ``stage N=...``: one right-hand side (``Dynamics.evaluate``) at N = 0, 10, 100 vortices, a new
  camber at every call (as at every RK stage), best of 5 x 400 calls;
- ``step N=100``: whole RK4 steps of a forward-gait ``Simulation`` holding 100 vortices
  (shedding off), per RK stage: the evaluation plus the gait, the stage states and the radial
  checks;
- ``seeking 2 s``: the Fig. 4 source-seeking scenario, 2 s simulated at dt = 1e-3 (400 vortices
  at the end), wall time of ``Simulation.run``, with ``[output] forces = false`` where the code
  has the loads (their cost is ``benchmarks/forces.py``'s); the clock starts at t = 0.011, after
  the first two sheds, when every kernel of a step with vortices has been compiled (in both
  codes: Taichi compiles a kernel at its first launch, ~0.4 s in a new process);
- ``seeking 2 s, loads`` (``--cases seeking_loads``): the same run with the defaults, a row every
  step and the loads on where the code has them (a code before them records the rows without);
  the clock starts at t = 0.011 as above;
- ``direct N=10000``, ``fast N=20000``, ``step N=2000`` (``--cases ...,large``): kernel-bound
  evaluations (direct, parallel; the treecode) and whole unrefined RK4 steps at N = 2 000
  (a Vogel-spiral wake, direct sums, per RK stage), best of 3;
- ``Fig. 4 20 s`` (``--cases ...,fig4``): the whole Fig. 4 scenario as configured (loads on), wall
  time of ``Simulation.run``, and its final state compared between the codes;
- ``near set N=4000``: one near-set evaluation of local refinement (all 4 000 vortices are
  sources and enter the impulse, 80 near ones are targets) as the simulation calls it: where
  the code has ``model.local_wake``, the near positions into its buffer, the evaluation there and
  the near rates out; before, ``evaluate`` of the assembled positions (without the circle-plane
  positions where the code can leave them out); best of 5 x 40 calls.

Prints the best time of each code over all rounds and the speed-up old/new. ``--identity`` also
runs the scenarios (``taichi-fish run ... --t-end T``) with both codes and byte-compares
trajectory.csv; where they differ it prints the largest pose difference (x, y, theta), and the
same between the old code and the old code with every I_cm moved by one rounding unit.

    python benchmarks/host_vs_commit.py --rev 6dd8aca [--new-rev REV2] [--repeat 3] [--identity [T]] [--json]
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
SCENARIOS = ("forward", "turning", "source_seeking", "source_seeking_slow", "path_following")

#: What both subprocess scripts (WORKER, CLI) begin with: the package's code only, and ``mod``.
PRELUDE = r"""
import importlib, os, sys
# an editable install's finder would fill in a module that the exported tree lacks from the
# checkout (a mixed code): with the tree on PYTHONPATH only the tree is imported
if os.environ.get("PYTHONPATH"):
    sys.meta_path[:] = [f for f in sys.meta_path
                        if not getattr(f, "__module__", "").startswith("__editable__")]


def mod(name):
    # the package's modules in its layered layout, or flat as before (e.g. c20fbbc)
    try:
        return importlib.import_module("taichi_fish." + name)
    except ModuleNotFoundError:
        return importlib.import_module("taichi_fish." + name.rsplit(".", 1)[-1])
"""

WORKER = PRELUDE + r"""
import json, time
import numpy as np


backend = mod("base.backend")
backend.init("cpu")
Dynamics = mod("model.dynamics").Dynamics
SimState, Simulation = mod("model.simulation").SimState, mod("model.simulation").Simulation
SinusoidalGait = mod("steering.gaits").SinusoidalGait

root, cases = sys.argv[1], json.loads(sys.argv[2])
out = {}
rng = np.random.default_rng(0)


def best(f, calls, rounds=5):
    # (wall, cpu) seconds per call, each the best of `rounds`: on a shared machine the
    # process's CPU time leaves out the time other processes hold the core
    f()
    b, c = float("inf"), float("inf")
    for _ in range(rounds):
        t0, c0 = time.perf_counter(), time.process_time()
        for i in range(calls):
            f(i)
        b = min(b, (time.perf_counter() - t0) / calls)
        c = min(c, (time.process_time() - c0) / calls)
    return b, c


def wake(dyn, n, r_lo=1.5, r_hi=4.0):
    shape = dyn.system(0.1).shape
    zeta = rng.uniform(r_lo, r_hi, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    return shape.F(zeta), rng.normal(0, 0.1, n)


if "stage" in cases:
    dyn = Dynamics()
    for n in (0, 10, 100):
        Z, gamma = wake(dyn, n)
        out[f"stage N={n}"] = best(lambda i=0: dyn.evaluate(0.2, 0j, 0.1 + 1e-6 * i, 0.5, Z, gamma), 400)

if "launch" in cases:  # one prepared launch of a 4-argument kernel with no work (n = 0)
    Launcher = mod("base.launch").Launcher
    from taichi_fish.kernels import wake as wake_kernels
    edge = Launcher(wake_kernels.edge_sum)
    w, t = np.zeros((8, 16)), np.zeros(2)
    # its output: one vec2 in the older codes, two floats after c539a8a
    out_dtype = edge._primal.arguments[2].annotation.dtype
    o = np.zeros((1, 2)) if getattr(out_dtype, "ndim", 0) else np.zeros(2)
    out["launch"] = best(lambda i=0: edge(w, t, o, 0), 2000)

if "step" in cases:
    dyn = Dynamics()
    Z, gamma = wake(dyn, 100, 2.0, 5.0)  # not so near the body that steps are refined
    state = SimState(zeta_y=0.0, ctrl=np.zeros(0), Z=Z.astype(np.complex128), gamma=gamma,
                     t_shed=np.zeros(100))
    sim = Simulation(dyn, SinusoidalGait(0.3, 20.0), dt=1e-3, shed_interval=None, state=state,
                     record_every=10)
    for _ in range(20):
        sim.step()
    out["step N=100"] = best(lambda i=0: sim.step(), 50)
    out["step N=100"] = [v / 4 for v in out["step N=100"]]  # per RK stage

# The seeking runs start the clock after the first two sheds (at 5 and 10 ms): the kernels of a
# step with vortices are compiled at their first launch, i.e. at the first shed, ~0.4 s of Taichi's
# Python-side AST pass in a new process that is not stepping time (in either code).
WARM_T = 0.011

if "seeking" in cases:
    config, build = mod("running.config"), mod("running.runner").build
    cfg = config.load(root + "/scenarios/source_seeking.toml")
    cfg["run"]["t_end"] = 2.0
    cfg["integrator"]["dt"] = 1e-3
    if "forces" in cfg["output"]:  # the loads are a diagnostic the old code lacks
        cfg["output"]["forces"] = False
    sim = build(config.resolve(cfg))
    sim.run(WARM_T)  # compile every kernel of a step with vortices (both codes) before the clock
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(2.0)
    out["seeking 2 s"] = [time.perf_counter() - t0, time.process_time() - c0]
    s = sim.state
    out["seeking pose"] = [s.z0.real, s.z0.imag, s.theta, s.zeta_y, int(s.Z.size)]

if "seeking_loads" in cases:  # the same 2 s with the defaults: loads on where the code has them,
    config, build = mod("running.config"), mod("running.runner").build  # and a row every step
    cfg = config.load(root + "/scenarios/source_seeking.toml")
    cfg["run"]["t_end"] = 2.0
    cfg["integrator"]["dt"] = 1e-3
    cfg["output"]["every"] = 0.0
    sim = build(config.resolve(cfg))
    sim.run(WARM_T)  # compile (the old code's kernels too) before the clock starts
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(2.0)
    out["seeking 2 s, loads"] = [time.perf_counter() - t0, time.process_time() - c0]

if "fig4" in cases:  # the whole Fig. 4 scenario as configured (20 s, 4 000 vortices, loads on)
    config, build = mod("running.config"), mod("running.runner").build
    cfg = config.load(root + "/scenarios/source_seeking.toml")
    sim = build(config.resolve(cfg))
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(cfg["run"]["t_end"])
    out["Fig. 4 20 s"] = [time.perf_counter() - t0, time.process_time() - c0]
    s = sim.state
    out["Fig. 4 pose"] = [s.z0.real, s.z0.imag, s.theta, s.zeta_y, int(s.Z.size), sim.n_refined]

if "near" in cases:
    dyn = Dynamics()
    Z, gamma = wake(dyn, 4000, 1.05, 30.0)
    zeta = dyn.system(0.1).shape.F_inv(Z)
    near = np.flatnonzero(np.abs(zeta) < 2.0).astype(np.int32)[:80]
    # as local refinement calls it: on model.local_wake's buffers where the code has them (the
    # near positions in, their rates out), else without forming zeta where it can leave it out
    import importlib.util
    import inspect
    if importlib.util.find_spec("taichi_fish.model.local_wake") is not None:
        from taichi_fish.model.local_wake import LocalWake
        lw = LocalWake()
        far = np.setdiff1d(np.arange(Z.size), near).astype(np.int32)
        lw.start(Z, np.zeros_like(Z), near, far, np.abs(zeta))
        lw.far_line(0.0)
        ZC = Z[near]

        def near_eval(i=0):
            lw.near(ZC)
            dyn.evaluate_into(0.2, 0j, 0.1 + 1e-6 * i, 0.5, lw.P, Z.size, gamma, lw.VC,
                              targets=near)
            return lw.near_rates()
    else:
        kw = {"with_zeta": False} if "with_zeta" in inspect.signature(dyn.evaluate).parameters else {}

        def near_eval(i=0):
            return dyn.evaluate(0.2, 0j, 0.1 + 1e-6 * i, 0.5, Z, gamma, near, **kw).dZ
    out["near set N=4000"] = best(near_eval, 40)
    out["near targets"] = int(near.size)

if "large" in cases:  # kernel-bound: no loss at large N
    make_cauchy_sum = mod("vortex_sums.summation").make_cauchy_sum
    for label, n, summed in (("direct N=10000", 10000, None),
                             ("fast N=20000", 20000, make_cauchy_sum("fast", 1e-10))):
        dyn = Dynamics(cauchy_sum=summed)
        Z, gamma = wake(dyn, n, 1.2, 60.0)
        out[label] = best(lambda i=0: dyn.evaluate(0.2, 0j, 0.1 + 1e-6 * i, 0.5, Z, gamma), 2, 3)
    # unrefined steps: a Vogel spiral (no close pairs, which random points have and which
    # make local refinement, and so the realization, the thing timed)
    dyn = Dynamics()
    k = np.arange(2000)
    zeta = (2.0 + 38.0 * np.sqrt((k + 0.5) / 2000)) * np.exp(2.399963j * k)
    Z = dyn.system(0.0).shape.F(zeta)
    state = SimState(zeta_y=0.0, ctrl=np.zeros(0), Z=Z, gamma=0.02 * np.cos(0.37 * k),
                     t_shed=np.zeros(2000))
    sim = Simulation(dyn, SinusoidalGait(0.3, 20.0), dt=1e-3, shed_interval=None, state=state,
                     record_every=10)
    sim.step()
    out["step N=2000"] = best(lambda i=0: sim.step(), 5, 3)
    out["step N=2000"] = [v / 4 for v in out["step N=2000"]]  # per RK stage
    assert sim.n_refined == 0, "step N=2000: a step was refined; the case times whole steps only"
print(json.dumps(out))
"""

CASES = ("launch", "stage N=0", "stage N=10", "stage N=100", "step N=100", "seeking 2 s",
         "seeking 2 s, loads", "near set N=4000", "direct N=10000", "fast N=20000", "step N=2000",
         "Fig. 4 20 s")
#: The runs whose final state (pose, N, ...) is compared between the codes.
POSES = ("seeking pose", "Fig. 4 pose")


def _env(pythonpath: str | None) -> dict[str, str]:
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    return env


def run_code(pythonpath: str | None, cases: list[str]) -> dict:
    # run outside the checkout so that the repository's own taichi_fish is not on sys.path first
    r = subprocess.run([sys.executable, "-c", WORKER, str(ROOT), json.dumps(cases)], capture_output=True,
                       text=True, env=_env(pythonpath), cwd=tempfile.gettempdir())
    if r.returncode:
        raise RuntimeError(f"worker failed ({pythonpath or 'this checkout'}):\n{r.stderr[-3000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


#: The CLI, optionally with the body inertia I_cm of every shape moved by one rounding unit: the
#: yardstick of how far rounding alone carries these runs apart.
CLI = PRELUDE + """

if PERTURB:
    shape = mod("model.shape")
    exact = shape.Shape.I_cm
    shape.Shape.I_cm = lambda self, rho_b=1.0: exact(self, rho_b) * (1.0 + 2.0**-52)
sys.exit(mod("running.cli").main())
"""


def run_scenario(pythonpath: str | None, scenario: str, out: Path, t_end: float,
                 perturb: bool = False) -> None:
    cmd = [sys.executable, "-c", CLI.replace("PERTURB", str(perturb)),
           "run", str(ROOT / "scenarios" / f"{scenario}.toml"), "--out", str(out), "--t-end", str(t_end),
           "--quiet", "--no-plot", "--force"]
    subprocess.run(cmd, env=_env(pythonpath), cwd=tempfile.gettempdir(), check=True, capture_output=True)


def compare_trajectories(a: Path, b: Path) -> dict:
    """Byte equality of two trajectory.csv files, else the largest pose difference."""
    if a.read_bytes() == b.read_bytes():
        return {"identical": True}
    names = a.read_text().splitlines()[0].split(",")
    ta, tb = (np.genfromtxt(p, delimiter=",", skip_header=1) for p in (a, b))
    n = min(len(ta), len(tb))
    cols = [names.index(c) for c in ("x", "y", "theta")]
    d = np.abs(ta[:n, cols] - tb[:n, cols]).max(axis=1)
    # how the difference grows: the largest one up to each fifth of the run
    t = ta[:n, 0]
    growth = {f"{q * t[-1]:.3g}": float(d[t <= q * t[-1] + 1e-12].max()) for q in (0.2, 0.4, 0.6, 0.8, 1.0)}
    return {"identical": False, "max_pose_diff": float(d.max()), "t_of_max": float(ta[int(d.argmax()), 0]),
            "pose_diff_at_end": float(d[-1]), "max_pose_diff_up_to": growth}


def export(rev: str, where: Path) -> Path:
    """The tree of commit ``rev`` in folder ``where``, importable as the package installs it
    (``kernels/`` linked in as ``taichi_fish/kernels``)."""
    where.mkdir()
    archive = subprocess.run(["git", "archive", rev], cwd=ROOT, check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive.stdout, check=True)
    (where / "taichi_fish" / "kernels").symlink_to(where / "kernels")
    return where


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--rev", required=True, help="the earlier commit to compare against")
    ap.add_argument("--new-rev", default=None,
                    help="compare against this commit instead of the checkout (e.g. a bit-identical one)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of old/new (default 3)")
    ap.add_argument("--cases", default="stage,step,seeking,near",
                    help="subset of launch,stage,step,seeking,seeking_loads,near,large,fig4 (large: direct "
                         "N = 1e4 and "
                         "fast N = 2e4 evaluations, whole steps at N = 2 000; fig4: the whole 20 s "
                         "Fig. 4 run, ~80 s a round and code)")
    ap.add_argument("--identity", nargs="?", type=float, const=0.3, default=None, metavar="T",
                    help="also byte-compare trajectory.csv of the scenarios run to T (default 0.3)")
    ap.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None, metavar="PATH",
                    help="merge results into PATH under 'host_vs_commit_vs_REV' "
                         "('host_vs_commit_REV2' with --new-rev)")
    args = ap.parse_args(argv)
    cases = [c for c in args.cases.split(",") if c]  # --cases "": only --identity
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        old = export(args.rev, Path(tmp) / "old")
        new = str(export(args.new_rev, Path(tmp) / "new_tree")) if args.new_rev else None
        best: dict[str, dict[str, list[float]]] = {"old": {}, "new": {}}
        poses: dict[str, list] = {}
        for _ in range(args.repeat if cases else 0):
            for tag, path in (("old", str(old)), ("new", new)):
                res = run_code(path, cases)
                for key in POSES:
                    if key in res:
                        poses.setdefault(key, {})[tag] = res.pop(key)
                res.pop("near targets", None)
                for k, v in res.items():
                    prev = best[tag].get(k, [float("inf")] * 2)
                    best[tag][k] = [min(a, b) for a, b in zip(v, prev, strict=True)]
        rows = []
        print(f"load average {load0[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end "
              f"({os.cpu_count()} CPUs); best of {args.repeat} alternating rounds; "
              "wall and process CPU time")
        print(f"{'case':>18} {'old wall':>9} {'new wall':>9} {'speed-up':>8}   "
              f"{'old cpu':>9} {'new cpu':>9} {'speed-up':>8}   (ms)")
        for k in CASES:
            if k not in best["new"]:
                continue
            (ow, oc), (nw, nc) = best["old"][k], best["new"][k]
            rows.append({"case": k, "old_wall_s": ow, "new_wall_s": nw, "old_cpu_s": oc, "new_cpu_s": nc,
                         "speedup_wall": ow / nw, "speedup_cpu": oc / nc})
            print(f"{k:>18} {ow * 1e3:9.3f} {nw * 1e3:9.3f} {ow / nw:7.2f}x   "
                  f"{oc * 1e3:9.3f} {nc * 1e3:9.3f} {oc / nc:7.2f}x")
        for key, pose in poses.items():
            same = pose["old"] == pose["new"]
            print(f"{key} at the end (x, y, theta, zeta_y, N, ...): old {pose['old']}\n"
                  f"{'':>{len(key) + 37}}new {pose['new']}  {'identical' if same else 'DIFFERENT'}")
        identity = {}
        if args.identity is not None:
            print(f"\ntrajectory.csv at t_end = {args.identity}, old vs new (where they differ, also old"
                  " vs old with I_cm x (1 + 2^-52): rounding's own spread):")
            for s in SCENARIOS:
                d = {}
                for tag, path in (("old", str(old)), ("new", new)):
                    d[tag] = Path(tmp) / f"{tag}_{s}"
                    run_scenario(path, s, d[tag], args.identity)
                cmp = compare_trajectories(d["old"] / "trajectory.csv", d["new"] / "trajectory.csv")
                if cmp["identical"]:
                    print(f"{s:>20}: bit-identical")
                else:
                    d["ulp"] = Path(tmp) / f"ulp_{s}"
                    run_scenario(str(old), s, d["ulp"], args.identity, perturb=True)
                    cmp["old_vs_old_1ulp"] = compare_trajectories(d["old"] / "trajectory.csv",
                                                                  d["ulp"] / "trajectory.csv")
                    u = cmp["old_vs_old_1ulp"]
                    u_max, u_end = u.get("max_pose_diff", 0.0), u.get("pose_diff_at_end", 0.0)
                    print(f"{s:>20}: differs: max |pose diff| {cmp['max_pose_diff']:.3g} at t = "
                          f"{cmp['t_of_max']:.3g} ({cmp['pose_diff_at_end']:.3g} at the end); "
                          f"old vs old+1ulp {u_max:.3g} ({u_end:.3g} at the end)")
                    for tag, c in (("old vs new", cmp), ("old vs old+1ulp", u)):
                        g = c.get("max_pose_diff_up_to", {})
                        print(f"{'':>22}{tag:>16}, largest up to t = " +
                              ", ".join(f"{k}: {v:.2g}" for k, v in g.items()))
                identity[s] = cmp
    if args.json:
        sys.path.insert(0, str(HERE))
        from _results import merge

        # one key per comparison, so that a run does not overwrite another's numbers
        merge("host_vs_commit" + (f"_{args.new_rev}" if args.new_rev else f"_vs_{args.rev}"),
              {"rev": args.rev, "new_rev": args.new_rev or "checkout", "repeat": args.repeat,
               "load_start": load0[0], "rows": rows, "final_states": poses, "identity": identity}, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
