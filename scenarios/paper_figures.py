"""Regenerate analogues of the paper's Figs. 1-6 into one folder.

    python scenarios/paper_figures.py --out figures [--quick] [--only forward,turning]

Runs the scenarios next to this file (MODEL.md sections 7-8) with a snapshot recorder, saves
each run under OUT/runs/<name>/ (trajectory.csv, config.toml, snapshots/, ...) and writes:

* fig1_forward.png        path and wake of the forward gait (paper Fig. 1)
* fig2_turning.png        the turning gait (Fig. 2)
* fig3_forward_psi.png    psi snapshots of the forward gait, one row per time (Fig. 3)
* fig4_source_seeking.png psi and the signal J (Fig. 4); fig5 (omega = 10) and fig6 (path)

A scenario file that does not exist (yet) is skipped with a message, as is one that fails.
``--quick`` caps every run at ``--quick-t-end`` (default 1.0) simulated seconds; otherwise the
scenario's own ``run.t_end`` is used (a few minutes per seeking run on 2 cores).
"""

from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
import traceback
from pathlib import Path

from taichi_fish.base.atomic_io import atomic_path
from taichi_fish.base.progress import ProgressBar
from taichi_fish.flow.render import RenderOptions, RunInfo, animate_run, render_run
from taichi_fish.flow.snapshots import SnapshotRecorder
from taichi_fish.running import config as config_mod
from taichi_fish.running.config import ConfigError
from taichi_fish.running.runner import build, result_of

HERE = Path(__file__).resolve().parent

#: (run name, scenario file, figure numbers); fig3 comes from the forward run's snapshots.
SCENARIOS = (
    ("forward", "forward.toml", "fig1_forward", "fig3_forward_psi"),
    ("turning", "turning.toml", "fig2_turning", None),
    ("source_seeking", "source_seeking.toml", None, "fig4_source_seeking"),
    ("source_seeking_slow", "source_seeking_slow.toml", None, "fig5_source_seeking_slow"),
    ("path_following", "path_following.toml", None, "fig6_path_following"),
)

FIG3_ROWS = 4


def run_scenario(path: Path, run_dir: Path, t_end: float | None, n_snapshots: int,
                 quiet: bool) -> RunInfo:
    """Run one scenario with snapshots (about ``n_snapshots`` of them) into ``run_dir``."""
    cfg = config_mod.load(path)
    if t_end is not None:
        cfg["run"]["t_end"] = min(cfg["run"]["t_end"], t_end)
        cfg = config_mod.resolve(cfg)
    t_end = cfg["run"]["t_end"]
    if run_dir.exists():
        shutil.rmtree(run_dir)
    sim = build(cfg)
    every = cfg["output"].get("snapshot_every", 0.0) or t_end / n_snapshots
    rec = SnapshotRecorder.from_seconds(run_dir, every, sim.dt, clear_existing=True)
    bar = None if quiet else ProgressBar(t_end)

    def callback(s) -> None:
        rec(s)
        if bar is not None:
            bar.update(s.t, s.state.Z.size, s.state.step)

    start = time.perf_counter()
    rec(sim)
    sim.run(t_end, callback)
    rec.finish(sim)
    if bar is not None:
        bar.update(sim.t, sim.state.Z.size, sim.state.step, force=True)
        bar.close()
    result_of(sim, time.perf_counter() - start).save(run_dir, plot=True)
    return RunInfo.load(run_dir)


def make_figures(name: str, info: RunInfo, out: Path, traj_fig: str | None,
                 psi_fig: str | None, opts: RenderOptions, animate: bool) -> list[Path]:
    written = []
    if traj_fig is not None:
        dst = out / f"{traj_fig}.png"
        with atomic_path(dst) as tmp:
            shutil.copyfile(info.run_dir / "trajectory.png", tmp)
        written.append(dst)
    if psi_fig is not None:
        t0, t1 = float(info.times.min()), float(info.times.max())
        if info.seeking:  # Figs. 4-6: psi and J, half-way and at the end
            times = [0.5 * (t0 + t1), t1]
        else:  # Fig. 3: snapshots in time
            times = [t0 + (t1 - t0) * (k + 1) / FIG3_ROWS for k in range(FIG3_ROWS)]
        written.append(render_run(info.run_dir, out / f"{psi_fig}.png", times, opts))
    if animate:
        written.append(animate_run(info.run_dir, out / f"{name}.gif", opts, fps=15,
                                   progress=False))
    return written


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="folder for the figures (and runs/)")
    p.add_argument("--quick", action="store_true", help="short runs (see --quick-t-end)")
    p.add_argument("--quick-t-end", type=float, default=1.0,
                   help="run.t_end cap with --quick (default 1.0)")
    p.add_argument("--only", default=None,
                   help="comma-separated run names: " + ", ".join(s[0] for s in SCENARIOS))
    p.add_argument("--snapshots", type=int, default=40,
                   help="snapshots per run when the scenario sets no output.snapshot_every")
    p.add_argument("--nx", type=int, default=400, help="psi grid columns (default 400)")
    p.add_argument("--animate", action="store_true", help="also write OUT/<run>.gif")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    if args.quick and not (math.isfinite(args.quick_t_end) and args.quick_t_end > 0):
        p.error(f"--quick-t-end must be > 0, got {args.quick_t_end}")
    if args.snapshots < 1:
        p.error(f"--snapshots must be >= 1, got {args.snapshots}")
    names = {s[0] for s in SCENARIOS}
    only = None if args.only is None else [n.strip() for n in args.only.split(",") if n.strip()]
    if only is not None and (bad := [n for n in only if n not in names]):
        p.error(f"--only: unknown run(s) {', '.join(bad)}; choose from {', '.join(sorted(names))}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    opts = RenderOptions(nx=args.nx)
    try:
        opts.check()
    except ConfigError as exc:
        p.error(str(exc))

    written: list[Path] = []
    failed = []
    for name, file, traj_fig, psi_fig in SCENARIOS:
        if only is not None and name not in only:
            continue
        path = HERE / file
        if not path.is_file():
            print(f"skip {name}: {path} does not exist", file=sys.stderr)
            continue
        print(f"== {name} ({path.name})", file=sys.stderr)
        try:
            info = run_scenario(path, out / "runs" / name,
                                args.quick_t_end if args.quick else None, args.snapshots,
                                args.quiet)
            written += make_figures(name, info, out, traj_fig, psi_fig, opts, args.animate)
        except Exception as exc:  # noqa: BLE001 - report and go on with the other figures
            traceback.print_exc()
            print(f"skip {name}: failed ({type(exc).__name__}: {exc})", file=sys.stderr)
            failed.append(name)
    for w in written:
        print(w)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
