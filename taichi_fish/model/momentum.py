"""Impulse of fluid and body and the 3x3 momentum balance (MODEL.md section 4, eqs. 8-18).

All impulses are body-frame components; the unknowns are (Omega, U, V). The balance
P_f + P_v + P_b = 0, A_f + A_v + A_b = 0 is written I (Omega, U, V)^T = -(b Psi + p) with
rows (A, P_x, P_y) as in paper eq. 17; I and b depend on zeta_y only (:class:`MomentumSystem`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .basis import Laurent, added_mass_rows, basis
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
        """The body of ``shape`` (MODEL.md sections 2 and 4)."""
        return cls(body_density * shape.area, shape.z_cm, shape.dz_cm, shape.I_cm(body_density))

    def impulse_matrix(self) -> np.ndarray:
        """3x4 body impulse map (rows A, Px, Py; cols Omega, U, V, Psi), MODEL.md section 4.

        v_cm = U + iV + i Omega z_cm + dz_cm Psi;  P_b = m_b v_cm;
        A_b = m_b Im(conj(z_cm) v_cm) + I_cm Omega.
        """
        return np.array(self.impulse_rows())

    def impulse_rows(self) -> list[list[float]]:
        """:meth:`impulse_matrix` as nested lists of floats."""
        m, z = self.m_b, complex(self.z_cm)
        e = (1j * z, 1.0 + 0j, 1j, complex(self.dz_cm))  # d v_cm / d q_j
        zc = z.conjugate()
        rows = [[m * (zc * ej).imag for ej in e], [m * ej.real for ej in e], [m * ej.imag for ej in e]]
        rows[0][0] += self.I_cm
        return rows


class MomentumSystem:
    """Everything of the balance that depends on zeta_y alone, computed once per camber.

    Built in scalar arithmetic, with I factored once (:func:`_factor_spd3`): a new camber at
    every RK stage costs ~15 us instead of ~80 us with numpy's small arrays and LAPACK. The
    arrays ``M``, ``I``, ``b`` are made on first access (read-only: a Dynamics shares a system).
    """

    def __init__(self, shape: Shape, fluid_density: float = 1.0, body_density: float = 1.0):
        self.shape = shape
        self.rho = fluid_density
        ws = basis(shape)
        self.w_Omega, self.w_U, self.w_V, self.w_s = ws
        self._M = added_mass_rows(shape, fluid_density, ws)
        self.body = BodyMass.of(shape, body_density)
        # Fluid rows: A_f = M[Omega, :] q, P_f = M[U, :] q + i M[V, :] q; then the body's.
        self._rows = [[m + b for m, b in zip(Mi, Bi, strict=True)]
                      for Mi, Bi in zip(self._M[:3], self.body.impulse_rows(), strict=True)]
        self._factors = _factor_spd3(self._rows)

    @cached_property
    def M(self) -> np.ndarray:
        """4x4 added mass of the fluid (:func:`~taichi_fish.model.basis.added_mass`)."""
        return _read_only(np.array(self._M))

    @cached_property
    def _total(self) -> np.ndarray:
        return _read_only(np.array(self._rows))

    @property
    def I(self) -> np.ndarray:  # noqa: E743 (the matrix I of paper eq. 17)
        """3x3 matrix of the balance over (Omega, U, V), rows (A, P_x, P_y) (paper eq. 17)."""
        return self._total[:, :3]

    @property
    def b(self) -> np.ndarray:
        """The Psi column of the balance."""
        return self._total[:, 3]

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
        """(Omega, U, V) from I q = -(b Psi + p), p = (A_v, Re P_v, Im P_v) (paper eq. 17-18)."""
        r0, r1, r2 = self._rows
        y0, y1, y2 = -(r0[3] * Psi + A_v), -(r1[3] * Psi + P_v.real), -(r2[3] * Psi + P_v.imag)
        f = self._factors
        if f is None:  # a pivot that is not positive (never seen): LAPACK's pivoted solve
            return np.linalg.solve(self.I, np.array((y0, y1, y2)))
        a01, a02, l10, l20, l21, d0, d1, d2, u12 = f
        y1 -= l10 * y0
        x2 = (y2 - l20 * y0 - l21 * y1) / d2
        x1 = (y1 - u12 * x2) / d1
        return np.array(((y0 - a01 * x1 - a02 * x2) / d0, x1, x2))

    def residual(self, q: np.ndarray, Psi: float, A_v: float, P_v: complex) -> float:
        """Relative max-norm of the balance I q + b Psi + p: |sum| / (1 + max |term|);
        zero up to rounding after :meth:`solve`; inf if anything is not finite."""
        q0, q1, q2 = (float(v) for v in q)
        worst = scale = 0.0
        for row, p in zip(self._rows, (A_v, P_v.real, P_v.imag), strict=True):
            Iq = row[0] * q0 + row[1] * q1 + row[2] * q2
            bP = row[3] * Psi
            r = Iq + bP + p
            if not math.isfinite(r):  # a NaN or inf term makes the sum so (max() would skip a NaN)
                return float("inf")
            worst = max(worst, abs(r))
            scale = max(scale, abs(Iq), abs(bP), abs(p))
        return worst / (1.0 + scale)


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _factor_spd3(rows: list[list[float]]) -> tuple | None:
    """Gaussian elimination of the 3x3 block I = rows[:, :3] without pivoting: backward stable
    for a symmetric positive definite matrix, which I is (the Hessian of the kinetic energy of
    body and fluid in (Omega, U, V)). All nine entries are used, not one triangle. Returns the
    factors for :meth:`MomentumSystem.solve`, or None if a pivot is not positive."""
    (a00, a01, a02, _), (a10, a11, a12, _), (a20, a21, a22, _) = rows
    if not a00 > 0.0:
        return None
    l10, l20 = a10 / a00, a20 / a00
    d1 = a11 - l10 * a01
    if not d1 > 0.0:
        return None
    u12 = a12 - l10 * a02
    l21 = (a21 - l20 * a01) / d1
    d2 = (a22 - l20 * a02) - l21 * u12
    if not (d2 > 0.0 and math.isfinite(d2)):
        return None
    return a01, a02, l10, l20, l21, a00, d1, d2, u12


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
