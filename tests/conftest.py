"""Shared test setup: Taichi on CPU, started once through the package's one init point."""

import numpy as np
import pytest

from taichi_fish import backend


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    backend.init("cpu")
    yield


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_wake(rng, shape, n, r_min=1.3, r_max=4.0):
    """n circle-plane vortex positions outside the circle and strengths (test helper)."""
    r = shape.r_c * rng.uniform(r_min, r_max, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    return r * np.exp(1j * phi), rng.normal(0, 0.3, n)
