"""Source seeking and path following: the ES controller driving the swimmer (MODEL.md section 8).

The gait measures J at the sensor (the nose, f_s = z0 + e^{i theta} x_nose) and hands the
controller only that number; the controller returns Psi. Paper eqs. 31-36. A mission
(:mod:`.missions`: waypoints, a moving source) decides which field is read at time t.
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
from .missions import Mission, make_mission


class SeekingGait:
    """Psi from extremum seeking on J measured at the nose; controller state (x1, x2, beta)."""

    n_states = 3
    #: where the source is over time (waypoints, a moving source); None: ``field`` as it is
    mission: Mission | None = None

    def __init__(self, controller: ExtremumSeeking, field: Field, x_nose: float,
                 noise_std: float = 0.0, seed: int = 0):
        self.controller = controller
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
        ctrl = self.controller.initial_state(self.measure(pose))
        return self.controller.zeta_y(pose.t, ctrl), ctrl

    def rates(self, pose: Pose, ctrl: np.ndarray) -> tuple[float, np.ndarray]:
        dctrl, psi = self.controller.rates(pose.t, ctrl, self.measure(pose))
        return psi, dctrl

    def begin_step(self, step: int) -> None:
        if isinstance(self.sensor, NoisySensor):
            self.sensor.begin_step(step)

    def after_step(self, pose: Pose) -> None:
        """After an accepted step (never within one): the mission's discrete update, e.g. the
        switch to the next waypoint when the nose is within its radius."""
        if self.mission is not None:
            self.mission.after_step(pose.t, self.sensor_position(pose))

    def project(self, zeta_y: float, ctrl: np.ndarray) -> tuple[float, np.ndarray]:
        """Clip beta back into [-beta_max, beta_max] after a step (shifting zeta_y with it)."""
        new = self.controller.project(ctrl)
        return zeta_y + (new[2] - ctrl[2]), new

    def outputs(self, pose: Pose, ctrl: np.ndarray) -> dict[str, float]:
        fs = self.sensor_position(pose)
        J = self.measure(pose)
        # to the target of this time (a moving source, the active waypoint); NaN for fields
        # with neither target nor path
        d = self.field_at(pose.t).distance(fs.real, fs.imag)
        out = {"J": J, "xi": self.controller.xi(ctrl, J), "beta": self.controller.beta(ctrl),
               "sensor_x": fs.real, "sensor_y": fs.imag, "distance": float(d)}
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


def make_seeking_gait(cfg: Mapping[str, Any], field: Field | None = None) -> SeekingGait:
    g, c = cfg["gait"], cfg["controller"]
    controller = ExtremumSeeking(a=g["a"], omega=g["omega"], c=c["c"], h=c["h"],
                                 beta_max=c["beta_max"], beta_rate_max=c["beta_rate_max"],
                                 beta_leak=c["beta_leak"])
    gait = SeekingGait(controller, field if field is not None else field_from_config(cfg),
                       nose_x(cfg["foil"]["r_c"], cfg["foil"]["mu"]), c["noise_std"], c["seed"])
    gait.mission = mission_from_config(cfg, gait.field)
    return gait
