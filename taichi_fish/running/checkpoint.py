"""Checkpoints: the complete state of a run in one ``.npz``, enough to continue bit for bit.

Holds the :class:`~taichi_fish.model.simulation.SimState`, the run diagnostics and, for a run
that streams its tables (:mod:`taichi_fish.running.outputs`), where ``trajectory.csv`` and
``diagnostics.csv`` end (byte offset and row count), not the rows: its size depends on the
number of vortices, not on the simulated time. Rows still in memory (``Simulation.rows``, a
run without an output directory) are kept too. The resolved config lives next to it
(``config.toml``).

Written atomically (a kill mid-write leaves the previous checkpoint) and self-checking: a
format version and a SHA-256 of every array, so a truncated, foreign, damaged or incompatible
file is refused by :func:`load` with a :class:`~taichi_fish.base.errors.BadFileError` naming it.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from dataclasses import astuple
from pathlib import Path
from typing import Any

import numpy as np

from ..base import faults
from ..base.atomic_io import atomic_path
from ..base.errors import BadFileError, ConfigError
from ..model.loads import SHED_COLUMNS
from ..model.simulation import SimState, Simulation
from ..vortex_sums.pair_terms import PairTerms

#: Version of the layout below; 1 held every trajectory row (before the tables were streamed).
FORMAT = 2
NAME = "checkpoint.npz"
MAGIC = "taichi-fish checkpoint"

#: Every array a checkpoint holds: (dtype kind, number of dimensions).
_LAYOUT = {
    "step": ("i", 0), "pose": ("f", 1), "ctrl": ("f", 1), "Z": ("c", 1), "gamma": ("f", 1),
    "t_shed": ("f", 1), "counts": ("i", 1), "rows": ("f", 2), "diagnostics": ("f", 1),
    "refinement": ("i", 1), "extra_columns": ("U", 0), "dt": ("f", 0), "outputs": ("U", 0),
    "shed_pending": ("f", 1),
}
#: Arrays a checkpoint holds only for some runs (one without still loads; read when present,
#: and in the checksum then too): ``mission``, the discrete state of a gait's mission
#: (steering.missions, e.g. the waypoint reached), as JSON; ``impulse`` = (Re Pi, Im Pi, Lambda),
#: the drag's impulse states (MODEL.md section 10), only with drag (without, the file is as
#: before); ``pair_terms``, the vortex sums' work so far (absent from earlier checkpoints).
_OPTIONAL = {"mission": ("U", 0), "impulse": ("f", 1), "pair_terms": ("i", 1)}


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for key in sorted(arrays):
        a = np.ascontiguousarray(arrays[key])
        h.update(f"{key}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save(path: str | os.PathLike, sim: Simulation, outputs: dict[str, Any] | None = None,
         late_rows: list | None = None) -> Path:
    """Write ``sim``'s state and diagnostics to ``path`` (atomically).

    ``outputs``: where the streamed tables end (``StreamedOutputs.position``), or None for a
    run that keeps its rows in memory (they are stored instead). ``late_rows``: a streamed
    run's row at the checkpoint instant, which ``position`` leaves out (``late_rows``); a
    continued run records that instant again, so its shed impulses go back to pending.
    """
    s = sim.state
    path = Path(path)
    rows = np.array(sim.rows, dtype=np.float64)
    arrays = {
        "step": np.asarray(s.step, dtype=np.int64),
        "pose": np.array([s.theta, s.z0.real, s.z0.imag, s.zeta_y]),
        "ctrl": np.asarray(s.ctrl, dtype=np.float64),
        "Z": np.asarray(s.Z, dtype=np.complex128),
        "gamma": np.asarray(s.gamma, dtype=np.float64),
        "t_shed": np.asarray(s.t_shed, dtype=np.float64),
        "counts": np.array([s.n_shed, s.n_removed], dtype=np.int64),
        "rows": rows.reshape(len(sim.rows), -1) if rows.size else np.zeros((0, 0)),
        "diagnostics": np.array([sim.max_residual, sim.max_edge_velocity]),
        "refinement": np.array([sim.n_refined, sim.n_local, sim.n_merged], dtype=np.int64),
        "extra_columns": np.asarray(json.dumps(sim.extra_columns)),
        "dt": np.asarray(sim.dt),
        "outputs": np.asarray(json.dumps(outputs if outputs is not None else {})),
        "shed_pending": _shed_pending(sim, late_rows),
        # optional (a checkpoint without it resumes counting from zero): the vortex sums' pair
        # terms so far, so that a resumed run's summary.json counts the whole run
        "pair_terms": np.array(astuple(sim.dyn.pair_terms), dtype=np.int64),
    }
    mission = getattr(sim.gait, "mission", None)
    if mission is not None:
        arrays["mission"] = np.asarray(json.dumps(mission.state()))
    if sim.drag is not None:
        arrays["impulse"] = np.array([s.Pi.real, s.Pi.imag, s.Lam])
    buf = io.BytesIO()  # O(N): the state only
    np.savez_compressed(buf, magic=np.asarray(MAGIC), format=np.asarray(FORMAT, dtype=np.int64),
                        checksum=np.asarray(_digest(arrays)), **arrays)
    data = buf.getbuffer()
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        half = len(data) // 2
        f.write(data[:half])
        f.flush()
        faults.point("checkpoint", path)  # test hook: a kill or a full disk mid-write
        f.write(data[half:])
    return path


def _shed_pending(sim: Simulation, late_rows: list | None) -> np.ndarray:
    """Shed impulses a continued run must still record: those not yet in a row, plus those of
    the row at the checkpoint instant that the continued run records again."""
    if sim.loads is None:
        return np.zeros(3)
    if late_rows is None:  # rows in memory: restore drops the ones at the checkpoint instant
        t_now = sim.state.step * sim.dt
        late_rows = [r for r in sim.rows if r[0] >= t_now - 0.5 * sim.dt]
    return np.asarray(sim.loads.pending, dtype=np.float64) + shed_columns(sim, late_rows)


def shed_columns(sim: Simulation, rows: list) -> np.ndarray:
    """Sum of the shed-impulse columns (model.loads.SHED_COLUMNS) over ``rows``."""
    names = sim.row_columns()
    if not rows or not set(SHED_COLUMNS) <= set(names):
        return np.zeros(3)
    idx = [names.index(c) for c in SHED_COLUMNS]
    return np.array([sum(float(r[i]) for r in rows) for i in idx])


def load(path: str | os.PathLike) -> dict[str, Any]:
    """Read and check a checkpoint into a plain dict (see :func:`restore`).

    Raises :class:`BadFileError` naming the file for anything that is not an intact
    checkpoint of this format: no zip, truncated, another program's ``.npz``, another format
    version, a damaged array (checksum), a missing key or one of the wrong type.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"no checkpoint at {path}: was the run started with "
                          f"[output] checkpoint_every > 0?")
    try:
        with np.load(path, allow_pickle=False) as d:
            foreign = BadFileError(path, "is not a taichi-fish checkpoint (an .npz of something else)")
            if "format" not in d.files or ("magic" in d.files and str(d["magic"]) != MAGIC):
                raise foreign
            version = int(d["format"])  # before the magic: format 1 had none
            if version != FORMAT:
                raise BadFileError(path, f"is a checkpoint of format {version}; this taichi-fish "
                                         f"(format {FORMAT}) cannot continue it: finish the run with "
                                         "the version that wrote it (meta.json names it) or start it again")
            if "magic" not in d.files:
                raise foreign
            missing = [k for k in (*_LAYOUT, "checksum") if k not in d.files]
            if missing:
                raise BadFileError(path, f"is missing {', '.join(missing)}: not a complete checkpoint")
            ckpt = {k: d[k] for k in (*_LAYOUT, *_OPTIONAL) if k in d.files}
            checksum = str(d["checksum"])
    except BadFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip, zlib, npy header: any failure means a broken file
        raise BadFileError(path, f"cannot be read as a checkpoint, it is truncated or damaged "
                                 f"({type(exc).__name__}: {exc})") from None
    for key, (kind, ndim) in {**_LAYOUT, **_OPTIONAL}.items():
        if key not in ckpt:
            continue
        a = ckpt[key]
        if a.dtype.kind != kind or a.ndim != ndim:
            raise BadFileError(path, f"holds {key} as {a.dtype} with {a.ndim} dimension(s), expected "
                                     f"kind {kind!r} with {ndim}: not a checkpoint of this format")
    if _digest(ckpt) != checksum:
        raise BadFileError(path, "is damaged: its contents do not match its checksum")
    try:
        ckpt["extra_columns"] = json.loads(str(ckpt["extra_columns"]))
        ckpt["outputs"] = json.loads(str(ckpt["outputs"]))
        if "mission" in ckpt:
            ckpt["mission"] = json.loads(str(ckpt["mission"]))
    except ValueError as exc:
        raise BadFileError(path, f"holds unreadable metadata ({exc})") from None
    n = ckpt["Z"].size
    if "impulse" in ckpt and ckpt["impulse"].size != 3:
        raise BadFileError(path, f"holds {ckpt['impulse'].size} drag impulse values, expected 3 "
                                 "(Re Pi, Im Pi, Lambda)")
    if ckpt["gamma"].size != n or ckpt["t_shed"].size != n or ckpt["pose"].size != 4:
        raise BadFileError(path, f"holds {n} vortex positions but {ckpt['gamma'].size} strengths and "
                                 f"{ckpt['t_shed'].size} shedding times")
    ckpt["path"] = path
    return ckpt


def _impulse(sim: Simulation, ckpt: dict[str, Any], where) -> tuple[complex, float]:
    """(Pi, Lambda) of a checkpoint: zero for one written without drag (format 2 has no
    ``impulse`` then), which only a run without drag can continue from."""
    if "impulse" not in ckpt:
        if sim.drag is not None and ckpt["step"] > 0:
            raise BadFileError(where, f"is a checkpoint of format {FORMAT} written without drag (it "
                                      "holds no impulse Pi, Lambda), but the run's config.toml has a "
                                      "[drag] coefficient > 0: config.toml was changed")
        return 0j, 0.0
    re, im, lam = (float(v) for v in ckpt["impulse"])
    if sim.drag is None and (re, im, lam) != (0.0, 0.0, 0.0):
        raise BadFileError(where, "holds the impulse of a run with drag, but the run's config.toml "
                                  "has every [drag] coefficient 0: config.toml was changed")
    return complex(re, im), lam


def _check_totals(totals: dict[str, Any] | None, where) -> None:
    """Refuse row totals (summary.json's sums, ``running.metrics.RowTotals.state``) that lack a
    sum this version keeps: a checkpoint of an older release would resume with it at zero and
    its summary would be wrong without a word."""
    from .metrics import RunningMetrics

    have = (totals or {}).get("metrics")
    if have is None:
        return
    missing = sorted(set(vars(RunningMetrics())) - set(have))
    if missing:
        raise BadFileError(where, f"holds row totals without {', '.join(missing)} (written by an "
                                  "older taichi-fish): finish the run with the version that wrote "
                                  "it (meta.json names it) or start it again")


def restore(sim: Simulation, ckpt: dict[str, Any]) -> dict[str, Any]:
    """Put a loaded checkpoint into a freshly built simulation of the same config.

    Returns where the streamed tables end (empty for a run without them).
    """
    where = ckpt.get("path", "checkpoint")
    if float(ckpt["dt"]) != sim.dt:
        raise BadFileError(where, f"was written with integrator.dt = {float(ckpt['dt'])}, but the "
                                  f"run's config.toml has {sim.dt}")
    if ckpt["ctrl"].shape != np.shape(sim.state.ctrl):
        raise BadFileError(where, f"holds {ckpt['ctrl'].size} controller states, the config's gait "
                                  f"has {np.size(sim.state.ctrl)}: config.toml was changed")
    mission = getattr(sim.gait, "mission", None)
    if mission is not None and mission.state():  # a mission with discrete state (waypoints)
        state = ckpt.get("mission")
        if state is None or state.get("kind", mission.kind) != mission.kind:
            raise BadFileError(where, f"holds no state of the config's mission.kind = "
                                      f"{mission.kind!r}: config.toml was changed")
        mission.restore(state)
    theta, x, y, zeta_y = (float(v) for v in ckpt["pose"])
    n_shed, n_removed = (int(v) for v in ckpt["counts"])
    Pi, Lam = _impulse(sim, ckpt, where)
    sim.state = SimState(int(ckpt["step"]), theta, complex(x, y), zeta_y,
                         ckpt["ctrl"].astype(np.float64), ckpt["Z"].astype(np.complex128),
                         ckpt["gamma"].astype(np.float64), ckpt["t_shed"].astype(np.float64),
                         n_shed, n_removed, Pi, Lam)
    # A row at (or after) the checkpoint time was the final record of a stopped run; the
    # continued run records that instant itself, exactly as an uninterrupted run would.
    t_now = sim.state.step * sim.dt
    sim.rows = [list(r) for r in ckpt["rows"] if r[0] < t_now - 0.5 * sim.dt]
    outputs = dict(ckpt["outputs"])
    _check_totals(outputs.get("totals"), where)
    sim.last_row_t = sim.rows[-1][0] if sim.rows else outputs.get("last_row_t")
    sim.max_residual, sim.max_edge_velocity = (float(v) for v in ckpt["diagnostics"])
    sim.n_refined, sim.n_local, sim.n_merged = (int(v) for v in ckpt["refinement"])
    if "pair_terms" in ckpt:
        sim.dyn.pair_terms = PairTerms(*(int(v) for v in ckpt["pair_terms"]))
    sim.extra_columns = ckpt["extra_columns"]
    if sim.loads is not None:  # shed impulses not yet in a row, and those of a dropped final row
        sim.loads.pending = ckpt["shed_pending"].astype(np.float64)
    return outputs
