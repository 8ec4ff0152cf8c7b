"""Parameter sweeps and ensembles on Dask distributed (``taichi-fish sweep``).

A sweep file names a base scenario, keys ``[set]`` for every run, and keys varied over
``[grid]`` (every combination) and ``[zip]`` (lists varied together). :func:`load_sweep`
resolves every run's config through :func:`config.resolve` before anything starts, so a bad
key or value in any combination is a :class:`ConfigError` naming it.

:func:`run_sweep` sends each run to a Dask worker, which runs it with the same runner as
``taichi-fish run`` (:func:`runner.build` + :func:`runner.execute`, into a private temporary
folder) and sends the files back; the client writes them under ``DIR/runs/<run>/``, so no
shared file system is needed. The client then writes ``runs.csv`` (one row per run: the swept
values, status, error, :mod:`metrics`), ``sweep.toml`` and ``sweep.png``.
:func:`load` reads ``runs.csv`` back as a pandas DataFrame.
"""

from __future__ import annotations

import copy
import itertools
import json
import logging
import os
import shutil
import signal
import threading
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..base.atomic_io import atomic_path, write_text
from ..base.errors import ConfigError
from . import config as config_mod
from .metrics import TABLE_NAMES as METRICS
from .run_files import RUN_FILES

#: Top-level keys of a sweep file.
SWEEP_KEYS = ("base", "set", "grid", "zip", "repeats")
#: Swept keys that count as repeats (realizations) by default, not as an axis of the figure.
DEFAULT_REPEATS = ("controller.seed",)
#: Statuses of a run in runs.csv: finished with a result, stopped by a numerical fault
#: (partial outputs kept), or raised (no outputs).
STATUSES = ("complete", "fault", "failed")
EXIT_OK, EXIT_FAILED, EXIT_SIGINT = 0, 1, 130


@dataclass
class Run:
    """One run of a sweep: a stable id, the swept values, the resolved config."""

    run: str
    values: dict[str, Any]
    config: dict[str, dict[str, Any]]


@dataclass
class Sweep:
    """A resolved sweep file (see the module docstring)."""

    path: Path
    base: Path | None
    set: dict[str, Any]
    grid: dict[str, list[Any]]
    zip: dict[str, list[Any]]
    repeats: list[str]
    runs: list[Run] = field(default_factory=list)

    @property
    def swept(self) -> list[str]:
        """Swept keys, in the order of runs.csv columns: grid keys, then zip keys."""
        return list(self.grid) + list(self.zip)

    @property
    def axes(self) -> list[str]:
        """The axes of the figure: each swept [grid] key that is not a repeat, then the [zip]
        lists as one axis (named by its first key that is not a repeat)."""
        axes = [k for k in self.grid if k not in self.repeats]
        return axes + [k for k in self.zip if k not in self.repeats][:1]

    def dumps(self) -> str:
        """The resolved sweep as TOML (base as an absolute path)."""
        v = config_mod._toml_value
        lines = []
        if self.base is not None:
            lines.append(f"base = {v(str(self.base))}")
        lines.append(f"repeats = {v(self.repeats)}")
        for name in ("set", "grid", "zip"):
            table = getattr(self, name)
            lines += ["", f"[{name}]"] + [f"{json.dumps(k)} = {v(x)}" for k, x in table.items()]
        return "\n".join(lines) + "\n"


def _read_toml(path: Path, what: str) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"{what} not found: {path}")
    try:
        with open(path, "rb") as f:
            return config_mod.tomllib.load(f)
    except config_mod.tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path} is not valid TOML: {exc}") from None


def _flat_keys(table: Any, name: str) -> dict[str, Any]:
    """``{"run.t_end": v}`` from a table of quoted ``"section.key"`` keys or of sub-tables."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"[{name}] must be a table of \"section.key\" = value, got {table!r}")
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, Mapping):  # unquoted run.t_end = ... is a TOML sub-table
            for sub, v in value.items():
                out[f"{key}.{sub}"] = v
        else:
            out[key] = value
    for key in out:
        section, dot, sub = key.partition(".")
        if not (dot and section and sub and "." not in sub):
            raise ConfigError(f"[{name}] key {key!r} must be \"section.key\" (e.g. \"run.t_end\")")
    return out  # the keys and values themselves are checked by config.resolve, run by run


def _with(user: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(dict(user))
    for key, value in values.items():
        section, _, name = key.partition(".")
        table = out.setdefault(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"[{section}] must be a table of keys, got {table!r}")
        table[name] = copy.deepcopy(value)
    return out


def _describe(values: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {config_mod._toml_value(v)}" for k, v in values.items())


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read a sweep file and resolve every run's config; :class:`ConfigError` on any bad input.

    Runs are numbered in grid order: every combination of the ``[grid]`` lists (the first key
    varies slowest), and within each the ``[zip]`` lists in step (varying fastest).
    """
    path = Path(path)
    raw = _read_toml(path, "sweep file")
    unknown = [k for k in raw if k not in SWEEP_KEYS]
    if unknown:
        raise ConfigError(f"sweep file {path}: unknown key(s) {', '.join(unknown)}; allowed: "
                          + ", ".join(SWEEP_KEYS))
    base = None
    user: dict[str, Any] = {}
    base_dir = path.parent
    if "base" in raw:
        if not isinstance(raw["base"], str) or not raw["base"]:
            raise ConfigError(f"base must be the path of a scenario file, got {raw['base']!r}")
        base = (path.parent / raw["base"]).resolve()
        if not base.is_file():
            raise ConfigError(f"base = {raw['base']!r}: scenario file not found ({base})")
        config_mod.load(base)  # the base alone must be valid (its own errors name its keys)
        user = _read_toml(base, "base scenario")
        base_dir = base.parent
    fixed = _flat_keys(raw.get("set", {}), "set")
    grid = _flat_keys(raw.get("grid", {}), "grid")
    zipped = _flat_keys(raw.get("zip", {}), "zip")
    for name, table in (("grid", grid), ("zip", zipped)):
        for key, values in table.items():
            if not isinstance(values, list):
                raise ConfigError(f"[{name}] {key!r} must be a list of values, got {values!r}")
            if not values:
                raise ConfigError(f"[{name}] {key!r} is an empty list: give at least one value")
    lengths = {k: len(v) for k, v in zipped.items()}
    if len(set(lengths.values())) > 1:
        raise ConfigError("[zip] lists must have equal lengths, got "
                          + ", ".join(f"{k}: {n}" for k, n in lengths.items()))
    seen: dict[str, str] = {}
    for name, table in (("set", fixed), ("grid", grid), ("zip", zipped)):
        for key in table:
            if key in seen:
                raise ConfigError(f"{key!r} is in both [{seen[key]}] and [{name}]; give it once")
            seen[key] = name
    repeats = raw.get("repeats", [k for k in DEFAULT_REPEATS if k in grid or k in zipped])
    if isinstance(repeats, str):
        repeats = [repeats]
    if not isinstance(repeats, list) or any(k not in grid and k not in zipped for k in repeats):
        raise ConfigError(f"repeats must list swept ([grid] or [zip]) keys, got {repeats!r}")
    sweep = Sweep(path.resolve(), base, fixed, grid, zipped, list(repeats))
    n_zip = next(iter(lengths.values()), 1)
    combos = itertools.product(*grid.values(), range(n_zip))
    runs = []
    for i, combo in enumerate(combos):
        values = dict(zip(grid, combo[:-1], strict=True))
        values.update({k: v[combo[-1]] for k, v in zipped.items()})
        try:
            cfg = config_mod.resolve(_with(_with(user, fixed), values), base_dir=base_dir)
        except ConfigError as exc:
            where = f" ({_describe(values)})" if values else ""
            raise ConfigError(f"sweep {path.name}, run {i}{where}: {exc}") from None
        runs.append(Run("", values, cfg))
    width = max(4, len(str(len(runs) - 1)))
    for i, r in enumerate(runs):
        r.run = f"r{i:0{width}d}"
    sweep.runs = runs
    return sweep


# --- on the client ---------------------------------------------------------------------------

def _run_finished(run_dir: Path, cfg_text: str) -> bool:
    """Whether ``run_dir`` holds a complete or faulted run of exactly this resolved config."""
    if not all((run_dir / n).is_file() for n in RUN_FILES):
        return False
    if (run_dir / "config.toml").read_text() != cfg_text:
        return False
    try:
        return json.loads((run_dir / "summary.json").read_text()).get("status") in ("complete", "fault")
    except (OSError, json.JSONDecodeError):
        return False


def _save_run(run_dir: Path, run: Run, result: Mapping[str, Any]) -> dict[str, Any]:
    """Write one run's files atomically (summary.json last); returns its summary."""
    files = dict(result["files"])
    for name in RUN_FILES:  # an earlier result of this run (e.g. failed, now complete) goes
        if name not in files:
            (run_dir / name).unlink(missing_ok=True)
    summary_bytes = files.pop("summary.json", None)
    for name, data in files.items():
        with atomic_path(run_dir / name) as tmp:
            tmp.write_bytes(data)
    if "config.toml" not in files:
        write_text(run_dir / "config.toml", config_mod.dumps(run.config))
    summary = json.loads(summary_bytes) if summary_bytes else {}
    # execute() calls a fault "failed"; the sweep's statuses tell a fault from a raise
    summary.update(status=result["status"], error=result.get("error", ""))
    write_text(run_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    return summary


def _row(run: Run, summary: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {"run": run.run}
    for k, v in run.values.items():
        row[k] = config_mod._toml_value(v) if isinstance(v, list) else v
    row["status"] = summary.get("status", "failed")
    row["error"] = summary.get("error", "")
    row.update({m: summary.get(m) for m in METRICS})
    return row


def _write_table(out: Path, sweep: Sweep, rows: Mapping[str, dict[str, Any]]) -> None:
    import pandas as pd

    cols = ["run"] + sweep.swept + ["status", "error"] + list(METRICS)
    table = pd.DataFrame([rows[r.run] for r in sweep.runs if r.run in rows], columns=cols)
    with atomic_path(out / "runs.csv") as tmp:
        table.to_csv(tmp, index=False)


def _connect(workers: int | None, scheduler: str | None):
    """A Dask client: to ``scheduler`` (an address or a scheduler file) or a new LocalCluster."""
    from distributed import Client, LocalCluster

    if scheduler:
        is_file = "://" not in scheduler
        if is_file and not Path(scheduler).is_file():
            raise ConfigError(f"--scheduler {scheduler!r} is neither an address (tcp://host:port) "
                              "nor a scheduler file")
        try:
            client = (Client(scheduler_file=scheduler, timeout="20s") if is_file
                      else Client(scheduler, timeout="20s"))
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        return client, None
    cores = os.cpu_count() or 1
    n = workers or cores
    # Ctrl-C is the client's to handle (cancel, write runs.csv, shut the cluster down): worker
    # processes inherit an ignored SIGINT (TaichiWorker keeps it so for restarted ones).
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        with warnings.catch_warnings():  # the scheduler's HTTP port moves on when 8787 is taken
            warnings.filterwarnings("ignore", message="Port 8787 is already in use")
            # loopback only: a local sweep opens no port to the network; the progress bar, not
            # Dask's log, says what happens
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None, worker_dashboard_address=None,
                                   silence_logs=logging.ERROR)
    finally:
        if main:
            signal.signal(signal.SIGINT, old)
    return Client(cluster), cluster


def _register_plugin(client: Any, threads: int | None, local: bool) -> None:
    from distributed.comm import get_address_host

    per_host: dict[str, int] = {}
    for addr, n in client.nthreads().items():
        host = get_address_host(addr)
        per_host[host] = per_host.get(host, 0) + n
    from .sweep_worker import TaichiWorker

    plugin = TaichiWorker(threads, per_host, ignore_sigint=local)
    if hasattr(client, "register_plugin"):
        client.register_plugin(plugin)
    else:  # pragma: no cover - distributed < 2023.9
        client.register_worker_plugin(plugin)


def prepare_out(out: Path, resume: bool, force: bool) -> None:
    """Check ``--out``: empty, or ``--resume`` / ``--force``; --force clears what a sweep wrote."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out} exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not (resume or force):
        raise ConfigError(f"--out {out} already holds files; pass --resume to continue the sweep "
                          "there or --force to overwrite it")
    if force and not resume:
        shutil.rmtree(out / "runs", ignore_errors=True)
        for name in ("runs.csv", "sweep.toml", "sweep.png"):
            (out / name).unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)


def run_sweep(sweep: Sweep, out: str | os.PathLike, *, workers: int | None = None,
              scheduler: str | None = None, resume: bool = False, force: bool = False,
              progress: bool = True, everything: bool = False, plot: bool = True,
              taichi_threads: int | None = None) -> int:
    """Run every run of ``sweep`` on Dask, writing DIR/runs/, runs.csv, sweep.toml, sweep.png.

    ``workers``: processes of the local cluster (default: the cores); ``scheduler``: use that
    cluster instead. ``resume``: skip runs already finished with the same resolved config.
    ``taichi_threads``: Taichi CPU threads per worker (default: the host's cores divided by the
    sweep's worker threads on it, so workers x threads does not oversubscribe the cores).
    ``everything``: keep each run's snapshots, checkpoint, diagnostics and plot too.
    Returns 0 (every run complete or fault), 1 (some run failed) or 130 (Ctrl-C: queued runs
    cancelled, runs.csv written for those that finished).
    """
    out = Path(out)
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    if taichi_threads is not None and taichi_threads < 1:
        raise ConfigError(f"--taichi-threads must be >= 1, got {taichi_threads}")
    prepare_out(out, resume, force)
    write_text(out / "sweep.toml", sweep.dumps())
    rows: dict[str, dict[str, Any]] = {}
    todo = []
    for run in sweep.runs:
        run_dir = out / "runs" / run.run
        if resume and _run_finished(run_dir, config_mod.dumps(run.config)):
            rows[run.run] = _row(run, json.loads((run_dir / "summary.json").read_text()))
        else:
            todo.append(run)
    code = EXIT_OK
    try:
        if todo:
            _run_all(todo, out, rows, workers, scheduler, progress, everything, taichi_threads)
    except KeyboardInterrupt:
        code = EXIT_SIGINT
        for run in todo:  # written to disk as the interrupt came, before its row was kept
            run_dir = out / "runs" / run.run
            if run.run not in rows and _run_finished(run_dir, config_mod.dumps(run.config)):
                rows[run.run] = _row(run, json.loads((run_dir / "summary.json").read_text()))
        import sys

        print(f"taichi-fish: interrupted; the {len(rows)} of {len(sweep.runs)} runs that finished "
              f"are in {out}/runs.csv; continue with --resume", file=sys.stderr)
    _write_table(out, sweep, rows)
    if plot and rows and code != EXIT_SIGINT:
        from .sweep_plot import plot_sweep

        with atomic_path(out / "sweep.png") as tmp:
            plot_sweep(load(out), sweep, out, tmp)
    if code == EXIT_OK and any(r["status"] == "failed" for r in rows.values()):
        code = EXIT_FAILED
    return code


def _run_all(todo: list[Run], out: Path, rows: dict[str, dict[str, Any]], workers: int | None,
             scheduler: str | None, progress: bool, everything: bool, threads: int | None) -> None:
    """Submit ``todo``, write each run as it finishes, fill ``rows``; Ctrl-C cancels the rest."""
    from distributed import as_completed

    from ..base.progress import bar
    from .sweep_worker import run_on_worker

    client, cluster = _connect(workers, scheduler)
    futures = []
    try:
        if threads is None and cluster is not None:
            threads = max(1, (os.cpu_count() or 1) // max(1, len(cluster.workers)))
        _register_plugin(client, threads, local=cluster is not None)
        slots = max(1, sum(client.nthreads().values()))
        by_key = {}
        for run in todo:  # in grid order; the scheduler starts them first come, first served
            fut = client.submit(run_on_worker, run.config, everything, pure=False,
                                key=f"taichi-fish-{run.run}-{os.urandom(4).hex()}")
            by_key[fut.key] = run
            futures.append(fut)
        counts = dict.fromkeys(STATUSES, 0)
        remaining = len(todo)
        with bar(len(todo), desc="runs", unit="run", disable=not progress) as pbar:
            pbar.set_postfix_str(f"running {min(slots, remaining)}", refresh=True)
            for fut in as_completed(futures):
                run = by_key[fut.key]
                try:
                    result = fut.result()
                except Exception as exc:  # e.g. KilledWorker after repeated worker deaths
                    result = {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "files": {}}
                rows[run.run] = _row(run, _save_run(out / "runs" / run.run, run, result))
                counts[result["status"]] += 1
                remaining -= 1
                pbar.set_postfix_str(", ".join(f"{k} {n}" for k, n in counts.items() if n)
                                     + f", running {min(slots, remaining)}", refresh=False)
                pbar.update(1)
                fut.release()
    except KeyboardInterrupt:
        client.cancel(futures)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def load(out: str | os.PathLike):
    """A sweep's ``runs.csv`` as a pandas DataFrame (one row per run, in grid order)."""
    import pandas as pd

    path = Path(out) / "runs.csv"
    if not path.is_file():
        raise ConfigError(f"{out} holds no runs.csv (not a sweep directory?)")
    table = pd.read_csv(path, dtype={"run": str, "status": str, "error": str})
    table["error"] = table["error"].fillna("")
    return table


__all__ = ["Run", "Sweep", "load", "load_sweep", "run_sweep"]
