"""Drag on the body: an external force and torque and the two impulse states they drive
(MODEL.md section 10; an extension, not in the paper, off by default).

The law acts on the centroid velocity v_cm of MODEL.md section 4 (body-frame components,
v_t = Re v_cm along the chord, v_n = Im v_cm across it) and on Omega:

    F_b = -[(k_t + c_t |v_cm|) v_t + i (k_n + c_n |v_cm|) v_n],    tau = -(k_r + c_r |Omega|) Omega.

World frame F_w = e^{i theta} F_b, applied at the centroid Z_cm = z0 + e^{i theta} z_cm. The
total impulse of body and fluid is then no longer zero; its rates are the external load,

    dPi/dt = F_w,    dLambda/dt = tau + Im(conj(Z_cm) F_w)     (world frame, about the origin),

and the balance of section 4 gains the right-hand side (A_ext, Re P_ext, Im P_ext), the same
impulse in body-frame components about the body-frame origin:

    P_ext = e^{-i theta} Pi,    A_ext = Lambda - Im(conj(z0) Pi).

``impulse`` below is the pair (Pi, Lambda) (complex, float), the state a
:class:`~taichi_fish.model.simulation.Simulation` integrates with the body; ``external`` the
pair (A_ext, P_ext) a momentum solve subtracts from the vortex impulse (A_v, P_v).
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Mapping
from dataclasses import astuple, dataclass, fields

import numpy as np

from .momentum import MomentumSystem

#: The trajectory columns of the drag (world frame, torque about the centroid) and D.
DRAG_COLUMNS = ("drag_x", "drag_y", "drag_torque", "dissipation")

#: (Pi, Lambda): world-frame linear impulse and angular impulse about the world origin.
Impulse = tuple[complex, float]


@dataclass(frozen=True)
class DragLaw:
    """The coefficients of MODEL.md section 10 (all >= 0; all zero: the paper's model).

    ``k_t``, ``k_n``: linear drag along and across the chord; ``c_t``, ``c_n``: quadratic
    (times |v_cm|); ``k_r``, ``c_r``: linear and quadratic rotational drag.
    """

    k_t: float = 0.0
    k_n: float = 0.0
    c_t: float = 0.0
    c_n: float = 0.0
    k_r: float = 0.0
    c_r: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"drag.{f.name} must be a finite number >= 0, got {v!r}")

    @classmethod
    def from_config(cls, section: Mapping[str, float]) -> DragLaw:
        """The law of a resolved ``[drag]`` config section."""
        return cls(**{f.name: float(section.get(f.name, 0.0)) for f in fields(cls)})

    @property
    def active(self) -> bool:
        """Whether any coefficient is non-zero (with none, nothing of this module runs)."""
        return any(v != 0.0 for v in astuple(self))

    def body_loads(self, v_cm: complex, Omega: float) -> tuple[complex, float]:
        """(F_b, tau): the drag force in body-frame components and the torque about the centroid."""
        speed = abs(v_cm)
        F_b = -complex((self.k_t + self.c_t * speed) * v_cm.real,
                       (self.k_n + self.c_n * speed) * v_cm.imag)
        return F_b, -(self.k_r + self.c_r * abs(Omega)) * Omega


def centroid_velocity(system: MomentumSystem, q, Psi: float) -> complex:
    """v_cm = U + iV + i Omega z_cm + (dz_cm/dzeta_y) Psi (body-frame components, MODEL.md 4)."""
    Omega, U, V = (float(x) for x in q[:3])
    _, z_cm, dz_cm, _ = system._body  # (m_b, z_cm, dz_cm, I_cm), as MomentumSystem keeps it
    return complex(U, V) + 1j * Omega * z_cm + dz_cm * Psi


def dissipation(F_b: complex, tau: float, v_cm: complex, Omega: float) -> float:
    """D = -Re(conj(F_b) v_cm) - tau Omega: the rate at which the drag takes energy (>= 0)."""
    return -(F_b.real * v_cm.real + F_b.imag * v_cm.imag) - tau * Omega


class Drag:
    """A :class:`DragLaw` in the form the time stepper and the recorder call (MODEL.md 10)."""

    def __init__(self, law: DragLaw):
        self.law = law

    @staticmethod
    def external(theta: float, z0: complex, impulse: Impulse) -> tuple[float, complex]:
        """(A_ext, P_ext): the impulse (Pi, Lambda) in body-frame components, angular about z0."""
        Pi, Lam = impulse
        return Lam - (z0.real * Pi.imag - z0.imag * Pi.real), cmath.exp(-1j * theta) * Pi

    def loads(self, system: MomentumSystem, q, Psi: float) -> tuple[complex, float, complex]:
        """(F_b, tau, v_cm) at body velocities q = (Omega, U, V) and shape rate Psi."""
        v_cm = centroid_velocity(system, q, Psi)
        F_b, tau = self.law.body_loads(v_cm, float(q[0]))
        return F_b, tau, v_cm

    def rates(self, system: MomentumSystem, theta: float, z0: complex, q, Psi: float) -> Impulse:
        """(dPi/dt, dLambda/dt) = (F_w, tau + Im(conj(Z_cm) F_w))."""
        F_b, tau, _ = self.loads(system, q, Psi)
        rot = cmath.exp(1j * theta)
        F_w = rot * F_b
        Z_cm = z0 + rot * system._body[1]
        return F_w, tau + (Z_cm.real * F_w.imag - Z_cm.imag * F_w.real)

    def external_rate(self, system: MomentumSystem, theta: float, z0: complex, impulse: Impulse,
                      q, Psi: float) -> tuple[float, complex]:
        """d/dt of (A_ext, P_ext) (body frame), what the differentiated balance gains
        (``loads.body_acceleration``): P_ext' = F_b - i Omega P_ext,
        A_ext' = tau + Im(conj(z_cm) F_b) - Im(conj(U + iV) P_ext)."""
        F_b, tau, _ = self.loads(system, q, Psi)
        _, P_ext = self.external(theta, z0, impulse)
        Omega, U, V = (float(x) for x in q[:3])
        z_cm = system._body[1]
        dA = tau + (z_cm.conjugate() * F_b).imag - (complex(U, -V) * P_ext).imag
        return dA, F_b - 1j * Omega * P_ext

    def columns(self, system: MomentumSystem, theta: float, q, Psi: float) -> dict[str, float]:
        """DRAG_COLUMNS of one evaluation: F_w, tau (about the centroid) and D."""
        F_b, tau, v_cm = self.loads(system, q, Psi)
        F_w = cmath.exp(1j * theta) * F_b
        return dict(zip(DRAG_COLUMNS, (F_w.real, F_w.imag, tau,
                                       dissipation(F_b, tau, v_cm, float(q[0]))), strict=True))


def make_drag(law: DragLaw | None) -> Drag | None:
    """A :class:`Drag` for an active law, else None (the step then computes nothing of it)."""
    return Drag(law) if law is not None and law.active else None


class DragTotals:
    """``drag_work``: the trapezoid of the ``dissipation`` column over the recorded rows,
    accumulated one row at a time (as ``loads.LoadTotals`` does for the power)."""

    def __init__(self, names: list[str]) -> None:
        self._ix = (names.index("t"), names.index("dissipation"))
        self.n = 0
        self.t = self.D = self.work = 0.0

    @classmethod
    def for_columns(cls, names: list[str]) -> DragTotals | None:
        return cls(names) if "dissipation" in names else None

    def add(self, row) -> None:
        t, D = (float(row[i]) for i in self._ix)
        if self.n:
            self.work += 0.5 * (D + self.D) * (t - self.t)
        self.n += 1
        self.t, self.D = t, D

    def state(self) -> dict[str, float]:
        return {"n": self.n, "t": self.t, "D": self.D, "work": self.work}

    def restore(self, state: Mapping[str, float]) -> None:
        self.n, self.t, self.D, self.work = (state[k] for k in ("n", "t", "D", "work"))

    def summary(self) -> dict[str, float]:
        return {"drag_work": self.work}


def drag_work(trajectory: Mapping[str, np.ndarray]) -> dict[str, float]:
    """:class:`DragTotals` of a whole trajectory (``{}`` without a dissipation column)."""
    if "dissipation" not in trajectory:
        return {}
    totals = DragTotals(["t", "dissipation"])
    for row in zip(np.asarray(trajectory["t"], float).tolist(),
                   np.asarray(trajectory["dissipation"], float).tolist(), strict=True):
        totals.add(row)
    return totals.summary()
