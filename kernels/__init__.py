"""Taichi kernels of taichi-fish (installed as ``taichi_fish.kernels``).

Conventions shared by every kernel here:

* A complex number is a ``ti.math.vec2`` (re, im). Host code passes numpy ``complex128`` arrays
  viewed as float64 ``(N, 2)`` (:func:`taichi_fish.base.arrays.as_vec2`), so no copy is made on CPU,
  or the Taichi ndarrays of ``taichi_fish.model.buffers`` (off the CPU, where a numpy argument is
  copied at every launch). Buffers may be longer than the wake: kernels take the count ``n``.
* Kernels take ``ti.types.ndarray`` arguments: the number of vortices changes at every shed and
  ndarray kernels compile once per dtype/ndim, never per length.
* Kernels are pure: inputs in, results written to an output array; the host owns all state.
"""
