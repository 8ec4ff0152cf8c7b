"""Complex numpy arrays <-> the float64 (N, 2) layout Taichi kernels read as ``vec2``."""

from __future__ import annotations

import numpy as np


def as_vec2(z: np.ndarray) -> np.ndarray:
    """View a complex128 array as float64 ``(N, 2)`` without copying (copies if not contiguous)."""
    z = np.ascontiguousarray(z, dtype=np.complex128)
    return z.view(np.float64).reshape(z.shape[0], 2)


def from_vec2(a: np.ndarray) -> np.ndarray:
    """View a float64 ``(N, 2)`` array as complex128 ``(N,)``."""
    a = np.ascontiguousarray(a, dtype=np.float64)
    return a.view(np.complex128).reshape(a.shape[0])
