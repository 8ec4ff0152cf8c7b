"""Direct and fast (FMM) Cauchy / log sums against a numpy reference."""

from __future__ import annotations

import json

import numpy as np
import pytest

from taichi_fish.model.dynamics import Dynamics
from taichi_fish.vortex_sums import summation

# --------------------------------------------------------------------------------------------
# configurations and references


def uniform(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    z = rng.random(n) + 1j * rng.random(n)
    return z, rng.standard_normal(n) + 1j * rng.standard_normal(n)


def clustered(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian clusters whose sizes span five decades, plus a few far outliers."""
    k = 6
    centres = rng.random(k) * 10 + 1j * rng.random(k) * 10
    sizes = 10.0 ** rng.uniform(-5, 0, k)
    lab = rng.integers(0, k, n)
    z = centres[lab] + sizes[lab] * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    z[:3] = [1e3, -1e3j, 500 + 500j]
    return z, rng.standard_normal(n) + 1j * rng.standard_normal(n)


def wake(n: int, rng: np.random.Generator, r: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A long noisy vortex trail outside the circle |zeta| = r plus its images r^2 / conj(zeta).

    Vortices carry w = i*gamma and images -i*gamma, as in the circle-plane velocity.
    """
    m = n // 2
    s = np.sort(rng.random(m)) * 40.0
    trail = (
        1.1 * r + s + 0.5j * np.sin(0.7 * s) + 0.05 * (rng.standard_normal(m) + 1j * rng.standard_normal(m))
    )
    zeta = np.exp(0.4j) * trail
    gamma = 0.1 * rng.standard_normal(m)
    z = np.concatenate((zeta, r * r / np.conj(zeta)))
    return z, np.concatenate((1j * gamma, -1j * gamma))


CONFIGS = {"uniform": uniform, "clustered": clustered, "wake": wake}


def reference(t: np.ndarray, s: np.ndarray, w: np.ndarray, log: bool = False):
    """Numpy broadcast sums (chunked): the value and sum_j |w_j| / |t - s_j| (or sum |w|)."""
    val = np.zeros(t.shape[0], dtype=np.complex128)
    mag = np.zeros(t.shape[0])
    for i0 in range(0, t.shape[0], 512):
        d = t[i0 : i0 + 512, None] - s[None, :]
        hit = d != 0
        ad = np.abs(np.where(hit, d, 1.0))
        if log:
            val[i0 : i0 + 512] = (np.where(hit, np.log(ad), 0.0) * w).sum(1)
        else:
            val[i0 : i0 + 512] = np.where(hit, w / np.where(hit, d, 1.0), 0.0).sum(1)
            mag[i0 : i0 + 512] = np.where(hit, np.abs(w) / ad, 0.0).sum(1)
    if log:
        mag[:] = np.abs(w).sum()
    return val, mag


def errors(approx: np.ndarray, exact: np.ndarray, mag: np.ndarray) -> tuple[float, float]:
    """(documented metric max |err| / mag, max |err| / max |exact|)."""
    err = np.abs(approx - exact)
    scaled = float(np.max(np.divide(err, mag, out=np.zeros_like(err), where=mag > 0)))
    return scaled, float(err.max() / max(np.abs(exact).max(), 1e-300))


# --------------------------------------------------------------------------------------------
# direct kernel


@pytest.mark.parametrize("name", list(CONFIGS))
def test_direct_matches_numpy(name: str) -> None:
    rng = np.random.default_rng(1)
    z, w = CONFIGS[name](1500, rng)
    ref, _ = reference(z, z, w)
    got = summation.cauchy_sum(z, z, w, method="direct")
    assert got.dtype == np.complex128
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))


def test_direct_log_matches_numpy() -> None:
    rng = np.random.default_rng(2)
    z, w = wake(1200, rng)
    ref, _ = reference(z, z, w, log=True)
    got = summation.log_abs_sum(z, z, w, method="direct")
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))


# --------------------------------------------------------------------------------------------
# fast vs reference


@pytest.mark.parametrize("tol", [1e-6, 1e-10])
@pytest.mark.parametrize("name", list(CONFIGS))
def test_fast_self_matches_reference(name: str, tol: float) -> None:
    rng = np.random.default_rng(3)
    z, w = CONFIGS[name](3000, rng)
    ref, mag = reference(z, z, w)
    got = summation.cauchy_sum(z, z, w, method="fast", tol=tol)
    scaled, rel = errors(got, ref, mag)
    assert scaled <= tol
    assert rel <= tol


@pytest.mark.parametrize("tol", [1e-6, 1e-10])
def test_fast_grid_targets(tol: float) -> None:
    """Targets distinct from the sources: a grid over the wake, some points exactly on sources."""
    rng = np.random.default_rng(4)
    z, w = wake(3000, rng)
    x, y = np.meshgrid(np.linspace(-3, 30, 41), np.linspace(-3, 12, 23))
    grid = np.concatenate(((x + 1j * y).ravel(), z[::97]))  # the tail coincides with sources
    ref, mag = reference(grid, z, w)
    got = summation.cauchy_sum(grid, z, w, method="fast", tol=tol)
    scaled, rel = errors(got, ref, mag)
    assert scaled <= tol
    assert rel <= tol
    direct = summation.cauchy_sum(grid, z, w, method="direct")
    assert errors(got, direct, mag)[0] <= tol


@pytest.mark.parametrize("tol", [1e-6, 1e-10])
def test_fast_log_matches_reference(tol: float) -> None:
    rng = np.random.default_rng(5)
    z, w = clustered(2500, rng)
    w = w.copy()
    w[::2] = 1j * w[::2].imag  # mixed: some purely imaginary, others complex
    grid = rng.random(400) * 10 + 1j * rng.random(400) * 10
    for t in (z, grid):
        ref, mag = reference(t, z, w, log=True)
        got = summation.log_abs_sum(t, z, w, method="fast", tol=tol)
        assert errors(got, ref, mag)[0] <= tol


def test_fast_large_wake_against_direct() -> None:
    """A deeper tree (2e4 points) at the default tolerance, checked on a subset of targets."""
    rng = np.random.default_rng(6)
    z, w = wake(20000, rng)
    got = summation.cauchy_sum(z, z, w, method="fast")
    idx = rng.choice(z.size, 600, replace=False)
    ref, mag = reference(z[idx], z, w)
    scaled, rel = errors(got[idx], ref, mag)
    assert scaled <= 1e-10
    assert rel <= 1e-10


# --------------------------------------------------------------------------------------------
# self-exclusion, coincident points, edge cases


def test_self_exclusion_same_and_copied_array() -> None:
    rng = np.random.default_rng(7)
    z, w = uniform(2000, rng)
    a = summation.cauchy_sum(z, z, w, method="fast")
    b = summation.cauchy_sum(z.copy(), z, w, method="fast")  # equal but not the same object
    d = summation.cauchy_sum(z, z, w, method="direct")
    assert np.all(np.isfinite(a))
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - d)) <= 1e-10 * np.max(np.abs(d))


def test_serial_and_parallel_traversal_agree(monkeypatch) -> None:
    """The one-launch serial traversal, its overflow fallback and the parallel rounds give
    identical interaction lists, hence bitwise identical sums."""
    from taichi_fish.vortex_sums import tree as tree_build

    rng = np.random.default_rng(10)
    z, w = wake(4000, rng)
    grid = rng.random(500) * 20 + 1j * rng.random(500) * 8
    serial = [summation.cauchy_sum(t, z, w, method="fast") for t in (z, grid)]
    monkeypatch.setattr(tree_build, "SERIAL_TRAVERSAL_CAP", 0)  # forces overflow + fallback
    fallback = [summation.cauchy_sum(t, z, w, method="fast") for t in (z, grid)]
    monkeypatch.setattr(tree_build, "SERIAL_TRAVERSAL_CELLS", 0)
    monkeypatch.setattr(tree_build, "SERIAL_PAIRS", 0)
    parallel = [summation.cauchy_sum(t, z, w, method="fast") for t in (z, grid)]
    for a, b, c in zip(serial, fallback, parallel, strict=True):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(a, c)


def test_numpy_traversal_rounds_equal_the_kernels(monkeypatch) -> None:
    """Off the CPU the traversal's rounds run in numpy (tree.classify / tree.expand, the tree
    being on the host) and the counting sort is numpy's stable argsort: the same interaction
    lists as the kernels', hence the same sums bit for bit."""
    from taichi_fish.base import backend
    from taichi_fish.vortex_sums import tree as tree_build

    rng = np.random.default_rng(11)
    z, w = wake(4000, rng)
    grid = rng.random(500) * 20 + 1j * rng.random(500) * 8
    ts = tree_build.build_tree(z, 32)
    kernels = tree_build.traverse(ts, ts, summation.THETA, 200.0)
    ref = [summation.cauchy_sum(t, z, w, method="fast") for t in (z, grid)]
    monkeypatch.setattr(backend, "serial_loops", lambda: False)
    host = tree_build.traverse(ts, ts, summation.THETA, 200.0)
    for name in ("m2l_targets", "m2l_ptr", "m2l_sources", "p2p_ptr", "p2p_ranges"):
        np.testing.assert_array_equal(getattr(kernels, name), getattr(host, name))
    assert kernels.m2l_sources.size and kernels.p2p_ranges.size
    got = [summation.cauchy_sum(t, z, w, method="fast") for t in (z, grid)]
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_array_equal(a, b)


def test_two_points_self_excluded() -> None:
    z = np.array([0.0, 1.0 + 0.0j])
    w = np.array([1.0 + 0.0j, 2.0j])
    for method in ("direct", "fast"):
        got = summation.cauchy_sum(z, z, w, method=method)
        np.testing.assert_allclose(got, [2.0j / (0.0 - 1.0), 1.0 / 1.0], rtol=1e-14)


def test_many_coincident_points() -> None:
    """More exact duplicates than a leaf holds: the tree must stop and P2P must skip them."""
    rng = np.random.default_rng(8)
    z, w = uniform(1500, rng)
    z[:300] = 0.25 + 0.5j
    ref, mag = reference(z, z, w)
    got = summation.cauchy_sum(z, z, w, method="fast")
    assert errors(got, ref, mag)[0] <= 1e-10


@pytest.mark.parametrize("method", ["direct", "fast", "auto"])
def test_empty_and_single(method: str) -> None:
    e = np.zeros(0, dtype=np.complex128)
    assert summation.cauchy_sum(e, e, e, method=method).shape == (0,)
    assert summation.log_abs_sum(e, e, e, method=method).shape == (0,)
    t = np.array([1.0 + 1.0j, 2.0])
    np.testing.assert_array_equal(summation.cauchy_sum(t, e, e, method=method), [0.0, 0.0])
    one = np.array([0.5 - 0.5j])
    np.testing.assert_array_equal(summation.cauchy_sum(one, one, [3.0 + 1.0j], method=method), [0])
    got = summation.cauchy_sum(t, one, np.array([2.0 + 0.0j]), method=method)
    np.testing.assert_allclose(got, 2.0 / (t - one[0]), rtol=1e-14)


# --------------------------------------------------------------------------------------------
# argument validation, auto and the crossover


@pytest.mark.parametrize("tol", [0.0, 1.0, -1e-3, 2.0, float("nan"), "1e-6"])
def test_bad_tol(tol) -> None:
    z = np.zeros(3, dtype=np.complex128)
    with pytest.raises(ValueError, match="tol"):
        summation.cauchy_sum(z, z, z, tol=tol)


def test_bad_arguments() -> None:
    z = np.arange(4, dtype=np.complex128)
    with pytest.raises(ValueError, match="method"):
        summation.cauchy_sum(z, z, z, method="fmm")
    with pytest.raises(ValueError, match="weights"):
        summation.cauchy_sum(z, z, z[:3])
    with pytest.raises(ValueError, match="1-D"):
        summation.cauchy_sum(z.reshape(2, 2), z, z)
    bad = z.copy()
    bad[1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        summation.cauchy_sum(bad, bad, z, method="fast")


def test_auto_dispatch_uses_crossover_override() -> None:
    rng = np.random.default_rng(9)
    z, w = uniform(3000, rng)
    fast = summation.cauchy_sum(z, z, w, method="fast")
    direct = summation.cauchy_sum(z, z, w, method="direct")
    np.testing.assert_array_equal(summation.cauchy_sum(z, z, w, crossover=100), fast)
    np.testing.assert_array_equal(summation.cauchy_sum(z, z, w, crossover=10**9), direct)
    # small problems go direct without measuring anything
    small = summation.cauchy_sum(z[:500], z[:500], w[:500])
    np.testing.assert_array_equal(small, summation.cauchy_sum(z[:500], z[:500], w[:500], "direct"))


def test_make_cauchy_sum_in_dynamics() -> None:
    """The callable runner.make_dynamics plugs in: N vortex targets, 2N sources (vortices then
    images); the fast path reproduces the fused direct kernel's velocities."""
    with pytest.raises(ValueError, match="method"):
        summation.make_cauchy_sum("treecode", 1e-10)
    with pytest.raises(ValueError, match="tol"):
        summation.make_cauchy_sum("fast", 0.0)
    rng = np.random.default_rng(11)
    fused, plugged = Dynamics(), Dynamics(cauchy_sum=summation.make_cauchy_sum("fast", 1e-10))
    shape = fused.system(0.3).shape
    r = shape.r_c * rng.uniform(1.05, 8.0, 1500)
    zeta = r * np.exp(1j * rng.uniform(0, 2 * np.pi, r.size))
    Z = 1j + np.exp(-0.4j) * shape.F(zeta)
    gamma = rng.normal(0, 0.3, r.size)
    a = fused.evaluate(-0.4, 1j, 0.3, 0.2, Z, gamma)
    b = plugged.evaluate(-0.4, 1j, 0.3, 0.2, Z, gamma)
    assert np.abs(a.dZ - b.dZ).max() < 1e-10 * np.abs(a.dZ).max()


def test_auto_callable_reads_its_crossover_once(monkeypatch) -> None:
    """A simulation's "auto" sum reads the crossover at its first large sum and keeps it (the
    cache's read is not paid per evaluation); small sums are decided without it, as before."""
    reads = []
    monkeypatch.setattr(summation, "calibrate_crossover", lambda tol: reads.append(tol) or 4000)
    auto = summation.make_cauchy_sum("auto", 1e-10)
    assert not auto.uses_fast(100, 200) and reads == []
    decisions = [auto.uses_fast(n, 2 * n) for n in (2000, 3000, 4000, 6000)]
    assert reads == [1e-10]
    assert decisions == [summation._use_fast(n, 2 * n, 1e-10, 4000) for n in (2000, 3000, 4000, 6000)]
    assert decisions == [False, False, True, True]
    rng = np.random.default_rng(3)
    z, w = uniform(200, rng)  # a small sum through the callable: direct, nothing read
    np.testing.assert_array_equal(auto(z, z, w), summation.cauchy_sum(z, z, w, method="direct"))
    assert reads == [1e-10]


def test_calibrate_crossover_caches(tmp_path) -> None:
    n = summation.calibrate_crossover(tol=1e-6, sizes=(200, 400, 800), cache_dir=tmp_path)
    assert isinstance(n, int) and n > 0
    data = json.loads((tmp_path / "crossover.json").read_text())
    assert list(data.values()) == [n]
    (tmp_path / "crossover.json").write_text(json.dumps({k: 1234 for k in data}))
    assert summation.calibrate_crossover(tol=1e-6, cache_dir=tmp_path) == 1234
    assert summation.calibrate_crossover(tol=1e-6, cache_dir=tmp_path / "x", force=True) > 0


def test_expansion_order_meets_bound() -> None:
    for tol in (1e-3, 1e-6, 1e-10, 1e-13):
        p = summation.expansion_order(tol)
        th = summation.THETA
        assert th ** (p + 1) * (1 + th) / (1 - th) <= tol < th**p * (1 + th) / (1 - th)
