"""What a :class:`~taichi_fish.model.simulation.Simulation` calls to record the loads of a row.

The loads themselves are computed by one of two paths to the same quantities: on the CPU the
one-launch path of :mod:`.load_row`, elsewhere (and as the tests' reference) the step-by-step
functions of :mod:`.loads` (``docs/loads.md``). Kept apart from both so that each depends only
on what it uses: :mod:`.load_row` reuses :mod:`.loads`' pieces, and this module chooses.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..base import backend
from .inputs import Gait, Pose
from .load_row import RowLoads
from .loads import (
    MAX_NODES,
    MIN_NODES,
    NODE_DIGITS,
    SHED_COLUMNS,
    Loads,
    ShapeRates,
    body_acceleration,
    input_rate,
    pressure_loads,
    shed_impulse,
    wake_rates,
)
from .momentum import MomentumSystem

if TYPE_CHECKING:
    from .dynamics import Evaluation
    from .shedding import Shed


class LoadRecorder:
    """What a :class:`~taichi_fish.model.simulation.Simulation` calls to record the loads.

    :meth:`columns` gives the LOAD_COLUMNS of one recorded evaluation and the SHED_COLUMNS:
    the impulse of the sheds since the previous row (``pending``; world frame, angular about
    the centroid), which :meth:`on_shed` accumulates. The trajectory never depends on it.
    """

    def __init__(self) -> None:
        self.pending = np.zeros(3)
        self._row: RowLoads | None = None

    def loads(self, gait: Gait, pose: Pose, ctrl: np.ndarray, gamma: np.ndarray,
              ev: Evaluation, external_rate: tuple[float, complex] | None = None,
              dctrl: np.ndarray | None = None) -> Loads:
        """Loads of one evaluation ``ev`` (:class:`~taichi_fish.model.dynamics.Evaluation` with
        all vortices as targets) at ``pose`` with controller state ``ctrl`` (``external_rate``:
        of the drag's impulse, :func:`solve_acceleration`; ``dctrl``: the controller state's rate at
        ``pose``, where the caller has it, :func:`input_rate`): by
        :class:`~taichi_fish.model.load_row.RowLoads` on the CPU, by :meth:`reference` off it; the same
        values to rounding."""
        row = self._row
        if row is None and backend.ensure() in backend.CPU_ARCHS:  # the arch is fixed per process
            row = self._row = RowLoads(NODE_DIGITS, MIN_NODES, MAX_NODES)
        # the row's kernels solve with the balance's factors (a system without them, never seen,
        # takes the reference's pivoted solve)
        if row is not None and ev.system._factors is not None:
            return row.loads(gait, pose, ctrl, gamma, ev, external_rate, dctrl)
        return self.reference(gait, pose, ctrl, gamma, ev, external_rate, dctrl)

    @staticmethod
    def reference(gait: Gait, pose: Pose, ctrl: np.ndarray, gamma: np.ndarray,
                  ev: Evaluation, external_rate: tuple[float, complex] | None = None,
                  dctrl: np.ndarray | None = None) -> Loads:
        """:meth:`loads` step by step: :func:`wake_rates`, :func:`body_acceleration`,
        :func:`pressure_loads` (the readable form, and the one with the near poles)."""
        system = ev.system
        q = np.append(ev.q, ev.Psi)
        wake = wake_rates(system.shape, pose.theta, q, ev.zeta, gamma, ev.dZ)
        rates = ShapeRates(system)
        dq = body_acceleration(system, rates, q, input_rate(gait, pose, ctrl, q, dctrl), wake,
                                external_rate)
        return pressure_loads(system, pose.theta, q, dq, wake, rates)

    def columns(self, gait: Gait, pose: Pose, ctrl: np.ndarray, gamma: np.ndarray,
                ev: Evaluation, external_rate: tuple[float, complex] | None = None,
                dctrl: np.ndarray | None = None) -> dict[str, float]:
        """LOAD_COLUMNS of ``ev`` and SHED_COLUMNS (the pending shed impulses, then reset)."""
        out = self.loads(gait, pose, ctrl, gamma, ev, external_rate, dctrl).columns()
        out.update(zip(SHED_COLUMNS, self.pending.tolist(), strict=True))
        self.pending = np.zeros(3)
        return out

    def on_shed(self, system: MomentumSystem, theta: float, shed: Shed) -> None:
        """Add the impulse of a shed (:class:`~taichi_fish.model.shedding.Shed`) to ``pending``."""
        J, L = shed_impulse(system, theta, shed.q_before, shed.q, shed.gamma, shed.zeta)
        self.pending = self.pending + np.array([J.real, J.imag, L])
