"""Force, torque and power of the fluid on the swimmer from the surface pressure.

The derivation is in ``docs/forces.md``; in short (MODEL.md sections 2-5, every symbol as there):

* Pressure on the body from the unsteady Bernoulli equation of the inertial frame, written with
  the circle-plane potential w(zeta, t) of MODEL.md section 3 at a boundary point that moves with
  the surface (u_s = U + iV + i Omega z + (dF/dzeta_y) Psi, body-frame components):

      p / rho = -Re(dw/dt|_zeta) + Re(W' u_s) - |W'|^2 / 2,       W' = w'(zeta) / F'(zeta)

  (the constant p_inf drops out of the force, the torque and, the area being constant, the power).
* dw/dt at fixed zeta needs the body accelerations (Omega, U, V)' from the differentiated momentum
  balance of MODEL.md section 4, d/dt [T(zeta_y) q + p_v] = 0 (not from the output), Psi' from
  the gait, the shape rates of the basis potentials and the vortex velocities zeta_k'.
* The surface integrals (force i closed-int p dz, torque about the centroid, power
  closed-int p u_s.n ds) run over the circle |zeta| = r_c by the trapezoidal rule on nodes placed
  symmetrically about the trailing edge zeta_te. Between sheds the edge velocity w'(zeta_te) is
  not zero and |W'|^2 dz has a simple pole there: the symmetric nodes give its principal value
  exactly, and the half residue that a rounded edge adds (the edge suction force, as leading-edge
  suction in thin-airfoil theory) is added in closed form:

      F_s = -(rho pi / 2) conj( w'(zeta_te)^2 / F''(zeta_te) ),  acting at z_te.

* The vortices too close to the body for the quadrature's nodes (with their images) are taken
  out of it and integrated exactly as poles (:func:`_near_pole_means`, docs/forces.md section 4),
  so the node count (:func:`smooth_nodes`, 180-256) does not depend on how close they come.

Frames: ``force`` is world-frame (Fx + i Fy), the force of the fluid on the body; ``torque`` is
the fluid's torque about the body's centroid z0 + e^{i theta} z_cm, counter-clockwise positive;
``power`` is the rate of work of the body on the fluid (positive when the swimmer spends energy).

:func:`impulse_loads` gives the same force and torque from the rate of the fluid impulse
(MODEL.md section 4, Lamb and vortex impulse), the independent cross-check of the tests.

A run's rows go through :class:`~.load_recorder.LoadRecorder`, which on the CPU computes them in
one kernel launch (:mod:`taichi_fish.model.load_row`, the same quantities to rounding); the
functions here are its step-by-step reference (:meth:`~.load_recorder.LoadRecorder.reference`,
which ``tests/test_load_row.py`` compares with it on recorded runs). The run's summary (work,
energy per distance) is in ``load_summary``.
"""

from __future__ import annotations

import bisect
import cmath
import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..base import backend
from ..base.arrays import as_vec2, device_copy, device_zeros
from .basis import Laurent, LaurentRate, added_mass_rate, basis_rates, combine_rates
from .inputs import Gait, Pose
from .load_summary import LoadTotals, centroid, centroid_path, load_summary  # noqa: F401 (re-exported)
from .momentum import MomentumSystem, vortex_impulse
from .shape import Shape

if TYPE_CHECKING:
    pass

#: Trajectory columns of the loads (world-frame force, torque about the centroid, power).
LOAD_COLUMNS = ("Fx", "Fy", "torque", "power")
#: Diagnostics columns: impulse the body received from the sheds since the previous row.
SHED_COLUMNS = ("shed_impulse_x", "shed_impulse_y", "shed_angular_impulse")

#: Quadrature nodes on the circle (see :func:`node_count`): the trapezoidal error of a
#: singularity at radius r_c R (R > 1 outside, R < 1 inside) falls like R^(-n) resp. R^n; the
#: node count keeps every one below exp(-NODE_DIGITS) ~ 1e-13 of its term, between MIN_NODES
#: and MAX_NODES (a multiple of 8; the plain rule of the tests' reference, ``n_nodes``).
NODE_DIGITS = 30.0
MIN_NODES = 64
MAX_NODES = 16384


class Loads(NamedTuple):
    """Loads at one instant. ``force``: world frame, fluid on body; ``torque``: about the
    centroid, CCW positive; ``power``: body on fluid; ``suction``: the edge-suction part of
    ``force`` (world frame, already included); ``dq``: (Omega, U, V, Psi)' used; ``n_nodes``: the
    quadrature nodes; ``n_poles``: near vortices and images integrated as poles. An immutable
    named tuple (one per recorded row: built faster than a frozen dataclass)."""

    force: complex
    torque: float
    power: float
    suction: complex
    dq: np.ndarray
    n_nodes: int
    n_poles: int = 0

    def columns(self) -> dict[str, float]:
        return {"Fx": self.force.real, "Fy": self.force.imag, "torque": self.torque,
                "power": self.power}


@dataclass(frozen=True)
class Wake:
    """Circle-plane vortex positions ``zeta``, strengths ``gamma`` and circle-plane velocities
    ``zeta_dot`` (MODEL.md section 5), with the body-frame positions ``z`` and velocities
    ``z_dot`` (world-frame velocity, body-frame components, relative to the body-frame origin
    and axes)."""

    zeta: np.ndarray
    gamma: np.ndarray
    zeta_dot: np.ndarray
    z: np.ndarray
    z_dot: np.ndarray


class ShapeRates:
    """Shape derivatives d/dzeta_y at one camber of the balance matrix T = [I | b] of MODEL.md
    section 4 and of the basis potentials at given points, all in closed form.

    The fluid parts from the basis' coefficient rates (:func:`~taichi_fish.model.basis.basis_rates`,
    :func:`~taichi_fish.model.basis.added_mass_rate`); the body part from z_cm(zeta_y) (MODEL.md
    section 2), with dI_cm/dzeta_y = 0: the moment of inertia about the centroid is the same for
    every camber (to rounding, for every mu and r_c; ``test_body_inertia_does_not_depend_on_camber``).
    tests/test_loads.py checks every one against a 5-point central difference in zeta_y.
    """

    def __init__(self, system: MomentumSystem):
        self.system = system
        self._ws = (system.w_Omega, system.w_U, system.w_V, system.w_s)
        #: d w_j / d zeta_y at fixed zeta of (w_Omega, w_U, w_V, w_s)
        self.basis = basis_rates(system.shape, self._ws)

    @property
    def body_total(self) -> np.ndarray:
        """d/dzeta_y of the body impulse map (rows A, Px, Py; columns Omega, U, V, Psi).

        With e = d v_cm/d q = (i z_cm, 1, i, z_cm') and e' = (i z_cm', 0, 0, z_cm''):
        rows P: m_b e'; row A: m_b Im(conj(z_cm') e + conj(z_cm) e')."""
        sh, body = self.system.shape, self.system.body
        d2z_cm = sh.d2zeta_c * (1.0 + sh.mu**3) / (1.0 - sh.mu**2)  # zeta_c'' is real
        e = np.array([1j * body.z_cm, 1.0, 1j, body.dz_cm])
        de = np.array([1j * body.dz_cm, 0.0, 0.0, d2z_cm])
        out = np.empty((3, 4))
        out[0] = body.m_b * np.imag(np.conj(body.dz_cm) * e + np.conj(body.z_cm) * de)
        out[1] = body.m_b * de.real
        out[2] = body.m_b * de.imag
        return out

    @property
    def total(self) -> np.ndarray:
        """dT/dzeta_y, T = [I | b] (3 x 4, rows A, Px, Py; columns Omega, U, V, Psi)."""
        return self.added_mass[:3] + self.body_total

    @functools.cached_property
    def added_mass(self) -> np.ndarray:
        """dM/dzeta_y (4 x 4, fluid only)."""
        return added_mass_rate(self.system.shape, self.system.rho, self._ws)

    def potential_values(self, q: np.ndarray, zeta: np.ndarray) -> np.ndarray:
        """d/dzeta_y at fixed zeta of sum_j q_j w_j over (Omega, U, V, s)."""
        return combine_rates(q, self.basis)(zeta)

    def omega_values(self, zeta: np.ndarray) -> np.ndarray:
        """d w_Omega / d zeta_y at fixed zeta."""
        return self.basis[0](zeta)


def wake_rates(shape: Shape, theta: float, q: np.ndarray, zeta: np.ndarray, gamma: np.ndarray,
               dZ: np.ndarray) -> Wake:
    """Body-frame and circle-plane vortex velocities from world-frame dZ_k/dt (MODEL.md 5).

    z_dot = e^{-i theta} dZ - (U + iV) - i Omega z;  zeta_dot = (z_dot - dF/dzeta_y Psi) / F'.
    """
    Omega, U, V, Psi = q
    z, dF, dF_dzeta_y = shape.map_and_rates(zeta)
    z_dot = np.exp(-1j * theta) * dZ - (complex(U, V) + 1j * Omega * z)
    zeta_dot = (z_dot - dF_dzeta_y * Psi) / dF
    return Wake(zeta, gamma, zeta_dot, z, z_dot)


def vortex_impulse_rate(system: MomentumSystem, rates: ShapeRates, wake: Wake,
                        Psi: float) -> tuple[float, complex]:
    """d/dt of (A_v, P_v) of MODEL.md section 4 (body frame, about the body-frame origin).

    P_v = 2 pi i rho sum gamma (zeta - r_c^2/conj zeta) ->
        2 pi i rho sum gamma (zeta' + r_c^2 conj(zeta') / conj(zeta)^2);
    A_v = rho sum gamma [2 pi Im w_Omega(zeta) + pi |z|^2] ->
        rho sum gamma [2 pi Im(w_Omega'(zeta) zeta' + dw_Omega/dzeta_y Psi) + 2 pi Re(conj(z) z')].
    """
    if wake.zeta.size == 0:
        return 0.0, 0j
    rho, r2 = system.rho, system.shape.r_c**2
    g, zeta, zd, z, z_dot = wake.gamma, wake.zeta, wake.zeta_dot, wake.z, wake.z_dot
    # w_Omega = a/zeta + b/s + const and its zeta_y-rate a'/zeta + b'/s + e/s^2 + const' (no
    # log terms), s = zeta + zeta_c: every sum over the vortices is a dot product with gamma
    wO, rO = system.w_Omega, rates.basis[0]
    iz = 1.0 / zeta
    inv = 1.0 / (zeta + wO.zeta_c)
    iz2, inv2 = iz * iz, inv * inv
    gzd = g * zd
    g_zd_iz2 = gzd @ iz2
    # gamma is real: sum gamma conj(zeta')/conj(zeta)^2 = conj(sum gamma zeta'/zeta^2)
    dP = 2j * np.pi * rho * (gzd.sum() + r2 * np.conj(g_zd_iz2))
    flow = -wO.a * g_zd_iz2 - wO.b * (gzd @ inv2)  # sum gamma w_Omega'(zeta) zeta'
    shape = rO.a * (g @ iz) + rO.b * (g @ inv) + rO.e * (g @ inv2) + rO.const * g.sum()
    kinetic = g @ (z.real * z_dot.real + z.imag * z_dot.imag)  # sum gamma Re(conj(z) z')
    dA = 2.0 * np.pi * rho * (np.imag(flow + Psi * shape) + kinetic)
    return float(dA), complex(dP)


def body_acceleration(system: MomentumSystem, rates: ShapeRates, q: np.ndarray, dPsi: float,
                      wake: Wake, external_rate: tuple[float, complex] | None = None) -> np.ndarray:
    """(Omega, U, V, Psi)' from the differentiated balance of MODEL.md section 4.

    T(zeta_y) q + p_v = 0 at all times between sheds, so
    I (Omega, U, V)' = -(dT/dzeta_y Psi q + b Psi' + p_v'), p_v = (A_v, Re P_v, Im P_v).
    With drag (MODEL.md section 10) the right-hand side is the impulse (A_ext, P_ext) instead of
    0, and ``external_rate`` = (A_ext', P_ext') (body frame, ``model.drag``) is subtracted from p.
    """
    Psi = float(q[3])
    dA, dP = vortex_impulse_rate(system, rates, wake, Psi)
    return solve_acceleration(system, (rates.total @ q * Psi).tolist(), dA, dP, dPsi, external_rate)


def solve_acceleration(system: MomentumSystem, shape_part, dA: float, dP: complex, dPsi: float,
                       external_rate: tuple[float, complex] | None = None) -> np.ndarray:
    """(Omega, U, V, Psi)' from the balance's own solve (I factored once per camber):
    I x = -(b Psi' + p), p = dT/dzeta_y Psi q (``shape_part``, rows A, P_x, P_y) + p_v'
    (``dA``, ``dP``), less the drag's impulse rate ``external_rate`` = (A_ext', P_ext') where
    there is one (MODEL.md section 10); both paths of :class:`~.load_recorder.LoadRecorder` end here."""
    p_A, p_P = shape_part[0] + dA, complex(shape_part[1] + dP.real, shape_part[2] + dP.imag)
    if external_rate is not None:
        p_A, p_P = p_A - external_rate[0], p_P - external_rate[1]
    x = system.solve(float(dPsi), p_A, p_P)
    return np.array([x[0], x[1], x[2], dPsi])


def node_count(shape: Shape, zeta: np.ndarray) -> int:
    """Quadrature nodes for this shape and wake.

    The integrands are analytic in an annulus about the circle except at the trailing-edge pole
    (summed exactly by the symmetric nodes): inside, the second zero of F' at -zeta_c - alpha
    (radius 0.70 r_c at zeta_y = 0, 0.79 r_c at |zeta_y| = 0.5 for mu = 0.74) and the body
    potentials' singularity at -zeta_c (0.15 r_c and 0.52 r_c; the farther out of the two for
    small mu: 0.54 r_c against 0.08 r_c at mu = 0.3, zeta_y = 0); outside, the nearest vortex
    and its image. n >= NODE_DIGITS / |log R| for each, R the radius ratio.
    """
    ratio = max(abs(shape.zeta_c + shape.alpha), abs(shape.zeta_c)) / shape.r_c
    need = NODE_DIGITS / max(-np.log(ratio), 1e-9)
    if zeta.size:
        gap_ratio = float(np.min(np.abs(zeta))) / shape.r_c
        need = max(need, NODE_DIGITS / max(np.log(gap_ratio), 1e-9))
    return int(min(max(8 * np.ceil(need / 8), MIN_NODES), MAX_NODES))


_series_kernel = None  # a base.launch.Launcher of kernels.loads.circle_series, made on first use


def circle_node_sums(zeta: np.ndarray, th0: float, r_c: float, vortices: np.ndarray,
                     gamma: np.ndarray, zeta_dot: np.ndarray, need: np.ndarray | None = None,
                     others: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """w' and dw/dt at fixed zeta of the vortices (circle plane, strengths ``gamma``,
    velocities ``zeta_dot``) and their images, on the nodes ``zeta = circle_nodes(n, th0, r_c)``
    and at the point t_e = r_c e^{i th0} (the trailing edge's angle); the terms of
    :func:`wake_sources`:

        w' = sum_j i gamma_j [1/(t - s_j) - 1/(t - s*_j)],
        dw/dt = sum_j i gamma_j [-zeta_j'/(t - s_j) + s*_j'/(t - s*_j)],   s* = r_c^2/conj(s).

    On the circle, t = r_c u with |u| = 1, a vortex outside gives 1/(t - s) = sum_k G_k u^k,
    G_k = -r_c^k/s^(k+1) (``kernels.loads``: G_k of the weights gamma_j, H_k of gamma_j zeta_j').
    Its image's series follows from the same coefficients, so each vortex is summed once:
    expanding 1/(t - s*) = (1/t) sum_m (s*/t)^m,

        w':    wave k >= 0: i G_k;    wave -(m+1): i conj(G_{m-1}),  G_{-1} = -sum gamma / r_c;
        dw/dt: wave k >= 0: -i H_k;   wave -(m+1): i conj(H_{m+1}).

    A vortex at radius ratio R = |s|/r_c falls like R^-k: NODE_DIGITS / ln R terms (half its
    :func:`_node_need`, plus the one that the images' dw/dt reads) keep it to exp(-NODE_DIGITS).
    Every vortex whose need is at most n (all but the near ones, which :func:`pressure_loads`
    takes as poles) is summed as its series and the series go to the nodes in one transform
    (:func:`node_values`) together with ``others``, the wave coefficients of other terms (the
    body's, :func:`body_spectrum`); the rest are summed directly. ``need``: each vortex's
    :func:`_node_need`, if known.
    Returns the rows (w', dw/dt) on the nodes and their vortex parts at t_e.
    """
    n = zeta.size
    if need is None:
        need = _node_need(np.abs(vortices) / r_c)
    F = np.zeros((2, n), dtype=np.complex128) if others is None else others.copy()
    at_edge = np.zeros(2, dtype=np.complex128)
    by_series = need <= n
    if by_series.any():
        sel = slice(None) if by_series.all() else by_series
        g = gamma[sel]
        terms = np.minimum(np.ceil(0.5 * need[sel]) + 1.0, n // 2).astype(np.int32)
        G, H = _series(vortices[sel], g, g * zeta_dot[sel], terms, r_c)
        K, half = G.size, n // 2  # K <= n/2: waves -n/2 .. n/2 - 1, the nodes' FFT bins
        W = np.zeros((2, n), dtype=np.complex128)  # wave m at m mod n
        W[0, :K], W[1, :K] = 1j * G, -1j * H
        neg = min(K + 1, half)  # waves -1 .. -neg of w'
        W[0, n - 1] = 1j * np.conj(-np.sum(g) / r_c)  # G_-1
        W[0, n - neg:n - 1] = (1j * np.conj(G[:neg - 1]))[::-1]
        W[1, n - K + 1:] = (1j * np.conj(H[1:]))[::-1]
        at_edge += W @ np.exp(1j * th0 * _wave_numbers(n))
        F += W
    out = node_values(F, th0)
    if not by_series.all():
        direct = ~by_series
        sources, wa, wb = wake_sources(vortices[direct], gamma[direct], zeta_dot[direct], r_c)
        targets = np.append(zeta, r_c * np.exp(1j * th0))
        sums = np.array([wa, wb]) @ (1.0 / (targets[:, None] - sources[None, :])).T
        out += sums[:, :n]
        at_edge += sums[:, n]
    return out, at_edge


def _series(vortices: np.ndarray, g: np.ndarray, h: np.ndarray, terms: np.ndarray,
            r: float) -> tuple[np.ndarray, np.ndarray]:
    """G_k = -sum_j g_j r^k / s_j^(k+1) and H_k likewise for weights h, each source's terms for
    k < terms[j] (at least), k < max(terms) (``kernels.loads.circle_series``)."""
    global _series_kernel
    if _series_kernel is None:
        from ..base.launch import Launcher

        backend.ensure()  # a library call before any run starts Taichi on the CPU
        from ..kernels.loads import circle_series

        _series_kernel = Launcher(circle_series)
    weights = np.empty((g.size, 3))
    weights[:, 0], weights[:, 1], weights[:, 2] = g, h.real, h.imag
    shape = (int(terms.max()), 4)
    sources = as_vec2(vortices)
    if backend.taichi_owned():  # each array up once, the result down once (no copies back)
        sources, weights, terms = device_copy(sources), device_copy(weights), device_copy(terms)
        out = device_zeros(shape)
        _series_kernel(sources, weights, terms, float(r), out)
        out = out.to_numpy()
    else:
        out = np.zeros(shape)
        _series_kernel(sources, weights, terms, float(r), out)
    c = out.view(np.complex128)
    return c[:, 0], c[:, 1]


def node_values(F: np.ndarray, th0: float) -> np.ndarray:
    """Samples on ``circle_nodes(n, th0, r)`` of sum_m F_m u^m, u = e^{i theta}, from the wave
    coefficients F (rows, n; wave m at index m mod n, |m| <= n/2): the nodes' FFT holds
    n F_m e^{i m phi}, phi = th0 + pi/n the first node's angle, so one inverse FFT."""
    n = F.shape[-1]
    return np.fft.ifft(F * (n * np.exp(1j * (th0 + np.pi / n) * _wave_numbers(n))), axis=-1)


@functools.cache
def _wave_numbers(n: int) -> np.ndarray:
    """The integer wave numbers of numpy's FFT bins for n samples (-n/2 .. n/2 - 1)."""
    return np.fft.fftfreq(n, 1.0 / n)


def body_terms(body: Laurent, w_t: Laurent, rate: LaurentRate,
               Psi: float) -> list[tuple[complex, ...]]:
    """The rows (A, P, B, E, D, K) of :func:`body_spectrum` of the body's w' (of the potential
    ``body``: -a/zeta^2 - b/s^2 + d/s - d/zeta) and of its dw/dt at fixed zeta, ``w_t`` (the
    potential of the accelerations) plus Psi times ``rate`` (its shape rate)."""
    return [(-body.d, -body.a, body.d, -body.b, 0.0, 0.0),
            (w_t.a + Psi * rate.a, 0.0, w_t.b + Psi * rate.b, Psi * rate.e, w_t.d + Psi * rate.d,
             w_t.const + Psi * rate.const)]


def body_spectrum(n: int, r_c: float, zeta_c: complex,
                  rows: list[tuple[complex, ...]]) -> np.ndarray:
    """The wave coefficients on the circle |zeta| = r_c (:func:`node_values`, n of them) of
    functions of the body's form

        f = A/zeta + P/zeta^2 + B/s + E/s^2 + D log(s/zeta) + K,   s = zeta + zeta_c,

    one row per (A, P, B, E, D, K), in closed form: with |zeta_c| < r_c and t = -zeta_c/r_c, on
    the circle 1/s = sum_m (-zeta_c)^m / zeta^(m+1), 1/s^2 = sum_m (m+1) (-zeta_c)^m / zeta^(m+2)
    and log(s/zeta) = -sum_{m>=1} (-zeta_c/zeta)^m / m, so wave -m has the coefficient

        F_-m = (A/r_c) [m=1] + (P/r_c^2) [m=2] + (B/r_c) t^(m-1) + (E/r_c^2) (m-1) t^(m-2) - D t^m/m

    and F_0 = K (MODEL.md section 3), for m up to n/2: |t| is one of the inner radius ratios that
    :func:`node_count` follows, so the cut is below exp(-NODE_DIGITS)."""
    h = n // 2
    m = np.arange(1, h + 1)
    t = -zeta_c / r_c
    tp = t ** (m - 1)  # t^(m-1)
    e_term = np.zeros(h, dtype=np.complex128)
    e_term[1:] = (m[1:] - 1) * tp[:-1]  # (m - 1) t^(m-2)
    log_term = -tp * t / m
    F = np.zeros((len(rows), n), dtype=np.complex128)
    for row, (A, P, B, E, D, K) in zip(F, rows, strict=True):
        neg = (B / r_c) * tp + (E / r_c**2) * e_term + D * log_term
        neg[0] += A / r_c
        neg[1] += P / r_c**2
        row[n - h:] = neg[::-1]  # waves -h .. -1
        row[0] = K
    return F


def circle_nodes(n: int, th0: float, r_c: float) -> np.ndarray:
    """The n quadrature nodes r_c exp(i (th0 + (m + 1/2) 2 pi / n)), symmetric about angle th0."""
    return r_c * np.exp(1j * (th0 + (np.arange(n) + 0.5) * (2.0 * np.pi / n)))


def pressure_loads(system: MomentumSystem, theta: float, q: np.ndarray, dq: np.ndarray,
                   wake: Wake, rates: ShapeRates | None = None, n_nodes: int | None = None) -> Loads:
    """Force, torque and power from the surface pressure for given body motion.

    ``q`` = (Omega, U, V, Psi) and its rate ``dq`` (body frame; any kinematics, e.g. prescribed);
    ``wake`` carries the vortices with their velocities. The loads hold for the true flow only
    when the vortices move freely (MODEL.md section 5); with ``dq`` from :func:`body_acceleration`
    they are the loads of the simulated swimmer.

    By default the trapezoidal rule runs on :func:`smooth_nodes` nodes, and the vortices too close
    to the body for it (with their images) are integrated exactly as poles
    (:func:`_near_pole_means`, docs/forces.md section 4). ``n_nodes`` instead puts every vortex in
    the quadrature on that many nodes (the reference the tests compare against).
    """
    sh = system.shape
    rho, r_c = system.rho, sh.r_c
    rates = ShapeRates(system) if rates is None else rates
    Omega, U, V, Psi = (float(x) for x in q)
    zeta_te = sh.zeta_te
    th0 = float(np.angle(zeta_te))
    need_v = _node_need(np.abs(wake.zeta) / r_c)
    if n_nodes is None:
        n = smooth_nodes(sh)
        near = need_v > n
    else:
        n = int(n_nodes)
        near = np.zeros(wake.zeta.size, dtype=bool)
    # nodes symmetric about the trailing edge: the pole of |W'|^2 dz there sums to its PV
    zeta = circle_nodes(n, th0, r_c)
    body = system.body_potential(Omega, U, V, Psi)
    # w' and dw/dt at fixed zeta of the body (a Laurent series on the circle: body_spectrum) and
    # of the vortices in the quadrature ("far", with their images), added as wave coefficients
    w_t = system.body_potential(*dq)
    rate = combine_rates(q, rates.basis)
    coeffs = body_spectrum(n, r_c, sh.zeta_c, body_terms(body, w_t, rate, Psi))
    wte = complex(body.derivative(zeta_te))
    far = ~near
    if far.any():
        sel = slice(None) if far.all() else far  # views when no vortex is near
        (wp, wt), at_te = circle_node_sums(zeta, th0, r_c, wake.zeta[sel], wake.gamma[sel],
                                           wake.zeta_dot[sel], need=need_v[sel], others=coeffs)
        wte += complex(at_te[0])
    else:
        wp, wt = node_values(coeffs, th0)
    if near.any():
        sources, wa, wb = wake_sources(wake.zeta[near], wake.gamma[near], wake.zeta_dot[near],
                                       r_c)
        wte += complex(np.sum(wa / (zeta_te - sources)))
    z, dF, dF_dzeta_y = sh.map_and_rates(zeta)
    A = (complex(U, V) + 1j * Omega * z + dF_dzeta_y * Psi) / dF  # u_s / F'
    C = 1.0 / np.abs(dF) ** 2
    # p/rho = -Re(dw/dt) + Re(W' u_s) - |W'|^2/2 with W' = w'/F'; the outputs are the means over
    # theta of p K (force i p dz, torque p Re(conj(z - z_cm) dz), power p Im(conj(u_s) dz))
    dz = 1j * zeta * dF  # dz / dtheta
    K = np.array([1j * dz, np.real(np.conj(z - sh.z_cm) * dz), np.imag(np.conj(A * dF) * dz)])
    f = -wt.real + (wp * A).real - 0.5 * np.abs(wp) ** 2 * C
    means = K @ f / n
    if near.any():
        means = means + _near_pole_means(sources, wa, wb, wp, A, C, K, zeta, zeta_te, th0, r_c)
    total = 2.0 * np.pi * rho * means
    force, torque, power = complex(total[0]), float(total[1].real), float(total[2].real)
    # edge suction: the half residue of -(i rho/2) conj(W'^2 dz) at the cusp, acting at z_te
    suction = -0.5 * rho * np.pi * np.conj(wte**2 / sh.d2F(zeta_te))
    u_te = complex(U, V) + 1j * Omega * sh.z_te + sh.dF_dzeta_y(zeta_te) * Psi
    force += suction
    torque += float(np.imag(np.conj(sh.z_te - sh.z_cm) * suction))
    power -= float(np.real(suction * np.conj(u_te)))
    rot = np.exp(1j * theta)
    return Loads(complex(rot * force), torque, power, complex(rot * suction), np.asarray(dq), n,
                 2 * int(near.sum()))


def wake_sources(zeta: np.ndarray, gamma: np.ndarray, zeta_dot: np.ndarray,
                 r_c: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vortices and their images as sources of w' and dw/dt at fixed zeta (MODEL.md 3, 5).

    w' = sum i gamma [1/(zeta - zeta_k) - 1/(zeta - image_k)]; at fixed zeta the vortex part moves
    with zeta_k' and image_k' = -r_c^2 conj(zeta_k') / conj(zeta_k)^2. Returns the positions
    (vortices, then images in the same order) and the two coefficient sets (w', dw/dt).
    """
    image_dot = -r_c**2 * np.conj(zeta_dot) / np.conj(zeta) ** 2
    ig = 1j * gamma
    sources = np.concatenate([zeta, r_c**2 / np.conj(zeta)])
    return (sources, np.concatenate([ig, -ig]), np.concatenate([-ig * zeta_dot, ig * image_dot]))


def smooth_nodes(shape: Shape) -> int:
    """Quadrature nodes of the smooth part of the integrands: twice the shape's own
    :func:`node_count` (the near poles read Fourier coefficients of smooth factors up to half the
    node count, docs/forces.md section 4), rounded up to :func:`fft_size`: 180 at zeta_y = 0,
    192 at 0.2, 256 at 0.5."""
    return fft_size(2 * node_count(shape, np.zeros(0)))


#: The even 5-smooth integers 2^a 3^b 5^c (a >= 1) up to 2 MAX_NODES, ascending.
_FFT_SIZES = sorted(2**a * 3**b * 5**c for a in range(1, 16) for b in range(10) for c in range(7)
                    if 2**a * 3**b * 5**c <= 2 * MAX_NODES)


def fft_size(n: int) -> int:
    """The smallest even 5-smooth integer >= n (n <= 2 MAX_NODES): a node count whose FFT the
    recorded row's kernel (``kernels.fft``) takes in radix-4, 2, 3 and 5 stages. At most 10 % more
    nodes than n at n >= 128 (more nodes only resolve more)."""
    return _FFT_SIZES[bisect.bisect_left(_FFT_SIZES, n)]


def _node_need(ratio: np.ndarray) -> np.ndarray:
    """Nodes that resolve a source at radius ratio ``ratio`` (> 1) to exp(-NODE_DIGITS): its
    Fourier coefficients on the circle fall like ratio^-|k|, so it needs wave numbers up to
    NODE_DIGITS / ln ratio, i.e. 2 NODE_DIGITS / ln ratio nodes (half of it: its series' terms)."""
    return 2.0 * NODE_DIGITS / np.maximum(np.log(ratio), 1e-300)


class _PoleMoments:
    """Weighted sums over poles ``a`` (off the circle |zeta| = r) of the means over the circle of
    G(zeta)/(zeta - a) and G(zeta)/(zeta - a)^2, for groups of rows G sampled on
    ``circle_nodes(n, th0, r)``.

    With G = sum_j c_j u^j, u = e^{i(theta - phi)}, phi the first node's angle (FFT, |j| < n/2):
    outside (|a| > r) 1/(zeta - a) = -(1/a) sum_j (zeta/a)^j, so the mean is -(1/a) sum_j c_-j x^j,
    x = r e^{i phi}/a; inside (1/a) sum_m c_m y^m, y = a e^{-i phi}/r; the second moment is the
    derivative in a. Exact up to the coefficients of G beyond n/2 (falling geometrically).
    """

    def __init__(self, G: np.ndarray, th0: float, r: float):
        n = G.shape[-1]
        c = np.fft.fft(G, axis=-1) / n  # (groups, rows, n)
        h = n // 2
        self.j = np.arange(h)
        self.neg = c[..., (-self.j) % n]  # c_-j, j = 0 .. h-1
        self.pos = c[..., self.j + 1]  # c_m, m = 1 .. h (c_h: the Nyquist term, negligible)
        # (groups x h, rows): the sum over groups and powers as one matrix product
        self.flat = [np.ascontiguousarray(cf.transpose(0, 2, 1)).reshape(-1, c.shape[1])
                     for cf in (self.neg, self.pos)]
        self.rot = r * np.exp(1j * (th0 + np.pi / n))

    def sums(self, a: np.ndarray, weights: np.ndarray, weights2: np.ndarray,
             group2: int) -> np.ndarray:
        """sum_i weights[g, i] mean(G_g/(zeta - a_i)) over groups g, plus sum_i weights2[i]
        mean(G_group2/(zeta - a_i)^2), one value per row. ``a``: k poles outside the circle,
        then their reflections r^2/conj(a) inside in the same order (the vortices and their
        images), whose y = conj(x): one Vandermonde matrix serves both."""
        j, k = self.j, a.size // 2
        x = self.rot / a[:k]
        X = np.vander(x, j.size, increasing=True)  # x^0 .. x^(h-1)
        Y = np.conj(X * x[:, None])  # y^1 .. y^h of the reflections
        total = np.zeros(self.neg.shape[1], dtype=np.complex128)
        for sel, P, coef, flat, sign, weight in (
                (slice(0, k), X, self.neg, self.flat[0], -1.0, j + 1),
                (slice(k, None), Y, self.pos, self.flat[1], 1.0, j)):
            s = a[sel]
            M1 = (weights[:, sel] / s) @ P  # (groups, h)
            M2 = (weights2[sel] / s**2) @ P
            total += sign * (M1.ravel() @ flat) + (M2 * weight) @ coef[group2].T
        return total


def _near_pole_means(a: np.ndarray, pw: np.ndarray, pt: np.ndarray, B: np.ndarray, A: np.ndarray,
                     C: np.ndarray, K: np.ndarray, zeta: np.ndarray, zeta_te: complex, th0: float,
                     r_c: float) -> np.ndarray:
    """Means over theta of the near vortices' part of p/rho K, exactly (docs/forces.md 4).

    ``a``: the near vortices then their images (the same order); ``pw``, ``pt``: their
    coefficients in w' and dw/dt at fixed zeta, so that the near parts are the pole sums
    P_w = sum pw/(zeta - a), P_t likewise. ``B`` the rest of w' on the nodes ``zeta``; ``A`` =
    u_s/F', ``C`` = 1/|F'|^2, ``K`` the three output kernels (rows) on the nodes.

    On the circle conj(P) = c0 + P^r, a pole sum on the same poles (each pole's reflection
    r_c^2/conj(a) is its partner's position). p/rho is then the quadrature part plus constants plus
    pole sums times smooth factors, plus P_w P_w^r C: means of G P (first moments), of G P Q
    (partial fractions: second moments and the sums P(a_i) over the other poles), and where C
    brings the trailing edge's simple pole (C K (zeta - zeta_te) is smooth) the partial fraction
    P/(zeta - t) = P~ + P(t)/(zeta - t), P~ = sum p/(a - t) / (zeta - a), whose last part is the
    principal value the symmetric nodes sum.
    """
    n = zeta.size
    k = a.size // 2
    partner = np.concatenate([np.arange(k, 2 * k), np.arange(k)])

    def reflect(p: np.ndarray) -> tuple[complex, np.ndarray]:
        # conj(p/(zeta - a)) = -conj(p/a) - conj(p) a*/conj(a) / (zeta - a*), a* = r_c^2/conj(a)
        pr = np.empty_like(p)
        pr[partner] = -np.conj(p) * a[partner] / np.conj(a)
        return complex(-np.sum(np.conj(p / a))), pr

    c0w, pwr = reflect(pw)
    c0t, ptr = reflect(pt)
    means = K @ (-0.5 * c0t + 0.5 * c0w * np.conj(A) - 0.5 * C * c0w * B) / n
    CK = C * K
    G_hat = (zeta - zeta_te) * CK  # smooth: C K has a simple pole at the trailing edge
    H_w, H_r = -0.5 * (np.conj(B) + c0w), -0.5 * B
    G = np.array([K, 0.5 * A * K, 0.5 * np.conj(A) * K, H_w * G_hat, H_r * G_hat, -0.5 * G_hat])
    d = 1.0 / (a - zeta_te)
    P_te, Q_te = np.sum(pw / (zeta_te - a)), np.sum(pwr / (zeta_te - a))
    # the trailing edge's principal values: P C K H = P~ G_hat H + P(t) C K H
    means = means + (P_te * (CK @ H_w) + Q_te * (CK @ H_r) - 0.5 * P_te * Q_te * CK.sum(axis=1)) / n
    # -P_w P_w^r C K / 2 = G'' (P Q~ + Q(t) P~) + P(t) Q(t) G''/(zeta - t), G'' = -G_hat/2, and
    # P Q~ = sum_i p_i qt_i/(zeta - a_i)^2 + sum_i [p_i Q~_(!=i)(a_i) + qt_i P_(!=i)(a_i)]/(zeta - a_i)
    qt = pwr * d
    D = 1.0 / (a[:, None] - a[None, :] + np.eye(a.size))
    np.fill_diagonal(D, 0.0)
    weights = np.array([-0.5 * (pt + ptr), pw, pwr, pw * d, qt,
                        pw * (D @ qt) + qt * (D @ pw) + Q_te * pw * d])
    return means + _PoleMoments(G, th0, r_c).sums(a, weights, pw * qt, 5)


def impulse_loads(system: MomentumSystem, theta: float, q: np.ndarray, dq: np.ndarray, wake: Wake,
                  rates: ShapeRates | None = None) -> tuple[complex, float]:
    """World-frame force and torque about the centroid from the rate of the fluid impulse
    (MODEL.md section 4): F = -d/dt (P_f + P_v) in the world frame and the matching moment,

        F = -e^{i theta} (P' + i Omega P),
        torque = -A' - Im(conj(U + iV) P) + Im(conj(z_cm) (P' + i Omega P)),

    with P = P_f + P_v, A = A_f + A_v (body frame, about the body-frame origin). Valid for any
    body motion when the vortices move freely (the cross-check of :func:`pressure_loads`).
    """
    rates = ShapeRates(system) if rates is None else rates
    M, dM = system.M, rates.added_mass
    Omega, U, V, Psi = q
    _, P_v = vortex_impulse(system, wake.zeta, wake.gamma)
    dA_v, dP_v = vortex_impulse_rate(system, rates, wake, Psi)
    P = complex(M[1] @ q, M[2] @ q) + P_v
    dP = complex(M[1] @ dq + Psi * (dM[1] @ q), M[2] @ dq + Psi * (dM[2] @ q)) + dP_v
    dA = float(M[0] @ dq + Psi * (dM[0] @ q)) + dA_v
    rate_w = dP + 1j * Omega * P  # body-frame components of the world-frame rate
    force = -np.exp(1j * theta) * rate_w
    torque = -dA - np.imag(np.conj(complex(U, V)) * P) + np.imag(np.conj(system.shape.z_cm) * rate_w)
    return complex(force), float(torque)


def shed_impulse(system: MomentumSystem, theta: float, q_before: np.ndarray, q_after: np.ndarray,
                 gamma_n: float, zeta_n: complex) -> tuple[complex, float]:
    """Impulse the body receives at a shed (MODEL.md section 6), from the fluid side.

    Minus the jump of the fluid impulse: the potential part M (Omega, U, V) changes with the body
    velocities, the wake gains the new vortex's impulse gamma_n (A_n, P_n). Returns the world-frame
    linear impulse and the angular impulse about the centroid (CCW positive). In Python scalars
    (one vortex, a 3-vector: numpy's small arrays cost ~60 us here, at every shed of a run that
    records its loads); the same quantities as the arrays to rounding (tests/test_loads.py).
    """
    (a0, a1, a2, _), (x0, x1, x2, _), (y0, y1, y2, _) = system._M[:3]  # the added mass's rows
    dO, dU, dV = (float(a) - float(b) for a, b in zip(q_after[:3], q_before[:3], strict=True))
    A_n, P_n = unit_vortex_impulse(system, complex(zeta_n))
    dP_fluid = complex(x0 * dO + x1 * dU + x2 * dV, y0 * dO + y1 * dU + y2 * dV) + gamma_n * P_n
    dA_fluid = a0 * dO + a1 * dU + a2 * dV + gamma_n * A_n
    angular = -dA_fluid + (system.shape.z_cm.conjugate() * dP_fluid).imag
    return -cmath.exp(1j * theta) * dP_fluid, angular


def unit_vortex_impulse(system: MomentumSystem, zeta: complex) -> tuple[float, complex]:
    """:func:`~taichi_fish.model.momentum.vortex_impulse` of one vortex of unit strength at
    ``zeta`` (circle plane), in Python complex arithmetic (MODEL.md section 4)."""
    sh, w = system.shape, system.w_Omega
    r2 = sh.r_c**2
    s = zeta + sh.zeta_c
    w_zeta = w.a / zeta + w.b / s + w.d * cmath.log(s / zeta) + w.const
    z = s + sh.alpha**2 / s  # F(zeta)
    P = 2j * math.pi * system.rho * (zeta - r2 / zeta.conjugate())
    A = system.rho * (2 * math.pi * w_zeta.imag + math.pi * abs(z) ** 2)
    return A, P


#: Time step of the central difference of the gait's Psi along the state (Psi' is an input rate).
GAIT_STEP = 1e-6


def input_rate(gait: Gait, pose: Pose, ctrl: np.ndarray, q, dctrl: np.ndarray | None = None) -> float:
    """Psi' = dPsi/dt along the motion: a central difference of ``gait.rates`` in time with the
    pose, camber and controller state moved by their own rates (a gait that reads the pose, e.g.
    extremum seeking, changes Psi through them). Nothing of the gait is modified. ``dctrl``: the
    controller state's rate ``gait.rates(pose, ctrl)`` gives, where the caller has it (the
    step's k1), so that only the two shifted calls are made."""
    Omega, U, V, Psi = q.tolist() if type(q) is np.ndarray else map(float, q)
    if dctrl is None:
        _, dctrl = gait.rates(pose, ctrl)
    h = GAIT_STEP
    if type(dctrl) is not np.ndarray or dctrl.dtype != np.float64:
        dctrl = np.asarray(dctrl, dtype=np.float64)
    step = h * dctrl
    dz0 = cmath.exp(1j * pose.theta) * complex(U, V)
    t, theta, z0, zeta_y = pose
    # tuple.__new__(Pose, ...): the Pose that Pose(...) makes, without its Python-level __new__
    up = gait.rates(tuple.__new__(Pose, (t + h, theta + h * Omega, z0 + h * dz0, zeta_y + h * Psi)),
                    ctrl + step)[0]
    down = gait.rates(tuple.__new__(Pose, (t - h, theta - h * Omega, z0 - h * dz0, zeta_y - h * Psi)),
                      ctrl - step)[0]
    return float((up - down) / (2.0 * h))


