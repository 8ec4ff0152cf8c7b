"""The recorded row's inverse FFT (kernels.fft) against numpy's, and the node counts it takes."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_fish.base import backend
from taichi_fish.model import loads
from taichi_fish.model.shape import Shape

ROWS = 2  # kernels.fft.ROWS (checked in taichi_ifft): w' and dw/dt on the nodes


def taichi_ifft(x: np.ndarray) -> np.ndarray:
    """kernels.fft.inverse_dft of the ROWS rows of ``x`` (complex, (ROWS, n))."""
    backend.ensure()
    from taichi_fish.kernels import fft

    assert x.shape[0] == fft.ROWS
    n = x.shape[1]
    turn = np.exp(2j * np.pi * np.arange(n) / n)
    unit = np.ascontiguousarray(np.stack([turn.real, turn.imag], axis=1))
    work = np.full((2,) + x.shape, np.nan, dtype=np.complex128)
    work[0] = x
    fft.inverse_dft_rows(work.view(np.float64).reshape(-1), unit, n)
    return work[1]


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8, 9, 15, 16, 25, 49, 97, 180, 192, 216, 256, 1000])
def test_inverse_dft_equals_numpys_to_rounding(n):
    """Every radix (4, 2, 3, 5 written out; 7 and 97 summed directly) and both stage parities."""
    rng = np.random.default_rng(n)
    x = rng.normal(size=(ROWS, n)) + 1j * rng.normal(size=(ROWS, n))
    want = np.fft.ifft(x, axis=-1, norm="forward")
    got = taichi_ifft(x)
    assert np.abs(got - want).max() <= 1e-14 * np.abs(want).max()


def test_inverse_dft_of_a_single_wave_is_the_nodes_exponential():
    """Wave m alone in row r gives e^{2 pi i m j / n} at node j (the layout: row after row)."""
    n = 180
    x = np.zeros((ROWS, n), dtype=np.complex128)
    x[0, 7] = 1.0
    x[1, n - 3] = 2.0j  # wave -3
    x[1, 0] = -1.5
    got = taichi_ifft(x)
    j = np.arange(n)
    assert np.allclose(got[0], np.exp(2j * np.pi * 7 * j / n), rtol=0, atol=1e-14)
    assert np.allclose(got[1], 2.0j * np.exp(-2j * np.pi * 3 * j / n) - 1.5, rtol=0, atol=1e-14)


@settings(max_examples=200, deadline=None)
@given(st.integers(min_value=1, max_value=2 * loads.MAX_NODES))
def test_fft_size_is_the_least_even_5_smooth_count_at_least_n(n):
    size = loads.fft_size(n)
    assert size >= n and size % 2 == 0 and _smooth(size)
    assert not any(k % 2 == 0 and _smooth(k) for k in range(n, size))


def _smooth(k: int) -> bool:
    for p in (2, 3, 5):
        while k % p == 0:
            k //= p
    return k == 1


@pytest.mark.parametrize("zeta_y", [0.0, 0.2, -0.35, 0.5, 0.8])
def test_smooth_nodes_are_fft_sizes_at_least_twice_the_shape_count(zeta_y):
    shape = Shape(zeta_y)
    n = loads.smooth_nodes(shape)
    assert n == loads.fft_size(n) >= 2 * loads.node_count(shape, np.zeros(0))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(min_value=-0.9, max_value=0.9), min_size=1, max_size=40),
       st.floats(min_value=1e-6, max_value=0.02))
def test_the_rows_cached_node_count_is_the_formulas(start, step):
    """RowLoads' bracketed node count equals smooth_node_count along a camber history (slow
    drifts, which stay in a bracket, and jumps), and at the brackets' edges."""
    import math

    from taichi_fish.model.load_row import _NodeCount, smooth_node_count

    rule = (loads.NODE_DIGITS, loads.MIN_NODES, loads.MAX_NODES)
    count = _NodeCount(*rule)
    for zeta_y in start:
        for i in range(5):
            sh = Shape(max(min(zeta_y + i * step, 0.95), -0.95))
            assert count(sh.zeta_c, sh.alpha, sh.r_c) == smooth_node_count(sh.zeta_c, sh.alpha,
                                                                            sh.r_c, *rule)
    for c in (12, 13, 20):  # ratios at and next to the edge exp(-digits / 8c) of c's bracket
        edge = math.exp(-rule[0] / (8 * c))
        for ratio in (edge, math.nextafter(edge, 0), math.nextafter(edge, 1), edge * (1 - 2e-12)):
            want = smooth_node_count(ratio + 0j, 0.0, 1.0, *rule)
            assert count(ratio + 0j, 0.0, 1.0) == want


def _stage_count(n: int) -> int:
    """The stages of kernels.fft's plan: radix 4 while 4 divides, then 2, then odd primes."""
    count = 0
    while n > 1:
        p = 4 if n % 4 == 0 else 2 if n % 2 == 0 else next(q for q in range(3, n + 1) if n % q == 0)
        n //= p
        count += 1
    return count


@pytest.mark.parametrize("n", [8, 16, 64, 96, 180, 256, 512])
def test_inverse_dft_from_takes_its_input_where_its_stages_start(n):
    """The first half for an odd number of stages, the second for an even one (no copy); the
    other half's NaN is never read, and the result equals inverse_dft's, bit for bit."""
    backend.ensure()
    from taichi_fish.kernels import fft

    rng = np.random.default_rng(n)
    x = rng.normal(size=(ROWS, n)) + 1j * rng.normal(size=(ROWS, n))
    turn = np.exp(2j * np.pi * np.arange(n) / n)
    unit = np.ascontiguousarray(np.stack([turn.real, turn.imag], axis=1))
    work = np.full((2, ROWS, n), np.nan, dtype=np.complex128)
    work[int(_stage_count(n) % 2 == 0)] = x
    fft.inverse_dft_from_rows(work.view(np.float64).reshape(-1), unit, n)
    assert np.array_equal(work[1], taichi_ifft(x))
