"""Progress bars on stderr, all on tqdm: a run's (simulated time, vortex count, steps per second)
and any count of items (frames of an animation, runs of a sweep) through :func:`bar`."""

from __future__ import annotations

import sys
from typing import Any, TextIO

from tqdm import tqdm


def bar(total: float, desc: str = "", unit: str = "it", stream: TextIO | None = None,
        **kw: Any) -> tqdm:
    """A tqdm bar with the package's conventions: stderr, sparse updates when not a terminal."""
    stream = stream or sys.stderr
    tty = getattr(stream, "isatty", lambda: False)()
    kw.setdefault("mininterval", 0.2 if tty else 5.0)
    return tqdm(total=total, desc=desc, unit=unit, file=stream, dynamic_ncols=tty, **kw)


class ProgressBar:
    """Progress of a run toward ``t_end`` (or of ``label`` toward a count): ``update(t, N, steps)``.

    Shows the simulated time, the vortex count N, the stepping rate in ``unit`` and tqdm's
    elapsed time and ETA.
    """

    def __init__(self, t_end: float, stream: TextIO | None = None, min_interval: float = 0.2,
                 width: int = 30, label: str = "t", unit: str = "steps/s"):
        self.label = label
        self.unit = unit
        self.t_end = t_end
        self.steps0: int | None = None
        fmt = ("{desc} {percentage:3.0f}%|{bar:" + str(width)
               + "}| {n:.3f}/{total:g} [{elapsed}<{remaining}{postfix}]")
        if label != "t":
            fmt = fmt.replace("{n:.3f}", "{n:g}")
        self.tqdm = bar(t_end, desc=f"{label}:", stream=stream, bar_format=fmt)
        tty = getattr(stream or sys.stderr, "isatty", lambda: False)()
        self.min_interval = min_interval if tty else 5.0
        self.last = -1e9

    def update(self, t: float, n_vortices: int, steps: int, force: bool = False) -> None:
        if self.steps0 is None:
            self.steps0 = steps
        elapsed = self.tqdm.format_dict["elapsed"]
        rate = (steps - self.steps0) / max(elapsed, 1e-9)
        self.tqdm.n = min(t, self.t_end) if self.t_end > 0 else t
        self.tqdm.set_postfix_str(f"N = {n_vortices}, {rate:.0f} {self.unit}", refresh=False)
        if force or elapsed - self.last >= self.min_interval:
            self.last = elapsed
            self.tqdm.refresh()

    def close(self) -> None:
        self.tqdm.close()
