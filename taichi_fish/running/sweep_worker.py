"""The worker side of a sweep: set up a Dask worker process, run one config, return its files.

Imported by Dask workers (and lazily by :mod:`sweep`), so ``import taichi_fish`` does not
load Dask.
"""

from __future__ import annotations

import copy
import json
import os
import signal
import tempfile
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from .run_files import RUN_FILES


class TaichiWorker(WorkerPlugin):
    """Sets each worker process's Taichi CPU thread count before its first run starts Taichi.

    ``threads``: the count for every worker; ``None``: this host's cores divided by the
    threads of the sweep's workers on it (``per_host``, seen when the sweep started).
    ``ignore_sigint``: the workers of the sweep's own local cluster leave Ctrl-C to the client.
    """

    name = "taichi-fish"

    def __init__(self, threads: int | None = None, per_host: Mapping[str, int] | None = None,
                 ignore_sigint: bool = False):
        self.threads = threads
        self.per_host = dict(per_host or {})
        self.ignore_sigint = ignore_sigint

    def setup(self, worker: Any) -> None:
        from distributed.comm import get_address_host

        from ..base import backend

        threads = self.threads
        if threads is None:
            host = get_address_host(worker.address)
            threads = max(1, (os.cpu_count() or 1) // max(1, self.per_host.get(host, worker.state.nthreads)))
        backend.limit_cpu_threads(threads)
        if self.ignore_sigint and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def run_on_worker(cfg: Mapping[str, Any], everything: bool = False) -> dict[str, Any]:
    """Run one config with the runner of ``taichi-fish run`` and return its files as bytes.

    Returns ``{"status", "error", "files"}``; status is complete, fault (a numerical fault:
    partial outputs) or failed (it raised: no outputs). ``everything``: also the snapshots,
    checkpoint, diagnostics, meta.json and trajectory.png.
    """
    import traceback

    from .runner import EXIT_FAULT, EXIT_OK, build, execute

    with tempfile.TemporaryDirectory(prefix="taichi-fish-run-") as tmp:
        out = Path(tmp)
        try:
            sim = build(copy.deepcopy(dict(cfg)))
            code = execute(sim, out, progress=False, plot=everything)
        except Exception as exc:  # a run that raises fails alone; the sweep goes on
            tb = traceback.format_exc(limit=-3)
            return {"status": "failed", "error": f"{type(exc).__name__}: {exc}", "traceback": tb,
                    "files": {}}
        meta = json.loads((out / "meta.json").read_text())
        status = {EXIT_OK: "complete", EXIT_FAULT: "fault"}.get(code, "failed")
        names = [p for p in out.rglob("*") if p.is_file()] if everything else [out / n for n in RUN_FILES]
        files = {str(p.relative_to(out)): p.read_bytes() for p in names if p.is_file()}
        return {"status": status, "error": meta.get("message", "") if status != "complete" else "",
                "files": files}
