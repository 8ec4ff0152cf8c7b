"""Basis potentials of the body motion and the added-mass matrix (MODEL.md sections 3-4).

Each basis potential has the form (circle plane, per unit velocity)

    w_j(zeta) = a_j / zeta + b_j / (zeta + zeta_c) + d_j log((zeta + zeta_c) / zeta)

so it is stored as a :class:`Laurent` triple (a, b, d). Its Laurent coefficients are
c_n = a delta_{n1} + b q^{n-1} - d q^n / n with q = -zeta_c, which gives the added mass
M_jk = rho pi sum_n n Re(c_n^j conj c_n^k) r_c^{-2n} in closed form (geometric and log series).
The FFT recipe of section 3 is kept in :func:`fft_coefficients` as the independent cross-check.

Order of motions everywhere: (Omega, U, V, Psi) = indices 0..3.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .shape import Shape

MOTIONS = ("Omega", "U", "V", "Psi")


class Laurent(NamedTuple):
    """w(zeta) = a/zeta + b/(zeta+zeta_c) + d log((zeta+zeta_c)/zeta), plus optional constant.

    An immutable named tuple: five of them are made per camber, i.e. at every RK stage, and a
    tuple is built several times faster than a frozen dataclass.
    """

    a: complex
    b: complex
    d: complex
    zeta_c: complex
    const: complex = 0.0

    def __call__(self, zeta):
        s = zeta + self.zeta_c
        return self.a / zeta + self.b / s + self.d * np.log(s / zeta) + self.const

    def derivative(self, zeta):
        s = zeta + self.zeta_c
        return -self.a / zeta**2 - self.b / s**2 + self.d * (1.0 / s - 1.0 / zeta)

    def coefficients(self, n_max: int) -> np.ndarray:
        """Laurent coefficients c_1..c_{n_max} of the zeta^{-n} series (constant excluded)."""
        n = np.arange(1, n_max + 1)
        q = -self.zeta_c
        c = self.b * q ** (n - 1) - self.d * q**n / n
        c[0] += self.a
        return c


def basis(shape: Shape) -> tuple[Laurent, Laurent, Laurent, Laurent]:
    """Closed-form (w_Omega, w_U, w_V, w_s) of MODEL.md section 3; w_Omega carries its constant."""
    r2 = shape.r_c**2
    al, zc, mu = shape.alpha, shape.zeta_c, shape.mu
    a2 = al * al
    w_U = Laurent(-r2, a2, 0.0, zc)
    w_V = Laurent(-1j * r2, -1j * a2, 0.0, zc)
    zc2 = zc.real**2 + zc.imag**2
    const_omega = -0.5j * (r2 + zc2 + a2 * a2 / (r2 - zc2))
    w_O = Laurent(
        -1j * r2 * (zc + a2 / zc),
        1j * a2 * (mu * zc + a2 / (mu * zc)),
        0.0,
        zc,
        const_omega,
    )
    dzc, dal = shape.dzeta_c, shape.dalpha
    A1 = -r2 * (dzc + 2 * al * dal / zc - a2 * dzc / zc**2)
    A2 = r2 * dzc * (a2 / zc**2 - mu**2) + dzc.conjugate() * (a2 - mu**2 * zc**2) - 2 * al * dal * mu * zc
    A3 = r2 * (2 * al * dal / zc**2 - 2 * a2 * dzc / zc**3)
    w_s = Laurent(A1, A2, A3, zc)
    return w_O, w_U, w_V, w_s


class LaurentRate(NamedTuple):
    """dw/dzeta_y at fixed zeta of a :class:`Laurent` w, in the closed form

        a/zeta + b/s + e/s^2 + d log(s/zeta) + const,   s = zeta + zeta_c:

    with w's coefficient rates (a', b', d', const') and zeta_c' (the centre moves),
    a = a', b = b' + d zeta_c', e = -b zeta_c', d = d' (:func:`basis_rates`)."""

    a: complex
    b: complex
    e: complex
    d: complex
    zeta_c: complex
    const: complex = 0.0

    def __call__(self, zeta):
        s = zeta + self.zeta_c
        inv = 1.0 / s
        out = self.a / zeta + inv * (self.b + self.e * inv) + self.const
        return out + self.d * np.log(s / zeta) if self.d != 0 else out


def combine_rates(weights, rates: tuple[LaurentRate, ...]) -> LaurentRate:
    """sum_j weights[j] rates[j] for rates of one shape (one zeta_c), e.g. the rate of the body
    potential sum_j q_j w_j."""
    a = b = e = d = const = 0j
    for w, r in zip(np.asarray(weights, dtype=np.float64).tolist(), rates, strict=True):
        a, b, e, d, const = a + w * r.a, b + w * r.b, e + w * r.e, d + w * r.d, const + w * r.const
    return LaurentRate(a, b, e, d, rates[0].zeta_c, const)


def coefficient_rates(shape: Shape, ws: tuple[Laurent, ...] | None = None
                      ) -> list[tuple[complex, complex, complex, complex]]:
    """d/dzeta_y of the coefficients (a, b, d, const) of (w_Omega, w_U, w_V, w_s) in closed form:
    the expressions of :func:`basis` differentiated with zeta_c', alpha' and zeta_c'' = k_x c'',
    alpha'' = -k_a c'' (MODEL.md sections 2-3). With a2 = alpha^2, a2' = 2 alpha alpha',
    a2'' = 2 (alpha'^2 + alpha alpha''), Z2 = |zeta_c|^2:

        w_U: b' = a2';  w_V: b' = -i a2';
        w_Omega: a' = -i r_c^2 (zeta_c' + a2'/zeta_c - a2 zeta_c'/zeta_c^2),
                 b' = i a2' (mu zeta_c + a2/(mu zeta_c))
                      + i a2 (mu zeta_c' + a2'/(mu zeta_c) - a2 zeta_c'/(mu zeta_c^2)),
                 const' = -(i/2) (Z2' + 2 a2 a2'/(r_c^2 - Z2) + a2^2 Z2'/(r_c^2 - Z2)^2);
        w_s: the rates of A1, A2, A3 (below, term by term).

    The coefficients of w_s grow like |zeta_c|^-3 and their rates like |zeta_c|^-4; differentiated
    exactly they cancel on the circle as the values do (a difference quotient of them would not).
    """
    if ws is None:
        ws = basis(shape)
    r2 = shape.r_c**2
    al, zc, mu = shape.alpha, shape.zeta_c, shape.mu
    dzc, dal, d2zc, d2al = shape.dzeta_c, shape.dalpha, shape.d2zeta_c, shape.d2alpha
    a2, da2, d2a2 = al * al, 2.0 * al * dal, 2.0 * (dal * dal + al * d2al)
    zc2, zc3, zc4 = zc * zc, zc**3, zc**4
    mu2, muzc = mu * mu, mu * zc
    Z2 = zc.real**2 + zc.imag**2
    dZ2 = 2.0 * (zc.real * dzc.real + zc.imag * dzc.imag)
    den = r2 - Z2
    da_O = -1j * r2 * (dzc + da2 / zc - a2 * dzc / zc2)
    db_O = (1j * da2 * (muzc + a2 / muzc)
            + 1j * a2 * (mu * dzc + da2 / muzc - a2 * dzc / (muzc * zc)))
    dconst_O = -0.5j * (dZ2 + 2.0 * a2 * da2 / den + a2 * a2 * dZ2 / den**2)
    # w_s = A1/zeta + A2/s + A3 log(s/zeta); d2zc is real (conj(zeta_c'') = zeta_c'')
    dA1 = -r2 * (d2zc + d2a2 / zc - da2 * dzc / zc2 - (da2 * dzc + a2 * d2zc) / zc2
                 + 2.0 * a2 * dzc * dzc / zc3)
    dA2 = (r2 * d2zc * (a2 / zc2 - mu2) + r2 * dzc * (da2 / zc2 - 2.0 * a2 * dzc / zc3)
           + d2zc * (a2 - mu2 * zc2) + dzc.conjugate() * (da2 - 2.0 * mu2 * zc * dzc)
           - mu * (d2a2 * zc + da2 * dzc))
    dA3 = r2 * (d2a2 / zc2 - 2.0 * da2 * dzc / zc3 - 2.0 * (da2 * dzc + a2 * d2zc) / zc3
                + 6.0 * a2 * dzc * dzc / zc4)
    return [(da_O, db_O, 0.0, dconst_O), (0.0, da2, 0.0, 0.0), (0.0, -1j * da2, 0.0, 0.0),
            (dA1, dA2, dA3, 0.0)]


def basis_rates(shape: Shape, ws: tuple[Laurent, ...] | None = None
                ) -> tuple[LaurentRate, LaurentRate, LaurentRate, LaurentRate]:
    """dw_j/dzeta_y at fixed zeta of (w_Omega, w_U, w_V, w_s) (:class:`LaurentRate`)."""
    if ws is None:
        ws = basis(shape)
    dzc = shape.dzeta_c
    return tuple(LaurentRate(da, db + w.d * dzc, -w.b * dzc, dd, w.zeta_c, dc)
                 for w, (da, db, dd, dc) in zip(ws, coefficient_rates(shape, ws), strict=True))


def added_mass_rate(shape: Shape, fluid_density: float = 1.0,
                    ws: tuple[Laurent, ...] | None = None) -> np.ndarray:
    """dM/dzeta_y (4 x 4) of :func:`added_mass` in closed form: M = rho pi Re(C G C^H) / r_c^2
    with C the rows (a_j, b_j, d_j), so dM = rho pi Re(C' G C^H + C G' C^H + C G C'^H) / r_c^2,
    C' from :func:`coefficient_rates` and G' from q' = -zeta_c', x' = Z2'/r_c^2, g' = g^2 x',
    L' = r_c^2 g x'."""
    if ws is None:
        ws = basis(shape)
    r2 = shape.r_c**2
    q, dq = -shape.zeta_c, -shape.dzeta_c
    qc, dqc = q.conjugate(), dq.conjugate()
    x = (q.real**2 + q.imag**2) / r2
    dx = 2.0 * (q.real * dq.real + q.imag * dq.imag) / r2
    g = 1.0 / (1.0 - x)
    dg = g * g * dx
    G = np.array([[1.0, 1.0, -qc], [1.0, g * g, -qc * g], [-q, -q * g, -r2 * math.log1p(-x)]])
    dG = np.array([[0.0, 0.0, -dqc], [0.0, 2.0 * g * dg, -(dqc * g + qc * dg)],
                   [-dq, -(dq * g + q * dg), r2 * g * dx]])
    C = np.array([[w.a, w.b, w.d] for w in ws], dtype=np.complex128)
    dC = np.array([r[:3] for r in coefficient_rates(shape, ws)], dtype=np.complex128)
    Ch = C.conj().T
    S = dC @ G @ Ch + C @ dG @ Ch + C @ G @ dC.conj().T
    return fluid_density * math.pi / r2 * S.real


def added_mass(shape: Shape, fluid_density: float = 1.0,
               ws: tuple[Laurent, Laurent, Laurent, Laurent] | None = None) -> np.ndarray:
    """4x4 added-mass matrix over (Omega, U, V, Psi) in closed form (MODEL.md section 4).

    With c_n = a delta_{n1} + b q^{n-1} - d q^n/n and x = |zeta_c|^2/r_c^2 the series
    S_jk = sum_n n c_n^j conj(c_n^k) r_c^{-2n} sums term by term to S = C G C^H, where the rows
    of C are (a_j, b_j, d_j) and G is the 3x3 Gram matrix of the three coefficient sequences:
    sum n x^{n-1} = 1/(1-x)^2, sum x^{n-1} = 1/(1-x), sum x^n/n = -log(1-x).

    The reference values of MODEL.md section 9 (mu = 0.74, r_c = rho = 1, fluid only):

    >>> import numpy as np
    >>> M = added_mass(Shape(0.0))
    >>> print(np.round(M, 6) + 0.0)          # + 0.0 prints -0.0 as 0.0
    [[ 3.46189   0.        0.455812  0.635959]
     [ 0.        0.316187  0.        0.      ]
     [ 0.455812  0.        9.407671 12.324233]
     [ 0.635959  0.       12.324233 16.712367]]
    >>> M = added_mass(Shape(0.2))
    >>> [round(float(v), 6) for v in (M[0, 0], M[0, 1], M[1, 1], M[1, 3], M[2, 2])]
    [2.958009, 0.635713, 0.498016, -0.022386, 9.225841]

    and the FFT recipe of section 3, an independent computation, agrees:

    >>> M_fft = added_mass_from_coefficients(fft_coefficients(Shape(0.2)), r_c=1.0)
    >>> bool(np.allclose(M_fft, M, rtol=0, atol=1e-10))
    True
    """
    return np.array(added_mass_rows(shape, fluid_density, ws))


def added_mass_rows(shape: Shape, fluid_density: float = 1.0,
                    ws: tuple[Laurent, Laurent, Laurent, Laurent] | None = None) -> list[list[float]]:
    """:func:`added_mass` as nested lists, M = rho pi Re(C G C^H) in scalar arithmetic: a few
    microseconds, where numpy's small arrays cost tens (it is computed for every new camber,
    i.e. at every RK stage). G is Hermitian: the upper triangle is mirrored, M is symmetric.
    """
    if ws is None:  # the basis of this shape, if the caller has it already
        ws = basis(shape)
    r2 = shape.r_c**2
    q = -shape.zeta_c
    qc = q.conjugate()
    x = (q.real**2 + q.imag**2) / r2
    g = 1.0 / (1.0 - x)
    g2, qg, qcg, L = g * g, q * g, qc * g, -r2 * math.log1p(-x)  # G r_c^2 = [[1, 1, -qc],
    rows = [(w.a, w.b, w.d) for w in ws]  # [1, g^2, -qc g], [-q, -q g, L]]
    conj = [(a.conjugate(), b.conjugate(), d.conjugate()) for a, b, d in rows]
    scale = fluid_density * math.pi / r2
    M = [[0.0] * 4 for _ in range(4)]
    for j, (a, b, d) in enumerate(rows):  # S_jk = (C G)_j . conj(C_k)
        t0, t1, t2 = a + b - q * d, a + g2 * b - qg * d, L * d - qc * a - qcg * b
        for k in range(j, 4):
            ac, bc, dc = conj[k]
            M[j][k] = M[k][j] = scale * (t0 * ac + t1 * bc + t2 * dc).real
    return M


# --- the FFT recipe (MODEL.md section 3), the independent cross-check ----------------------
def boundary_stream_functions(shape: Shape, n: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """psi_j on the circle zeta = r_c e^{i theta} for (Omega, U, V, s); returns (theta, psi[4, n]).

    psi_U = y, psi_V = -x, psi_Omega = -|z|^2/2, and psi_s integrated spectrally from
    dpsi_s/dtheta = -Im(dF/dzeta_y conj(dz/dtheta)) (zero mean since the area is constant).
    """
    theta = 2 * np.pi * np.arange(n) / n
    zeta = shape.r_c * np.exp(1j * theta)
    z = shape.F(zeta)
    dz = 1j * zeta * shape.dF(zeta)
    dpsi_s = -np.imag(shape.dF_dzeta_y(zeta) * np.conj(dz))
    k = np.fft.fftfreq(n, 1.0 / n)
    hat = np.fft.fft(dpsi_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        hat = np.where(k != 0, hat / (1j * k), 0.0)
    psi_s = np.fft.ifft(hat).real
    psi = np.array([-0.5 * np.abs(z) ** 2, z.imag, -z.real, psi_s])
    return theta, psi


def fft_coefficients(shape: Shape, n: int = 512, n_max: int | None = None) -> np.ndarray:
    """c_n (n = 1..n_max) of each decaying w_j with Im w_j = psi_j on the circle, by FFT.

    c_n = 2i r_c^n psi_hat_{-n}; returns an array [4, n_max] in the order (Omega, U, V, s).
    """
    n_max = n // 2 - 1 if n_max is None else n_max
    _, psi = boundary_stream_functions(shape, n)
    hat = np.fft.fft(psi, axis=1) / n
    m = np.arange(1, n_max + 1)
    return 2j * shape.r_c**m * hat[:, n - m]


def added_mass_from_coefficients(
    coeffs: np.ndarray, r_c: float, fluid_density: float = 1.0
) -> np.ndarray:
    """M_jk = rho pi sum_n n Re(c_n^j conj c_n^k) r_c^{-2n} from explicit coefficients."""
    n = np.arange(1, coeffs.shape[1] + 1)
    wgt = n * r_c ** (-2.0 * n)
    return fluid_density * np.pi * np.real((coeffs * wgt) @ np.conj(coeffs).T)
