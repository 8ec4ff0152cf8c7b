"""Impulse of fluid and body and the 3x3 momentum balance (MODEL.md section 4, eqs. 8-18).

All impulses are body-frame components; the unknowns are (Omega, U, V). The balance
P_f + P_v + P_b = 0, A_f + A_v + A_b = 0 is written I (Omega, U, V)^T = -(b Psi + p) with
rows (A, P_x, P_y) as in paper eq. 17; I and b depend on zeta_y only (:class:`MomentumSystem`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .basis import Laurent, added_mass, basis
from .shape import Shape


@dataclass(frozen=True)
class BodyMass:
    """Uniform body of density rho_b: mass, centroid and its rate, inertia about the centroid."""

    m_b: float
    z_cm: complex
    dz_cm: complex
    I_cm: float

    @classmethod
    def of(cls, shape: Shape, body_density: float) -> BodyMass:
        return cls(body_density * shape.area, shape.z_cm, shape.dz_cm, shape.I_cm(body_density))

    def impulse_matrix(self) -> np.ndarray:
        """4x4 body impulse map (rows A, Px, Py; cols Omega, U, V, Psi), MODEL.md section 4.

        v_cm = U + iV + i Omega z_cm + dz_cm Psi;  P_b = m_b v_cm;
        A_b = m_b Im(conj(z_cm) v_cm) + I_cm Omega.
        """
        e = np.array([1j * self.z_cm, 1.0, 1j, self.dz_cm])  # d v_cm / d q_j
        out = np.empty((3, 4))
        out[0] = self.m_b * np.imag(np.conj(self.z_cm) * e)
        out[0, 0] += self.I_cm
        out[1] = self.m_b * e.real
        out[2] = self.m_b * e.imag
        return out


class MomentumSystem:
    """Everything of the balance that depends on zeta_y alone, computed once per evaluation."""

    def __init__(self, shape: Shape, fluid_density: float = 1.0, body_density: float = 1.0):
        self.shape = shape
        self.rho = fluid_density
        ws = basis(shape)
        self.w_Omega, self.w_U, self.w_V, self.w_s = ws
        self.M = added_mass(shape, fluid_density, ws)
        self.body = BodyMass.of(shape, body_density)
        # Fluid rows: A_f = M[Omega, :] q, P_f = M[U, :] q + i M[V, :] q.
        total = self.M[:3, :] + self.body.impulse_matrix()
        total.flags.writeable = False  # a Dynamics shares one system per camber (read-only)
        self.I = total[:, :3]
        self.b = total[:, 3]

    def body_potential(self, Omega: float, U: float, V: float, Psi: float) -> Laurent:
        """The non-vortex part of w as one Laurent triple: U w_U + V w_V + Omega w_Omega + Psi w_s."""
        wO, wU, wV, ws = self.w_Omega, self.w_U, self.w_V, self.w_s
        return Laurent(
            Omega * wO.a + U * wU.a + V * wV.a + Psi * ws.a,
            Omega * wO.b + U * wU.b + V * wV.b + Psi * ws.b,
            Omega * wO.d + U * wU.d + V * wV.d + Psi * ws.d,
            wU.zeta_c,
            Omega * wO.const + U * wU.const + V * wV.const + Psi * ws.const,
        )

    def solve(self, Psi: float, A_v: float, P_v: complex) -> np.ndarray:
        """(Omega, U, V) from I q = -(b Psi + p), p = (A_v, Re P_v, Im P_v)."""
        rhs = -(self.b * Psi + np.array([A_v, P_v.real, P_v.imag]))
        return np.linalg.solve(self.I, rhs)

    def residual(self, q: np.ndarray, Psi: float, A_v: float, P_v: complex) -> float:
        """Relative max-norm of the balance I q + b Psi + p: |sum| / (1 + max |term|);
        zero up to rounding after :meth:`solve`."""
        p = np.array([A_v, P_v.real, P_v.imag])
        terms = (self.I @ q, self.b * Psi, p)
        r = terms[0] + terms[1] + terms[2]
        scale = 1.0 + max(float(np.abs(t).max()) for t in terms)
        out = float(np.abs(r).max()) / scale
        return out if np.isfinite(out) else float("inf")


def vortex_impulse(system: MomentumSystem, zeta: np.ndarray, gamma: np.ndarray):
    """Vortex impulse (A_v, P_v), numpy form of MODEL.md section 4 (O(1) per vortex).

    P_v = 2 pi i rho sum gamma_k (zeta_k - r_c^2/conj zeta_k);
    A_v = rho sum gamma_k [2 pi Im w_Omega(zeta_k) + pi |F(zeta_k)|^2] (w_Omega with its constant).
    The simulation uses the Taichi kernel of the same sums; this is its reference.
    """
    zeta = np.asarray(zeta, dtype=np.complex128)
    gamma = np.asarray(gamma, dtype=np.float64)
    r2 = system.shape.r_c**2
    P = 2j * np.pi * system.rho * np.sum(gamma * (zeta - r2 / np.conj(zeta)))
    A = system.rho * np.sum(
        gamma * (2 * np.pi * np.imag(system.w_Omega(zeta)) + np.pi * np.abs(system.shape.F(zeta)) ** 2)
    )
    return float(A), complex(P)
