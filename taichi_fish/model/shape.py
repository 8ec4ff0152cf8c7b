"""Foil shape and the Joukowski map (MODEL.md section 2, paper eqs. 3, 12-13).

Everything that depends only on the shape depends on the camber zeta_y alone; :class:`Shape`
computes it once per evaluation. Coordinates: ``zeta`` is the circle plane, ``z`` the body frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def check_foil(r_c: float, mu: float) -> None:
    """Raise ValueError unless 0 < mu < 1 and r_c > 0 (MODEL.md section 2, valid input)."""
    if not (math.isfinite(r_c) and r_c > 0):
        raise ValueError(f"foil.r_c must be > 0, got {r_c!r}")
    if not (math.isfinite(mu) and 0.0 < mu < 1.0):
        raise ValueError(f"foil.mu must be in (0, 1), got {mu!r}")


def nose_x(r_c: float, mu: float) -> float:
    """Body-frame x of the nose, the leading edge of the uncambered foil (MODEL.md section 2)."""
    return 2.0 * r_c * (1.0 + mu * mu) / (1.0 + mu)


@dataclass(frozen=True)
class Shape:
    """The foil at camber ``zeta_y``: map parameters, their zeta_y-rates, body moments.

    ``zeta_c = zeta_x + i zeta_y`` and real ``alpha`` with ``|zeta_c - alpha| = r_c``;
    ``z = F(zeta) = zeta + zeta_c + alpha**2 / (zeta + zeta_c)`` (MODEL.md eq. for F, with alpha^2).

    The identities of MODEL.md section 9: the circle passes through alpha, the map's derivative
    vanishes at the trailing edge, and F^{-1} undoes F outside the circle:

    >>> import cmath
    >>> s = Shape(0.2)                       # r_c = 1, mu = 0.74
    >>> round(abs(s.zeta_c - s.alpha), 12)
    1.0
    >>> abs(s.dF(s.zeta_te)) < 1e-15
    True
    >>> zeta = 1.5 * cmath.exp(0.3j)
    >>> bool(abs(s.F_inv(s.F(zeta)) - zeta) < 1e-14)
    True

    The reference values of section 9 at zeta_y = 0 (centroid, moment of inertia about it):

    >>> s0 = Shape(0.0)
    >>> round(s0.z_cm.real, 6), round(s0.I_cm(), 6)
    (0.464138, 0.842707)
    >>> round(s0.area, 12) == round(Shape(0.5).area, 12)   # the area does not depend on zeta_y
    True
    """

    zeta_y: float
    r_c: float = 1.0
    mu: float = 0.74
    c: float = field(init=False)
    zeta_x: float = field(init=False)
    alpha: float = field(init=False)
    zeta_c: complex = field(init=False)
    dzeta_c: complex = field(init=False)
    dalpha: float = field(init=False)

    def __post_init__(self) -> None:
        check_foil(self.r_c, self.mu)
        self._derive()

    @classmethod
    def of_checked_foil(cls, zeta_y: float, r_c: float, mu: float) -> Shape:
        """``Shape(zeta_y, r_c, mu)`` for a foil (r_c, mu) that :func:`check_foil` has passed:
        the same object without the dataclass constructor's frozen-field setting and the foil
        check (a Dynamics makes one per camber, i.e. at every RK stage). zeta_y is checked."""
        out = object.__new__(cls)
        d = out.__dict__
        d["zeta_y"], d["r_c"], d["mu"] = zeta_y, r_c, mu
        out._derive()
        return out

    def _derive(self) -> None:
        """The derived fields (MODEL.md section 2); raises ValueError unless |zeta_y| < r_c."""
        zy = float(self.zeta_y)
        if not (math.isfinite(zy) and abs(zy) < self.r_c):
            raise ValueError(f"zeta_y must satisfy |zeta_y| < r_c = {self.r_c}, got {zy!r}")
        mu, r_c = self.mu, self.r_c
        k_x = (1.0 - mu) / (1.0 + mu)
        k_a = 2.0 * mu / (1.0 + mu)
        c = math.sqrt(r_c * r_c - zy * zy)  # correctly rounded, as np.sqrt
        dc = -zy / c  # c'(zeta_y)
        d = self.__dict__  # frozen: the derived fields are filled directly (once per camber)
        d["c"] = c
        d["zeta_x"] = k_x * c
        d["alpha"] = -k_a * c
        d["zeta_c"] = complex(k_x * c, zy)
        d["dzeta_c"] = complex(k_x * dc, 1.0)
        d["dalpha"] = -k_a * dc

    @property
    def d2zeta_c(self) -> float:
        """d^2 zeta_c / d zeta_y^2 = k_x c'' (real), c'' = -r_c^2 / c^3 (MODEL.md section 2)."""
        return (1.0 - self.mu) / (1.0 + self.mu) * (-self.r_c**2 / self.c**3)

    @property
    def d2alpha(self) -> float:
        """d^2 alpha / d zeta_y^2 = -k_a c'', k_a = 2 mu / (1 + mu) (MODEL.md section 2)."""
        return -2.0 * self.mu / (1.0 + self.mu) * (-self.r_c**2 / self.c**3)

    # --- the map -------------------------------------------------------------------------
    def F(self, zeta):
        """z = F(zeta), circle plane -> body frame."""
        return zeta + self.zeta_c + self.alpha**2 / (zeta + self.zeta_c)

    def dF(self, zeta):
        """F'(zeta) = 1 - alpha^2/(zeta+zeta_c)^2."""
        return 1.0 - self.alpha**2 / (zeta + self.zeta_c) ** 2

    def d2F(self, zeta):
        """F''(zeta) = 2 alpha^2/(zeta+zeta_c)^3."""
        return 2.0 * self.alpha**2 / (zeta + self.zeta_c) ** 3

    def dF_dzeta_y(self, zeta):
        """dF/dzeta_y at fixed zeta: the shape-change velocity of the point F(zeta)."""
        s = zeta + self.zeta_c
        return self.dF(zeta) * self.dzeta_c + 2.0 * self.alpha / s * self.dalpha

    def map_and_rates(self, zeta):
        """(F, F', dF/dzeta_y) at ``zeta`` together, from one division 1/(zeta + zeta_c) (the
        loads evaluate all three at every vortex and node)."""
        inv = 1.0 / (zeta + self.zeta_c)
        a2inv = self.alpha**2 * inv
        dF = 1.0 - a2inv * inv
        return (zeta + self.zeta_c + a2inv, dF,
                dF * self.dzeta_c + (2.0 * self.alpha * self.dalpha) * inv)

    def F_inv(self, z):
        """zeta = F^{-1}(z) outside the circle: the root of s^2 - z s + alpha^2 = 0, s = zeta+zeta_c,
        with |zeta| > r_c (the two roots multiply to alpha^2; exactly one lies outside)."""
        z = np.asarray(z, dtype=np.complex128)
        disc = np.sqrt(z * z - 4.0 * self.alpha**2)
        s1 = 0.5 * (z + disc)
        s2 = 0.5 * (z - disc)
        zeta1 = s1 - self.zeta_c
        zeta2 = s2 - self.zeta_c
        return np.where(np.abs(zeta1) >= np.abs(zeta2), zeta1, zeta2)

    @property
    def zeta_te(self) -> complex:
        """Trailing edge in the circle plane, alpha - zeta_c (F'(zeta_te) = 0)."""
        return self.alpha - self.zeta_c

    @property
    def z_te(self) -> float:
        """Trailing edge in the body frame, F(zeta_te) = 2 alpha."""
        return 2.0 * self.alpha

    @property
    def x_nose(self) -> float:
        return nose_x(self.r_c, self.mu)

    def boundary(self, n: int = 256) -> np.ndarray:
        """Body-frame foil outline F(r_c e^{i theta}), n points, counter-clockwise."""
        theta = 2.0 * np.pi * np.arange(n) / n
        return self.F(self.r_c * np.exp(1j * theta))

    # --- body moments (closed forms of MODEL.md section 2) ---------------------------------
    @property
    def area(self) -> float:
        """A = pi r_c^2 (1 - mu^2), the same for every zeta_y."""
        return math.pi * self.r_c**2 * (1.0 - self.mu**2)

    @property
    def z_cm(self) -> complex:
        """Centroid, (zeta_c + mu^3 conj zeta_c) / (1 - mu^2)."""
        return (self.zeta_c + self.mu**3 * self.zeta_c.conjugate()) / (1.0 - self.mu**2)

    @property
    def dz_cm(self) -> complex:
        """d z_cm / d zeta_y."""
        return (self.dzeta_c + self.mu**3 * self.dzeta_c.conjugate()) / (1.0 - self.mu**2)

    @property
    def polar_moment(self) -> float:
        """int |z|^2 dA over the foil, in closed form.

        The outline z(theta) = F(r_c e^{i theta}) = sum_k beta_k e^{ik theta} has beta_1 = r_c,
        beta_0 = zeta_c and beta_{-m} = c t^{m-1} (m >= 1) with c = alpha^2/r_c, t = -zeta_c/r_c.
        Green's theorem, int |z|^2 dA = (1/4i) closed-int z conj(z)^2 dz, keeps the zero frequency
        (pi/2) sum_s A_s conj(B_s) with A_s = sum_{j+k=s} k beta_j beta_k and
        B_s = sum_{j+k=s} beta_j beta_k. For s = -n <= -1 the terms in c t^n cancel, leaving
        A_{-n} = -n(n-1)/2 c^2 t^{n-2} and B_{-n} = (n-1) c^2 t^{n-2}; with x = |t|^2 and
        sum_{n>=2} n (n-1)^2 x^{n-2} = (2 + 4x)/(1 - x)^4:

            int |z|^2 dA = (pi/2) [r_c^4 + 2 r_c^2 |zeta_c|^2 - c^4 (1 + 2x)/(1 - x)^4].

        Equal to the series of :func:`polar_moment_series` to rounding (tests/test_shape.py).
        """
        r2 = self.r_c * self.r_c
        zc2 = self.zeta_c.real**2 + self.zeta_c.imag**2
        x = zc2 / r2
        a2 = self.alpha * self.alpha
        c4 = (a2 * a2 / r2) ** 2
        return 0.5 * math.pi * (r2 * r2 + 2.0 * r2 * zc2 - c4 * (1.0 + 2.0 * x) / (1.0 - x) ** 4)

    def I_cm(self, body_density: float = 1.0) -> float:
        """Moment of inertia about the centroid, rho_b * int |z - z_cm|^2 dA (MODEL.md section 4)."""
        z = self.z_cm
        return body_density * (self.polar_moment - self.area * (z.real**2 + z.imag**2))


def polar_moment_series(shape: Shape) -> float:
    """int |z|^2 dA by the Laurent series of the outline summed term by term: the reference of
    :attr:`Shape.polar_moment`, which sums the same series in closed form.

    On zeta = r_c e^{i theta}, z = sum_k beta_k e^{ik theta} with beta_1 = r_c,
    beta_0 = zeta_c, beta_{-m} = alpha^2 (-zeta_c)^{m-1} r_c^{-m}. Green's theorem,
    int |z|^2 dA = (1/4i) closed-int z conj(z)^2 dz, keeps only the zero frequency:
    (pi/2) sum_s [sum_{k1+k2=s} k2 beta_k1 beta_k2] [sum_{j+l=s} conj(beta_j beta_l)].
    The tail decays as (|zeta_c|/r_c)^m; it is cut below 1e-18.
    """
    r = shape.r_c
    q = -shape.zeta_c
    ratio = max(abs(q) / r, 1e-3)
    m_max = int(np.clip(np.ceil(-41.0 / np.log(ratio)), 8, 4000))
    m = np.arange(1, m_max + 1)
    beta = np.empty(m_max + 2, dtype=np.complex128)
    beta[0] = r
    beta[1] = shape.zeta_c
    beta[2:] = shape.alpha**2 * q ** (m - 1) * r ** (-m.astype(np.float64))
    k = 1 - np.arange(m_max + 2)
    c1 = np.convolve(beta, k * beta)
    c2 = np.convolve(np.conj(beta), np.conj(beta))
    return float(np.real(np.dot(c1, c2)) * np.pi / 2)
