"""Complex numpy arrays <-> the float64 (N, 2) layout Taichi kernels read as ``vec2``, and host
arrays into new Taichi ndarrays (:func:`device_copy`, :func:`device_zeros`) for the
Taichi-owned layout of ``base.backend.taichi_owned``."""

from __future__ import annotations

from typing import Any

import numpy as np


def as_vec2(z: np.ndarray) -> np.ndarray:
    """View a complex128 array as float64 ``(N, 2)`` without copying (copies if not contiguous)."""
    z = np.ascontiguousarray(z, dtype=np.complex128)
    return z.view(np.float64).reshape(z.shape[0], 2)


def from_vec2(a: np.ndarray) -> np.ndarray:
    """View a float64 ``(N, 2)`` array as complex128 ``(N,)``."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.view(np.complex128).reshape(a.shape[0])


def device_copy(a: np.ndarray, vec2: bool = False) -> Any:
    """The host array ``a`` (float64 or int32) as a new Taichi ndarray, in one transfer; with
    ``vec2`` its last axis (of 2) is the vec2 element (the ``V2`` / ``C2`` kernel layouts). An
    empty array stays a numpy array: Taichi has no empty ndarrays, and a launch copies nothing
    of an empty one."""
    if a.size == 0:
        return a
    import taichi as ti

    dtypes = {np.dtype(np.float64): ti.f64, np.dtype(np.int32): ti.i32}
    if a.dtype not in dtypes:
        raise TypeError(f"device_copy: dtype {a.dtype}, float64 or int32 expected")
    dt = dtypes[a.dtype]
    if vec2:
        d = ti.Vector.ndarray(2, dt, shape=a.shape[:-1])
    else:
        d = ti.ndarray(dt, a.shape)
    d.from_numpy(np.ascontiguousarray(a))
    return d


def device_zeros(shape: tuple[int, ...], vec2: bool = False) -> Any:
    """A float64 Taichi ndarray of zeros (of vec2 elements if ``vec2``), filled on the device."""
    import taichi as ti

    d = ti.Vector.ndarray(2, ti.f64, shape=shape) if vec2 else ti.ndarray(ti.f64, shape)
    d.fill(0.0)
    return d
