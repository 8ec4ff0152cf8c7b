"""The stream function psi = Im W of a flow snapshot on a world-frame grid (MODEL.md 1-3).

W(z) = w(zeta), z = F(zeta): the body part U w_U + V w_V + Omega w_Omega + Psi w_s (one Laurent
triple, :meth:`taichi_fish.model.momentum.MomentumSystem.body_potential`) plus the vortices and their
images at r_c^2 / conj(zeta_k). psi is normalised to vanish at infinity: the additive constant
of w_Omega (it only matters in the angular impulse, MODEL.md section 4) is dropped. psi is the
stream function of the world-frame fluid velocity; it is a scalar, so its value at a world
point Z is Im W at the body-frame point z = e^{-i theta}(Z - z0). Points inside the foil are NaN.

:func:`stream_function` (grid) and :func:`stream_at` (scattered points) run the Taichi kernels
of ``taichi_fish.kernels.stream`` (one launch per call); :func:`stream_reference` is the
independent numpy evaluation used by the tests and the benchmark; :func:`foil_mask` marks the
interior. Grids: ``psi[j, i]`` is the value at ``(x[i], y[j])``.

On the foil psi is NOT constant for a moving body: no penetration means psi equals the body's
own stream function U y - V x - Omega |z|^2/2 + Psi psi_s there, up to a constant
(:func:`boundary_stream_function`); only the vortex part is constant on the outline.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..base import backend
from ..base.arrays import as_vec2
from ..model.basis import Laurent
from ..model.momentum import MomentumSystem
from ..model.shape import Shape

#: Below this many vortices the wake-mapping loop of the kernel runs serially (on a CPU arch
#: only: ``base.backend.serial_below``).
SERIAL_BELOW = 20000


def _serial(n: int) -> bool:
    return n < backend.serial_below(SERIAL_BELOW)


class FlowLike(Protocol):
    """What psi needs (a :class:`taichi_fish.flow.snapshots.Snapshot` has all of it)."""

    theta: float
    z0: complex
    zeta_y: float
    Omega: float
    U: float
    V: float
    Psi: float
    Z: np.ndarray
    gamma: np.ndarray
    r_c: float
    mu: float


def shape_of(flow: FlowLike) -> Shape:
    """The foil at the snapshot's camber (MODEL.md section 2)."""
    return Shape(flow.zeta_y, flow.r_c, flow.mu)


def body_laurent(flow: FlowLike) -> Laurent:
    """U w_U + V w_V + Omega w_Omega + Psi w_s as one Laurent triple (MODEL.md section 3),
    without the additive constant (so that psi vanishes at infinity)."""
    system = MomentumSystem(shape_of(flow))  # densities do not enter the potential
    w = system.body_potential(flow.Omega, flow.U, flow.V, flow.Psi)
    return Laurent(w.a, w.b, w.d, w.zeta_c)


def stream_params(flow: FlowLike) -> np.ndarray:
    """The kernel's ``par`` array (layout in ``taichi_fish.kernels.stream``)."""
    sh = shape_of(flow)
    w = body_laurent(flow)
    a, b, d = complex(w.a), complex(w.b), complex(w.d)
    return np.array([
        flow.z0.real, flow.z0.imag, np.cos(flow.theta), np.sin(flow.theta),
        sh.zeta_c.real, sh.zeta_c.imag, sh.alpha, sh.r_c,
        a.real, a.imag, b.real, b.imag, d.real, d.imag,
    ], dtype=np.float64)


def _wake(flow: FlowLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    Z = as_vec2(np.asarray(flow.Z, dtype=np.complex128).reshape(-1))
    gamma = np.ascontiguousarray(flow.gamma, dtype=np.float64).reshape(-1)
    if Z.shape[0] != gamma.shape[0]:
        raise ValueError(f"wake: {Z.shape[0]} positions but {gamma.shape[0]} strengths")
    return Z, gamma, np.empty((2 * Z.shape[0], 2))


def _axis(name: str, v: np.ndarray) -> np.ndarray:
    v = np.ascontiguousarray(v, dtype=np.float64)
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"{name} must be a non-empty 1-D array of grid coordinates, "
                         f"got shape {v.shape}")
    return v


def stream_function(flow: FlowLike, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """psi on the world grid ``x`` (nx,) by ``y`` (ny,): array (ny, nx), NaN inside the foil.

    One Taichi launch (``backend.init`` must have run). MODEL.md sections 1-3.
    """
    from ..kernels import stream  # Taichi must be initialised first

    x = _axis("x", x)
    y = _axis("y", y)
    Z, gamma, scratch = _wake(flow)
    psi = np.empty((y.size, x.size))
    stream.stream_grid(x, y, Z, gamma, stream_params(flow), scratch, psi,
                       _serial(Z.shape[0]))
    return psi


def stream_at(flow: FlowLike, points: np.ndarray) -> np.ndarray:
    """psi at arbitrary world points (complex array, any shape), NaN inside the foil (kernel).

    Any object with the fields of :class:`FlowLike` will do; the kernel agrees with the numpy
    reference :func:`stream_reference`, written independently:

    >>> from types import SimpleNamespace
    >>> from taichi_fish.base import backend
    >>> _ = backend.init("cpu")
    >>> flow = SimpleNamespace(theta=0.3, z0=1 + 2j, zeta_y=0.1, Omega=0.5, U=1.0, V=-0.2,
    ...                        Psi=0.7, Z=np.array([4 + 3j, -2 + 1j]), gamma=np.array([0.3, -0.5]),
    ...                        r_c=1.0, mu=0.74)
    >>> P = np.array([0j, 5 + 5j, -3 + 1j])
    >>> bool(np.max(np.abs(stream_at(flow, P) - stream_reference(flow, P))) < 1e-12)
    True
    >>> bool(np.isnan(stream_at(flow, np.array([flow.z0 + 0.1]))[0]))   # inside the foil
    True
    """
    from ..kernels import stream

    P = np.asarray(points, dtype=np.complex128)
    flat = P.reshape(-1)
    Z, gamma, scratch = _wake(flow)
    out = np.empty(flat.size)
    if flat.size:
        stream.stream_points(as_vec2(flat), Z, gamma, stream_params(flow), scratch, out,
                             _serial(Z.shape[0]))
    return out.reshape(P.shape)


def circle_coordinates(flow: FlowLike, points: np.ndarray) -> np.ndarray:
    """zeta = F^{-1}(e^{-i theta}(Z - z0)) (the root of larger |zeta|), numpy."""
    P = np.asarray(points, dtype=np.complex128)
    return shape_of(flow).F_inv(np.exp(-1j * flow.theta) * (P - flow.z0))


def foil_mask(flow: FlowLike, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Boolean grid (ny, nx): True where (x[i], y[j]) lies inside the foil (or on it).

    A point is inside iff no root of F(zeta) = z lies outside the circle (see
    ``taichi_fish.kernels.stream``): the larger root has |zeta| <= r_c.
    """
    X, Y = np.meshgrid(_axis("x", x), _axis("y", y))
    return np.abs(circle_coordinates(flow, X + 1j * Y)) <= flow.r_c


def stream_reference(flow: FlowLike, points: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """psi at world points by plain numpy (the tests' and benchmark's reference).

    Written independently of the kernel: the body part through :class:`Laurent` (principal
    log((zeta+zeta_c)/zeta)), the vortices as gamma_k (log|zeta - zeta_k| - log|zeta - zeta_k'|),
    two logs per pair; points are processed ``chunk`` at a time to bound memory.

    A body at rest: each vortex and its image at r_c^2 / conj(zeta_k) make the outline a
    streamline, so psi is one constant along the foil:

    >>> from types import SimpleNamespace
    >>> flow = SimpleNamespace(theta=0.3, z0=1 + 2j, zeta_y=0.1, Omega=0.0, U=0.0, V=0.0, Psi=0.0,
    ...                        Z=np.array([4 + 3j]), gamma=np.array([0.3]), r_c=1.0, mu=0.74)
    >>> sh = shape_of(flow)
    >>> zeta = (1 + 1e-12) * np.exp(2j * np.pi * np.arange(64) / 64)   # just outside |zeta| = r_c
    >>> psi = stream_reference(flow, flow.z0 + np.exp(1j * flow.theta) * sh.F(zeta))
    >>> bool(np.ptp(psi) < 1e-10), bool(abs(psi[0]) > 0.1)
    (True, True)
    """
    P = np.asarray(points, dtype=np.complex128)
    flat = P.reshape(-1)
    zeta = circle_coordinates(flow, flat)
    inside = np.abs(zeta) <= flow.r_c
    out = np.full(flat.size, np.nan)
    ok = np.flatnonzero(~inside)
    if ok.size == 0:
        return out.reshape(P.shape)
    w = body_laurent(flow)
    zk = circle_coordinates(flow, np.asarray(flow.Z, dtype=np.complex128).reshape(-1))
    img = flow.r_c**2 / np.conj(zk)
    g = np.asarray(flow.gamma, dtype=np.float64).reshape(-1)
    for start in range(0, ok.size, chunk):
        idx = ok[start:start + chunk]
        zt = zeta[idx]
        val = np.imag(w(zt))
        if zk.size:
            d1 = np.abs(zt[:, None] - zk[None, :])
            d2 = np.abs(zt[:, None] - img[None, :])
            val = val + (np.log(d1) - np.log(d2)) @ g
        out[idx] = val
    return out.reshape(P.shape)


def boundary_stream_function(flow: FlowLike, n: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """The no-penetration boundary values: world outline points and
    U y - V x - Omega |z|^2/2 + Psi psi_s at them (MODEL.md section 3), up to one constant.

    psi on the foil must equal this plus a constant (the vortex pairs are constant on the
    circle); the tests use it.
    """
    from ..model.basis import boundary_stream_functions

    sh = shape_of(flow)
    theta, psi_j = boundary_stream_functions(sh, n)
    z = sh.F(sh.r_c * np.exp(1j * theta))
    values = flow.Omega * psi_j[0] + flow.U * psi_j[1] + flow.V * psi_j[2] + flow.Psi * psi_j[3]
    return flow.z0 + np.exp(1j * flow.theta) * z, values
