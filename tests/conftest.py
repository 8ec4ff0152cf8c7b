"""Shared test setup: Taichi on CPU, started once through the package's one init point."""

import numpy as np
import pytest

from taichi_fish.base import backend


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu():
    backend.init("cpu")
    yield


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

