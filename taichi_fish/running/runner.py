"""From a config to a finished run: build the simulation, run it, package the result."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..base import backend
from ..model.drag import DragLaw
from ..model.dynamics import Dynamics
from ..model.inputs import Pose
from ..model.simulation import SimState, Simulation
from ..steering.gaits import Gait, SinusoidalGait
from . import config as config_mod
from .result import Result

ConfigLike = Mapping[str, Any] | str | os.PathLike


def resolve_config(config: ConfigLike | None) -> dict[str, dict[str, Any]]:
    """A TOML path, a (partial) dict, or ``None`` (all defaults) -> the validated config."""
    if config is None:
        return config_mod.resolve({})
    if isinstance(config, (str, os.PathLike)):
        return config_mod.load(config)
    return config_mod.resolve(config)


def make_gait(cfg: Mapping[str, Any], law: Any = None) -> Gait:
    """The gait of ``[gait]``; ``law`` (a steering-law object) replaces ``[controller] law``."""
    g = cfg["gait"]
    if g["kind"] in ("forward", "turning"):
        if law is not None:
            raise config_mod.ConfigError(f"a steering law needs gait.kind = 'source_seeking' or "
                                         f"'path_following', got {g['kind']!r}")
        return SinusoidalGait(g["a"], g["omega"], g["beta"])
    from ..steering.seeking import make_seeking_gait

    if law is not None:
        from ..steering.controller import ExtremumSeeking
        from ..steering.law import check_camber, check_law
        from ..steering.laws import PaperLaw

        if isinstance(law, ExtremumSeeking):  # the paper's law built by hand
            law = PaperLaw.wrap(law)
        problem = check_camber(check_law(law), cfg["foil"]["r_c"])
        if problem:
            raise config_mod.ConfigError(problem)
    return make_seeking_gait(cfg, law=law)


def make_dynamics(cfg: Mapping[str, Any]) -> Dynamics:
    f = cfg["foil"]
    backend.init(cfg["run"]["arch"])
    cauchy_sum = None
    if cfg["solver"]["summation"] != "direct":
        from ..vortex_sums.summation import make_cauchy_sum

        cauchy_sum = make_cauchy_sum(cfg["solver"]["summation"], cfg["solver"]["tolerance"])
    return Dynamics(f["r_c"], f["mu"], f["fluid_density"], f["body_density"], cauchy_sum,
                    blob=cfg["wake"]["blob"])


def start_state(cfg: Mapping[str, Any], gait: Gait) -> SimState:
    """The state at t = 0: the ``[start]`` pose, at rest, no wake, the gait's initial camber."""
    s = cfg["start"]
    state = SimState(theta=s["theta"], z0=complex(s["x"], s["y"]))
    zeta_y0, ctrl0 = gait.initial(Pose(0.0, state.theta, state.z0, 0.0))
    state.zeta_y = float(zeta_y0)
    state.ctrl = np.asarray(ctrl0, dtype=np.float64)
    return state


def build(config: ConfigLike | None = None, gait: Gait | None = None, law: Any = None
          ) -> Simulation:
    """A ready-to-step :class:`Simulation` from a config (``gait`` overrides ``[gait]``; ``law``,
    a steering-law object (:mod:`taichi_fish.steering.law`), overrides ``[controller] law``).

    With ``law``, the config a run directory keeps records ``law = "module:Class"`` and the
    law's declared parameters, so ``resume`` rebuilds it where that class is importable."""
    cfg = resolve_config(config)
    if law is not None and gait is not None:
        raise config_mod.ConfigError("pass either gait or law, not both")
    dt = cfg["integrator"]["dt"]
    every = cfg["output"]["every"]
    dynamics = make_dynamics(cfg)  # starts Taichi before the gait's first measurement
    gait = gait if gait is not None else make_gait(cfg, law)
    if law is not None:
        cfg = _record_law(cfg, gait.law)  # the law as the gait holds it
    sim = Simulation(
        dynamics,
        gait,
        dt=dt,
        shed_interval=cfg["shedding"]["interval"] if cfg["shedding"]["enabled"] else None,
        placement=cfg["shedding"]["placement"],
        record_every=max(1, int(round(every / dt))) if every > 0 else 1,
        merge=(cfg["wake"]["merge_distance"], cfg["wake"]["merge_tolerance"])
        if cfg["wake"]["merge"] else None,
        resolve_fraction=cfg["integrator"]["resolve_fraction"],
        refinement=cfg["integrator"]["refinement"],
        state=start_state(cfg, gait),
        forces=cfg["output"]["forces"],
        drag=DragLaw.from_config(cfg["drag"]),
    )
    sim.config = cfg
    return sim


def _record_law(cfg: dict[str, dict[str, Any]], law: Any) -> dict[str, dict[str, Any]]:
    """``cfg`` with ``[controller]`` naming ``law``'s class and its declared parameters, and
    ``[gait]`` holding the gait keys it took (a, omega)."""
    import copy

    from ..steering.law import law_label, law_params

    cfg = copy.deepcopy(cfg)
    keys = law_params(type(law))
    cfg["controller"] = {"law": law_label(law),
                         **{k: getattr(law, k) for k in keys if hasattr(law, k)},
                         **{k: cfg["controller"][k] for k in config_mod.SENSOR_KEYS}}
    for k in getattr(law, "gait_keys", ()):
        cfg["gait"][k] = getattr(law, k)
    return cfg


def result_of(sim: Simulation, wall_time: float = 0.0, status: str = "complete",
              trajectory: dict[str, np.ndarray] | None = None) -> Result:
    """The :class:`Result` of ``sim`` (``trajectory``: instead of the rows ``sim`` holds)."""
    s = sim.state
    return Result(
        trajectory=sim.trajectory() if trajectory is None else trajectory,
        wake_Z=s.Z.copy(),
        wake_gamma=s.gamma.copy(),
        wake_t_shed=s.t_shed.copy(),
        config=sim.config,
        n_shed=s.n_shed,
        n_removed=s.n_removed,
        n_refined=sim.n_refined,
        n_local=sim.n_local,
        max_residual=sim.max_residual,
        max_edge_velocity=sim.max_edge_velocity,
        wall_time=wall_time,
        extra_columns=list(sim.extra_columns or []),
        status=status,
        pair_terms=sim.dyn.pair_terms.as_dict(),
    )


EXIT_OK, EXIT_FAULT, EXIT_OUTPUT, EXIT_SIGINT, EXIT_SIGTERM = 0, 3, 4, 130, 143


def _meta(sim: Simulation, status: str, message: str = "") -> dict[str, Any]:
    import platform

    import numpy as np

    from .. import __version__
    from .config import dumps

    cfg = sim.config
    return {
        "package": "taichi-fish", "version": __version__, "status": status, "message": message,
        "t": sim.t, "step": sim.state.step, "seed": cfg["controller"]["seed"],
        "arch": cfg["run"]["arch"], "taichi": backend.version(),
        "numpy": np.__version__, "python": platform.python_version(),
        "platform": platform.platform(), "config_toml": dumps(cfg), "config": cfg,
    }


def execute(sim: Simulation, out: str | os.PathLike, *, progress: bool = True, plot: bool = True,
            resumed: bool = False) -> int:
    """Run ``sim`` to ``run.t_end`` writing everything a run directory holds; returns an exit code.

    ``trajectory.csv`` and ``diagnostics.csv`` are appended as the run goes and flushed at each
    checkpoint (:mod:`~taichi_fish.running.outputs`), so memory does not grow with simulated
    time; snapshots and checkpoints are written as it goes. SIGINT/SIGTERM end it after the
    current step with a final checkpoint and valid outputs up to that time; a numerical fault
    stops it with the last good state checkpointed (exit 3); a write that fails (a full disk)
    stops it at once with the previous checkpoint intact (exit 4). A hard kill loses at most
    the steps since the last checkpoint: ``resumed=True`` (a ``sim`` from :func:`resume`)
    truncates the tables back to it and continues. Nothing is half-written (atomic files).
    """
    import sys

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if resumed:
        _remove_stale_temporaries(out)
    progress_at = {"checkpoint_t": sim.t if resumed else None}
    try:
        return _execute(sim, out, progress, plot, resumed, progress_at)
    except OSError as exc:  # a full disk, a vanished directory: stop, keep the last checkpoint
        import contextlib
        import json

        from ..base.atomic_io import write_text

        t_ck = progress_at["checkpoint_t"]
        kept = (f"the checkpoint at t = {t_ck:.6g} is intact; once the problem is fixed (free some "
                f"space) continue with:\n    taichi-fish resume {out}") if t_ck is not None else \
            "no checkpoint was written yet; run it again once the problem is fixed"
        message = f"{exc.strerror or exc} while writing {exc.filename or out}"
        print(f"taichi-fish: error: {message}; {kept}", file=sys.stderr)
        with contextlib.suppress(OSError):
            write_text(out / "meta.json", json.dumps(_meta(sim, "failed", message), indent=2) + "\n")
        return EXIT_OUTPUT


def _remove_stale_temporaries(out: Path) -> None:
    """Delete the temporary files of atomic writes a killed run left behind."""
    import contextlib

    for d in (out, out / "snapshots"):
        for p in d.glob(".*.tmp*"):
            with contextlib.suppress(OSError):
                p.unlink()


def _execute(sim: Simulation, out, progress: bool, plot: bool, resumed: bool,
             progress_at: dict[str, Any]) -> int:
    import json
    import signal
    import sys
    from dataclasses import replace

    from ..base.atomic_io import write_text
    from ..base.progress import ProgressBar
    from ..flow.snapshots import SnapshotRecorder
    from ..model.simulation import SimulationFault
    from . import checkpoint
    from .config import dumps
    from .outputs import StreamedOutputs, read_path

    cfg = sim.config
    write_text(out / "config.toml", dumps(cfg))
    write_text(out / "meta.json", json.dumps(_meta(sim, "running"), indent=2) + "\n")
    snaps = SnapshotRecorder.from_seconds(out, cfg["output"]["snapshot_every"], sim.dt,
                                          clear_existing=not resumed)
    positions = getattr(sim, "outputs_at", None) if resumed else None
    tables = StreamedOutputs.reopen(out, positions) if positions else StreamedOutputs(out)
    try:
        def save_checkpoint(s: Simulation) -> None:
            # tables first: a kill between the two leaves rows past the old checkpoint's
            # offsets, which resume cuts off
            tables.drain(s)
            tables.flush()
            checkpoint.save(out / checkpoint.NAME, s, tables.position(s.t, s.dt),
                            late_rows=tables.late_rows(s.t, s.dt))
            progress_at["checkpoint_t"] = s.t

        if not resumed:
            snaps(sim)
        every = cfg["output"]["checkpoint_every"]
        ckpt_steps = max(1, int(round(every / sim.dt))) if every > 0 else 0
        t_end = cfg["run"]["t_end"]
        bar = ProgressBar(t_end) if progress else None
        received: list[int] = []

        def on_signal(signum, frame) -> None:
            received.append(signum)
            sim.stop_requested = True

        def after_step(s: Simulation) -> None:
            tables.drain(s)
            snaps(s)
            if ckpt_steps and s.state.step % ckpt_steps == 0:
                save_checkpoint(s)
            if bar is not None:
                bar.update(s.t, s.state.n_vortices, s.state.step)

        # Signal handlers can only be set from the main thread; a sweep worker runs this in a
        # worker thread, where the scheduler, not a signal, stops the run.
        in_main = threading.current_thread() is threading.main_thread()
        old = ({sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
               if in_main else {})
        start = time.perf_counter()
        status, message, code = "complete", "", EXIT_OK
        try:
            sim.run(t_end, after_step)
        except SimulationFault as fault:
            status, code = "failed", EXIT_FAULT
            message = f"{fault}; the last good state (t = {sim.t:.6g}) is checkpointed"
        finally:
            for sig, handler in old.items():
                signal.signal(sig, handler)
        if received:
            status = "interrupted"
            code = EXIT_SIGINT if received[0] == signal.SIGINT else EXIT_SIGTERM
            message = f"stopped by signal {signal.Signals(received[0]).name} at t = {sim.t:.6g}"
        elif status == "complete" and sim.state.step < int(round(t_end / sim.dt)):
            status, code = "interrupted", EXIT_SIGINT
            message = f"stopped on request at t = {sim.t:.6g}"
        if status != "complete" and sim.last_row_t != sim.t:
            sim.record_now()
        if bar is not None:
            bar.update(sim.t, sim.state.n_vortices, sim.state.step, force=True)
            bar.close()
        save_checkpoint(sim)
        snaps.finish(sim)
    except BaseException:
        tables.close(quiet=True)  # keep the first error (a full disk fails the close too)
        raise
    tables.close()
    names = sim.row_columns()
    result = result_of(sim, time.perf_counter() - start, status, tables.last_trajectory(names))
    result.totals = tables.totals_for(sim)  # summary.json's sums, accumulated as rows were written
    result.drag_totals = tables.drag_totals
    result.save(out, plot=False, tables=False)  # the tables are streamed
    if plot:  # the one place the whole path is read back: a few columns, at the end
        replace(result, trajectory=read_path(out, loads="power" in names)).save_plot(out)
    write_text(out / "meta.json", json.dumps(_meta(sim, status, message), indent=2) + "\n")
    if status != "complete":
        print(f"taichi-fish: {message}", file=sys.stderr)
        print(f"taichi-fish: outputs up to t = {sim.t:.6g} are in {out}/; continue with:\n"
              f"    taichi-fish resume {out}", file=sys.stderr)
    return code


def resume(out: str | os.PathLike, t_end: float | None = None) -> Simulation:
    """Rebuild the simulation of run directory ``out`` at its last checkpoint.

    The returned simulation carries ``outputs_at``, where the checkpoint says the streamed
    tables end; :func:`execute` with ``resumed=True`` truncates them there and continues.
    """
    from . import checkpoint

    out = Path(out)
    cfg = config_mod.load(out / "config.toml")
    if t_end is not None:
        cfg["run"]["t_end"] = t_end
        cfg = config_mod.resolve(cfg)
    sim = build(cfg)
    sim.outputs_at = checkpoint.restore(sim, checkpoint.load(out / checkpoint.NAME))
    if sim.state.step > 0:
        # what the gait held at the end of the last step (a seeking gait's sample-and-hold
        # noise, a function of the step): a record at the checkpoint instant, before any new
        # step, then sees it exactly as the run that wrote the checkpoint did
        sim.gait.begin_step(sim.state.step - 1)
    return sim


def run(config: ConfigLike | None = None, *, gait: Gait | None = None, law: Any = None,
        callback: Callable[[Simulation], None] | None = None) -> Result:
    """Run a whole config and return its :class:`Result` (nothing is written). ``law``: a
    steering-law object in place of ``[controller] law`` (see :func:`build`).

    The rows stay in memory (``Result.trajectory``), so memory grows with simulated time; a
    long run is better written to a directory (:func:`execute`, ``taichi-fish run``), which
    streams them to ``trajectory.csv``."""
    sim = build(config, gait, law)
    start = time.perf_counter()
    sim.run(sim.config["run"]["t_end"], callback)
    return result_of(sim, time.perf_counter() - start)
