"""Test-only fault injection at named points of a run: a hard kill or a full disk on demand.

The environment variable ``TAICHI_FISH_FAULT`` holds ``point:n:action`` items separated by
commas: the ``n``-th time the run reaches ``point`` (1-based), ``action`` happens there:

* ``kill``: SIGKILL this process (no handler, no cleanup runs: a power cut, the OOM killer);
* ``enospc``: raise ``OSError(ENOSPC)``, as a write to a full disk does.

Points: ``step`` (inside a time step, after its RK4 stages and before it is accepted),
``checkpoint`` (inside a checkpoint write, the temporary file half-written), ``snapshot``
(inside a snapshot write, the temporary file written but not yet renamed) and ``table``
(flushing ``trajectory.csv`` / ``diagnostics.csv`` at a checkpoint, before the bytes reach
the file). Unset (the normal case)
each point costs one dictionary lookup. Used by the durability tests; never set it otherwise.
"""

from __future__ import annotations

import errno
import os
import signal

ENV = "TAICHI_FISH_FAULT"

_spec: str | None = None
_counts: dict[str, int] = {}
_plan: dict[str, tuple[int, str]] = {}


def _parse(spec: str) -> dict[str, tuple[int, str]]:
    plan = {}
    for item in filter(None, (s.strip() for s in spec.split(","))):
        point, n, action = item.split(":")
        if action not in ("kill", "enospc"):
            raise ValueError(f"{ENV}: unknown action {action!r} in {item!r} (kill | enospc)")
        plan[point] = (int(n), action)
    return plan


def point(name: str, path: object = None) -> None:
    """Reached point ``name`` (``path``: the file being written, for the error message)."""
    global _spec, _plan
    spec = os.environ.get(ENV)
    if not spec:
        return
    if spec != _spec:  # a new plan (tests change it between runs in one process)
        _spec, _plan = spec, _parse(spec)
        _counts.clear()
    if name not in _plan:
        return
    _counts[name] = _counts.get(name, 0) + 1
    n, action = _plan[name]
    if _counts[name] != n:
        return
    if action == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), None if path is None else str(path))


def reset() -> None:
    """Forget the counts (tests that set the same plan twice in one process)."""
    global _spec
    _spec = None
    _counts.clear()
