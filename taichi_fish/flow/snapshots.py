"""Flow snapshots of a run: enough state at one instant to rebuild W and psi anywhere.

MODEL.md sections 1, 3 and 4. The flow at time t is fixed by the pose (theta, z0), the camber
zeta_y, the body velocities (Omega, U, V) with the shape rate Psi, the wake (world positions Z_k,
strengths gamma_k) and the foil parameters. (Omega, U, V) are not part of the integrated state:
the recorder evaluates them from the momentum balance (section 4) at the snapshot instant.

Layout: one compressed ``.npz`` per snapshot, ``DIR/snapshots/snap_<step:09d>.npz``, each written
atomically (a crash leaves whole files only). Keys: ``version, t, step, theta, z0, zeta_y,
Omega, U, V, Psi, Z, gamma, t_shed, r_c, mu, rho, rho_b, ctrl, n_shed, n_removed`` (``z0`` and
``Z`` complex128; ``rho`` fluid density, ``rho_b`` body density).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..base import faults
from ..base.atomic_io import atomic_path
from ..base.errors import BadFileError

SNAPSHOT_DIR = "snapshots"
FORMAT_VERSION = 1
_PREFIX = "snap_"


@dataclass
class Snapshot:
    """The flow at one instant (MODEL.md sections 1, 3): pose, shape, body velocities, wake."""

    t: float
    theta: float
    z0: complex
    zeta_y: float
    Omega: float
    U: float
    V: float
    Psi: float
    Z: np.ndarray
    gamma: np.ndarray
    t_shed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    r_c: float = 1.0
    mu: float = 0.74
    rho: float = 1.0
    rho_b: float = 1.0
    step: int = 0
    ctrl: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_shed: int = 0
    n_removed: int = 0
    path: Path | None = None

    def __post_init__(self) -> None:
        self.Z = np.asarray(self.Z, dtype=np.complex128).reshape(-1)
        self.gamma = np.asarray(self.gamma, dtype=np.float64).reshape(-1)
        self.t_shed = np.asarray(self.t_shed, dtype=np.float64).reshape(-1)
        self.ctrl = np.asarray(self.ctrl, dtype=np.float64).reshape(-1)
        self.z0 = complex(self.z0)
        if self.Z.shape != self.gamma.shape:
            raise ValueError(f"snapshot: Z has {self.Z.size} vortices but gamma {self.gamma.size}")

    @property
    def n_vortices(self) -> int:
        return int(self.Z.size)

    @property
    def q(self) -> tuple[float, float, float, float]:
        """(Omega, U, V, Psi), the order of MODEL.md section 4."""
        return (self.Omega, self.U, self.V, self.Psi)

    @classmethod
    def from_simulation(cls, sim: Any) -> Snapshot:
        """The current state of a :class:`taichi_fish.model.simulation.Simulation`.

        (Omega, U, V) come from ``sim.evaluate_now`` (Psi from the gait, and with drag the
        balance with its impulse, MODEL.md section 10), exactly as ``Simulation.record_now``.
        """
        s = sim.state
        _, ev = sim.evaluate_now()
        Psi = ev.Psi
        dyn = sim.dyn
        return cls(
            t=float(sim.t), theta=float(s.theta), z0=complex(s.z0), zeta_y=float(s.zeta_y),
            Omega=ev.Omega, U=ev.U, V=ev.V, Psi=float(Psi),
            Z=s.Z.copy(), gamma=s.gamma.copy(), t_shed=s.t_shed.copy(),
            r_c=float(dyn.r_c), mu=float(dyn.mu), rho=float(dyn.rho), rho_b=float(dyn.rho_b),
            step=int(s.step), ctrl=np.array(s.ctrl, dtype=np.float64, copy=True),
            n_shed=int(s.n_shed), n_removed=int(s.n_removed),
        )

    def save(self, path: str | os.PathLike) -> Path:
        """Write this snapshot as one compressed ``.npz``, atomically."""
        path = Path(path)
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez_compressed(
                f, version=FORMAT_VERSION, t=self.t, step=self.step, theta=self.theta,
                z0=np.complex128(self.z0), zeta_y=self.zeta_y, Omega=self.Omega, U=self.U,
                V=self.V, Psi=self.Psi, Z=self.Z, gamma=self.gamma, t_shed=self.t_shed,
                r_c=self.r_c, mu=self.mu, rho=self.rho, rho_b=self.rho_b, ctrl=self.ctrl,
                n_shed=self.n_shed, n_removed=self.n_removed,
            )
            faults.point("snapshot", path)  # test hook: a kill or a full disk before the rename
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Snapshot:
        """Read one snapshot file written by :meth:`save`.

        Raises :class:`~taichi_fish.base.errors.BadFileError` naming the file when it is not an
        intact snapshot: no zip, truncated, damaged (zip CRC), a newer format, a missing key, a
        value of the wrong kind or shape, or a non-finite value.
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as d:
                missing = [k for k in _LAYOUT if k not in d.files]
                if missing:
                    raise BadFileError(path, f"is not a taichi-fish snapshot: it lacks {', '.join(missing)}")
                version = int(d["version"])
                if version > FORMAT_VERSION:
                    raise BadFileError(path, f"is a snapshot of format {version}, newer than this "
                                             f"taichi-fish understands ({FORMAT_VERSION})")
                f = {k: d[k] for k in _LAYOUT}
        except BadFileError:
            raise
        except FileNotFoundError:
            raise BadFileError(path, "does not exist") from None
        except Exception as exc:  # noqa: BLE001 - zip, zlib, npy header: any failure is a broken file
            raise BadFileError(path, f"cannot be read as a snapshot, it is truncated or damaged "
                                     f"({type(exc).__name__}: {exc})") from None
        for key, ndim in _LAYOUT.items():
            a = f[key]
            if a.dtype.kind not in "biufc" or a.ndim != ndim:
                raise BadFileError(path, f"holds {key} as {a.dtype} with {a.ndim} dimension(s), "
                                         f"expected a number{' array' if ndim else ''}")
            if not np.isfinite(a).all():
                raise BadFileError(path, f"holds a non-finite value in {key}")
        if f["Z"].size != f["gamma"].size or f["t_shed"].size != f["Z"].size:
            raise BadFileError(path, f"holds {f['Z'].size} vortex positions but {f['gamma'].size} "
                                     f"strengths and {f['t_shed'].size} shedding times")
        return cls(
            t=float(f["t"]), theta=float(f["theta"]), z0=complex(f["z0"]),
            zeta_y=float(f["zeta_y"]), Omega=float(f["Omega"]), U=float(f["U"]),
            V=float(f["V"]), Psi=float(f["Psi"]), Z=f["Z"], gamma=f["gamma"],
            t_shed=f["t_shed"], r_c=float(f["r_c"]), mu=float(f["mu"]), rho=float(f["rho"]),
            rho_b=float(f["rho_b"]), step=int(f["step"]), ctrl=f["ctrl"],
            n_shed=int(f["n_shed"]), n_removed=int(f["n_removed"]), path=path,
        )


#: Every key of a snapshot file and its number of dimensions.
_LAYOUT = {"version": 0, "t": 0, "step": 0, "theta": 0, "z0": 0, "zeta_y": 0, "Omega": 0, "U": 0,
           "V": 0, "Psi": 0, "Z": 1, "gamma": 1, "t_shed": 1, "r_c": 0, "mu": 0, "rho": 0,
           "rho_b": 0, "ctrl": 1, "n_shed": 0, "n_removed": 0}


def snapshot_dir(run_dir: str | os.PathLike) -> Path:
    """``DIR/snapshots`` (accepts that folder itself too)."""
    run_dir = Path(run_dir)
    if run_dir.name == SNAPSHOT_DIR and not (run_dir / SNAPSHOT_DIR).is_dir():
        return run_dir
    return run_dir / SNAPSHOT_DIR


def snapshot_path(run_dir: str | os.PathLike, step: int) -> Path:
    """Where the snapshot of ``step`` lives."""
    return snapshot_dir(run_dir) / f"{_PREFIX}{step:09d}.npz"


def snapshot_steps(every_seconds: float, dt: float) -> int:
    """Steps between snapshots for an interval in seconds (``0`` = off, returned as 0).

    The interval is rounded to whole steps (at least one)."""
    if not (math.isfinite(every_seconds) and every_seconds >= 0):
        raise ValueError(f"output.snapshot_every must be >= 0, got {every_seconds!r}")
    if every_seconds == 0:
        return 0
    return max(1, int(round(every_seconds / dt)))


class SnapshotRecorder:
    """Simulation step callback writing a :class:`Snapshot` every ``every_steps`` steps.

    ``recorder(sim)`` writes when ``sim.state.step`` is a multiple of ``every_steps`` (so a call
    before ``sim.run`` records t = 0); :meth:`finish` writes the final state if it is not on the
    interval. A step already written is never written twice. ``every_steps = 0`` disables it.
    ``clear_existing`` deletes the snapshot files already in ``out_dir/snapshots`` (a rerun into
    the same folder, e.g. ``--force``, must not mix in the old run's snapshots).
    """

    def __init__(self, out_dir: str | os.PathLike, every_steps: int,
                 clear_existing: bool = False):
        if isinstance(every_steps, bool) or int(every_steps) != every_steps or every_steps < 0:
            raise ValueError(f"snapshot interval must be a whole number of steps >= 0, "
                             f"got {every_steps!r}")
        self.out_dir = Path(out_dir)
        self.every_steps = int(every_steps)
        self.written: list[Path] = []
        self._last_step: int | None = None
        if clear_existing:
            for p in snapshot_files(self.out_dir):
                p.unlink()

    @classmethod
    def from_seconds(cls, out_dir: str | os.PathLike, every_seconds: float, dt: float,
                     clear_existing: bool = False) -> SnapshotRecorder:
        """A recorder for ``[output] snapshot_every`` seconds (0 = off) at time step ``dt``."""
        return cls(out_dir, snapshot_steps(every_seconds, dt), clear_existing)

    @property
    def enabled(self) -> bool:
        return self.every_steps > 0

    def __call__(self, sim: Any) -> None:
        if self.every_steps and sim.state.step % self.every_steps == 0:
            self.record(sim)

    def record(self, sim: Any) -> Path | None:
        """Write the current state now (no-op if this step was written already)."""
        step = int(sim.state.step)
        if step == self._last_step:
            return None
        path = Snapshot.from_simulation(sim).save(snapshot_path(self.out_dir, step))
        self._last_step = step
        self.written.append(path)
        return path

    def finish(self, sim: Any) -> Path | None:
        """Write the final state (call after ``sim.run``) when the recorder is enabled."""
        return self.record(sim) if self.every_steps else None


def snapshot_files(run_dir: str | os.PathLike) -> list[Path]:
    """Snapshot files of a run, in step order (temporary files of an unfinished write skipped)."""
    d = snapshot_dir(run_dir)
    if not d.is_dir():
        return []
    return sorted(p for p in d.glob(f"{_PREFIX}*.npz") if p.name[len(_PREFIX):-4].isdigit())


def snapshot_times(run_dir: str | os.PathLike) -> tuple[list[Path], np.ndarray]:
    """(files, times) without loading the wakes (reads only the ``t`` entry)."""
    files = snapshot_files(run_dir)
    times = np.empty(len(files))
    for i, p in enumerate(files):
        try:
            with np.load(p, allow_pickle=False) as d:
                times[i] = float(d["t"])
        except Exception as exc:  # noqa: BLE001 - any failure is a broken file
            raise BadFileError(p, f"cannot be read as a snapshot, it is truncated or damaged "
                                  f"({type(exc).__name__}: {exc})") from None
        if not np.isfinite(times[i]):
            raise BadFileError(p, "holds a non-finite time t")
    return files, times


def load_snapshots(run_dir: str | os.PathLike) -> list[Snapshot]:
    """Every snapshot of a run, in time order (may be large: prefer :func:`nearest`)."""
    return [Snapshot.load(p) for p in snapshot_files(run_dir)]


def nearest(run_dir: str | os.PathLike, t: float) -> Snapshot:
    """The snapshot closest in time to ``t``; raises FileNotFoundError if there is none."""
    files, times = snapshot_times(run_dir)
    if not files:
        raise FileNotFoundError(f"no snapshots in {snapshot_dir(run_dir)}")
    return Snapshot.load(files[int(np.argmin(np.abs(times - t)))])
