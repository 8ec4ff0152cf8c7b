"""The loads' two-kernel path (model.load_row) against the reference of model.loads, on recorded runs."""

import numpy as np
import pytest

from taichi_fish.model import loads as ld
from taichi_fish.model.basis import coefficient_rates
from taichi_fish.model.load_row import shape_rate_product
from taichi_fish.model.momentum import MomentumSystem
from taichi_fish.model.shape import Shape
from taichi_fish.running.runner import build


def recorded_rows(cfg: dict, t_end: float) -> list[tuple]:
    """The arguments of every LoadRecorder.loads call of a run (a copy of the mutable ones)."""
    sim = build(cfg)
    rows = []
    inner = sim.loads.loads

    def capture(gait, pose, ctrl, gamma, ev):
        rows.append((gait, pose, np.array(ctrl), np.array(gamma), ev))
        return inner(gait, pose, ctrl, gamma, ev)

    sim.loads.loads = capture
    sim.run(t_end)
    return rows


def compare(rows: list[tuple]) -> tuple[int, float]:
    """Rows taken by the fast path, and the largest difference from the reference relative to
    the largest magnitude of its column over the rows (force, torque, power, suction, dq)."""
    rec = ld.LoadRecorder()
    fast, ref = [], []
    for row in rows:
        got = rec.loads(*row)
        if got.n_poles == 0 and rec._row.loads(*row) is not None:
            fast.append(got)
            ref.append(ld.LoadRecorder.reference(*row))
    worst = 0.0
    for get in (lambda x: x.force, lambda x: x.torque, lambda x: x.power, lambda x: x.suction,
                lambda x: x.dq):
        a = np.array([get(x) for x in fast])
        b = np.array([get(x) for x in ref])
        worst = max(worst, float(np.abs(a - b).max() / np.abs(b).max()))
    for a, b in zip(fast, ref, strict=True):
        assert a.n_nodes == b.n_nodes
    return len(fast), worst


@pytest.mark.parametrize("gait", [{"kind": "source_seeking", "a": 0.3, "omega": 20.0},
                                  {"kind": "turning", "a": 0.2, "omega": 15.0, "beta": 0.1}])
def test_fast_loads_match_the_reference_on_a_recorded_run(gait):
    cfg = {"gait": gait, "integrator": {"dt": 2e-3}, "shedding": {"interval": 4e-3},
           "output": {"forces": True, "every": 0.0}}
    if gait["kind"] == "source_seeking":
        cfg["field"] = {"kind": "quadratic", "q_r": 10.2, "target": [10.0, 10.0]}
    rows = recorded_rows(cfg, 0.5)
    n_fast, worst = compare(rows)
    assert n_fast >= 0.9 * len(rows)  # the vortices stay clear of the nodes in these runs
    # the reference itself is this far from a 2048-node quadrature (cancellation in the means)
    assert worst < 1e-9


def test_a_vortex_on_the_nodes_goes_to_the_reference():
    """A vortex at 1.02 r_c needs more nodes than the smooth rule: the fast path declines and the
    recorder's loads are the reference's, bit for bit, with the vortex and its image as poles."""
    cfg = {"gait": {"a": 0.2}, "output": {"forces": True, "every": 0.0}}
    rows = recorded_rows(cfg, 0.02)
    gait, pose, ctrl, gamma, ev = rows[-1]
    shape = ev.system.shape
    zeta = np.append(ev.zeta, 1.02 * shape.r_c * np.exp(2.0j))
    from dataclasses import replace
    ev2 = replace(ev, zeta=zeta, dZ=np.append(ev.dZ, 0.1 + 0.2j))
    g2 = np.append(gamma, 0.05)
    rec = ld.LoadRecorder()
    assert rec.loads(*rows[-1]).n_poles == 0
    assert rec._row.loads(gait, pose, ctrl, g2, ev2) is None
    got, want = rec.loads(gait, pose, ctrl, g2, ev2), ld.LoadRecorder.reference(gait, pose, ctrl, g2, ev2)
    assert got.n_poles == 2 and (got.force, got.torque, got.power) == (want.force, want.torque, want.power)


@pytest.mark.parametrize("zeta_y", [0.0, 0.2, -0.45])
def test_shape_rate_product_is_the_matrix_product(zeta_y):
    """dT/dzeta_y q in scalar arithmetic equals ShapeRates.total @ q (numpy, added_mass_rate)."""
    system = MomentumSystem(Shape(zeta_y, 1.0, 0.74), 1.0, 1.3)
    q = (0.7, -1.1, 0.4, 2.3)
    ws = (system.w_Omega, system.w_U, system.w_V, system.w_s)
    dc = coefficient_rates(system.shape, ws)
    dv = tuple(sum(x * c[i] for x, c in zip(q, dc, strict=True)) for i in range(3))
    body = system.body_potential(*q)
    got = np.array(shape_rate_product(system, q, body, dc, dv))
    rates = ld.ShapeRates(system)
    want = rates.total @ np.array(q)
    # to rounding of the largest products: C' G C^H holds the rates of w_s's coefficients,
    # which grow like |zeta_c|^-4 and cancel in the sum
    big = max(abs(c) for row in dc for c in row) * max(abs(c) for w in ws for c in (w.a, w.b, w.d))
    assert np.abs(got - want).max() < 1e-14 * big * np.abs(q).sum()
