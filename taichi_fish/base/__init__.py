"""Layer 0, shared plumbing: the one place Taichi is initialised (``backend``), the complex <->
vec2 array layout kernels read (``arrays``), the input-error type (``errors``), atomic file
writes (``atomic_io``), the progress bar (``progress``) and test-only fault injection
(``faults``).

May import: numpy, taichi and the standard library only; every other layer may import it.
"""

# First, so that Taichi's start-up banner is off before anything imports taichi (backend docstring).
from . import backend  # noqa: F401
