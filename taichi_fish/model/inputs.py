"""What drives the model: the pose a gait reads and the gait protocol (MODEL.md sections 1, 7).

The model (time stepping) calls a gait for Psi = d zeta_y/dt at every RK stage; it defines that
interface here so that it never imports the steering layer, which implements it
(:mod:`taichi_fish.steering.gaits`, :mod:`taichi_fish.steering.seeking`).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np


class Pose(NamedTuple):
    """What a gait may read at one RK stage: time, world pose and camber. An immutable named
    tuple: several are made per step (each RK stage, the projection, a recorded row's Psi'), and
    a tuple is built several times faster than a frozen dataclass."""

    t: float
    theta: float
    z0: complex
    zeta_y: float


class Gait(Protocol):
    """Optional hooks, called where a gait has them: ``project(zeta_y, ctrl)`` after each RK4
    (sub)step (a saturation clip) and ``after_step(pose)`` once after each step, at its end
    pose (a discrete update: a mission's switch to the next waypoint)."""

    n_states: int

    def initial(self, pose: Pose) -> tuple[float, np.ndarray]:
        """(zeta_y(0), controller state at t = 0)."""

    def rates(self, pose: Pose, ctrl: np.ndarray) -> tuple[float, np.ndarray]:
        """(Psi, d ctrl/dt) at one RK stage."""

    def begin_step(self, step: int) -> None:
        """Called once before each RK4 step (sample-and-hold noise uses it)."""

    def outputs(self, pose: Pose, ctrl: np.ndarray) -> dict[str, float]:
        """Extra trajectory columns."""

    # Optional: ``project(zeta_y, ctrl) -> (zeta_y, ctrl)`` after each accepted (sub)step; a
    # gait with ``project_reads_pose = True`` is called ``project(zeta_y, ctrl, pose)`` with the
    # pose at the step's end (the seeking gait: a law's hook gets the time, a law that reads its
    # own motion the pose).
