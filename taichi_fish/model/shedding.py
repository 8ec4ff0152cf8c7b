"""Vortex shedding with the Kutta condition and momentum conservation (MODEL.md section 6,
paper eqs. 21-22, 27-28).

The new vortex sits at zeta_n = lambda (alpha - zeta_c). Its strength gamma_n and the body
velocities after the shed solve together: the balance I q = -(b Psi + p_old + gamma_n p_n) gives
q = q0 + gamma_n q1, and the Kutta condition Im(zeta_te w'(zeta_te)) = 0 is one linear scalar
equation in gamma_n once q is substituted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dynamics import Dynamics, solve
from .momentum import vortex_impulse


@dataclass(frozen=True)
class Shed:
    gamma: float  # strength of the new vortex (Gamma = -2 pi gamma)
    zeta: complex  # circle-plane position
    Z: complex  # world-frame position
    edge_velocity: complex  # w'(zeta_te) after the shed (zero to rounding, both parts)
    q: np.ndarray  # (Omega, U, V) after the shed
    q_before: np.ndarray | None = None  # (Omega, U, V) just before the shed


def shed_vortex(dyn: Dynamics, theta: float, z0: complex, zeta_y: float, Psi: float,
                Z: np.ndarray, gamma: np.ndarray, placement: float = 1.5,
                positions=None, external: tuple[float, complex] | None = None) -> Shed:
    """Strength and position of the vortex shed at this instant (nothing is modified).
    ``positions``: a kernel buffer already holding Z (``Dynamics.edge_sums``), or None; with
    one, Z is only counted (``Z.shape[0]``: held positions, ``model.positions``, will do).
    ``external``: the drag's (A_ext, P_ext) (MODEL.md section 10), which a shed does not change:
    the balance before and after it has that right-hand side."""
    system = dyn.system(zeta_y)
    shape = system.shape
    zeta_te = shape.zeta_te
    A_v, P_v, edge = dyn.edge_sums(system, theta, z0, Z, gamma, zeta_te, positions)
    zeta_n = placement * zeta_te
    A_n, P_n = vortex_impulse(system, np.array([zeta_n]), np.array([1.0]))

    q0 = solve(system, Psi, A_v, P_v, external)
    q1 = system.solve(0.0, A_n, P_n)  # linear in gamma_n; Psi enters q0 only
    image_n = shape.r_c**2 / np.conj(zeta_n)
    E0 = system.body_potential(*q0, Psi).derivative(zeta_te) + edge
    E1 = system.body_potential(*q1, 0.0).derivative(zeta_te) + 1j * (
        1.0 / (zeta_te - zeta_n) - 1.0 / (zeta_te - image_n)
    )
    denom = np.imag(zeta_te * E1)
    if not np.isfinite(denom) or denom == 0.0:
        raise FloatingPointError("Kutta condition is singular: the new vortex does not move the edge")
    gamma_n = -np.imag(zeta_te * E0) / denom
    Z_n = z0 + np.exp(1j * theta) * shape.F(zeta_n)
    return Shed(float(gamma_n), complex(zeta_n), complex(Z_n), complex(E0 + gamma_n * E1),
                q0 + gamma_n * q1, q0)
