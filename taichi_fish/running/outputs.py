"""Streamed tables of a run: ``trajectory.csv`` and ``diagnostics.csv`` appended as it goes.

A run's rows go straight to the files (buffered, flushed at every checkpoint), so they can be
watched while the run goes and its memory does not grow with simulated time. A checkpoint
stores, for each file, the byte offset and the row count where it ends (:meth:`position`);
``resume`` truncates each file back to that point (:meth:`StreamedOutputs.reopen`) and appends
from there, so rows written after the checkpoint by a run that was killed are dropped and
written again, identically.

The bytes are exactly those :meth:`Result.save <taichi_fish.running.result.Result.save>` writes
with ``numpy.savetxt`` (``%.10g``, comma-separated, one header line, ``\\n``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..base import faults
from ..base.errors import BadFileError
from ..model.drag import DRAG_COLUMNS, DragTotals
from ..model.loads import SHED_COLUMNS
from ..model.simulation import Simulation
from .metrics import RowTotals

TRAJECTORY, DIAGNOSTICS = "trajectory.csv", "diagnostics.csv"
DIAGNOSTICS_HEADER = "t,momentum_residual"
FMT = "%.10g"


def table_columns(names: Sequence[str]) -> tuple[list[str], list[str]]:
    """Which columns of a row (``names``) go to trajectory.csv and which to diagnostics.csv:
    the residual and the shed impulses (``model.loads.SHED_COLUMNS``) are diagnostics, ``t``
    leads both; everything else is the trajectory."""
    traj = [n for n in names if n != "residual" and n not in SHED_COLUMNS]
    return traj, ["t", "residual"] + [c for c in SHED_COLUMNS if c in names]


def table_headers(traj: Sequence[str], diag: Sequence[str]) -> tuple[str, str]:
    """The header lines of the two tables (the residual is named momentum_residual there)."""
    return ",".join(traj), ",".join([DIAGNOSTICS_HEADER] + list(diag[2:]))


class OutputWriteError(OSError):
    """Writing an output file failed (e.g. the disk is full); names the file."""

    def __init__(self, path: Path, cause: OSError):
        self.path = path
        super().__init__(cause.errno, cause.strerror or str(cause), str(path))


class Table:
    """One CSV file opened for appending, with the offset and row count after every row.

    The header is written with the first row (its columns are known only then). ``_before``
    is where the file ended before its last row, for :meth:`position`.
    """

    def __init__(self, path: Path, offset: int = 0, rows: int = 0):
        self.path = path
        self.rows = rows
        try:
            self.file = open(path, "r+b" if offset else "wb")  # noqa: SIM115 - kept open
            if offset:
                self.file.truncate(offset)
                self.file.seek(offset)
        except OSError as exc:
            raise OutputWriteError(path, exc) from exc
        self.offset = offset
        self._before = (offset, rows)

    def write(self, header: str, row: Sequence[float]) -> None:
        self.write_rows(header, [row])

    def write_rows(self, header: str, rows: Sequence[Sequence[float]]) -> None:
        """Append ``rows`` (each ``%.10g``, comma-separated) in one write; ``_before`` is then
        where the file ended before the last of them."""
        if not rows:
            return
        fmt = ",".join([FMT] * len(rows[0]))
        lines = [fmt % tuple(row) for row in rows]
        last = (lines.pop() + "\n").encode("ascii")
        head = ((f"{header}\n" if self.offset == 0 else "")
                + "".join(line + "\n" for line in lines)).encode("ascii")
        try:
            self.file.write(head + last)
        except OSError as exc:
            raise OutputWriteError(self.path, exc) from exc
        self._before = (self.offset + len(head), self.rows + len(rows) - 1)
        self.offset += len(head) + len(last)
        self.rows += len(rows)

    def flush(self) -> None:
        try:
            faults.point("table", self.path)
            self.file.flush()
        except OSError as exc:
            raise OutputWriteError(self.path, exc) from exc

    def close(self) -> None:
        try:
            self.file.close()
        except OSError as exc:
            raise OutputWriteError(self.path, exc) from exc


class StreamedOutputs:
    """``trajectory.csv`` and ``diagnostics.csv`` of run directory ``out``, written from the
    rows a :class:`Simulation` records (:meth:`drain` moves them from ``sim.rows`` to the files).

    Keeps only the last row (full precision) for the run's summary."""

    def __init__(self, out: str | os.PathLike, positions: dict[str, Any] | None = None):
        out = Path(out)
        pos = positions or {}
        self.tables = {name: Table(out / name, *pos.get(name, (0, 0))) for name in (TRAJECTORY, DIAGNOSTICS)}
        self.last_row: list[float] | None = None
        self.last_t: float | None = pos.get("last_row_t")
        self._last_t_before = self.last_t
        # summary.json's sums over the rows, kept as they are written (see metrics.RowTotals);
        # made at the first drain, which knows the columns
        self.totals: RowTotals | None = None
        self._totals_state: dict[str, Any] | None = pos.get("totals")
        self._totals_before = self._totals_state
        # summary.json's drag_work (model.drag.DragTotals; a run with drag), kept the same way
        self.drag_totals: DragTotals | None = None
        self._drag_state: dict[str, Any] | None = pos.get("drag_totals")
        self._drag_before = self._drag_state

    @classmethod
    def reopen(cls, out: str | os.PathLike, positions: dict[str, Any]) -> StreamedOutputs:
        """Continue the files of ``out`` from a checkpoint's :meth:`position` (truncating them
        there); :class:`BadFileError` if a file no longer holds what the checkpoint says."""
        out = Path(out)
        for name in (TRAJECTORY, DIAGNOSTICS):
            offset, rows = positions[name]
            check_table(out / name, int(offset), int(rows))
        return cls(out, positions)

    def drain(self, sim: Simulation) -> None:
        """Append the rows ``sim`` recorded since the last call and drop them from memory.

        The columns are split as :meth:`Result.save <taichi_fish.running.result.Result.save>`
        splits them: the shed impulses (``model.loads.SHED_COLUMNS``) and the residual go to
        diagnostics.csv, everything else to trajectory.csv."""
        if not sim.rows:
            return
        names = sim.row_columns()
        self.totals_for(sim)
        traj_cols, diag_cols = table_columns(names)
        traj_ix, diag_ix = ([names.index(c) for c in cols] for cols in (traj_cols, diag_cols))
        traj_header, diag_header = table_headers(traj_cols, diag_cols)
        rows = [[float(v) for v in row] for row in sim.rows]
        # one write per table and drain; the sums row by row (the state before the last row is
        # what a checkpoint at that row's instant keeps, see position)
        self.tables[TRAJECTORY].write_rows(traj_header, [[row[i] for i in traj_ix] for row in rows])
        self.tables[DIAGNOSTICS].write_rows(diag_header, [[row[i] for i in diag_ix] for row in rows])
        totals, drag = self.totals, self.drag_totals
        for row in rows[:-1]:
            totals.add(row)
            if drag is not None:
                drag.add(row)
        last = rows[-1]
        self._last_t_before = rows[-2][0] if len(rows) > 1 else self.last_t
        self.last_t = last[0]
        self._totals_before = totals.state()
        totals.add(last)
        if drag is not None:
            self._drag_before = drag.state()
            drag.add(last)
        self.last_row = last
        sim.rows.clear()

    def totals_for(self, sim: Simulation) -> RowTotals:
        """The row sums (made on first use, with ``sim``'s columns; a resumed run's continue
        from the checkpoint's)."""
        if self.totals is None:
            names = sim.row_columns()
            foil = sim.config["foil"]
            self.totals = RowTotals(names, foil["r_c"], foil["mu"])
            if self._totals_state:
                self.totals.restore(self._totals_state)
            self.drag_totals = DragTotals.for_columns(names)
            if self.drag_totals is not None and self._drag_state:
                self.drag_totals.restore(self._drag_state)
        return self.totals

    def flush(self) -> None:
        for table in self.tables.values():
            table.flush()

    def position(self, t_now: float, dt: float) -> dict[str, Any]:
        """Where each file ends for a checkpoint at ``t_now`` (flush first).

        A row at ``t_now`` itself is left out: it is the final record of a run that stopped
        there, and the continued run records that instant again exactly as an uninterrupted
        run would (only the last row can be that late: rows are at distinct steps <= t_now).
        """
        late = self._late(t_now, dt)
        out: dict[str, Any] = {}
        for name, table in self.tables.items():
            out[name] = list(table._before) if late else [table.offset, table.rows]
        out["last_row_t"] = self._last_t_before if late else self.last_t
        out["totals"] = self._totals_before if late else (self.totals.state() if self.totals else None)
        drag = self.drag_totals
        out["drag_totals"] = self._drag_before if late else (drag.state() if drag else self._drag_state)
        return out

    def late_rows(self, t_now: float, dt: float) -> list[list[float]]:
        """The row at ``t_now`` that :meth:`position` leaves out (none or one): the continued run
        records it again."""
        return [self.last_row] if self._late(t_now, dt) and self.last_row is not None else []

    def _late(self, t_now: float, dt: float) -> bool:
        """Whether the last row written is at the instant ``t_now`` itself."""
        return self.last_t is not None and self.last_t >= t_now - 0.5 * dt

    def last_trajectory(self, names: Sequence[str]) -> dict[str, np.ndarray]:
        """The last row as one-element columns named ``names`` (the Simulation row layout)."""
        row = self.last_row or []
        return {name: np.array(row[i:i + 1], dtype=np.float64) for i, name in enumerate(names)}

    def close(self, quiet: bool = False) -> None:
        """Flush and close both files; ``quiet``: ignore a failure (another error is on its way)."""
        for table in self.tables.values():
            try:
                table.close()
            except OSError:
                if not quiet:
                    raise


def check_table(path: Path, offset: int, rows: int) -> None:
    """A streamed file must hold at least ``offset`` bytes, with ``rows`` + 1 lines (header and
    rows) in them, the last one complete; otherwise it is not the file the checkpoint saw."""
    if offset == 0:
        return
    if not path.is_file():
        raise BadFileError(path, "is missing; the checkpoint expects its first "
                                 f"{rows} rows ({offset} bytes), so the run cannot be resumed")
    size = path.stat().st_size
    if size < offset:
        raise BadFileError(path, f"holds {size} bytes but the checkpoint expects at least {offset}: "
                                 "it was cut short or replaced, so the run cannot be resumed")
    lines, last = 0, b""
    with open(path, "rb") as f:
        left = offset
        while left:
            chunk = f.read(min(left, 1 << 20))
            if not chunk:
                break
            lines += chunk.count(b"\n")
            last = chunk[-1:]
            left -= len(chunk)
    if lines != rows + 1 or last != b"\n":
        raise BadFileError(path, f"its first {offset} bytes hold {lines} lines, the checkpoint expects "
                                 f"{rows + 1} (header and {rows} rows): it was edited or replaced, so "
                                 "the run cannot be resumed")


def read_path(out: str | os.PathLike, loads: bool = False) -> dict[str, np.ndarray]:
    """Columns t, x, y, theta, zeta_y (and with ``loads`` Fx, Fy, torque, power, and the drag's
    columns if the run has them; and a waypoint mission's ``waypoint``) of ``out/trajectory.csv``,
    by header name, for the final plots."""
    path = Path(out) / TRAJECTORY
    with open(path) as f:
        header = f.readline().strip().split(",")
    names = ["t", "x", "y", "theta", "zeta_y"] + (["Fx", "Fy", "torque", "power"] if loads else [])
    if loads and "drag_x" in header:
        names += list(DRAG_COLUMNS)
    if "waypoint" in header:
        names.append("waypoint")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2,
                      usecols=[header.index(n) for n in names])
    return {name: data[:, i] for i, name in enumerate(names)}
