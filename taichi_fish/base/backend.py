"""The one place Taichi is initialised, and the one place its start-up output is silenced.

Every entry point (``Simulation``, the CLI, benchmarks, tests) calls :func:`init` before the
first kernel launch. Taichi is started once per process with f64 as the default float type and
the offline cache on, so kernels compiled in one run load from disk in the next; the memos of
``base.frontend`` spare the Python front-end that Taichi runs before it reads that cache its
repeated work.

Taichi 1.7 prints two lines of its own to stdout: a version banner when ``taichi._lib.utils``
is first imported (skipped when the environment variable ``ENABLE_TAICHI_HEADER_PRINT`` is
false) and ``[Taichi] Starting on arch=...`` from ``ti.init`` (a plain ``print``). Importing this
module sets that variable (unless the user set it), and this package's ``__init__`` imports the
base layer before anything that imports taichi, so the banner never appears; :func:`init`
swallows the second line. Taichi itself is imported only when :func:`init` or :func:`version`
is called, so commands such as ``taichi-fish --help`` never load it. The version goes into
``meta.json`` instead (:func:`version`).
"""

from __future__ import annotations

import contextlib
import io
import os

# Before any `import taichi` in this process (see the module docstring).
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")

#: Arch names accepted in ``[run] arch``; each maps to a ``ti.<name>`` constant.
ARCHS = ("cpu", "cuda", "vulkan", "metal", "opengl", "gpu", "x64", "arm64", "amdgpu")
#: The archs whose kernels run on this machine's cores (numpy arrays used in place).
CPU_ARCHS = ("cpu", "x64", "arm64")

_current_arch: str | None = None
_cpu_threads: int | None = None  # see limit_cpu_threads


def limit_cpu_threads(n: int | None) -> None:
    """Cap Taichi's CPU threads for this process when Taichi starts (a sweep worker calls this)."""
    global _cpu_threads
    _cpu_threads = int(n) if n else None


def init(arch: str = "cpu", cpu_threads: int | None = None) -> str:
    """Initialise Taichi once with ``arch`` (f64 default, offline cache on), silently.

    ``cpu_threads`` caps Taichi's CPU thread pool (None: Taichi's default, every core); a sweep
    sets it in each worker process so that workers x threads does not oversubscribe the cores.
    It only matters on the first call, which starts Taichi.

    Calling again with the same arch is a no-op; asking for a different arch after Taichi has
    started raises, because Taichi cannot switch backends without dropping every field.
    Returns the arch name in use.
    """
    global _current_arch
    if arch not in ARCHS:
        raise ValueError(f"[run] arch = {arch!r} is not a Taichi arch; allowed: {', '.join(ARCHS)}")
    if _current_arch is not None:
        if arch != _current_arch:
            raise RuntimeError(
                f"Taichi already runs on arch {_current_arch!r} in this process; "
                f"cannot switch to {arch!r} (start a new process)"
            )
        return _current_arch
    cpu_threads = cpu_threads or _cpu_threads
    extra = {"cpu_max_num_threads": int(cpu_threads)} if cpu_threads else {}
    import taichi as ti

    from . import frontend

    _clear_stale_cache_lock(ti)
    frontend.install()  # the front-end's repeated source lookups, done once (base/frontend.py)

    # ti.init prints "[Taichi] Starting on arch=..." with print(); warnings still reach stderr
    # through Taichi's logger (log_level WARN).
    with contextlib.redirect_stdout(io.StringIO()):
        ti.init(
            arch=getattr(ti, arch),
            default_fp=ti.f64,
            default_ip=ti.i32,
            offline_cache=True,
            log_level=ti.WARN,
            **extra,
        )
    _current_arch = arch
    if arch in CPU_ARCHS:
        _single_threaded_blas()
    return arch


_blas_limit = None  # the threadpoolctl limiter, kept for the life of the process


def _single_threaded_blas() -> None:
    """Run numpy's BLAS (OpenBLAS, MKL, ...) on one thread while Taichi's CPU pool owns the cores.

    Both pools busy-wait between jobs: a small matrix product of the host code (the loads'
    pole sums, a few hundred by a hundred) that wakes a BLAS thread while Taichi's threads spin
    waits for the scheduler, ~1-5 ms instead of ~20 us on a 2-core machine. Results do not change
    (BLAS splits its work by output blocks, not along the summed index). threadpoolctl is the
    standard tool for this (numpy has no API of its own); without it nothing is limited.
    """
    global _blas_limit
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; only a broken install lacks it
        return
    _blas_limit = threadpool_limits(limits=1, user_api="blas")


#: A cache lock older than this is stale: Taichi holds it only while it reads or writes the
#: offline cache (well under a second).
STALE_LOCK_S = 60.0


def _clear_stale_cache_lock(ti) -> None:
    """Remove a ``ticache.lock`` that a killed process left behind.

    Taichi creates the lock exclusively and, when it exists, gives up with a warning instead of
    reading or writing the cache: one process killed (SIGKILL, out of memory) while it held the
    lock would otherwise switch the offline cache off for every later run on the machine.
    """
    import contextlib
    import time
    from pathlib import Path

    try:
        cache = (os.environ.get("TI_OFFLINE_CACHE_FILE_PATH")
                 or ti.lang.impl.default_cfg().offline_cache_file_path)
        lock = Path(cache) / "ticache.lock"
        if time.time() - lock.stat().st_mtime > STALE_LOCK_S:
            with contextlib.suppress(FileNotFoundError):
                lock.unlink()
    except (OSError, AttributeError):  # no lock (the usual case), or another Taichi layout
        pass


def current_arch() -> str | None:
    """The arch Taichi was started with, or ``None`` before :func:`init`."""
    return _current_arch


def ensure() -> str:
    """The arch in use, starting Taichi on the CPU first if nothing has started it (library
    calls outside a run, e.g. ``loads.pressure_loads`` or ``vortex_sums.cauchy_sum``)."""
    return _current_arch if _current_arch is not None else init("cpu")


def serial_loops() -> bool:
    """Whether the kernels' small loops may run serially (their compile-time ``serial``): on a
    CPU arch a parallel launch wakes the thread pool (~0.1 ms), more than a small loop costs;
    on a GPU a serial loop runs on one GPU thread, slower than any launch, so never there. The
    results are the same either way (every such loop writes disjoint outputs or reduces
    exactly)."""
    return ensure() in CPU_ARCHS


def serial_below(limit: float) -> float:
    """The size below which a kernel's loop runs serially: ``limit`` where loops may
    (:func:`serial_loops`), 0 (never) elsewhere."""
    return limit if serial_loops() else 0


#: Where the kernels' buffers live (``taichi_fish.model.buffers``): None: by arch (Taichi
#: ndarrays off the CPU, numpy arrays used in place on it); True / False: forced (tests run the
#: GPU layout on the CPU this way, and ``benchmarks/gpu.py --owned``).
TAICHI_OWNED: bool | None = None


def taichi_owned() -> bool:
    """Whether buffers made now are Taichi ndarrays (see :data:`TAICHI_OWNED`)."""
    if TAICHI_OWNED is not None:
        return TAICHI_OWNED
    return ensure() not in CPU_ARCHS


def version() -> str:
    """Taichi's version, e.g. ``"1.7.4"`` (from the installed package's metadata: no import)."""
    from importlib import metadata

    try:
        return metadata.version("taichi")
    except metadata.PackageNotFoundError:  # pragma: no cover - taichi not installed as a dist
        import taichi as ti

        return ".".join(map(str, ti.__version__))
