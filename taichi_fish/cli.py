"""Command line: ``taichi-fish run | config``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import __version__
from . import config as config_mod
from .config import ConfigError


def _config_epilog() -> str:
    lines = ["config keys (section.key = default  -- meaning [range]):"]
    for section, keys in config_mod.SCHEMA.items():
        for name, key in keys.items():
            rng = f" [{key.allowed}]" if key.allowed else ""
            lines.append(f"  {section}.{name} = {config_mod._toml_value(key.default)}  -- {key.doc}{rng}")
    return "\n".join(lines)


def _check_out_dir(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ConfigError(f"--out {out} already holds files; pass --force to overwrite them")


def cmd_run(args: argparse.Namespace) -> int:
    from .progress import ProgressBar
    from .runner import build, result_of

    cfg = config_mod.load(args.config)
    if args.t_end is not None:
        cfg["run"]["t_end"] = args.t_end
    if args.arch is not None:
        cfg["run"]["arch"] = args.arch
    cfg = config_mod.resolve(cfg)  # re-validate after overrides
    out = Path(args.out)
    _check_out_dir(out, args.force)
    sim = build(cfg)
    t_end = cfg["run"]["t_end"]
    bar = None if args.quiet else ProgressBar(t_end)

    def progress(s) -> None:
        if bar is not None:
            bar.update(s.t, s.state.Z.size, s.state.step)

    start = time.perf_counter()
    status = "complete"
    try:
        sim.run(t_end, progress)
    except KeyboardInterrupt:
        status = "interrupted"
        sim.record_now()
    if bar is not None:
        bar.update(sim.t, sim.state.Z.size, sim.state.step, force=True)
        bar.close()
    result = result_of(sim, time.perf_counter() - start, status)
    result.save(out, plot=not args.no_plot)
    print(f"{status}: t = {sim.t:.4g}, {result.wake_Z.size} vortices "
          f"({result.n_removed} removed), wall {result.wall_time:.1f} s -> {out}/")
    return 0 if status == "complete" else 130


def cmd_config(args: argparse.Namespace) -> int:
    if args.defaults:
        sys.stdout.write(config_mod.dumps(config_mod.defaults(), with_docs=True))
        return 0
    if args.check:
        cfg = config_mod.load(args.check)
        sys.stdout.write(config_mod.dumps(cfg))
        return 0
    print("nothing to do: use --defaults or --check FILE", file=sys.stderr)
    return 2


def make_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="taichi-fish",
        description="Joukowski-foil fish swimming by vortex shedding, steered by extremum seeking.",
    )
    p.add_argument("--version", action="version", version=f"taichi-fish {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser(
        "run", help="run a scenario (TOML config) and write its results",
        description="Run CONFIG and write DIR/trajectory.csv, wake.npz, config.toml (resolved), "
                    "summary.json, diagnostics.csv and trajectory.png.",
        epilog=_config_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("config", help="scenario TOML file (see scenarios/)")
    r.add_argument("--out", required=True, help="output directory")
    r.add_argument("--t-end", type=float, default=None, help="override run.t_end")
    r.add_argument("--arch", default=None, help="override run.arch (Taichi backend)")
    r.add_argument("--force", action="store_true", help="overwrite a non-empty output directory")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--no-plot", action="store_true", help="skip trajectory.png")
    r.set_defaults(func=cmd_run)

    c = sub.add_parser(
        "config", help="print the default config or check a config file",
        epilog=_config_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    c.add_argument("--defaults", action="store_true", help="print every key with its default")
    c.add_argument("--check", metavar="FILE", help="validate FILE and print it resolved")
    c.set_defaults(func=cmd_config)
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
