"""The RK4 state and rate tuples of the body (``model.simulation``'s steps, MODEL.md 4-5, 10).

A state is (theta, z0, zeta_y, ctrl, Z); its rates are (Omega, dz0/dt, Psi, dctrl/dt, dZ/dt).
With drag on the body (MODEL.md section 10, ``model.drag``) both have a sixth slot: the impulse
(Pi, Lambda) of body and fluid, resp. its rates (F_w, dLambda/dt). Without drag the tuples have
five slots and nothing here touches the impulse, so a drag-free step is the paper model's bit
for bit. The wake slot holds host positions, or NO_WAKE when the stages' positions are in the
kernel buffers of ``model.wake_stepper``.
"""

from __future__ import annotations

import cmath

import numpy as np

from .drag import Drag

#: The wake slot of a body-only RK state or rate tuple (the wake is in the stepper's buffers).
NO_WAKE = np.zeros(0, np.complex128)


def rates(q: np.ndarray, theta: float, Psi: float, dctrl, dZ: np.ndarray) -> tuple:
    """The rate tuple (Omega, dz0/dt, Psi, dctrl/dt, dZ/dt) from (Omega, U, V) of the body."""
    Omega, U, V = q.tolist()
    dz0 = cmath.exp(1j * theta) * complex(U, V)  # as np.exp, without numpy's scalar cost
    return (Omega, dz0, Psi, np.asarray(dctrl, dtype=np.float64), dZ)


def body_rates(drag: Drag | None, ev, theta: float, z0: complex, Psi: float, dctrl,
               dZ: np.ndarray) -> tuple:
    """:func:`rates` of an evaluation ``ev``, with the drag's impulse rates in a sixth slot."""
    k = rates(ev.q, theta, Psi, dctrl, dZ)
    if drag is None:
        return k
    return k + (drag.rates(ev.system, theta, z0, ev.q, Psi),)


def external(drag: Drag | None, theta: float, z0: complex,
             impulse: tuple) -> tuple[float, complex] | None:
    """The drag's (A_ext, P_ext) of a state whose impulse slot is ``impulse`` (a state tuple's
    ``y[5:]``; ``()`` without drag), or None without drag."""
    return None if drag is None else drag.external(theta, z0, impulse[0])


def external_now(drag: Drag | None, state) -> tuple[float, complex] | None:
    """:func:`external` of a ``SimState``."""
    return None if drag is None else drag.external(state.theta, state.z0, (state.Pi, state.Lam))


def state_tuple(state, drag: Drag | None, wake) -> tuple:
    """(theta, z0, zeta_y, ctrl, wake) of a ``SimState``, with (Pi, Lambda) if there is drag."""
    y = (state.theta, state.z0, state.zeta_y, state.ctrl, wake)
    return y if drag is None else y + ((state.Pi, state.Lam),)


def set_body(state, drag: Drag | None, y: tuple) -> None:
    """Put the body part (theta, z0, zeta_y, ctrl[, impulse]) of an RK result ``y`` into ``state``."""
    state.theta, state.z0, state.zeta_y, state.ctrl = float(y[0]), complex(y[1]), float(y[2]), y[3]
    if drag is not None:
        state.Pi, state.Lam = complex(y[5][0]), float(y[5][1])


def shifted(y: tuple, k: tuple, h: float) -> tuple:
    """The RK stage state y + h k of y = (theta, z0, zeta_y, ctrl, Z[, (Pi, Lambda)]),
    componentwise (an empty controller state or wake, as for open-loop gaits, is passed
    through: numpy's cost is per call, not per element). Written out: it runs at every stage."""
    if len(y) > 5:  # the drag's impulse slot
        (Pi, Lam), (dPi, dLam) = y[5], k[5]
        return shifted(y[:5], k, h) + ((Pi + h * dPi, Lam + h * dLam),)
    theta, z0, zeta_y, ctrl, Z = y
    return (theta + h * k[0], z0 + h * k[1], zeta_y + h * k[2],
            ctrl if empty(ctrl) else ctrl + h * k[3], Z if empty(Z) else Z + h * k[4])


def rk4_combine(y: tuple, k1: tuple, k2: tuple, k3: tuple, k4: tuple, h: float) -> tuple:
    """y + h/6 (k1 + 2 k2 + 2 k3 + k4), componentwise as :func:`shifted`."""
    w = h / 6.0
    if len(y) > 5:  # the drag's impulse slot
        (Pi, Lam), a, b, c, d = y[5], k1[5], k2[5], k3[5], k4[5]
        return rk4_combine(y[:5], k1, k2, k3, k4, h) + (
            (Pi + w * (a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0]),
             Lam + w * (a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1])),)
    theta, z0, zeta_y, ctrl, Z = y
    return (theta + w * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            z0 + w * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            zeta_y + w * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            ctrl if empty(ctrl) else ctrl + w * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            Z if empty(Z) else Z + w * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]))


def empty(y) -> bool:
    return type(y) is np.ndarray and y.size == 0
