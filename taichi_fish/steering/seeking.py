"""Source seeking and path following: a steering law driving the swimmer (MODEL.md section 8).

The gait measures J at the sensor (the nose, f_s = z0 + e^{i theta} x_nose) and hands the
steering law (:mod:`taichi_fish.steering.law`; the paper's by default, eqs. 31-33) only that
number and the time; the law returns Psi. Paper eqs. 31-36. A mission (:mod:`.missions`:
waypoints, a moving source) decides which field is read at time t.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..model.inputs import Pose
from ..model.shape import nose_x
from .controller import ExtremumSeeking, NoisySensor
from .fields import Field, as_field, make_field
from .law import check_initial, check_law, make_law
from .missions import Mission, make_mission

#: What a gait holds for a law that reads the swimmer's own motion, after the law's states:
#: the pose at the end of the last accepted (sub)step (t, theta, x, y) and the held (U, V, Omega)
MOTION_STATES = 7


class SeekingGait:
    """Psi from a steering law (:mod:`taichi_fish.steering.law`) fed with J measured at the nose.

    ``controller``: the law (an :class:`ExtremumSeeking` is taken as the paper's law). The
    controller state ``ctrl`` is the law's state, followed, for a law with ``reads_motion``, by
    :data:`MOTION_STATES` entries: the pose at the end of the last accepted (sub)step and the
    body-frame velocity and turn rate over it, held over the next step's RK stages (their rates
    are zero, so RK4 leaves them; :meth:`project` updates them from the new pose).
    """

    #: where the source is over time (waypoints, a moving source); None: ``field`` as it is
    mission: Mission | None = None

    def __init__(self, controller: Any, field: Field, x_nose: float,
                 noise_std: float = 0.0, seed: int = 0):
        if isinstance(controller, ExtremumSeeking):
            from .laws.paper import PaperLaw

            controller = PaperLaw.wrap(controller)
        self.controller = self.law = check_law(controller)
        self._n = int(controller.n_states)
        #: Simulation passes the end pose to :meth:`project` (every law's hook gets the time)
        self.project_reads_pose = True
        self.reads_motion = bool(getattr(controller, "reads_motion", False))
        self.n_states = self._n + (MOTION_STATES if self.reads_motion else 0)
        self._project = getattr(controller, "project", None)
        self._outputs = getattr(controller, "outputs", None)
        self.field = as_field(field)
        self.sensor = NoisySensor(self.field, noise_std, seed) if noise_std > 0 else self.field
        # J at one point as a float; a clean field's own scalar path (Field.value) where it has one
        self._read = self.field.value if self.sensor is self.field else self._read_sensor
        self.x_nose = float(x_nose)

    def _read_sensor(self, x: float, y: float) -> float:
        return float(self.sensor(x, y))

    def sensor_position(self, pose: Pose) -> complex:
        # cmath.exp: the same libm value as np.exp on a scalar, without numpy's scalar overhead
        return pose.z0 + cmath.exp(1j * pose.theta) * self.x_nose

    def field_at(self, t: float) -> Field:
        """The field read at time ``t`` (the mission's, else ``field``)."""
        return self.field if self.mission is None else self.mission.field_at(t)

    def measure(self, pose: Pose) -> float:
        """J at the sensor at the pose's time: the one place the gait reads the field."""
        fs = self.sensor_position(pose)
        if self.mission is None:
            J = self._read(fs.real, fs.imag)
        else:  # the field of this stage's time, plus the step's held noise
            J = self.mission.field_at(pose.t).value(fs.real, fs.imag)
            if isinstance(self.sensor, NoisySensor):
                J = J + self.sensor.current_noise
        if not math.isfinite(J):
            raise FloatingPointError(f"field J is {J} at the sensor ({fs.real:.4g}, {fs.imag:.4g}),"
                                     f" t = {pose.t}")
        return J

    def initial(self, pose: Pose) -> tuple[float, np.ndarray]:
        J0 = self.measure(pose)
        ctrl = check_initial(self.law, self.law.initial_state(J0), J0, pose.t)
        if self.reads_motion:
            held = [pose.t, pose.theta, pose.z0.real, pose.z0.imag, 0.0, 0.0, 0.0]  # at rest
            ctrl = np.concatenate([ctrl, held])
        return float(self.law.zeta_y0), ctrl

    def rates(self, pose: Pose, ctrl: np.ndarray) -> tuple[float, np.ndarray]:
        if not self.reads_motion:
            dctrl, psi = self.law.rates(pose.t, ctrl, self.measure(pose))
            return psi, dctrl
        n = self._n
        motion = tuple(float(v) for v in ctrl[n + 4:n + 7])
        dlaw, psi = self.law.rates(pose.t, ctrl[:n], self.measure(pose), motion=motion)
        return psi, np.concatenate([np.asarray(dlaw, dtype=np.float64), np.zeros(MOTION_STATES)])

    def begin_step(self, step: int) -> None:
        if isinstance(self.sensor, NoisySensor):
            self.sensor.begin_step(step)

    def after_step(self, pose: Pose) -> None:
        """After an accepted step (never within one): the mission's discrete update, e.g. the
        switch to the next waypoint when the nose is within its radius."""
        if self.mission is not None:
            self.mission.after_step(pose.t, self.sensor_position(pose))

    def project(self, zeta_y: float, ctrl: np.ndarray, pose: Pose | None = None
                ) -> tuple[float, np.ndarray]:
        """After an accepted (sub)step ending at ``pose``: the law's projection (the paper's
        clips beta into [-beta_max, beta_max], shifting zeta_y with it), and for a law that
        reads its own motion, the new held velocities."""
        t = pose.t if pose is not None else math.nan
        if not self.reads_motion:
            return self._project(t, zeta_y, ctrl) if self._project is not None else (zeta_y, ctrl)
        n = self._n
        law_state = ctrl[:n]
        if self._project is not None:
            zeta_y, law_state = self._project(t, zeta_y, law_state)
        if pose is None:
            raise ValueError("a law that reads its own motion needs the pose after each step")
        t0, theta0, x0, y0 = (float(v) for v in ctrl[n:n + 4])
        dt = pose.t - t0
        vel = cmath.exp(-0.5j * (theta0 + pose.theta)) * (pose.z0 - complex(x0, y0)) / dt
        held = [pose.t, pose.theta, pose.z0.real, pose.z0.imag, vel.real, vel.imag,
                (pose.theta - theta0) / dt]
        return zeta_y, np.concatenate([np.asarray(law_state, dtype=np.float64), held])

    def outputs(self, pose: Pose, ctrl: np.ndarray) -> dict[str, float]:
        fs = self.sensor_position(pose)
        J = self.measure(pose)
        # to the target of this time (a moving source, the active waypoint); NaN for fields
        # with neither target nor path
        d = self.field_at(pose.t).distance(fs.real, fs.imag)
        law = self._outputs(pose.t, ctrl[:self._n], J) if self._outputs is not None else {}
        out = {"J": J, **law, "sensor_x": fs.real, "sensor_y": fs.imag, "distance": float(d)}
        if self.mission is not None:
            out.update(self.mission.columns())
        return out


def mission_from_config(cfg: Mapping[str, Any], field: Field) -> Mission | None:
    """The ``[mission]`` on ``field`` (None: a static source)."""
    if "mission" not in cfg or cfg["gait"]["kind"] != "source_seeking":
        return None
    try:
        return make_mission(cfg["mission"], field)
    except ValueError as exc:
        from ..base.errors import ConfigError

        raise ConfigError(str(exc)) from None


def field_from_config(cfg: Mapping[str, Any]) -> Field:
    f = dict(cfg["field"])
    if cfg["gait"]["kind"] == "path_following":
        f["kind"] = "path"
    try:
        return make_field(f, strict=False)
    except ValueError as exc:
        from ..base.errors import ConfigError

        raise ConfigError(str(exc)) from None


def make_seeking_gait(cfg: Mapping[str, Any], field: Field | None = None,
                      law: Any = None) -> SeekingGait:
    """The ES gait of a resolved config; ``law`` (a law object) replaces ``[controller] law``."""
    c = cfg["controller"]
    law = make_law(c, cfg["gait"]) if law is None else law
    gait = SeekingGait(law, field if field is not None else field_from_config(cfg),
                       nose_x(cfg["foil"]["r_c"], cfg["foil"]["mu"]), c["noise_std"], c["seed"])
    gait.mission = mission_from_config(cfg, gait.field)
    return gait
