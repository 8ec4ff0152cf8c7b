"""The vortex sums' pair-term counts (vortex_sums.pair_terms): exact for the direct sums."""

import numpy as np

from taichi_fish.model.dynamics import Dynamics
from taichi_fish.running.runner import build, result_of
from taichi_fish.vortex_sums.summation import make_cauchy_sum


def wake(dyn: Dynamics, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    zeta = rng.uniform(1.5, 6.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    return dyn.system(0.1).shape.F(zeta), rng.normal(0, 0.1, n)


def test_direct_evaluations_count_targets_times_vortices_and_images():
    dyn = Dynamics()
    Z, gamma = wake(dyn, 50)
    dyn.evaluate(0.2, 0j, 0.1, 0.5, Z, gamma)
    assert dyn.pair_terms.as_dict()["direct"] == 2 * 50 * 50
    dyn.evaluate(0.2, 0j, 0.1, 0.5, Z, gamma, np.arange(7, dtype=np.int32))
    assert dyn.pair_terms.as_dict()["direct"] == 2 * 50 * 50 + 2 * 50 * 7
    assert dyn.pair_terms.near == dyn.pair_terms.far == 0


def test_fast_summation_counts_its_near_field_only_there():
    dyn = Dynamics(cauchy_sum=make_cauchy_sum("fast", 1e-10))
    Z, gamma = wake(dyn, 400)
    dyn.evaluate(0.2, 0j, 0.1, 0.5, Z, gamma)
    pt = dyn.pair_terms
    assert pt.serial == pt.parallel == 0
    assert 0 < pt.near < 2 * 400 * 400 and pt.far > 0


def test_a_run_reports_its_counts_in_the_summary():
    sim = build({"gait": {"a": 0.1}, "output": {"forces": False}})
    sim.run(0.02)
    counts = result_of(sim).summary()["pair_terms"]
    assert counts == sim.dyn.pair_terms.as_dict() and counts["direct"] > 0
