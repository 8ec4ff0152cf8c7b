"""Names shared by a sweep's client (:mod:`.sweep`) and its workers (:mod:`.sweep_worker`).

Kept apart so that the worker depends on these names only, not on the client module.
"""

from __future__ import annotations

#: Files every finished run directory holds; summary.json is written last.
RUN_FILES = ("trajectory.csv", "wake.npz", "config.toml", "summary.json")
