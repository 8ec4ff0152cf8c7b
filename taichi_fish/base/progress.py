"""A dependency-free progress bar on stderr: simulated time, vortex count, steps per second."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class ProgressBar:
    def __init__(self, t_end: float, stream: TextIO | None = None, min_interval: float = 0.2,
                 width: int = 30, label: str = "t", unit: str = "steps/s"):
        self.label = label
        self.unit = unit
        self.t_end = t_end
        self.stream = stream or sys.stderr
        self.min_interval = min_interval
        self.width = width
        self.start = time.perf_counter()
        self.last = 0.0
        self.steps0: int | None = None
        self.tty = getattr(self.stream, "isatty", lambda: False)()

    def update(self, t: float, n_vortices: int, steps: int, force: bool = False) -> None:
        now = time.perf_counter()
        if self.steps0 is None:
            self.steps0 = steps
        if not force and now - self.last < (self.min_interval if self.tty else 5.0):
            return
        self.last = now
        frac = min(1.0, t / self.t_end) if self.t_end > 0 else 1.0
        fill = int(round(frac * self.width))
        rate = (steps - self.steps0) / max(now - self.start, 1e-9)
        bar = "#" * fill + "-" * (self.width - fill)
        shown = f"{t:.3f}" if self.label == "t" else f"{t:g}"
        line = (f"[{bar}] {self.label} = {shown}/{self.t_end:g}  N = {n_vortices}  "
                f"{rate:.0f} {self.unit}  {now - self.start:.0f} s")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
