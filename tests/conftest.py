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



@pytest.fixture
def stop_at():
    """``stop_at(sim, n)``: ``sim`` requests a stop (as on SIGINT) after its step ``n``."""

    def stop(sim, n: int) -> None:
        orig = sim.step

        def step():
            orig()
            if sim.state.step == n:
                sim.stop_requested = True

        sim.step = step

    return stop
