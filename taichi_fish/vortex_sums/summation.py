"""Cauchy and log-potential sums over point vortices: direct or fast (FMM), chosen by size.

Public API
----------
``cauchy_sum(targets, sources, weights, method="auto", tol=1e-10)``
    S_i = sum_j w_j / (t_i - s_j); a source exactly coinciding with a target is skipped (so
    ``targets is sources`` gives the self-excluded sum).
``log_abs_sum(targets, sources, weights, method="auto", tol=1e-10)``
    G_i = sum_j w_j log|t_i - s_j| (complex weights times the real log), coincidences skipped.
    This is the branch-free part of sum w log(t - s): with w = i*gamma the stream function is
    Im sum w log(t - s) = sum gamma log|t - s| = Im G. The imaginary part of the complex log sum
    depends on branch cuts and has no fast version.
``calibrate_crossover(tol=1e-10, ...)``
    Times direct against fast on this machine and caches the crossover size.
``make_cauchy_sum(method, tol)``
    The validated ``(targets, sources, weights) -> S`` callable that ``Dynamics`` plugs in.

Accuracy (``tol``)
------------------
The fast method guarantees, per target and up to round-off,

    |S_fast(t_i) - S(t_i)| <= tol * sum_j |w_j| / |t_i - s_j|      (Cauchy sum)
    |G_fast(t_i) - G(t_i)| <= tol * sum_j |w_j|                    (log sum)

i.e. the error is relative to the sum of the absolute values of the terms, which is what a
truncated expansion controls (it is scale-free and can be stated per target). Without heavy
cancellation this is also the relative error; the tests check it against direct summation.
Round-off of the direct sum itself is ~1e-16 times the same quantity, so tol below ~1e-14 is
not meaningful.

The bound is rigorous: with the separation test r_A + r_B < THETA |c_A - c_B| every source in a
far cell contributes an error <= |w| THETA^(p+1) (1 + THETA) / ((1 - THETA) |t - s|), and
:func:`expansion_order` picks the smallest p for which that is <= tol (p = 34 for 1e-10; p is
capped at ``P_MAX`` = 64, i.e. tol ~ 1e-19, below round-off anyway). Being a worst case, the
measured errors are typically 2-4 decades below tol.

``method="auto"`` uses the fast method when n_t * n_s > n_x * (n_t + n_s) / 2, where n_x is the
measured crossover for n_t = n_s (direct costs ~ n_t n_s, fast ~ n_t + n_s).
"""

from __future__ import annotations

import json
import math
import numbers
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..base import backend
from ..base.arrays import as_vec2, from_vec2
from .pair_terms import COUNTS

METHODS = ("auto", "direct", "fast")

#: Separation parameter of the far-field test r_A + r_B < THETA |c_A - c_B|.
THETA = 0.5
#: Points per leaf of the quadtree.
LEAF_SIZE = 64
#: Two well-separated leaves are summed directly when n_A * n_B <= this times (p + 1)^2.
P2P_FACTOR = 0.5

#: Used by ``auto`` when no measurement exists and none can be made (a conservative guess).
FALLBACK_CROSSOVER = 4000
#: Below this many pair interactions ``auto`` goes direct without measuring anything.
_ALWAYS_DIRECT_PAIRS = 1_000_000

_crossover_memo: dict[str, int] = {}


# --------------------------------------------------------------------------------------------
# argument handling


def _check_method_tol(method: str, tol: float) -> None:
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is not one of {', '.join(METHODS)}")
    if not (isinstance(tol, numbers.Real) and 0.0 < float(tol) < 1.0):
        raise ValueError(f"tol = {tol!r} must be a number in (0, 1)")


def _as_points(name: str, a: np.ndarray) -> np.ndarray:
    z = np.asarray(a)
    if z.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array of complex numbers, got shape {z.shape}")
    if not (np.issubdtype(z.dtype, np.number) or z.size == 0):
        raise ValueError(f"{name} must be numeric, got dtype {z.dtype}")
    return np.ascontiguousarray(z, dtype=np.complex128)


def _prepare(
    targets: np.ndarray, sources: np.ndarray, weights: np.ndarray, method: str, tol: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    _check_method_tol(method, tol)
    same = targets is sources
    t = _as_points("targets", targets)
    s = t if same else _as_points("sources", sources)
    w = _as_points("weights", weights)
    if w.shape != s.shape:
        raise ValueError(f"weights has {w.shape[0]} entries but sources has {s.shape[0]}")
    return t, s, w, same


def expansion_order(tol: float, theta: float = THETA) -> int:
    """Smallest p with theta^(p+1) (1 + theta) / (1 - theta) <= tol (the per-term M2L bound)."""
    p = math.ceil(math.log(tol * (1.0 - theta) / (1.0 + theta)) / math.log(theta)) - 1
    from ..kernels.treecode import P_MAX

    return int(min(max(p, 1), P_MAX))


# --------------------------------------------------------------------------------------------
# direct


def _direct(t: np.ndarray, s: np.ndarray, w: np.ndarray, log: bool) -> np.ndarray:
    from ..kernels.cauchy import cauchy_sum_direct
    from ..kernels.treecode import log_abs_sum_direct

    out = np.zeros((t.shape[0], 2))
    if t.shape[0] == 0 or s.shape[0] == 0:
        return from_vec2(out)
    kern = log_abs_sum_direct if log else cauchy_sum_direct
    kern(as_vec2(t), as_vec2(s), as_vec2(w), out)
    COUNTS.parallel += t.shape[0] * s.shape[0]
    return from_vec2(out)


# --------------------------------------------------------------------------------------------
# fast (FMM)

_tables: dict[tuple[int, int], np.ndarray] = {}


def _table(p: int, kind: int) -> np.ndarray:
    """kind 0: binom[n, k] = C(n, k); 1: C(k+l, k) for k + l <= p; 2: C(k+l, k)/(k+l)."""
    key = (p, kind)
    if key not in _tables:
        b = np.zeros((p + 1, p + 1))
        for n in range(p + 1):
            for k in range(n + 1):
                b[n, k] = math.comb(n, k)
        if kind == 0:
            tab = b
        else:
            tab = np.zeros((p + 1, p + 1))
            for l in range(p + 1):
                for k in range(p + 1 - l):
                    c = b[k + l, k]
                    tab[l, k] = c if kind == 1 else (c / (k + l) if k + l > 0 else 0.0)
        _tables[key] = np.ascontiguousarray(tab)
    return _tables[key]


_device_tables: dict[tuple[int, int], object] = {}


def _device_table(p: int, kind: int):
    """:func:`_table` as a Taichi ndarray, uploaded once per (p, kind) (the owned layout)."""
    from ..base.arrays import device_copy

    key = (p, kind)
    if key not in _device_tables:
        _device_tables[key] = device_copy(_table(p, kind))
    return _device_tables[key]


def _i32(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int32)


#: Kernels whose estimated work (~ns) is below this run serially: a parallel launch costs
#: ~50-100 us of thread-pool wake-up, which dominates small trees.
_SERIAL_WORK = 60_000


def _serial(work: float) -> bool:
    """Serial below _SERIAL_WORK, on a CPU arch only (``base.backend.serial_below``)."""
    return work < backend.serial_below(_SERIAL_WORK)


def _launch_plan(keys: np.ndarray, cell_work: float) -> list[tuple[int, int, bool]]:
    """Split a depth-ordered cell list into kernel launches ``(lo, hi, serial)``.

    Each run of equal depth must finish before the next starts (parents need their children, or
    children their parent). A big run is one parallel launch; consecutive small runs are merged
    into one serial launch, which keeps the order and saves the per-launch overhead.
    """
    if keys.size == 0:
        return []
    cuts = np.concatenate(([0], np.flatnonzero(np.diff(keys)) + 1, [keys.size]))
    plan: list[tuple[int, int, bool]] = []
    for a, b in zip(cuts[:-1].tolist(), cuts[1:].tolist(), strict=True):
        if not _serial((b - a) * cell_work):
            plan.append((a, b, False))
        elif plan and plan[-1][2] and _serial((b - plan[-1][0]) * cell_work):
            plan[-1] = (plan[-1][0], b, True)
        else:
            plan.append((a, b, True))
    return plan


class _Timer:
    """Optional per-stage wall times (for benchmarks), off by default."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.times: dict[str, float] = {}
        self._t = time.perf_counter()

    def lap(self, name: str) -> None:
        if self.enabled:
            now = time.perf_counter()
            self.times[name] = self.times.get(name, 0.0) + now - self._t
            self._t = now


def _fast(
    t: np.ndarray,
    s: np.ndarray,
    w: np.ndarray,
    same: bool,
    tol: float,
    log: bool,
    timings: dict[str, float] | None = None,
    theta: float = THETA,
    leaf_size: int = LEAF_SIZE,
) -> np.ndarray:
    """FMM sum (Cauchy, or log|.| when ``log``); ``same``: targets are the sources (one tree).

    ``timings``, if given, receives wall seconds per stage (tree, traverse, prepare, upward,
    m2l, downward, eval).

    The tree and its interaction lists are built on the host. In the Taichi-owned layout
    (``base.backend.taichi_owned``: a GPU arch) each of their arrays goes to the device once,
    the expansions M, L and the result are device buffers that the passes chain on, and only the
    result comes back; on the CPU layout the kernels use the numpy arrays in place.
    """
    from ..base.arrays import device_copy, device_zeros
    from ..kernels import treecode as tc
    from .tree import build_tree, eval_blocks, traverse

    n_t = t.shape[0]
    if n_t == 0 or s.shape[0] == 0:
        return np.zeros(n_t, dtype=np.complex128)
    if not (np.isfinite(s).all() and (same or np.isfinite(t).all())):
        raise ValueError("fast summation needs finite targets and sources")
    tm = _Timer(timings is not None)
    p = expansion_order(tol, theta)
    p1 = p + 1
    ts = build_tree(s, leaf_size)
    tt = ts if same else build_tree(t, leaf_size)
    tm.lap("tree")
    inter = traverse(tt, ts, theta, P2P_FACTOR * p1 * p1)
    tm.lap("traverse")

    binom = _table(p, 0)
    m2l_table = _table(p, 2 if log else 1)
    mode = tc.MODE_LOG if log else tc.MODE_CAUCHY

    # Upward pass order: internal source cells grouped by depth, deepest first.
    internal = np.flatnonzero(ts.child_count > 0)
    internal = internal[np.argsort(-ts.depth[internal], kind="stable")]
    up_plan = _launch_plan(ts.depth[internal], 4.0 * p1 * p1)
    up_cells = _i32(internal)
    s_leaves = _i32(np.flatnonzero(ts.child_count == 0))
    # Downward pass order: non-root target cells grouped by depth, shallowest first.
    nonroot = np.flatnonzero(tt.depth > 0)
    nonroot = nonroot[np.argsort(tt.depth[nonroot], kind="stable")]
    down_plan = _launch_plan(tt.depth[nonroot], 1.0 * p1 * p1)
    down_cells = _i32(nonroot)
    m2l_t, m2l_ptr, m2l_s = (
        _i32(inter.m2l_targets),
        _i32(inter.m2l_ptr),
        _i32(inter.m2l_sources),
    )
    p2p_ptr = _i32(inter.p2p_ptr)
    s_pts = as_vec2(ts.points)
    t_pts = s_pts if same else as_vec2(tt.points)
    t_perm = _i32(tt.perm)
    blocks = eval_blocks(tt)
    p2p_ranges = inter.p2p_ranges
    owned = backend.taichi_owned()
    if owned:  # each array to the device once (the target tree is the source tree if same)
        up: dict[int, object] = {}

        def device(a: np.ndarray, vec2: bool = False):
            if id(a) not in up:
                up[id(a)] = device_copy(a, vec2)
            return up[id(a)]

        s_pts, t_pts = device(s_pts, True), device(t_pts, True)
        s_geo, s_topo, t_geo, t_topo = device(ts.geo), device(ts.topo), device(tt.geo), device(tt.topo)
        (s_leaves, up_cells, down_cells, m2l_t, m2l_ptr, m2l_s, p2p_ptr, t_perm, blocks,
         p2p_ranges) = (
            device(a) for a in (s_leaves, up_cells, down_cells, m2l_t, m2l_ptr, m2l_s, p2p_ptr,
                                t_perm, blocks, p2p_ranges))
        binom, m2l_table = _device_table(p, 0), _device_table(p, 2 if log else 1)
    else:
        s_geo, s_topo, t_geo, t_topo = ts.geo, ts.topo, tt.geo, tt.topo

    def zeros(shape: tuple[int, ...]):
        return device_zeros(shape, vec2=True) if owned else np.zeros(shape + (2,))
    near = inter.p2p_ranges[:, 1] - inter.p2p_ranges[:, 0]
    leaf_n = tt.end - tt.start
    near_pairs = float(np.dot(np.repeat(leaf_n, np.diff(inter.p2p_ptr)), near))
    eval_serial = _serial(0.5 * near_pairs + 4 * n_t * p1)
    tm.lap("prepare")
    n_passes = (int(np.any(w.real)) + int(np.any(w.imag))) if log else 1
    COUNTS.near += int(near_pairs) * n_passes
    COUNTS.far += int(inter.m2l_sources.size) * n_passes

    # Log sums use real weights (Re F is branch free), so complex weights take two passes.
    passes = [w.real, w.imag] if log else [w]
    result = np.zeros(n_t, dtype=np.complex128)
    for k, wk in enumerate(passes):
        if log and not np.any(wk):
            continue
        sw = as_vec2(np.ascontiguousarray(wk, dtype=np.complex128)[ts.perm])
        if owned:
            sw = device_copy(sw, True)
        M = zeros((ts.n_cells, p1))
        tc.tree_p2m(s_pts, sw, s_leaves, s_geo, s_topo, M, _serial(s.shape[0] * p1 * 2))
        for lo, hi, serial in up_plan:
            tc.tree_m2m(up_cells, lo, hi, s_geo, s_topo, binom, M, serial)
        tm.lap("upward")
        L = zeros((tt.n_cells, p1))
        if inter.m2l_targets.size:
            serial = _serial(inter.m2l_sources.size * p1 * p1)
            tc.tree_m2l(m2l_t, m2l_ptr, m2l_s, t_geo, s_geo, M, m2l_table, mode, L, serial)
        tm.lap("m2l")
        for lo, hi, serial in down_plan:
            tc.tree_l2l(down_cells, lo, hi, t_geo, t_topo, binom, L, serial)
        tm.lap("downward")
        out = zeros((n_t,))
        tc.tree_eval(
            t_pts,
            t_perm,
            blocks,
            t_geo,
            L,
            p2p_ptr,
            p2p_ranges,
            s_pts,
            sw,
            mode,
            out,
            eval_serial,
        )
        if owned:
            out = out.to_numpy()
        tm.lap("eval")
        if log:
            result += from_vec2(out).real * (1.0 if k == 0 else 1j)
        else:
            result = from_vec2(out)
    if timings is not None:
        timings.update(tm.times)
    return result


# --------------------------------------------------------------------------------------------
# crossover


def _cache_dir(cache_dir: str | os.PathLike | None) -> Path:
    if cache_dir is not None:
        return Path(cache_dir)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "taichi-fish"


def _cache_key(arch: str, tol: float) -> str:
    return f"{arch}|tol={tol:.3g}"


def _read_cache(path: Path) -> dict:
    try:
        with open(path) as f:
            data = json.load(f)
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _write_cache(path: Path, key: str, value: int) -> None:
    """Merge ``key`` into the JSON cache atomically; a read-only cache dir is not an error."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        data = _read_cache(path)
        data[key] = value
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".crossover-", suffix=".json")
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True)
        os.replace(tmp, path)
    except OSError:
        pass


def best_time(fn, budget: float, max_reps: int = 5) -> float:
    """Fastest of a few calls (the first one is a warm-up that also triggers compilation)."""
    fn()
    best = math.inf
    t_end = time.perf_counter() + budget
    for _ in range(max_reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
        if time.perf_counter() > t_end:
            break
    return best


def calibrate_crossover(
    tol: float = 1e-10,
    sizes: tuple[int, ...] = (500, 1000, 2000, 4000, 8000),
    cache_dir: str | os.PathLike | None = None,
    force: bool = False,
    seed: int = 0,
) -> int:
    """Measure the N (targets = sources) above which the fast method beats direct, and cache it.

    Both methods are timed on a uniform random cloud at each of ``sizes`` (best of a few runs);
    the crossover is the geometric interpolation of the first sign change of
    log(t_direct / t_fast). If fast never wins, twice the largest size is returned; if it always
    wins, the smallest size. The result is stored in ``<cache_dir>/crossover.json`` (default
    ``~/.cache/taichi-fish``, honouring ``XDG_CACHE_HOME``) under a key of arch and tol, and is
    returned from there on later calls unless ``force``. Takes about a second.
    """
    _check_method_tol("fast", tol)
    arch = backend.ensure()
    key = _cache_key(arch, tol)
    path = _cache_dir(cache_dir) / "crossover.json"
    memo_key = f"{path}|{key}"
    if not force:
        cached = _read_cache(path).get(key)
        if isinstance(cached, int) and cached > 0:
            return cached
        if memo_key in _crossover_memo:  # measured before but the cache was not writable
            return _crossover_memo[memo_key]
    rng = np.random.default_rng(seed)
    ratios = []
    for n in sorted(sizes):
        z = rng.random(n) + 1j * rng.random(n)
        w = rng.standard_normal(n) + 1j * rng.standard_normal(n)
        td = best_time(lambda z=z, w=w: _direct(z, z, w, False), 0.15)
        tf = best_time(lambda z=z, w=w: _fast(z, z, w, True, tol, False), 0.15)
        ratios.append((n, td / tf))
    n_x = None
    for (n0, r0), (n1, r1) in zip(ratios[:-1], ratios[1:], strict=True):
        if r0 < 1.0 <= r1:
            # log-log interpolation of the ratio between the bracketing sizes
            f = -math.log(r0) / (math.log(r1) - math.log(r0))
            n_x = int(round(n0 * (n1 / n0) ** f))
            break
    if n_x is None:
        n_x = ratios[0][0] if ratios[0][1] >= 1.0 else 2 * ratios[-1][0]
    _crossover_memo[memo_key] = n_x
    _write_cache(path, key, n_x)
    return n_x


def _crossover_or_fallback(tol: float) -> int:
    """The cached (or newly measured) crossover; FALLBACK_CROSSOVER if measuring fails."""
    try:
        return calibrate_crossover(tol)
    except Exception:  # measuring must never break a simulation step
        return FALLBACK_CROSSOVER


def _use_fast(n_t: int, n_s: int, tol: float, crossover: int | None) -> bool:
    pairs = n_t * n_s
    if crossover is None:
        if pairs <= _ALWAYS_DIRECT_PAIRS:
            return False
        crossover = _crossover_or_fallback(tol)
    return pairs > 0.5 * crossover * (n_t + n_s)


# --------------------------------------------------------------------------------------------
# public sums


def cauchy_sum(
    targets: np.ndarray,
    sources: np.ndarray,
    weights: np.ndarray,
    method: str = "auto",
    tol: float = 1e-10,
    crossover: int | None = None,
) -> np.ndarray:
    """S_i = sum_j weights_j / (targets_i - sources_j) as complex128, coincident pairs skipped.

    ``method``: "direct" (exact O(n_t n_s) kernel), "fast" (FMM, error <= tol * sum_j |w_j| /
    |t_i - s_j| per target) or "auto" (direct below the measured crossover, see
    :func:`calibrate_crossover`; ``crossover`` overrides the measurement). Pass the same array
    as ``targets`` and ``sources`` for the self-excluded sum (one tree is built then).
    """
    return _dispatch(targets, sources, weights, method, tol, crossover, log=False)


def log_abs_sum(
    targets: np.ndarray,
    sources: np.ndarray,
    weights: np.ndarray,
    method: str = "auto",
    tol: float = 1e-10,
    crossover: int | None = None,
) -> np.ndarray:
    """G_i = sum_j weights_j * log|targets_i - sources_j| as complex128, coincident pairs skipped.

    Same methods as :func:`cauchy_sum`; the fast error is <= tol * sum_j |w_j| per target. Complex
    weights with both parts non-zero cost two fast passes (one per part).
    """
    return _dispatch(targets, sources, weights, method, tol, crossover, log=True)


def _dispatch(targets, sources, weights, method: str, tol: float, crossover: int | None,
              log: bool) -> np.ndarray:
    """Shared body of :func:`cauchy_sum` and :func:`log_abs_sum`.

    For the log sum the Cauchy crossover is used as is: the log kernels cost about the same per
    term (the direct one pays a log per pair, the fast one up to two real-weight passes).
    """
    t, s, w, same = _prepare(targets, sources, weights, method, tol)
    backend.ensure()
    if method == "auto":
        method = "fast" if _use_fast(t.shape[0], s.shape[0], tol, crossover) else "direct"
    if method == "direct":
        return _direct(t, s, w, log=log)
    same = same or (t.shape == s.shape and np.array_equal(t, s))
    return _fast(t, s, w, same, float(tol), log=log)


def make_cauchy_sum(
    method: str = "auto", tol: float = 1e-10
) -> Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """A validated ``(targets, sources, weights) -> sum`` callable for ``Dynamics(cauchy_sum=)``.

    ``method`` and ``tol`` are checked here, once, so a bad configuration fails at start-up. The
    callable's ``uses_fast(n_t, n_s)`` says whether a sum of that size takes the fast method
    ("auto": above the crossover), so that a caller with a direct kernel of its own (the
    simulation's fused vortex-and-image kernel) uses that one where this would sum directly.
    Under "auto" the callable keeps the crossover it first reads (:func:`calibrate_crossover`),
    so a run decides by one value.
    """
    _check_method_tol(method, tol)
    tol = float(tol)
    # "auto": the crossover, read from its cache (or measured) once, at the first sum too large
    # to be direct regardless, and then kept: reading the cache costs ~80 us, every evaluation
    crossover: list[int] = []

    def resolved(n_t: int, n_s: int) -> int | None:
        if method != "auto" or n_t * n_s <= _ALWAYS_DIRECT_PAIRS:
            return None  # _use_fast decides a small sum without one
        if not crossover:
            crossover.append(_crossover_or_fallback(tol))
        return crossover[0]

    def summed(targets: np.ndarray, sources: np.ndarray, weights: np.ndarray) -> np.ndarray:
        return cauchy_sum(targets, sources, weights, method=method, tol=tol,
                          crossover=resolved(len(targets), len(sources)))

    def uses_fast(n_t: int, n_s: int) -> bool:
        if method == "auto":
            return _use_fast(n_t, n_s, tol, resolved(n_t, n_s))
        return method == "fast"

    summed.__doc__ = f"cauchy_sum(..., method={method!r}, tol={tol:g})"
    summed.uses_fast = uses_fast
    return summed
