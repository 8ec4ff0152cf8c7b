"""Missions: where the source is over time, i.e. which field J the sensor reads at time t.

A static source is the field of ``[field]`` itself (no mission object). Beyond it (the paper's
conclusion: "find the source of a signal, move to a target waypoint"; ``docs/missions.md``):

- :class:`MovingSource`: the source moves at constant velocity, ``p*(t) = p*_0 + v t``, so
  ``J(p, t) = J_0(p; p*(t))``: the field of ``[field]`` with its target moved to ``p*(t)``. The
  sensor's reading at an RK stage uses that stage's time.
- :class:`Waypoints`: a list of targets p*_0, p*_1, ...; J is the field of ``[field]`` centred on
  the active one, k. After each accepted step, while the nose is within ``radius`` of waypoint
  k, k advances (k = n once the last is reached; J then stays centred on the last). k is
  discrete state that changes only between steps, so every RK stage of one step reads the same
  field; a checkpoint keeps it (:meth:`Waypoints.state`).

A mission only moves the field's source (``Field.with_target``): it works with the fields that
have one, the quadratic source (paper eq. 34) and the Gaussian plume.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .fields import Field

__all__ = ["MISSION_KINDS", "Mission", "MovingSource", "Waypoints", "make_mission"]

#: ``mission.kind`` values; "static" is the ``[field]`` source as it is.
MISSION_KINDS = ("static", "waypoints", "moving")


class Mission:
    """Base: the field read at time t, the trajectory columns, the discrete state (none)."""

    kind = "static"

    def __init__(self, field: Field) -> None:
        if not field.movable:
            raise ValueError(f"mission.kind = {self.kind!r} needs a field with a source to move "
                             f"(field.kind 'quadratic' or 'gaussian'), got field.kind {field.kind!r}")
        self.field = field

    def field_at(self, t: float) -> Field:
        """The field the sensor reads at time ``t`` (an RK stage's time)."""
        return self.field

    def after_step(self, t: float, sensor: complex) -> None:
        """After an accepted step ending at time ``t`` with the nose at ``sensor``."""

    def columns(self) -> dict[str, float]:
        """Extra trajectory columns (the same keys at every row)."""
        return {}

    def state(self) -> dict[str, Any]:
        """The discrete state a checkpoint keeps (JSON-ready)."""
        return {}

    def restore(self, state: Mapping[str, Any]) -> None:
        """Continue from :meth:`state`."""


class MovingSource(Mission):
    """The source at ``p*(t) = target0 + velocity t`` (``target0``: the field's own target)."""

    kind = "moving"

    def __init__(self, field: Field, velocity: Sequence[float]) -> None:
        super().__init__(field)
        self.target0 = field.target
        self.velocity = complex(float(velocity[0]), float(velocity[1]))

    def target_at(self, t: float) -> complex:
        """``p*(t) = p*_0 + v t``, component by component."""
        p, v = self.target0, self.velocity
        return complex(p.real + v.real * t, p.imag + v.imag * t)

    def field_at(self, t: float) -> Field:
        return self.field.with_target(self.target_at(t))


class Waypoints(Mission):
    """Targets ``points`` visited in order; the next becomes active within ``radius`` of the nose.

    ``reached`` (0..n) is the number of waypoints reached so far and the index of the active one
    while it is < n (then the last stays active); the trajectory column ``waypoint`` holds it.
    """

    kind = "waypoints"

    def __init__(self, field: Field, points: Sequence[Sequence[float]], radius: float = 2.0) -> None:
        super().__init__(field)
        if len(points) == 0:
            raise ValueError("mission.waypoints needs at least one [x, y] for mission.kind = 'waypoints'")
        if not radius > 0:
            raise ValueError(f"mission.radius must be > 0, got {radius!r}")
        self.points = [complex(float(p[0]), float(p[1])) for p in points]
        self.fields = [field.with_target(p) for p in self.points]
        self.radius = float(radius)
        self.reached = 0

    @property
    def active(self) -> int:
        """Index of the waypoint J is centred on."""
        return min(self.reached, len(self.points) - 1)

    def field_at(self, t: float) -> Field:
        return self.fields[self.active]

    def after_step(self, t: float, sensor: complex) -> None:
        # the distance of the trajectory's column (Field.distance); a NaN pose never arrives
        while (self.reached < len(self.points)
               and float(self.fields[self.reached].distance(sensor.real, sensor.imag)) < self.radius):
            self.reached += 1

    def columns(self) -> dict[str, float]:
        return {"waypoint": float(self.reached)}

    def state(self) -> dict[str, Any]:
        return {"kind": self.kind, "reached": self.reached}

    def restore(self, state: Mapping[str, Any]) -> None:
        self.reached = int(state["reached"])


def make_mission(m: Mapping[str, Any], field: Field) -> Mission | None:
    """The mission of a resolved ``[mission]`` table on ``field``; None for a static source."""
    kind = m["kind"]
    if kind == "static":
        return None
    if kind == "moving":
        return MovingSource(field, m["velocity"])
    if kind == "waypoints":
        return Waypoints(field, m["waypoints"], m["radius"])
    raise ValueError(f"mission.kind must be one of {', '.join(MISSION_KINDS)}, got {kind!r}")
