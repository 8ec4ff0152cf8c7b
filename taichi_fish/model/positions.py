"""Vortex positions that stay in a kernel buffer between steps.

In the Taichi-owned layout (``model.buffers``, a GPU arch's) a step's end positions are written
by ``kernels.stepping.stage_last`` into a device buffer, and the next step starts from there.
:class:`HeldPositions` stands for them in :class:`~taichi_fish.model.simulation.SimState`
instead of a host array: the first ``n_held`` rows of that buffer, then a short host ``tail``
(the vortices shed since). They come down to the host only when something reads ``SimState.Z``
(a snapshot, a checkpoint, the removal or merge of vortices, local refinement, the end of a
run); the next step's start copies them on the device and uploads only the tail.

A buffer is written again two steps later (``model.wake_stepper`` alternates two end buffers,
so the state a retried step restores is still there); before that, every held set of positions
still alive on it is read into the host (:meth:`HeldPositions.materialize`), so none ever
changes under its holder.
"""

from __future__ import annotations

import itertools
import weakref
from typing import Any

import numpy as np

from . import buffers

_NONE = np.zeros(0, np.complex128)
_serials = itertools.count()


class HeldPositions:
    """n_held positions in the vec2 kernel buffer ``buffer``, then the complex host ``tail``.

    ``finite``: the kernel that wrote them found none non-finite (``stage_last``'s count), so
    ``Simulation`` does not read them to check. ``live``: the set of held positions on that
    buffer, which its owner reads before writing the buffer again. :attr:`serial` names this
    set of positions (a state known clear of the body is remembered by it, not by a copy).
    """

    __slots__ = ("buffer", "n_held", "tail", "finite", "serial", "_host", "_live", "__weakref__")

    def __init__(self, buffer: Any, n_held: int, live: weakref.WeakSet, finite: bool,
                 tail: np.ndarray = _NONE) -> None:
        self.buffer = buffer
        self.n_held = n_held
        self.tail = tail
        self.finite = finite
        self.serial = next(_serials)
        self._host: np.ndarray | None = None
        self._live = live
        live.add(self)

    @property
    def size(self) -> int:
        return self.n_held + self.tail.shape[0]

    @property
    def shape(self) -> tuple[int]:
        return (self.size,)

    @property
    def on_device(self) -> bool:
        """Whether the buffer still holds them (else they were read into the host)."""
        return self.buffer is not None

    def host(self) -> np.ndarray:
        """The positions as a complex host array (read once, then kept; read-only)."""
        if self._host is None:
            head = buffers.to_complex(self.buffer, self.n_held)
            Z = np.concatenate([head, self.tail]) if self.tail.size else head
            Z.flags.writeable = False
            self._host = Z
        return self._host

    def materialize(self) -> None:
        """Read them into the host and let go of the buffer (which its owner will write)."""
        self.host()
        self.buffer = None
        self._live.discard(self)

    def appended(self, Z_new: complex) -> HeldPositions:
        """These positions (still :attr:`on_device`) and one more (a shed): the same buffer
        with a longer tail."""
        tail = np.append(self.tail, Z_new)
        finite = self.finite and bool(np.isfinite(Z_new))
        return HeldPositions(self.buffer, self.n_held, self._live, finite, tail)

    def copy_into(self, dst: Any) -> None:
        """Write them into the vec2 kernel buffer ``dst`` (its first :attr:`size` rows): on the
        device from the buffer, the tail uploaded."""
        if self.buffer is None:
            buffers.load(dst, self._host, self.size)
            return
        if self.n_held:
            from ..kernels.buffers import copy_vec2

            copy_vec2(self.buffer, self.n_held, dst, 0)
        if self.tail.size:
            buffers.load(dst, self.tail, self.tail.shape[0], self.n_held)


def release(live: weakref.WeakSet) -> None:
    """Before a buffer is written again: read the positions still held on it into the host."""
    for held in list(live):
        held.materialize()
