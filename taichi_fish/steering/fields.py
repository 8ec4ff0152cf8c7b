"""Scalar signal fields J(x, y) measured at the fish's sensor (MODEL.md section 8).

Every field is a vectorised callable ``field(x, y)``: ``x`` and ``y`` are floats or numpy arrays
(broadcast together); the result has their broadcast shape, and is a numpy float64 scalar for
scalar input. The controller never sees a field, only the float J it returns at the sensor.

Fields:

- :class:`QuadraticField`: ``J = -q_r |p - p*|^2`` (paper eq. 34), a source at ``p*``.
- :class:`PathField`: ``J = 300 / sqrt(1 + |x - P(y)|)``, ``P(y) = 3/1000 y^3 - 4/15 y^2 +
  16/3 y + 1`` (paper eq. 36): maximal (300) on the curve ``x = P(y)``.
- :class:`GaussianField`: ``J = peak exp(-|p - p*|^2 / sigma^2)``.
- :class:`GridField`: a 2-D array on a grid, bilinearly interpolated.
- :class:`CallableField`: any user-supplied vectorised callable.

Each field has ``target`` (complex, or None where it has no single source), ``distance(x, y)``
(``|p - target|``; for :class:`PathField` the distance to the path; NaN where there is neither)
and ``describe()`` (a dict that
:func:`make_field` accepts back, where the field came from one). The source of a
:attr:`~Field.movable` field (quadratic, Gaussian) can be moved with ``with_target`` (the missions
of :mod:`taichi_fish.steering.missions`: waypoints, a moving source).
"""

from __future__ import annotations

import copy
import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..base.checks import finite_real, positive_real

__all__ = [
    "Field",
    "QuadraticField",
    "PathField",
    "GaussianField",
    "GridField",
    "CallableField",
    "FIELD_KINDS",
    "make_field",
    "as_field",
]

ArrayLike = Any  # float or numpy array


# --- validation helpers ------------------------------------------------------------------------


def _point(key: str, value: Any) -> complex:
    """A target given as ``[x, y]`` (any 2-sequence) or as a complex number ``x + iy``."""
    if isinstance(value, (complex, np.complexfloating)):
        z = complex(value)
        if not (math.isfinite(z.real) and math.isfinite(z.imag)):
            raise ValueError(f"field.{key} must be finite, got {value!r}")
        return z
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)):
        raise ValueError(f"field.{key} must be [x, y] (two finite numbers), got {value!r}")
    if len(value) != 2:
        raise ValueError(f"field.{key} must be [x, y] (two finite numbers), got {value!r}")
    x = finite_real(f"field.{key}[0]", value[0])
    y = finite_real(f"field.{key}[1]", value[1])
    return complex(x, y)


def _out(v: np.ndarray) -> ArrayLike:
    """0-d arrays come back as numpy float64 scalars."""
    v = np.asarray(v, dtype=np.float64)
    return v[()] if v.ndim == 0 else v


def _xy(x: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)


# --- fields ------------------------------------------------------------------------------------


class Field:
    """Base class: a scalar field ``J(x, y)`` with an optional target (its maximum)."""

    kind: str = "field"
    target: complex | None = None
    #: J depends on ``target`` (a source that can be moved: :meth:`with_target`)
    movable: bool = False

    def __call__(self, x: ArrayLike, y: ArrayLike) -> ArrayLike:
        x, y = _xy(x, y)
        return _out(self._evaluate(x, y))

    def value(self, x: float, y: float) -> float:
        """``J(x, y)`` at one point, as a float (what a sensor reads at every RK stage)."""
        return float(self(x, y))

    def _evaluate(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def distance(self, x: ArrayLike, y: ArrayLike) -> ArrayLike:
        """``|p - target|`` with ``p = x + iy``; NaN (broadcast shape) where there is no target."""
        x, y = _xy(x, y)
        if self.target is None:
            return _out(np.full(np.broadcast(x, y).shape, np.nan))
        return _out(np.hypot(x - self.target.real, y - self.target.imag))

    def describe(self) -> dict[str, Any]:
        """The field's parameters as a plain dict (``kind`` included)."""
        return {"kind": self.kind}

    def with_target(self, target: complex) -> Field:
        """The same field with its source moved to ``target`` (a shallow copy; this one is
        unchanged): J and :meth:`distance` then equal, bit for bit, those of the field built
        with that target. Only for :attr:`movable` fields (a waypoint or a moving source)."""
        if not self.movable:
            raise ValueError(f"field kind {self.kind!r} has no source to move")
        moved = copy.copy(self)
        moved.target = complex(target)
        return moved

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self.describe().items() if k != "kind")
        return f"{type(self).__name__}({params})"


def _target_list(target: complex | None) -> list[float] | None:
    return None if target is None else [target.real, target.imag]


class QuadraticField(Field):
    """Source field of paper eq. 34: ``J = -q_r |p - target|^2`` (maximum 0 at the target).

    ``q_r > 0``; ``target`` is ``[x*, y*]`` or ``x* + i y*``.
    """

    kind = "quadratic"
    movable = True

    def __init__(self, q_r: float, target: Sequence[float] | complex) -> None:
        self.q_r = positive_real("field.q_r", q_r)
        self.target = _point("target", target)

    def _evaluate(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        dx = x - self.target.real
        dy = y - self.target.imag
        return -self.q_r * (dx * dx + dy * dy)

    def value(self, x: float, y: float) -> float:
        """:meth:`_evaluate` in float arithmetic (the same IEEE operations, bit for bit, without
        numpy's 0-d array overhead)."""
        dx = float(x) - self.target.real
        dy = float(y) - self.target.imag
        return -self.q_r * (dx * dx + dy * dy)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "q_r": self.q_r, "target": _target_list(self.target)}


class PathField(Field):
    """Path-following field of paper eq. 36.

    ``J = 300 / sqrt(1 + |x - P(y)|)`` with ``P(y) = 3/1000 y^3 - 4/15 y^2 + 16/3 y + 1``: the
    maximum, 300, is reached on the whole curve ``x = P(y)`` (:meth:`path_curve`), so there is
    no single target; :meth:`distance` is the (Euclidean) distance to the curve and
    :meth:`offset` the signed horizontal offset that J itself uses.
    """

    kind = "path"
    peak: float = 300.0
    #: P(y) as numpy polynomial coefficients, highest power first.
    COEFFS = np.array([3.0 / 1000.0, -4.0 / 15.0, 16.0 / 3.0, 1.0])

    @staticmethod
    def path_curve(y: ArrayLike) -> ArrayLike:
        """The path ``x = P(y) = 3/1000 y^3 - 4/15 y^2 + 16/3 y + 1`` (paper eq. 36)."""
        return _out(np.polyval(PathField.COEFFS, np.asarray(y, dtype=np.float64)))

    def offset(self, x: ArrayLike, y: ArrayLike) -> ArrayLike:
        """Signed horizontal offset from the path, ``x - P(y)``."""
        x, y = _xy(x, y)
        return _out(x - self.path_curve(y))

    def distance(self, x: ArrayLike, y: ArrayLike) -> ArrayLike:
        """Distance from ``(x, y)`` to the curve ``x = P(s)``: min over s of |(x, y) - (P(s), s)|.

        The nearest points are real roots of the quintic d/ds |.|^2 / 2 = (P(s) - x) P'(s) + s - y,
        found for all points at once as eigenvalues of their companion matrices, then polished by
        one Newton step.
        """
        x, y = _xy(x, y)
        shape = np.broadcast(x, y).shape
        xf = np.broadcast_to(x, shape).ravel()
        yf = np.broadcast_to(y, shape).ravel()
        P = self.COEFFS
        dP = np.polyder(P)
        base = np.polymul(P, dP)  # P P', degree 5
        c = np.tile(base, (xf.size, 1))
        c[:, 3:] -= xf[:, None] * dP  # - x P'
        c[:, 4] += 1.0  # + s
        c[:, 5] -= yf  # - y
        # companion matrices of the monic quintics, eigenvalues = roots
        comp = np.zeros((xf.size, 5, 5))
        comp[:, 0, :] = -c[:, 1:] / c[:, :1]
        comp[:, np.arange(1, 5), np.arange(4)] = 1.0
        roots = np.linalg.eigvals(comp)
        s = roots.real
        ok = np.abs(roots.imag) <= 1e-6 * (1.0 + np.abs(roots))
        ok[np.arange(xf.size), np.argmin(np.abs(roots.imag), axis=1)] = True  # odd degree: >= 1
        f = np.polyval(base, s) - xf[:, None] * np.polyval(dP, s) + s - yf[:, None]
        fp = np.polyval(np.polyder(base), s) - xf[:, None] * np.polyval(np.polyder(dP), s) + 1.0
        s = s - np.where(fp != 0.0, f / np.where(fp != 0.0, fp, 1.0), 0.0)  # one Newton step
        d = np.hypot(xf[:, None] - np.polyval(P, s), yf[:, None] - s)
        d = np.where(ok, d, np.inf).min(axis=1)
        return _out(d.reshape(shape))

    def _evaluate(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return self.peak / np.sqrt(1.0 + np.abs(x - self.path_curve(y)))


class GaussianField(Field):
    """``J = peak exp(-|p - target|^2 / sigma^2)``; ``peak > 0``, ``sigma > 0``."""

    kind = "gaussian"
    movable = True

    def __init__(self, peak: float, target: Sequence[float] | complex, sigma: float) -> None:
        self.peak = positive_real("field.peak", peak)
        self.target = _point("target", target)
        self.sigma = positive_real("field.sigma", sigma)

    def _evaluate(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        dx = x - self.target.real
        dy = y - self.target.imag
        return self.peak * np.exp(-(dx * dx + dy * dy) / (self.sigma * self.sigma))

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "peak": self.peak,
            "target": _target_list(self.target),
            "sigma": self.sigma,
        }


class GridField(Field):
    """A field sampled on a regular grid (a 2-D ``.npy`` file), interpolated bilinearly.

    Layout: ``values[iy, ix]`` is the value at the grid node
    ``x = xmin + ix (xmax - xmin)/(nx - 1)``, ``y = ymin + iy (ymax - ymin)/(ny - 1)`` with
    ``extent = [xmin, xmax, ymin, ymax]``: row 0 is at ``ymin``, column 0 at ``xmin``, and the
    array's corner entries sit exactly on the extent's corners (node-centred, not cell-centred
    like matplotlib's ``imshow``; with ``imshow`` use ``origin="lower"``). At least 2 x 2 nodes.

    Inside the extent the value is the bilinear interpolant of the 4 surrounding nodes, which
    reproduces ``a x + b y + c x y + d`` exactly. Outside, the point is clamped to the extent
    (the edge values are continued outward), so the field is defined everywhere.

    ``target`` is optional (e.g. the known source location, for distance reports).
    """

    kind = "grid"

    def __init__(
        self,
        file: str | os.PathLike[str],
        extent: Sequence[float],
        target: Sequence[float] | complex | None = None,
    ) -> None:
        path = os.fspath(file)
        if not os.path.isfile(path):
            raise ValueError(f"field.file: no such file {path!r}")
        try:
            values = np.load(path, allow_pickle=False)
        except Exception as exc:  # noqa: BLE001 - report any load failure against the key
            raise ValueError(f"field.file: cannot read {path!r} as a .npy array ({exc})") from exc
        try:
            self._init(values, extent, target, path)
        except ValueError as exc:
            if not str(exc).startswith("field.file"):
                raise
            raise ValueError(f"{exc} (in {path!r})") from None  # name the file, not only the key

    @classmethod
    def from_array(
        cls,
        values: np.ndarray,
        extent: Sequence[float],
        target: Sequence[float] | complex | None = None,
    ) -> GridField:
        """Build from an in-memory array with the same layout as the file (``file`` is None)."""
        self = cls.__new__(cls)
        self._init(values, extent, target, None)
        return self

    def _init(
        self,
        values: Any,
        extent: Sequence[float],
        target: Sequence[float] | complex | None,
        file: str | None,
    ) -> None:
        arr = np.asarray(values)
        if not isinstance(arr, np.ndarray) or arr.dtype.kind not in "biuf":
            raise ValueError(f"field.file must hold a real numeric array, got dtype {arr.dtype}")
        if arr.ndim != 2:
            raise ValueError(f"field.file must hold a 2-D array [iy, ix], got shape {arr.shape}")
        if arr.shape[0] < 2 or arr.shape[1] < 2:
            raise ValueError(
                f"field.file must hold at least 2 x 2 grid nodes, got shape {arr.shape}"
            )
        arr = arr.astype(np.float64)
        bad = ~np.isfinite(arr)
        if bad.any():
            iy, ix = np.argwhere(bad)[0]
            raise ValueError(
                f"field.file holds {int(bad.sum())} non-finite value(s), first at "
                f"[iy={iy}, ix={ix}]"
            )
        if isinstance(extent, (str, bytes)) or not isinstance(extent, (Sequence, np.ndarray)):
            raise ValueError(f"field.extent must be [xmin, xmax, ymin, ymax], got {extent!r}")
        if len(extent) != 4:
            raise ValueError(f"field.extent must be [xmin, xmax, ymin, ymax], got {extent!r}")
        xmin, xmax, ymin, ymax = (finite_real(f"field.extent[{i}]", e) for i, e in enumerate(extent))
        if not xmin < xmax:
            raise ValueError(f"field.extent needs xmin < xmax, got xmin={xmin}, xmax={xmax}")
        if not ymin < ymax:
            raise ValueError(f"field.extent needs ymin < ymax, got ymin={ymin}, ymax={ymax}")
        self.values = arr
        self.values.flags.writeable = False
        self.extent = (xmin, xmax, ymin, ymax)
        self.file = file
        self.target = None if target is None else _point("target", target)
        ny, nx = arr.shape
        self._dx = (xmax - xmin) / (nx - 1)
        self._dy = (ymax - ymin) / (ny - 1)

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``."""
        return self.values.shape  # type: ignore[return-value]

    def node_coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """The node abscissae ``x[ix]`` and ordinates ``y[iy]`` (1-D arrays)."""
        xmin, xmax, ymin, ymax = self.extent
        ny, nx = self.values.shape
        return np.linspace(xmin, xmax, nx), np.linspace(ymin, ymax, ny)

    def _evaluate(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        xmin, xmax, ymin, ymax = self.extent
        ny, nx = self.values.shape
        x, y = np.broadcast_arrays(x, y)
        if np.isnan(x).any() or np.isnan(y).any():
            raise ValueError("GridField: NaN sample position")
        u = (np.clip(x, xmin, xmax) - xmin) / self._dx
        v = (np.clip(y, ymin, ymax) - ymin) / self._dy
        i0 = np.clip(np.floor(u).astype(np.intp), 0, nx - 2)
        j0 = np.clip(np.floor(v).astype(np.intp), 0, ny - 2)
        fx = u - i0
        fy = v - j0
        V = self.values
        return (
            V[j0, i0] * (1.0 - fx) * (1.0 - fy)
            + V[j0, i0 + 1] * fx * (1.0 - fy)
            + V[j0 + 1, i0] * (1.0 - fx) * fy
            + V[j0 + 1, i0 + 1] * fx * fy
        )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "file": self.file,
            "extent": list(self.extent),
            "target": _target_list(self.target),
        }


class CallableField(Field):
    """Wrap any user-supplied vectorised callable ``fn(x, y) -> J``.

    The result is converted to float64; ``target`` is optional (for distance reports only).
    """

    kind = "callable"

    def __init__(
        self,
        fn: Callable[[Any, Any], Any],
        target: Sequence[float] | complex | None = None,
        name: str | None = None,
    ) -> None:
        if not callable(fn):
            raise ValueError(f"field: a callable J(x, y) is needed, got {fn!r}")
        self.fn = fn
        self.target = None if target is None else _point("target", target)
        self.name = name if name is not None else getattr(fn, "__name__", type(fn).__name__)

    def _evaluate(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.asarray(self.fn(x, y), dtype=np.float64)

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind, "name": self.name, "target": _target_list(self.target)}


def as_field(obj: Field | Callable[[Any, Any], Any]) -> Field:
    """Return ``obj`` if it is a :class:`Field`, else wrap the callable in a CallableField."""
    return obj if isinstance(obj, Field) else CallableField(obj)


# --- factory -----------------------------------------------------------------------------------

#: kind -> (required keys, optional keys with defaults). Quadratic defaults: paper Fig. 4.
FIELD_KINDS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "quadratic": ((), {"q_r": 10.2, "target": [10.0, 10.0]}),
    "path": ((), {}),
    "gaussian": (("peak", "target", "sigma"), {}),
    "grid": (("file", "extent"), {"target": None}),
}


def make_field(params: Mapping[str, Any], strict: bool = True) -> Field:
    """Build a field from a dict such as ``{"kind": "quadratic", "q_r": 10.2, "target": [10, 10]}``.

    Kinds and keys (MODEL.md section 8):

    - ``quadratic``: ``q_r`` (> 0, default 10.2), ``target`` ([x, y], default [10, 10]) -- eq. 34
    - ``path``: no parameters -- eq. 36
    - ``gaussian``: ``peak`` (> 0), ``target`` ([x, y]), ``sigma`` (> 0)
    - ``grid``: ``file`` (2-D .npy), ``extent`` ([xmin, xmax, ymin, ymax]), optional ``target``

    Raises ValueError naming the key (``field.<key>``) for a bad, missing or unknown key, and
    listing the allowed kinds for an unknown ``kind``. With ``strict=False`` (a flat config
    table that carries every kind's keys) keys belonging to *another* kind are ignored; keys
    no kind knows are still rejected.
    """
    if not isinstance(params, Mapping):
        raise ValueError(f"field must be a table/dict with a 'kind' key, got {params!r}")
    allowed = ", ".join(repr(k) for k in FIELD_KINDS)
    if "kind" not in params:
        raise ValueError(f"field.kind is required (one of {allowed})")
    kind = params["kind"]
    if kind not in FIELD_KINDS:
        raise ValueError(f"field.kind must be one of {allowed}, got {kind!r}")
    required, optional = FIELD_KINDS[kind]
    known = set(required) | set(optional)
    any_kind = {k for req, opt in FIELD_KINDS.values() for k in (*req, *opt)}
    for key in params:
        if key == "kind" or key in known or (not strict and key in any_kind):
            continue
        keys = ", ".join(sorted(known)) or "none"
        raise ValueError(f"field.{key} is not a parameter of field kind {kind!r} (allowed: {keys})")
    for key in required:
        if key not in params:
            raise ValueError(f"field.{key} is required for field kind {kind!r}")
    p = {**optional, **{k: v for k, v in params.items() if k in known}}
    if kind == "quadratic":
        return QuadraticField(p["q_r"], p["target"])
    if kind == "path":
        return PathField()
    if kind == "gaussian":
        return GaussianField(p["peak"], p["target"], p["sigma"])
    if not isinstance(p["file"], (str, os.PathLike)):
        raise ValueError(f"field.file must be a path to a .npy file, got {p['file']!r}")
    return GridField(p["file"], p["extent"], p["target"])
