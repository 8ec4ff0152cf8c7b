"""Kernel launches without Taichi's per-call argument parsing (the host path's overhead).

A ``@ti.kernel`` call costs ~12 us plus ~9 us per numpy argument in Taichi's Python layer
(type checks, template lookup, a fresh launch context) before the kernel runs; at small N that
is most of a right-hand side. :class:`Launcher` compiles a kernel once per template instance
through the public path, keeps its launch context, and re-points an array argument only when a
different array object is passed (it holds a reference to each bound array, so an unchanged
identity means an unchanged pointer and shape). A launch with unchanged arguments is then one
C++ call (~2 us).

Array arguments are numpy arrays (bound by pointer: used in place on the CPU) or Taichi
ndarrays (bound as ndarrays, the layout of ``taichi_fish.model.buffers`` off the CPU), set on
the launch context exactly as Taichi's own call sets them. A kernel may return one float or one
vector of floats (the small results of ``kernels.buffers``): the launch then synchronises, as
Taichi's call does, and returns a float or a tuple of floats.

The fast path uses Taichi 1.7 internals (``Kernel.compiled_kernels``, the launch context's
setters); it is taken on the CPU arch, and on other archs only with :data:`FAST_OFF_CPU` (not
yet run on a GPU: ``benchmarks/gpu.py --fast-launch`` turns it on there). Otherwise, or if those
internals are missing, a :class:`Launcher` calls the kernel the ordinary way. Either way the
same compiled kernel runs, so results are bit-identical.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import backend

#: Take the fast path on non-CPU archs too (off by default until it has run on a GPU).
FAST_OFF_CPU = False


class _Prepared:
    """One template instance: the compiled kernel, its launch context and the bound arguments."""

    __slots__ = ("prog", "data", "ctx", "bound", "slots", "device", "ret")

    def __init__(self, prog: Any, data: Any, ctx: Any, slots: list[tuple[int, int, Any]],
                 ret: tuple | None):
        self.prog = prog
        self.data = data
        self.ctx = ctx
        self.slots = slots  # per non-template argument: (position in the call, element ndim, annotation)
        self.bound: list[Any] = [None] * len(slots)
        self.device = [False] * len(slots)  # the bound array is a Taichi ndarray
        self.ret = ret  # None, or the result-buffer indices of the returned float(s)


class Launcher:
    """``Launcher(kernel)(*args)`` runs ``kernel(*args)``, bit for bit, with less Python per call.

    Array arguments must be C-contiguous numpy arrays or Taichi ndarrays of the annotated dtype
    and ndim (checked when an array is first bound); scalar arguments are floats or ints;
    ``ti.template()`` arguments select the compiled instance as in Taichi.
    """

    def __init__(self, kernel: Any):
        self.kernel = kernel
        self._primal = getattr(kernel, "_primal", None)
        self._instances: dict[tuple, _Prepared] = {}
        on_cpu = backend.current_arch() in backend.CPU_ARCHS
        fast = (on_cpu or FAST_OFF_CPU) and self._primal is not None
        self._templates: tuple[int, ...] = ()
        if fast:
            try:
                self._templates = tuple(self._primal.template_slot_locations)
            except AttributeError:
                fast = False
        self.fast = fast
        # the kernels here have one template argument (``serial``): its value is the key
        self._one_template = self._templates[0] if len(self._templates) == 1 else None
        self._last: _Prepared | None = None  # the instance of the last fast call

    def relaunch(self, *first: Any) -> bool:
        """Run the kernel again with the last call's arguments, as they are bound (the same
        array objects, in place; scalars as last set): one C++ call, none of the per-argument
        checks of a call (~2-4 us of a launch with ten arguments, more inside a run). ``first``:
        objects that must be the very ones bound to the first non-template arguments at the
        last call (the arrays a caller may have replaced since). Only a kernel that returns
        nothing, with numpy arrays bound (a Taichi ndarray must be bound again at every launch).
        Returns False, having launched nothing, where any of that does not hold or there was no
        call yet."""
        inst = self._last
        if inst is None or inst.ret is not None or any(inst.device):
            return False
        bound = inst.bound
        for j, v in enumerate(first):
            if v is not bound[j]:
                return False
        inst.prog.launch_kernel(inst.data, inst.ctx)
        return True

    def __call__(self, *args: Any) -> Any:
        if not self.fast:
            ret = self.kernel(*args)
            if ret is None or isinstance(ret, float):
                return ret
            return tuple(ret.to_numpy().tolist())
        one = self._one_template
        key = (args[one],) if one is not None else tuple(args[i] for i in self._templates)
        inst = self._instances.get(key)
        if inst is None:
            inst = self._instances[key] = self._prepare(args)
        ctx, bound = inst.ctx, inst.bound
        for j, (i, element_dim, anno) in enumerate(inst.slots):
            v = args[i]
            if v is bound[j]:
                if inst.device[j]:  # a launch turns an ndarray argument into its raw pointer:
                    ctx.set_arg_ndarray((j,), v.arr)  # set it again (else the next one crashes)
                continue
            if element_dim < 0:  # a scalar: cheap to set every time
                if element_dim == -1:
                    ctx.set_arg_float((j,), float(v))
                else:
                    ctx.set_arg_int((j,), int(v))
                continue
            if isinstance(v, np.ndarray):
                _check_array(v, anno, element_dim)
                shape = v.shape[: v.ndim - element_dim]
                ctx.set_arg_external_array_with_shape((j,), int(v.ctypes.data), v.nbytes, shape, 0)
                inst.device[j] = False
            else:
                _check_ndarray(v, anno, element_dim)
                ctx.set_arg_ndarray((j,), v.arr)
                inst.device[j] = True
            bound[j] = v  # the reference keeps the pointer (the ndarray) valid
        self._last = inst
        inst.prog.launch_kernel(inst.data, ctx)
        if inst.ret is None:
            return None
        inst.prog.synchronize()
        if len(inst.ret) == 1 and len(inst.ret[0]) == 1:
            return ctx.get_struct_ret_float(inst.ret[0])
        return tuple(ctx.get_struct_ret_float(i) for i in inst.ret)

    def _prepare(self, args: tuple) -> _Prepared:
        """Compile (or load) the template instance of ``args`` and make its launch context."""
        from taichi.lang import impl
        from taichi.types import ndarray_type, primitive_types

        primal = self._primal
        key = primal.ensure_compiled(*args)
        t_kernel = primal.compiled_kernels[key]
        prog = impl.get_runtime().prog
        data = prog.compile_kernel(prog.config(), prog.get_device_caps(), t_kernel)
        slots = []
        for i, a in enumerate(primal.arguments):
            if i in self._templates:
                continue
            anno = a.annotation
            if isinstance(anno, ndarray_type.NdarrayType):
                dt = anno.dtype
                element_dim = 0 if dt is None or id(dt) in primitive_types.type_ids else dt.ndim
            elif id(anno) in primitive_types.real_type_ids:
                element_dim = -1
            elif id(anno) in primitive_types.integer_type_ids:
                element_dim = -2
            else:
                raise TypeError(f"Launcher: unsupported argument {a.name!r} of {primal.func.__name__}")
            slots.append((i, element_dim, anno))
        return _Prepared(prog, data, t_kernel.make_launch_context(), slots, _returned(primal))


def _returned(primal: Any) -> tuple | None:
    """The result-buffer indices of a kernel's return value: None if it returns nothing, one
    index for a float, one per entry of a float vector (Taichi's own indexing)."""
    from taichi.lang.matrix import MatrixType
    from taichi.types import primitive_types

    ret = primal.return_type
    if not ret:
        return None
    if len(ret) == 1:
        r = ret[0]
        if id(r) in primitive_types.real_type_ids:
            return ((0,),)
        if isinstance(r, MatrixType) and id(r.dtype) in primitive_types.real_type_ids and r.ndim == 1:
            return tuple((0, j) for j in range(r.n * r.m))
    raise TypeError(f"Launcher: unsupported return type of {primal.func.__name__}")


def _check_ndarray(v: Any, anno: Any, element_dim: int) -> None:
    """As :func:`_check_array`, for a Taichi ndarray."""
    from taichi.lang._ndarray import Ndarray

    if not isinstance(v, Ndarray) or v.grad is not None:
        raise TypeError("Launcher: array arguments must be numpy arrays or Taichi ndarrays (no grad)")
    dt = anno.dtype if element_dim == 0 else anno.dtype.dtype
    have, want_dt = v.dtype.to_string(), dt.to_string()
    if have != want_dt:
        raise TypeError(f"Launcher: ndarray of dtype {have} where {want_dt} is annotated")
    if anno.ndim is not None and len(v.shape) != anno.ndim:
        raise TypeError(f"Launcher: ndarray of ndim {len(v.shape)} where {anno.ndim} is annotated")
    want = tuple(anno.dtype.get_shape()) if element_dim else ()
    if tuple(v.element_shape) != want:
        raise TypeError(f"Launcher: element shape {tuple(v.element_shape)} does not match {want}")


def _check_array(v: Any, anno: Any, element_dim: int) -> None:
    """The launch context takes a raw pointer: refuse anything but a C-contiguous array of the
    annotated dtype and ndim (Taichi's own call would check or copy)."""
    if not isinstance(v, np.ndarray) or not v.flags.c_contiguous:
        raise TypeError("Launcher: array arguments must be C-contiguous numpy arrays")
    dt = anno.dtype if element_dim == 0 else anno.dtype.dtype
    want = {"f64": np.float64, "f32": np.float32, "i32": np.int32, "i64": np.int64}.get(dt.to_string())
    if want is None or v.dtype != want:
        raise TypeError(f"Launcher: array of dtype {v.dtype} where {dt.to_string()} is annotated")
    if anno.ndim is not None and v.ndim - element_dim != anno.ndim:
        raise TypeError(f"Launcher: array of ndim {v.ndim} where {anno.ndim} (+{element_dim}) is annotated")
    if element_dim and v.shape[v.ndim - element_dim:] != tuple(anno.dtype.get_shape()):
        raise TypeError(f"Launcher: element shape {v.shape[v.ndim - element_dim:]} does not match")
