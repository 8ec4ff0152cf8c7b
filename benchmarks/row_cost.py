"""What one recorded row costs, with and without the loads, in a real source-seeking run.

The Fig. 4 scenario (``scenarios/source_seeking.toml``) at dt = 1e-3 with a row every step (the
defaults otherwise: loads on) is run to the time at which it holds ``--n`` vortices (one shed
per 5 ms); from that state, one evaluation of all vortices (as a step's k1) is recorded over and
over, alternating in rounds so that every case sees the same load on a shared machine:

- ``row, loads``: ``Simulation._record`` as a step calls it (the gait's outputs, the loads by
  ``model.load_row.RowLoads`` with the k1's controller rate, the columns);
- ``loads``: ``LoadRecorder.loads`` alone, as the row calls it;
- ``loads, Psi' of three gait calls``: the same without the k1's controller rate (``input_rate``
  then calls ``gait.rates`` three times instead of two, as a row without a step's k1 does);
- ``row, no loads``: ``Simulation._record`` with ``[output] forces = false`` (the gait's outputs
  and the row itself): the host work a row costs without loads;
- the loads' kernel alone (``row kernel``: ``kernels.load_row.row_loads``, with the buffers of the
  last row) and its three passes, each launched as a kernel of its own (``vortex pass``,
  ``inverse FFT``: from a copy of the waves, ``node pass``), and the host's Psi' (``input_rate``'s
  two ``gait.rates`` calls);
- ``loads, host statements only``: the loads with that kernel and Psi' replaced by calls that do
  nothing (the host's statements around them, alone).

Prints per case the best and the median process CPU time per call (``--rounds`` rounds of
``--calls`` calls), in microseconds. The targets (docs/performance.md): loads at most 100 us per
row at N <= 500, a row without loads at most 30 us.

The same evaluation recorded over and over runs hot in the caches; ``--in-run T`` measures what
the loads cost inside a run instead: every ``LoadRecorder.loads`` call of the seeking run above
(a row every step; ``--dt`` sets its step) from t = 0.011 (every kernel compiled) to T, timed as
the step makes it, in ``--rounds`` runs, the median per row over N <= 100, 100 < N <= 400,
400 < N <= 500 and N > 500 (at dt = 1e-3, T = 2 ends at N = 400), the rows with vortices near the
body apart (none at dt = 1e-3; at the scenario's own 5e-3 most past N = 500). A step's k1 leaves
its vortices in kernel buffers, which the loads read in place there (the evaluation above is a
host one). Inside each call the kernel, Psi' and the near poles' kernels are timed apart as well;
the rest is the host's Python around them.

    python benchmarks/row_cost.py [--n 100 400] [--calls 200] [--rounds 7] [--in-run T [--dt DT]] [--json]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _results import cpu_model  # noqa: E402 (benchmarks/ on the path first)

SHED_INTERVAL = 5e-3  # the scenario's: one vortex per 5 ms


def seeking_run(dt: float = 1e-3):
    """A new Simulation of the Fig. 4 scenario at ``dt``, a row every step, the loads on."""
    from taichi_fish.running import config
    from taichi_fish.running.runner import build

    cfg = config.load(ROOT / "scenarios" / "source_seeking.toml")
    cfg["integrator"]["dt"] = dt
    cfg["output"]["every"] = 0.0
    return build(config.resolve(cfg))


def cases(n: int) -> dict:
    """The timed callables at a state of the Fig. 4 run holding about ``n`` vortices."""
    import numpy as np

    from taichi_fish.base.launch import Launcher
    from taichi_fish.kernels import fft
    from taichi_fish.model.loads import input_rate

    sim = seeking_run()
    sim.run(max(n * SHED_INTERVAL, 2e-3))
    s = sim.state
    pose, ev = sim.evaluate_now()
    _, dctrl = sim.gait.rates(pose, s.ctrl)
    rec = sim.loads

    def row() -> None:
        sim._record(pose, ev, dctrl)
        sim.rows.pop()

    def row_no_loads() -> None:  # the row's columns as a run with forces = false has them
        columns, sim.loads, sim.extra_columns = sim.extra_columns, None, None
        try:
            sim._record(pose, ev, dctrl)
        finally:
            sim.loads, sim.extra_columns = rec, columns
        sim.rows.pop()

    row()  # the first row compiles the kernels
    rl = rec._row

    def host_statements() -> None:
        """The loads with their kernel and Psi' replaced by calls that do nothing: the host's
        statements around them, alone."""
        from taichi_fish.model import loads as loads_mod

        kept = (rl._launch, loads_mod.input_rate)
        rl._launch, loads_mod.input_rate = _nothing, _zero
        try:
            rec.loads(sim.gait, pose, s.ctrl, s.gamma, ev, None, dctrl)
        finally:
            rl._launch, loads_mod.input_rate = kept

    n_nodes = int(rl.par[rl.k.P_NODES])
    m, wake, dZ = rl._packed(ev, s.gamma)
    series, _, work_f, unit = rl._buffers(m, n_nodes)
    k = rl.k
    row_kernel = Launcher(k.row_loads)  # a full call each time (binding checks included)
    passes = {name: Launcher(f) for name, f in
              (("vortex", k.wake_load_sums), ("fft", fft.inverse_dft_from_rows), ("node", k.circle_loads))}
    passes["vortex"](wake, dZ, rl.lengths, rl.par, rl.sums, series, work_f)
    waves, fft_work = work_f.copy(), work_f.copy()  # the FFT overwrites its input: from a copy

    def fft_pass() -> None:
        np.copyto(fft_work, waves)
        passes["fft"](fft_work, unit, n_nodes)

    q = (ev.Omega, ev.U, ev.V, float(ev.Psi))
    return {
        "N": int(s.Z.size),
        "calls": {
            "row, loads": row,
            "loads": lambda: rec.loads(sim.gait, pose, s.ctrl, s.gamma, ev, None, dctrl),
            "loads, Psi' of three gait calls": lambda: rec.loads(sim.gait, pose, s.ctrl, s.gamma, ev),
            "row, no loads": row_no_loads,
            "row kernel": lambda: row_kernel(wake, dZ, rl.lengths, rl.par, rl.sums, series, work_f,
                                             unit, rl.out),
            "vortex pass": lambda: passes["vortex"](wake, dZ, rl.lengths, rl.par, rl.sums,
                                                    series, work_f),
            "inverse FFT": fft_pass,
            "node pass": lambda: passes["node"](work_f, unit, rl.par, rl.sums, rl.out),
            "Psi' (two gait calls)": lambda: input_rate(sim.gait, pose, s.ctrl, q, dctrl),
            "loads, host statements only": host_statements,
        },
    }


def _nothing(*args, **kw) -> None:
    return None


def _zero(*args) -> float:
    return 0.0


#: the in-run clock starts after the first two sheds (5 and 10 ms): every kernel compiled
WARM_T = 0.011


#: the pieces of a row's loads that ``--in-run`` times apart (the rest is the host's Python
#: around them): the row's kernel, Psi', and the near poles' kernels where a row has any
PIECES = ("kernel", "Psi'", "near poles")
#: ``--in-run``'s bins of N (lo < N <= hi)
BINS = ((0, 100), (100, 400), (400, 500), (500, 10**9))


def _bin(n: int, parts: dict[str, float]) -> str:
    """The bin (BINS) of a row of N = n with the pieces ``parts``: its N range, and whether it
    had near vortices (their poles)."""
    lo, hi = next((lo, hi) for lo, hi in BINS if n <= hi)
    name = f"N {lo}-{hi}" if hi < 10**9 else f"N > {lo}"
    return name + (", near vortices" if parts["near poles"] > 0 else "")


def in_run(t_end: float, rounds: int, dt: float = 1e-3) -> dict:
    """Each recorded row's loads inside the seeking run at ``dt`` from WARM_T to ``t_end``
    (process CPU time of every ``LoadRecorder.loads`` call, as a step makes it), in ``rounds``
    runs: per run the median over the rows of each bin of N (BINS; the mean takes in the rare
    row that a collection or the OS stretches), the rows with near vortices (their poles) apart
    from the others, and the best run's. Inside each call the PIECES are timed too (the kernel
    launch of ``model.load_row``, ``loads.input_rate``, the near poles' kernels), and the best
    run's medians of each piece and of the rest are kept, and each run's first row with near
    vortices."""
    from taichi_fish.model import loads as loads_mod

    per_run: list[dict[str, float]] = []
    pieces_per_run: list[dict[str, dict[str, float]]] = []
    first_near: list[float | None] = []
    for _ in range(rounds):
        sim = seeking_run(dt)
        sim.run(WARM_T)
        inner, spent = sim.loads.loads, []
        rl = sim.loads._row
        parts = dict.fromkeys(PIECES, 0.0)  # the current call's pieces

        def piece(f, name, parts=parts):
            # perf_counter: ~0.06 us a call here, where process_time (a system call) is ~1 us,
            # which would add about that to each piece and several to the row's total; a piece
            # of ~20 us is rarely preempted, and the medians drop the rows that are
            def timed_piece(*args, **kw):
                c0 = time.perf_counter()
                try:
                    return f(*args, **kw)
                finally:
                    parts[name] += time.perf_counter() - c0
            return timed_piece

        def timed(*args, inner=inner, spent=spent, parts=parts):
            for k in parts:
                parts[k] = 0.0
            c0 = time.process_time()
            out = inner(*args)
            spent.append((args[3].size, time.process_time() - c0, dict(parts)))  # gamma: N
            return out

        sim.loads.loads = timed
        rl._launch = piece(rl._launch, "kernel")
        rl._near_poles = piece(rl._near_poles, "near poles")
        plain = loads_mod.input_rate
        loads_mod.input_rate = piece(plain, "Psi'")
        try:
            sim.run(t_end)
        finally:
            loads_mod.input_rate = plain
        row, split = {}, {}
        by_bin: dict[str, list] = {}
        for n, c, p in spent:
            by_bin.setdefault(_bin(n, p), []).append((c, p))
        for key, sel in sorted(by_bin.items()):
            row[key] = 1e6 * statistics.median(c for c, _ in sel)
            split[key] = {k: 1e6 * statistics.median(p[k] for _, p in sel) for k in PIECES}
            split[key]["rest"] = 1e6 * statistics.median(c - sum(p.values()) for c, p in sel)
        per_run.append(row)
        pieces_per_run.append(split)
        # the first row with near vortices of each run (in the first run of the process its
        # kernels' front-end too, which Taichi runs before its offline cache is read)
        first_near.append(next((c for _, c, p in spent if p["near poles"] > 0), None))
    keys = [k for k in per_run[0] if all(k in r for r in per_run)]
    best = {k: min(range(rounds), key=lambda i, k=k: per_run[i][k]) for k in keys}
    return {"t_end": t_end, "dt": dt, "rows": len(spent), "N_end": int(sim.state.Z.size),
            "rows_by_bin": {k: len(v) for k, v in by_bin.items()},
            "median_us_per_row": {k: [r[k] for r in per_run] for k in keys},
            "best_us_per_row": {k: per_run[best[k]][k] for k in keys},
            "best_run_pieces_us": {k: pieces_per_run[best[k]][k] for k in keys},
            "first_near_row_s": first_near}


def measure(calls: dict, n_calls: int, rounds: int) -> dict[str, dict[str, float]]:
    times: dict[str, list[float]] = {name: [] for name in calls}
    for _ in range(rounds):
        for name, f in calls.items():
            c0 = time.process_time()
            for _ in range(n_calls):
                f()
            times[name].append((time.process_time() - c0) / n_calls)
    return {name: {"best_us": 1e6 * min(t), "median_us": 1e6 * statistics.median(t)}
            for name, t in times.items()}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, nargs="+", default=[100, 400], help="vortices (default 100 400)")
    p.add_argument("--calls", type=int, default=200, help="calls per case and round (default 200)")
    p.add_argument("--rounds", type=int, default=7, help="alternating rounds (default 7)")
    p.add_argument("--json", nargs="?", const=str(HERE / "results.json"), default=None,
                   help="merge results into this JSON file")
    p.add_argument("--in-run", type=float, default=None, metavar="T",
                   help="instead: the loads' cost per row inside the seeking run to t = T (> 0.011)")
    p.add_argument("--dt", type=float, default=1e-3,
                   help="--in-run's time step (default 1e-3; the scenario's own 5e-3 turns vortices "
                        "back to the body, whose rows have near poles)")
    args = p.parse_args(argv)
    if min(args.n) < 0 or args.calls < 1 or args.rounds < 1:
        p.error("--n must be >= 0, --calls and --rounds >= 1")
    if args.in_run is not None:
        if not args.in_run > WARM_T:
            p.error(f"--in-run must be > {WARM_T}")
        if not 0 < args.dt <= 0.01:
            p.error("--dt must be in (0, 0.01]")
        r = in_run(args.in_run, args.rounds, args.dt)
        print(f"the loads of each recorded row inside the seeking run (dt = {args.dt:g}, a row every step, "
              f"t = {WARM_T} to {r['t_end']}: {r['rows']} rows, N = {r['N_end']} at the end), process "
              f"CPU per call, median over the rows; {args.rounds} runs ({cpu_model()}, "
              f"{os.cpu_count()} CPUs)")
        for k, v in r["median_us_per_row"].items():
            print(f"  {k:<28} ({r['rows_by_bin'][k]:5d} rows) best run {min(v):7.1f} us   runs "
                  f"{', '.join(f'{x:.0f}' for x in v)}")
            print(f"  {'':<28} the best run's median pieces: " + ", ".join(
                f"{name} {us:.1f} us" for name, us in r["best_run_pieces_us"][k].items()))
        if any(x is not None for x in r["first_near_row_s"]):
            firsts = ", ".join("-" if x is None else f"{x:.3f} s" for x in r["first_near_row_s"])
            print(f"  the first row with near vortices, per run (the first run's with its kernels' "
                  f"front-end): {firsts}")
        if args.json:
            from _results import merge

            dt_key = "" if args.dt == 1e-3 else f"_dt{args.dt:g}"
            merge(f"row_cost_in_run_t{args.in_run:g}{dt_key}", r, args.json)
        return 0
    print(f"one recorded row of the Fig. 4 run, dt = 1e-3, process CPU time per call, best / median "
          f"of {args.rounds} x {args.calls} ({cpu_model()}, {os.cpu_count()} CPUs)")
    print(f"{'N':>5} {'case':<34} {'best us':>9} {'median us':>10}")
    out = []
    for n in args.n:
        c = cases(n)
        res = measure(c["calls"], args.calls, args.rounds)
        for name, r in res.items():
            print(f"{c['N']:>5} {name:<34} {r['best_us']:>9.1f} {r['median_us']:>10.1f}")
        out.append({"N": c["N"], "cases": res})
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    print(f"load average at the end: {load:.2f}")
    if args.json:
        from _results import merge

        merge("row_cost", {"calls": args.calls, "rounds": args.rounds, "load_at_end": load, "rows": out},
              args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
