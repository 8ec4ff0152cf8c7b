"""The loads' two-kernel path (model.load_row) against the reference of model.loads, on recorded runs."""

import numpy as np
import pytest

from taichi_fish.model.load_recorder import LoadRecorder
from taichi_fish.running.runner import build

IN_RUN: dict[int, object] = {}  # id(ev) -> the Loads the run computed (its k1 buffers in place)


def recorded_rows(cfg: dict, t_end: float) -> list[tuple]:
    """The arguments of every LoadRecorder.loads call of a run (a copy of the mutable ones);
    the run's own result of each is kept in IN_RUN."""
    sim = build(cfg)
    rows = []
    inner = sim.loads.loads
    IN_RUN.clear()

    def capture(gait, pose, ctrl, gamma, ev, external_rate=None, dctrl=None):
        rows.append((gait, pose, np.array(ctrl), np.array(gamma), ev, external_rate, dctrl))
        out = IN_RUN[id(ev)] = inner(gait, pose, ctrl, gamma, ev, external_rate, dctrl)
        return out

    sim.loads.loads = capture
    sim.run(t_end)
    return rows


def compare(rows: list[tuple]) -> tuple[int, float]:
    """Rows with near poles, and the largest difference from the reference relative to the
    largest magnitude of its column over the rows (force, torque, power, suction, dq)."""
    rec = LoadRecorder()
    fast, ref = [], []
    for row in rows:
        fast.append(rec.loads(*row))
        ref.append(LoadRecorder.reference(*row))
        # in the run the first pass read the step's k1 buffers in place; here (the buffers long
        # since reused) the evaluation's arrays: the same inputs, the same bits
        run = IN_RUN.get(id(row[4]))
        if run is not None:
            assert (run.force, run.torque, run.power) == (fast[-1].force, fast[-1].torque, fast[-1].power)
            assert np.array_equal(run.dq, fast[-1].dq)
        # the step's k1 hands its controller rate to Psi' (input_rate): the same bits as
        # Psi' from the gait's own three calls
        alone = rec.loads(*row[:6])
        assert (alone.force, alone.torque, alone.power) == (fast[-1].force, fast[-1].torque, fast[-1].power)
        assert np.array_equal(alone.dq, fast[-1].dq)
    worst = 0.0
    for get in (lambda x: x.force, lambda x: x.torque, lambda x: x.power, lambda x: x.suction,
                lambda x: x.dq):
        a = np.array([get(x) for x in fast])
        b = np.array([get(x) for x in ref])
        worst = max(worst, float(np.abs(a - b).max() / np.abs(b).max()))
    for a, b in zip(fast, ref, strict=True):
        assert (a.n_nodes, a.n_poles) == (b.n_nodes, b.n_poles)
    return sum(x.n_poles > 0 for x in ref), worst


@pytest.mark.parametrize("gait,drag", [({"kind": "source_seeking", "a": 0.3, "omega": 20.0}, {}),
                                       ({"kind": "turning", "a": 0.2, "omega": 15.0, "beta": 0.1}, {}),
                                       ({"kind": "turning", "a": 0.2, "omega": 15.0, "beta": 0.1},
                                        {"k_t": 0.3, "c_n": 0.5, "c_r": 0.4})])
def test_fast_loads_match_the_reference_on_a_recorded_run(gait, drag):
    """Both paths on every row; with drag the impulse's rate enters both the same way."""
    cfg = {"gait": gait, "integrator": {"dt": 2e-3}, "shedding": {"interval": 4e-3},
           "output": {"forces": True, "every": 0.0}, "drag": drag}
    if gait["kind"] == "source_seeking":
        cfg["field"] = {"kind": "quadratic", "q_r": 10.2, "target": [10.0, 10.0]}
    rows = recorded_rows(cfg, 0.5)
    assert all((row[5] is not None) == bool(drag) for row in rows)
    _, worst = compare(rows)
    # the reference itself is this far from a 2048-node quadrature (cancellation in the means)
    assert worst < 1e-9


def test_near_vortices_as_poles_match_the_reference():
    """Vortices at 1.01-1.1 r_c need more nodes than the smooth rule: both paths take them as
    poles (the series leaves them out) and agree to rounding, as without them."""
    cfg = {"gait": {"a": 0.2}, "output": {"forces": True, "every": 0.0}}
    rows = recorded_rows(cfg, 0.1)
    gait, pose, ctrl, gamma, ev, _, _ = rows[-1]
    from dataclasses import replace

    near = np.array([1.01, 1.03, 1.1]) * ev.system.shape.r_c * np.exp(1j * np.array([2.0, -1.0, 0.4]))
    ev2 = replace(ev, zeta=np.append(ev.zeta, near), dZ=np.append(ev.dZ, [0.1 + 0.2j, -0.3j, 0.2]))
    row = (gait, pose, ctrl, np.append(gamma, [0.05, -0.02, 0.03]), ev2)
    n_near, worst = compare([rows[-1], row])
    assert n_near == 1 and LoadRecorder().loads(*row).n_poles == 6
    assert worst < 1e-9


def test_many_near_vortices_close_to_the_body_match_the_reference():
    """Thirty near vortices at gaps of 2e-5 - 0.3 r_c all round the body: two blocks of the
    near poles' waves loop (16 poles each) and a remainder, and poles almost on the circle;
    the kernels agree with the reference's numpy sums to rounding."""
    from dataclasses import replace

    cfg = {"gait": {"a": 0.2}, "output": {"forces": True, "every": 0.0}}
    rows = recorded_rows(cfg, 0.1)
    gait, pose, ctrl, gamma, ev, _, _ = rows[-1]
    gaps = np.array([0.3, 0.2, 0.1, 0.05, 0.02, 1e-3, 3e-4, 1e-4, 5e-5, 2e-5] * 3)
    ang = np.linspace(-2.5, 2.8, gaps.size)
    near = (1 + gaps) * ev.system.shape.r_c * np.exp(1j * ang)
    ev2 = replace(ev, zeta=np.append(ev.zeta, near), dZ=np.append(ev.dZ, 0.1 * np.exp(1j * ang)))
    row = (gait, pose, ctrl, np.append(gamma, 0.01 * np.cos(3 * ang)), ev2)
    n_near, worst = compare([rows[-1], row])
    assert n_near == 1 and LoadRecorder().loads(*row).n_poles == 60
    assert worst < 1e-9


def test_near_poles_of_a_seeking_run_match_the_reference():
    """The scenario of Fig. 4 to t = 3 s: its turns bring vortices of the wake back within a few
    percent of r_c of the body, on rows of their own (not placed by hand). Their poles, taken by
    ``kernels.near_poles`` on the first kernel's node values, agree with the reference's numpy
    sums (``loads._near_pole_means``) to rounding, as the rows without near vortices do."""
    from pathlib import Path

    from taichi_fish.running import config

    cfg = config.load(Path(__file__).resolve().parents[1] / "scenarios" / "source_seeking.toml")
    rows = recorded_rows(cfg, 3.0)
    n_near, worst = compare(rows)
    assert n_near >= 5
    assert worst < 1e-9


def test_kernel_balance_accelerations_match_the_reference():
    """The node pass solves the differentiated balance itself (kernels.balance_rate: the
    coefficient rates, dT/dzeta_y q and the factored solve); its (Omega, U, V)' match the
    reference's numpy path (added_mass_rate, MomentumSystem.solve) to rounding on every row of
    a run that sweeps the camber over -0.35..0.55."""
    cfg = {"gait": {"kind": "turning", "a": 0.45, "omega": 15.0, "beta": 0.1},
           "integrator": {"dt": 2e-3}, "shedding": {"interval": 4e-3},
           "output": {"forces": True, "every": 0.0}}
    rows = recorded_rows(cfg, 0.5)
    assert max(r[1].zeta_y for r in rows) > 0.5 and min(r[1].zeta_y for r in rows) < -0.3
    rec = LoadRecorder()
    got = np.array([rec.loads(*r).dq for r in rows])
    want = np.array([LoadRecorder.reference(*r).dq for r in rows])
    assert np.array_equal(got[:, 3], want[:, 3])  # Psi' is the gait's, the same call
    err = np.abs(got - want).max(axis=0)[:3] / np.abs(want).max(axis=0)[:3]
    assert err.max() < 1e-11

