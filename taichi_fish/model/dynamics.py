"""The right-hand side of the swimmer (MODEL.md sections 4-5, paper eqs. 17-20, 23, 26).

Frames: ``Z`` are world-frame vortex positions (the stored state), ``z`` body-frame, ``zeta``
circle-plane. One evaluation: Taichi maps Z -> zeta and writes the impulse contributions; the
host sums them and solves the 3x3 balance for (Omega, U, V); Taichi then evaluates every vortex
velocity (N targets x 2N sources: vortices and images) and returns dZ/dt.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..base import backend
from ..base.arrays import as_vec2, device_copy
from ..base.launch import Launcher
from ..vortex_sums.pair_terms import COUNTS, PairTerms
from . import buffers
from .momentum import MomentumSystem
from .shape import Shape, check_foil

#: Below these sizes a kernel loop runs serially: a parallel launch costs 0.1-0.3 ms on CPU (on a
#: CPU arch only, ``base.backend.serial_loops``: a GPU would run a serial loop on one thread).
#: Pair terms (targets x 2 N sources): on the 2-vCPU development machine serial and parallel
#: break even near 2e6 (the near-set evaluations of local refinement, ~4e5, ran 2x slower in
#: parallel); above, two threads give 1.1-1.8x.
SERIAL_BELOW_GEOMETRY = 20000
SERIAL_BELOW_PAIRS = 2_000_000

#: Up to this many targets a subset evaluation sums directly even with a fast ``cauchy_sum``:
#: a tree over all 2N sources costs more than a few hundred direct rows (and is less exact).
SUBSET_DIRECT_MAX = 256

#: A Cauchy-sum backend: (targets, sources, weights) complex arrays -> sum_j w_j/(t_i - s_j).
CauchySum = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass
class Evaluation:
    """Everything one right-hand-side evaluation knows (body-frame components)."""

    system: MomentumSystem
    Psi: float
    q: np.ndarray  # (Omega, U, V)
    A_v: float
    P_v: complex
    zeta: np.ndarray | None  # circle-plane vortex positions (None if not asked for)
    dZ: np.ndarray  # world-frame vortex velocities
    #: (A_ext, P_ext) of the drag's impulse (MODEL.md section 10) on the balance's right-hand
    #: side, or None (no drag: the paper's zero-impulse balance)
    external: tuple[float, complex] | None = None

    @cached_property
    def residual(self) -> float:
        """Relative momentum-balance residual (computed on demand: only recorded stages ask)."""
        ext = self.external
        if ext is None:
            return self.system.residual(self.q, self.Psi, self.A_v, self.P_v)
        return self.system.residual(self.q, self.Psi, self.A_v - ext[0], self.P_v - ext[1])

    @property
    def Omega(self) -> float:
        return float(self.q[0])

    @property
    def U(self) -> float:
        return float(self.q[1])

    @property
    def V(self) -> float:
        return float(self.q[2])


class BufferEvaluation(Evaluation):
    """An :class:`Evaluation` whose ``zeta`` and ``dZ`` stay in kernel buffers until read
    (off the CPU each read is a transfer, and most steps never read them).

    The buffers are reused: whoever overwrites them first calls :meth:`materialize`
    (``WakeStepper`` does so before the next k1). The host arrays are those
    :meth:`Dynamics.evaluate` returns, bit for bit.
    """

    def __init__(self, system: MomentumSystem, Psi: float, q: np.ndarray, A_v: float,
                 P_v: complex, n: int, wake, dZ, rows: int | None = None,
                 external: tuple[float, complex] | None = None):
        # n vortices (zeta: n columns of wake), ``rows`` velocity rows in dZ (n if None)
        self._source = (n, wake, dZ, n if rows is None else rows)
        self._zeta = self._dZ = None
        super().__init__(system, Psi, q, A_v, P_v, None, None, external)

    def _get_zeta(self) -> np.ndarray | None:
        n, wake, _, _ = self._source
        if self._zeta is None and wake is not None:
            self._zeta = zeta_rows(wake, n)
        return self._zeta

    def _get_dZ(self) -> np.ndarray:
        _, _, dZ, rows = self._source
        if self._dZ is None:
            self._dZ = buffers.to_complex(dZ, rows) if rows else np.empty(0, np.complex128)
        return self._dZ

    def _set_zeta(self, value) -> None:
        self._zeta = value

    def _set_dZ(self, value) -> None:
        self._dZ = value

    zeta = property(_get_zeta, _set_zeta)
    dZ = property(_get_dZ, _set_dZ)

    def host_buffers(self) -> tuple[int, np.ndarray, np.ndarray] | None:
        """(n, packed wake, dZ rows) while the buffers still hold this evaluation (nothing read
        from them yet, so :meth:`materialize` has not run: no later k1 took them) and are numpy
        arrays with a velocity row per vortex; else None. A recorded row's loads
        (``model.load_row``) read them in place."""
        n, wake, dZ, rows = self._source
        if (self._zeta is None and self._dZ is None and rows == n and type(wake) is np.ndarray
                and type(dZ) is np.ndarray):
            return n, wake, dZ
        return None

    def materialize(self) -> None:
        """Read both arrays now (their buffers are about to be overwritten)."""
        self._get_zeta()
        self._get_dZ()
        self._source = (self._source[0], None, None, 0)


#: Buffer slots of Dynamics (see Dynamics.__init__).
HOST, STAGE, FIRST = 0, 1, 2


def zeta_rows(wake, n: int) -> np.ndarray:
    """The circle-plane positions of the first n vortices of a packed wake (``kernels.wake``
    rows 0-1; a numpy or Taichi buffer) as a new complex array."""
    w = buffers.to_host(wake, n, 0, 2)
    return w[0] + 1j * w[1]


class Dynamics:
    """Evaluates (Omega, U, V) and dZ_k/dt for a given state (the kernels do the vortex work).

    ``cauchy_sum`` replaces the fused direct kernel with another summation (e.g. a treecode)
    for large N; ``None`` keeps the direct N x 2N kernel. A ``cauchy_sum`` with a
    ``uses_fast(n_t, n_s)`` attribute (``vortex_sums.summation.make_cauchy_sum``) replaces it only
    for the sums it would take fast: "auto" below its crossover runs the fused kernel, the same
    bits as "direct", rather than its own direct sum over the 2N sources taken apart.
    ``blob`` > 0 regularises the vortex-vortex and vortex-image kernels (Krasny):
    1/|d|^2 -> 1/(|d|^2 + blob^2).
    """

    def __init__(
        self,
        r_c: float = 1.0,
        mu: float = 0.74,
        fluid_density: float = 1.0,
        body_density: float = 1.0,
        cauchy_sum: CauchySum | None = None,
        blob: float = 0.0,
    ):
        from ..kernels import wake  # imported late: Taichi must be initialised first

        check_foil(r_c, mu)  # once: the shapes of every camber are made for this foil
        self._wake = wake
        self.r_c = r_c
        self.mu = mu
        self.rho = fluid_density
        self.rho_b = body_density
        self.cauchy_sum = cauchy_sum
        # which sums cauchy_sum takes over (all of them without a uses_fast of its own)
        self._fast_for = getattr(cauchy_sum, "uses_fast", None)
        if blob < 0 or (blob > 0 and cauchy_sum is not None):
            raise ValueError("wake.blob must be >= 0 and needs solver.summation = 'direct'")
        self.blob = float(blob)  # Krasny blob radius delta in the circle plane (0: point vortices)
        #: the pair terms of every vortex sum evaluated so far (refined and near-set ones too)
        self.pair_terms = PairTerms()
        # Host-path state: prepared launches, parameter buffers filled in place, wake
        # buffers grown by doubling, and the shape-only systems of recent cambers.
        # One launcher per buffer slot (HOST: evaluate()'s numpy buffers; STAGE, FIRST: an RK
        # step's later stages and its k1 on the buffers of model.buffers, Taichi ndarrays off
        # the CPU): each keeps its arrays bound, so the callers do not re-point each other's.
        self.owned = buffers.taichi_owned()  # the STAGE and FIRST buffers are Taichi ndarrays
        slots = range(3)  # HOST, STAGE, FIRST
        self._launch_geometry = tuple(Launcher(wake.wake_geometry) for _ in slots)
        self._launch_direct = tuple(Launcher(wake.wake_velocity_direct) for _ in slots)
        self._launch_subset = tuple(Launcher(wake.wake_velocity_direct_subset) for _ in slots)
        self._launch_velocity = tuple(Launcher(wake.wake_velocity) for _ in slots)
        from ..kernels.buffers import wake_row_sums

        self._row_sums = Launcher(wake_row_sums)
        # serial loops below these sizes, on a CPU arch only (base.backend.serial_below)
        self._serial_geometry = backend.serial_below(SERIAL_BELOW_GEOMETRY)
        self._serial_pairs = backend.serial_below(SERIAL_BELOW_PAIRS)
        self._launch_edge = tuple(Launcher(wake.edge_sum) for _ in slots)
        # off the CPU the edge sum runs in parallel blocks (edge_sum is one serial loop)
        self._edge_blocks = None if backend.serial_loops() else Launcher(wake.edge_sum_blocks)
        # the kernels' parameter blocks (``geo``, ``vel`` of kernels.wake, the trailing edge)
        # and the edge sum's result: used in place on the CPU layout, crossing as scalar
        # arguments and a return value if Taichi-owned (model.buffers.Params / Results)
        self._geo = buffers.Params(14, self.owned)
        self._vel = buffers.Params(12, self.owned)
        self._edge_t = buffers.Params(2, self.owned)
        self._edge_out = buffers.Results(2, self.owned)
        self._targets: dict = {}  # Taichi-owned: device copies of recent target index arrays
        # Wake buffers for up to `_cap` vortices, grown by doubling (the kernels take N), in
        # evaluate()'s layout (numpy; Taichi ndarrays if owned): its staged positions and its
        # velocity output (all vortices, or the first m rows for m targets)
        self._cap = 0
        self._Zv = self._dZ_out = None
        # the packed wake of the HOST and STAGE slots (STAGE shares HOST's unless
        # Taichi-owned; FIRST's is the caller's, kept with its k1), the device copy of gamma
        # (Taichi-owned: with the host array it was loaded from) and the row sums
        self._wake_buf = np.empty((self._wake.WAKE_ROWS, 0))
        self._wakes = (self._wake_buf,) * 2
        self._gamma_stage: tuple = (None, None)
        self._partial = None  # the blocked reductions' partial sums (made by _buffers)
        self._shapes: dict = {}
        self._systems: dict = {}

    def shape(self, zeta_y: float) -> Shape:
        """The :class:`Shape` at camber zeta_y, kept for the last few distinct cambers."""
        key = _camber_key(zeta_y)
        sh = self._shapes.get(key)
        if sh is None:
            sh = _remember(self._shapes, key, Shape.of_checked_foil(zeta_y, self.r_c, self.mu))
        return sh

    def system(self, zeta_y: float) -> MomentumSystem:
        """Shape-only quantities at camber zeta_y (MODEL.md sections 2-4), computed once per
        distinct zeta_y: a step's end state is also the next step's k1, the camber of a shed and
        of the radial check, and a retried step repeats its first evaluations."""
        key = _camber_key(zeta_y)
        system = self._systems.get(key)
        if system is None:
            sh = self._shapes.get(key)
            if sh is None:
                sh = _remember(self._shapes, key, Shape.of_checked_foil(zeta_y, self.r_c, self.mu))
            system = _remember(self._systems, key, MomentumSystem(sh, self.rho, self.rho_b))
        return system

    def _buffers(self, n: int) -> None:
        """Room for N = n vortices in the wake buffers (grown by doubling, so a run that sheds
        reallocates O(log N) times and the prepared launches keep their bound arrays)."""
        if n > self._cap or not self._cap:
            cap = max(n, 2 * self._cap, 64)
            self._cap = cap
            self._Zv = buffers.empty_vec2(cap, self.owned)
            self._dZ_out = buffers.empty_vec2(cap, self.owned)
            self._wake_buf = np.empty((self._wake.WAKE_ROWS, cap))
            stage = buffers.empty((self._wake.WAKE_ROWS, cap), True) if self.owned else self._wake_buf
            self._wakes = (self._wake_buf, stage)
            if self.owned or self._edge_blocks is not None:
                from ..kernels.buffers import BLOCK

                # one column per block of the impulse sums (Taichi-owned) and of the edge sum
                # (off the CPU), each read before the next uses it
                block = min(BLOCK, self._wake.EDGE_BLOCK)
                self._partial = buffers.empty((3, cap // block + 1), self.owned)
            if self.owned:
                self._gamma_stage = (None, buffers.empty((cap,), True))

    def _geometry(self, system: MomentumSystem, theta: float, z0: complex, Zv: np.ndarray,
                  n: int, gamma: np.ndarray, slot: int = HOST,
                  wake=None) -> tuple[np.ndarray, float, complex]:
        """Kernel 1 on the (>= n, 2) positions ``Zv`` into the packed wake buffer (valid until
        the next evaluation; its first n columns are the wake) and the vortex impulse."""
        self._buffers(n)
        if wake is None:
            wake = self._wakes[slot]
        if n == 0:
            return wake, 0.0, 0j
        sh = system.shape
        wO = system.w_Omega
        self._geo.values[:] = (  # math.cos/sin: the same libm values as numpy's, 20x cheaper on a float
            z0.real, z0.imag, math.cos(theta), math.sin(theta), sh.zeta_c.real, sh.zeta_c.imag,
            sh.alpha, sh.r_c, self.rho, wO.a.real, wO.a.imag, wO.b.real, wO.b.imag,
            wO.const.imag,
        )
        if gamma.dtype != np.float64 or not gamma.flags.c_contiguous:
            gamma = np.ascontiguousarray(gamma, dtype=np.float64)
        owned = slot != HOST and self.owned
        if owned:
            gamma = self._stage_gamma(gamma)
        self._launch_geometry[slot](Zv, gamma, self._geo.sync(), wake, n,
                                    n < self._serial_geometry)
        if owned:  # three numbers cross, summed in a fixed order on the device
            tot = self._row_sums(wake, self._wake.IMP_A, n, self._partial)
        else:
            # numpy's pairwise sum of the N x 3 impulse contributions, in place: the order
            # every earlier release used (a deterministic result)
            tot = wake[self._wake.IMP_A:, :n].sum(axis=1)
        return wake, float(tot[0]), complex(tot[1], tot[2])

    def _stage_gamma(self, gamma: np.ndarray):
        """The strengths as a Taichi ndarray, uploaded when the host array object changes
        (sheds, removals and merges make a new one): after a shed (the old strengths and one
        more) only the new one goes up."""
        src, dev = self._gamma_stage
        if src is not gamma:
            n = gamma.shape[0]
            if src is not None and src.shape[0] == n - 1 and np.array_equal(src, gamma[:-1]):
                buffers.load_array(dev, gamma[-1:], 1, n - 1)
            else:
                buffers.load_array(dev, gamma, n)
            self._gamma_stage = (gamma, dev)
        return dev

    def _staged(self, Z: np.ndarray, held=None) -> tuple:
        """World positions Z in evaluate()'s positions buffer (copied, or uploaded if
        Taichi-owned), or ``held``, a kernel buffer that already holds them, and the buffer slot
        that goes with that layout."""
        n = Z.shape[0]
        self._buffers(n)
        if held is None:
            if n:
                buffers.load(self._Zv, Z, n)
            held = self._Zv
        return held, STAGE if self.owned else HOST

    def geometry(self, system: MomentumSystem, theta: float, z0: complex, Z: np.ndarray,
                 gamma: np.ndarray) -> tuple[np.ndarray, float, complex]:
        """Kernel 1: the packed wake (rows zeta_k, image_k, gamma_k, impulse contributions, as
        named in ``kernels.wake``; one column per vortex) and the vortex impulse (A_v, P_v)."""
        n = Z.shape[0]
        Zv, slot = self._staged(Z)
        wake, A_v, P_v = self._geometry(system, theta, z0, Zv, n, gamma, slot)
        return buffers.to_host(wake, n).copy(), A_v, P_v

    def _fill_velocity_params(self, out: np.ndarray, system: MomentumSystem, q: np.ndarray,
                              Psi: float, theta: float) -> np.ndarray:
        Omega, U, V = q.tolist()  # Python floats: the same products as numpy's, without its overhead
        body = system.body_potential(Omega, U, V, Psi)
        sh = system.shape
        out[:] = (
            body.a.real, body.a.imag, body.b.real, body.b.imag, body.d.real, body.d.imag,
            sh.zeta_c.real, sh.zeta_c.imag, sh.alpha, math.cos(theta), math.sin(theta),
            self.blob**2,
        )
        return out

    def velocity_params(self, system: MomentumSystem, q: np.ndarray, Psi: float,
                        theta: float) -> np.ndarray:
        """The ``vel`` parameters of ``kernels.wake`` (the body potential as one Laurent triple)."""
        return self._fill_velocity_params(np.empty(12), system, q, Psi, theta)

    def evaluate(self, theta: float, z0: complex, zeta_y: float, Psi: float, Z: np.ndarray,
                 gamma: np.ndarray, targets: np.ndarray | None = None,
                 with_zeta: bool = True, external: tuple[float, complex] | None = None) -> Evaluation:
        """Body velocities and world-frame vortex velocities at one instant.

        ``targets`` (indices into Z) limits the vortex velocities to those vortices: ``dZ`` then
        has one row per target. Every vortex is still a source and enters the impulse, so the
        body velocities are the same as with all targets. ``with_zeta=False`` leaves
        ``Evaluation.zeta`` None (the RK stages after the first do not read it). ``external``:
        the drag's (A_ext, P_ext) on the balance's right-hand side (MODEL.md section 10), or None.

        On Taichi-owned buffers Z goes up and (A_v, P_v), the m velocities and zeta (if asked
        for) come down, not every array at every launch.
        """
        system = self.system(zeta_y)
        n = Z.shape[0]
        Zv, slot = self._staged(Z)
        wake, A_v, P_v = self._geometry(system, theta, z0, Zv, n, gamma, slot)
        q = solve(system, Psi, A_v, P_v, external)
        zeta = zeta_rows(wake, n) if with_zeta else None
        m = n if targets is None else targets.shape[0]
        if not m:
            return Evaluation(system, Psi, q, A_v, P_v, zeta, np.empty(0, np.complex128), external)
        self._velocities(system, wake, n, q, Psi, theta, targets, self._dZ_out, slot)
        return Evaluation(system, Psi, q, A_v, P_v, zeta, buffers.to_complex(self._dZ_out, m),
                          external)

    def evaluate_into(self, theta: float, z0: complex, zeta_y: float, Psi: float, Zv: np.ndarray,
                      n: int, gamma: np.ndarray, dZ: np.ndarray,
                      first_wake=None, targets: np.ndarray | None = None,
                      external: tuple[float, complex] | None = None) -> Evaluation:
        """:meth:`evaluate` on kernel buffers (an RK stage of ``model.wake_stepper``, an
        evaluation of ``model.local_wake``): positions read from the (>= n, 2) ``Zv``, world
        velocities of all n vortices (or of ``targets``, one row each) written into the
        (>= n, 2) ``dZ``, nothing copied (``external`` as there). ``first_wake``: a step's k1, whose
        packed wake goes into that (8, >= n) buffer of the caller (``WakeStepper.wake1``)
        and stays there. The Evaluation reads its ``zeta`` (k1 only) and ``dZ`` from the
        buffers when first asked for them (:class:`BufferEvaluation`)."""
        system = self.system(zeta_y)
        slot = STAGE if first_wake is None else FIRST
        wake, A_v, P_v = self._geometry(system, theta, z0, Zv, n, gamma, slot, first_wake)
        q = system.solve(Psi, A_v, P_v) if external is None else solve(system, Psi, A_v, P_v, external)
        if n and (targets is None or targets.shape[0]):
            self._velocities(system, wake, n, q, Psi, theta, targets, dZ, slot)
        rows = None if targets is None else targets.shape[0]
        return BufferEvaluation(system, Psi, q, A_v, P_v, n, first_wake, dZ, rows, external)

    def _velocities(self, system: MomentumSystem, wake: np.ndarray, n: int, q: np.ndarray,
                    Psi: float, theta: float, targets: np.ndarray | None, dZ: np.ndarray,
                    slot: int = HOST) -> None:
        """Kernel 2: the world velocities of all n vortices, or of ``targets``, into ``dZ``."""
        self._fill_velocity_params(self._vel.values, system, q, Psi, theta)
        vel = self._vel.sync()
        m = n if targets is None else targets.shape[0]
        fast = self.cauchy_sum is not None and (targets is None or m > SUBSET_DIRECT_MAX)
        if fast and self._fast_for is not None:
            fast = self._fast_for(m, 2 * n)  # m targets, the n vortices and their images
        if not fast:
            serial = 2 * n * m < self._serial_pairs
            if serial:
                self.pair_terms.serial += 2 * n * m
            else:
                self.pair_terms.parallel += 2 * n * m
            if targets is None:
                self._launch_direct[slot](wake, vel, dZ, n, serial, self.blob > 0)
            else:
                idx = self._target_index(targets)
                self._launch_subset[slot](wake, idx, vel, dZ, n, serial, self.blob > 0)
        else:  # the fast sum's tree is built on the host: the wake comes down, the sums go up
            host = buffers.to_host(wake, n)
            zeta, sources, weights = cauchy_sources(host)
            own = wake if targets is None else np.ascontiguousarray(host[:, targets])
            before = COUNTS.copy()
            pair = as_vec2(self.cauchy_sum(zeta if targets is None else zeta[targets], sources,
                                           weights))
            self.pair_terms.add(COUNTS.since(before))
            if self.owned and slot != HOST:
                pair = device_copy(pair, vec2=True)
                if targets is not None:
                    own = device_copy(own)
            self._launch_velocity[slot](own, pair, vel, dZ, m, m < self._serial_geometry)

    def edge_sums(self, system: MomentumSystem, theta: float, z0: complex, Z: np.ndarray,
                  gamma: np.ndarray, zeta_te: complex,
                  positions=None) -> tuple[float, complex, complex]:
        """The vortex impulse (A_v, P_v) and the vortex part of w'(zeta_te),
        sum_j i gamma_j [1/(zeta_te - zeta_j) - 1/(zeta_te - image_j)], of the wake (Z, gamma):
        what a shed needs (``model.shedding``, MODEL.md section 6). The edge sum reads the packed
        wake where the geometry kernel wrote it; only the five numbers come back. ``positions``:
        a kernel buffer (of the layout of ``model.buffers``) that already holds Z, e.g. the
        step's end positions in ``WakeStepper.Z1``; Z is then not copied (uploaded) again."""
        n = Z.shape[0]
        if not n:
            return 0.0, 0j, 0j
        Zv, slot = self._staged(Z, positions)
        wake, A_v, P_v = self._geometry(system, theta, z0, Zv, n, gamma, slot)
        self._edge_t.values[:] = (zeta_te.real, zeta_te.imag)
        self.pair_terms.serial += 2 * n  # one target (the edge), the vortices and images
        if self._edge_blocks is None:
            self._launch_edge[slot](wake, self._edge_t.sync(), self._edge_out.arg, n)
        else:
            self._edge_blocks(wake, self._edge_t.sync(), self._partial, self._edge_out.arg, n)
        out = self._edge_out.read()
        return A_v, P_v, complex(out[0], out[1])

    def _target_index(self, targets: np.ndarray):
        """The int32 target indices as a launch binds them: a numpy array (the same object
        while the near set holds), or Taichi-owned, its device copy, uploaded once per index
        array (local refinement alternates two: its near and far sets)."""
        idx = np.asarray(targets, np.int32)
        if not self.owned:
            return idx
        kept = self._targets.get(id(targets))
        if kept is None or kept[0] is not targets:
            if len(self._targets) >= 2:
                self._targets.pop(next(iter(self._targets)))
            kept = self._targets[id(targets)] = (targets, device_copy(idx))
        return kept[1]


def solve(system: MomentumSystem, Psi: float, A_v: float, P_v: complex,
          external: tuple[float, complex] | None = None) -> np.ndarray:
    """(Omega, U, V) of the balance I q = -(b Psi + p) + (A_ext, Re P_ext, Im P_ext): the
    paper's solve (MODEL.md section 4) without ``external``, that of section 10 with it."""
    if external is None:
        return system.solve(Psi, A_v, P_v)
    return system.solve(Psi, A_v - external[0], P_v - external[1])


#: Distinct cambers whose Shape / MomentumSystem a Dynamics keeps (a step visits 4 new ones).
RECENT_CAMBERS = 8


def _camber_key(zeta_y: float):
    """Cache key of a camber: its float value, with the sign of a zero kept apart (a -0.0 gives
    other zero signs in the complex coefficients, hence possibly other bits downstream)."""
    zy = float(zeta_y)
    return zy if zy != 0.0 else (zy, math.copysign(1.0, zy))


def _remember(cache: dict, key, value):
    """Insert into a first-in-first-out cache of RECENT_CAMBERS entries; returns ``value``."""
    if len(cache) >= RECENT_CAMBERS:
        del cache[next(iter(cache))]
    cache[key] = value
    return value


def cauchy_sources(wake: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets, sources and weights of the generic Cauchy sum from the packed wake:
    sources = vortices then images, weights = i gamma then -i gamma."""
    zeta = wake[0] + 1j * wake[1]
    image = wake[2] + 1j * wake[3]
    g = 1j * wake[4]
    return zeta, np.concatenate([zeta, image]), np.concatenate([g, -g])
