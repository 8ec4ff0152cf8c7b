"""Command line: ``taichi-fish run | resume | sweep | config`` (and render/animate)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import __version__
from . import config as config_mod
from .config import ConfigError


def _config_epilog() -> str:
    lines = ["config keys (section.key = default  -- meaning [range]):"]
    for section, keys in config_mod.SCHEMA.items():
        for name, key in keys.items():
            rng = f" [{key.allowed}]" if key.allowed else ""
            lines.append(f"  {section}.{name} = {config_mod._toml_value(key.default)}  -- {key.doc}{rng}")
    return "\n".join(lines)


def _version_line() -> str:
    """``taichi-fish X (taichi Y, numpy Z, python W)``: the versions Taichi's banner used to show."""
    import platform
    from importlib import metadata

    from ..base.backend import version

    return (f"taichi-fish {__version__} (taichi {version()}, numpy {metadata.version('numpy')}, "
            f"python {platform.python_version()})")


def _check_out_dir(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ConfigError(f"--out {out} already holds files; pass --force to overwrite them")


def cmd_run(args: argparse.Namespace) -> int:
    from .runner import build, execute

    cfg = config_mod.load(args.config)
    if args.t_end is not None:
        cfg["run"]["t_end"] = args.t_end
    if args.arch is not None:
        cfg["run"]["arch"] = args.arch
    cfg = config_mod.resolve(cfg)  # re-validate after overrides
    out = Path(args.out)
    _check_out_dir(out, args.force)
    sim = build(cfg)  # every input (field files too) is checked before the directory is made
    start = time.perf_counter()
    code = execute(sim, out, progress=not args.quiet, plot=not args.no_plot)
    if code == 0:
        print(f"complete: t = {sim.t:.4g}, {sim.state.n_vortices} vortices "
              f"({sim.state.n_removed} removed, {sim.n_refined} steps refined, {sim.n_local} locally), "
              f"wall {time.perf_counter() - start:.1f} s -> {out}/")
    return code


def _finished(out: Path) -> bool:
    """The run in ``out`` wrote all its outputs (meta.json says complete). A run that reached
    t_end but failed to write them (a full disk) is resumed to write them."""
    import json

    try:
        return json.loads((out / "meta.json").read_text())["status"] == "complete"
    except (OSError, ValueError, KeyError, TypeError):
        return False


def cmd_resume(args: argparse.Namespace) -> int:
    from .runner import execute, resume

    out = Path(args.dir)
    if not (out / "config.toml").is_file():
        raise ConfigError(f"{out} is not a run directory (no config.toml)")
    sim = resume(out, args.t_end)
    if (sim.state.step >= int(round(sim.config["run"]["t_end"] / sim.dt))
            and _finished(out)):
        print(f"{out}: already at t = {sim.t:.6g} = run.t_end; pass --t-end to go further")
        return 0
    start = time.perf_counter()
    code = execute(sim, out, progress=not args.quiet, plot=not args.no_plot, resumed=True)
    if code == 0:
        print(f"complete: t = {sim.t:.4g}, {sim.state.n_vortices} vortices, "
              f"wall {time.perf_counter() - start:.1f} s -> {out}/")
    return code


def cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import load_sweep, run_sweep

    sweep = load_sweep(args.sweep)  # every run's config is checked before anything starts
    out = Path(args.out)
    code = run_sweep(sweep, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                     force=args.force, progress=not args.quiet, everything=args.all_outputs,
                     taichi_threads=args.taichi_threads)
    if code != 130:
        from .sweep import load

        counts = load(out)["status"].value_counts().to_dict()
        print(f"sweep: {len(sweep.runs)} runs, " + ", ".join(f"{n} {k}" for k, n in counts.items())
              + f" -> {out}/runs.csv")
    return code


def cmd_config(args: argparse.Namespace) -> int:
    if args.defaults:
        sys.stdout.write(config_mod.dumps(config_mod.defaults(), with_docs=True))
        sys.stdout.write(config_mod.law_defaults_text())
        return 0
    if args.check:
        cfg = config_mod.load(args.check)
        sys.stdout.write(config_mod.dumps(cfg))
        return 0
    print("nothing to do: use --defaults or --check FILE", file=sys.stderr)
    return 2


def _display_flags(p: argparse.ArgumentParser) -> None:
    """--quiet and --no-plot, the same for ``run`` and ``resume``."""
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--no-plot", action="store_true",
                   help="skip trajectory.png (and forces.png, when the loads are recorded)")


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="taichi-fish",
        description="Joukowski-foil fish swimming by vortex shedding, steered by extremum seeking.",
    )
    p.add_argument("--version", action="version", version=_version_line())
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser(
        "run", help="run a scenario (TOML config) and write its results",
        description="Run CONFIG and write DIR/trajectory.csv, wake.npz, config.toml (resolved), "
                    "summary.json, diagnostics.csv, meta.json, trajectory.png, checkpoint.npz "
                    "and snapshots/. Ctrl-C stops after the current step with valid outputs "
                    "and a checkpoint (taichi-fish resume DIR continues). Exit codes: 0 done, "
                    "2 bad input, 3 numerical fault, 4 an output could not be written (disk full), "
                    "130/143 interrupted.",
        epilog=_config_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("config", help="scenario TOML file (see scenarios/)")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--t-end", type=float, default=None, help="override run.t_end")
    r.add_argument("--arch", default=None, help="override run.arch (Taichi backend)")
    r.add_argument("--force", action="store_true", help="overwrite a non-empty output directory")
    _display_flags(r)
    r.set_defaults(func=cmd_run)

    rs = sub.add_parser(
        "resume", help="continue a run from its last checkpoint",
        description="Continue the run in DIR from DIR/checkpoint.npz (same results as an "
                    "uninterrupted run) and rewrite its outputs.",
    )
    rs.add_argument("dir", help="run directory (holds config.toml and checkpoint.npz)")
    rs.add_argument("--t-end", type=float, default=None, help="run further than run.t_end")
    _display_flags(rs)
    rs.set_defaults(func=cmd_resume)

    sw = sub.add_parser(
        "sweep", help="run a parameter sweep or ensemble (sweep TOML) on Dask",
        description="Run every combination of SWEEP's [grid] (and [zip]) lists on a Dask cluster "
                    "(default: a local cluster of worker processes) and write DIR/runs.csv, "
                    "DIR/runs/<run>/ (trajectory.csv, summary.json, config.toml, wake.npz), "
                    "DIR/sweep.toml and DIR/sweep.png. Exit codes: 0 every run complete or fault, "
                    "1 some run failed, 2 bad input, 130 interrupted (runs.csv holds what finished; "
                    "--resume continues).",
    )
    sw.add_argument("sweep", help="sweep TOML file (see scenarios/sweeps/)")
    sw.add_argument("--out", required=True, help="output directory")
    sw.add_argument("--workers", type=int, default=None,
                    help="worker processes of the local cluster (default: the cores)")
    sw.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on an existing Dask cluster: tcp://host:port or a scheduler file")
    sw.add_argument("--taichi-threads", type=int, default=None, metavar="N",
                    help="Taichi CPU threads per worker (default: cores / workers on each host)")
    sw.add_argument("--resume", action="store_true",
                    help="skip runs already complete (or faulted) in DIR with the same resolved config")
    sw.add_argument("--force", action="store_true", help="overwrite a sweep already in DIR")
    sw.add_argument("--quiet", action="store_true", help="no progress bar")
    sw.add_argument("--all-outputs", action="store_true",
                    help="also keep each run's snapshots, checkpoint, diagnostics and trajectory.png")
    sw.set_defaults(func=cmd_sweep)

    c = sub.add_parser(
        "config", help="print the default config or check a config file",
        epilog=_config_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    c.add_argument("--defaults", action="store_true", help="print every key with its default")
    c.add_argument("--check", metavar="FILE", help="validate FILE and print it resolved")
    c.set_defaults(func=cmd_config)

    from ..flow.render import add_render_commands

    add_render_commands(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ConfigError as exc:
        print(f"taichi-fish: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
