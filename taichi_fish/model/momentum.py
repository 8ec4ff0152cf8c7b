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
        _build(self, shape, fluid_density, body_density)

    @classmethod
    def reference(cls, shape: Shape, fluid_density: float = 1.0,
                  body_density: float = 1.0) -> MomentumSystem:
        """The same system assembled from :func:`basis`, :func:`added_mass_rows` and
        :class:`BodyMass` one call at a time: the readable form of :func:`_build`, which
        inlines them (tests/test_momentum.py checks that the two agree bit for bit)."""
        out = cls.__new__(cls)
        out.shape = shape
        out.rho = fluid_density
        ws = basis(shape)
        out.w_Omega, out.w_U, out.w_V, out.w_s = ws
        out._M = added_mass_rows(shape, fluid_density, ws)
        body = BodyMass.of(shape, body_density)
        out._body = (body.m_b, body.z_cm, body.dz_cm, body.I_cm)
        # Fluid rows: A_f = M[Omega, :] q, P_f = M[U, :] q + i M[V, :] q; then the body's.
        out._rows = [[m + b for m, b in zip(Mi, Bi, strict=True)]
                     for Mi, Bi in zip(out._M[:3], body.impulse_rows(), strict=True)]
        out._factors = _factor_spd3(out._rows)
        return out

    @cached_property
    def body(self) -> BodyMass:
        """The body's mass, centroid, centroid rate and inertia (MODEL.md sections 2 and 4)."""
        return BodyMass(*self._body)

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
        q0, q1, q2 = q.tolist() if type(q) is np.ndarray else (float(v) for v in q)
        (a0, a1, a2, a3), (b0, b1, b2, b3), (c0, c1, c2, c3) = self._rows
        pa, pb, pc = A_v, P_v.real, P_v.imag
        Ia, Ib, Ic = a0 * q0 + a1 * q1 + a2 * q2, b0 * q0 + b1 * q1 + b2 * q2, c0 * q0 + c1 * q1 + c2 * q2
        Ba, Bb, Bc = a3 * Psi, b3 * Psi, c3 * Psi
        ra, rb, rc = Ia + Ba + pa, Ib + Bb + pb, Ic + Bc + pc
        if not (math.isfinite(ra) and math.isfinite(rb) and math.isfinite(rc)):
            return float("inf")  # a NaN or inf term makes the sum so (max() would skip a NaN)
        worst = max(abs(ra), abs(rb), abs(rc))
        scale = max(abs(Ia), abs(Ba), abs(pa), abs(Ib), abs(Bb), abs(pb), abs(Ic), abs(Bc), abs(pc))
        return worst / (1.0 + scale)


def _build(out: MomentumSystem, shape: Shape, rho: float, rho_b: float) -> None:
    """Fill ``out`` with the basis (:func:`~taichi_fish.model.basis.basis`), the added mass
    (:func:`~taichi_fish.model.basis.added_mass_rows`), the body (:class:`BodyMass`) and the
    factored balance (MODEL.md sections 2-4), with those functions' expressions inlined term by
    term, in the same order, so every value is the same to the bit
    (:meth:`MomentumSystem.reference`): a new camber, i.e. every RK stage, then costs no
    function calls, loops or temporary lists (a lean host path)."""
    # basis (MODEL.md section 3)
    r2 = shape.r_c**2
    al, zc, mu = shape.alpha, shape.zeta_c, shape.mu
    a2 = al * al
    w_U = Laurent(-r2, a2, 0.0, zc)
    w_V = Laurent(-1j * r2, -1j * a2, 0.0, zc)
    zc2 = zc.real**2 + zc.imag**2
    const_omega = -0.5j * (r2 + zc2 + a2 * a2 / (r2 - zc2))
    # a subexpression that occurs several times is formed once (the same operation, the same bits)
    dzc, dal = shape.dzeta_c, shape.dalpha
    muzc, zq, mu2, tad = mu * zc, zc**2, mu**2, 2 * al * dal
    w_O = Laurent(-1j * r2 * (zc + a2 / zc), 1j * a2 * (muzc + a2 / muzc), 0.0, zc, const_omega)
    A1 = -r2 * (dzc + tad / zc - a2 * dzc / zq)
    A2 = r2 * dzc * (a2 / zq - mu2) + dzc.conjugate() * (a2 - mu2 * zq) - tad * mu * zc
    A3 = r2 * (tad / zq - 2 * a2 * dzc / zc**3)
    w_s = Laurent(A1, A2, A3, zc)
    out.w_Omega, out.w_U, out.w_V, out.w_s = w_O, w_U, w_V, w_s
    # added mass, M = rho pi Re(C G C^H) / r_c^2 (MODEL.md section 4): rows j of C are (a, b, d)
    q = -zc
    qc = q.conjugate()
    x = (q.real**2 + q.imag**2) / r2
    g = 1.0 / (1.0 - x)
    g2, qg, qcg, L = g * g, q * g, qc * g, -r2 * math.log1p(-x)
    scale = rho * math.pi / r2
    # rows j of C: w_Omega, w_U, w_V, w_s; the first three have d = 0.0 (a float, as in basis)
    a0, b0, a1, b1, a2_, b2, a3, b3, d3 = w_O.a, w_O.b, -r2, a2, w_V.a, w_V.b, A1, A2, A3
    d0 = d1 = d2 = 0.0
    a0c, b0c, d0c = a0.conjugate(), b0.conjugate(), d0.conjugate()
    a1c, b1c, d1c = a1.conjugate(), b1.conjugate(), d1.conjugate()
    a2c, b2c, d2c = a2_.conjugate(), b2.conjugate(), d2.conjugate()
    a3c, b3c, d3c = a3.conjugate(), b3.conjugate(), d3.conjugate()
    t0, t1, t2 = a0 + b0 - q * d0, a0 + g2 * b0 - qg * d0, L * d0 - qc * a0 - qcg * b0
    m00 = scale * (t0 * a0c + t1 * b0c + t2 * d0c).real
    m01 = scale * (t0 * a1c + t1 * b1c + t2 * d1c).real
    m02 = scale * (t0 * a2c + t1 * b2c + t2 * d2c).real
    m03 = scale * (t0 * a3c + t1 * b3c + t2 * d3c).real
    t0, t1, t2 = a1 + b1 - q * d1, a1 + g2 * b1 - qg * d1, L * d1 - qc * a1 - qcg * b1
    m11 = scale * (t0 * a1c + t1 * b1c + t2 * d1c).real
    m12 = scale * (t0 * a2c + t1 * b2c + t2 * d2c).real
    m13 = scale * (t0 * a3c + t1 * b3c + t2 * d3c).real
    t0, t1, t2 = a2_ + b2 - q * d2, a2_ + g2 * b2 - qg * d2, L * d2 - qc * a2_ - qcg * b2
    m22 = scale * (t0 * a2c + t1 * b2c + t2 * d2c).real
    m23 = scale * (t0 * a3c + t1 * b3c + t2 * d3c).real
    t0, t1, t2 = a3 + b3 - q * d3, a3 + g2 * b3 - qg * d3, L * d3 - qc * a3 - qcg * b3
    m33 = scale * (t0 * a3c + t1 * b3c + t2 * d3c).real
    out._M = [[m00, m01, m02, m03], [m01, m11, m12, m13], [m02, m12, m22, m23], [m03, m13, m23, m33]]
    # the body (Shape.area, z_cm, dz_cm, polar_moment, I_cm; BodyMass.impulse_rows)
    r_c = shape.r_c
    one_mu2, mu3 = 1.0 - mu2, mu**3
    area = math.pi * r_c**2 * one_mu2
    z = (zc + mu3 * zc.conjugate()) / one_mu2
    dz = (dzc + mu3 * dzc.conjugate()) / one_mu2
    rr = r_c * r_c
    xp = zc2 / rr
    c4 = (a2 * a2 / rr) ** 2
    polar = 0.5 * math.pi * (rr * rr + 2.0 * rr * zc2 - c4 * (1.0 + 2.0 * xp) / (1.0 - xp) ** 4)
    I_cm = rho_b * (polar - area * (z.real**2 + z.imag**2))
    m = rho_b * area
    out._body = (m, z, dz, I_cm)
    e0, e1, e2 = 1j * z, 1.0 + 0j, 1j
    zcc = z.conjugate()
    out._rows = rows = [
        [m00 + (m * (zcc * e0).imag + I_cm), m01 + m * (zcc * e1).imag, m02 + m * (zcc * e2).imag,
         m03 + m * (zcc * dz).imag],
        [m01 + m * e0.real, m11 + m * e1.real, m12 + m * e2.real, m13 + m * dz.real],
        [m02 + m * e0.imag, m12 + m * e1.imag, m22 + m * e2.imag, m23 + m * dz.imag],
    ]
    out._factors = _factor_spd3(rows)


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
