"""Time stepping: classic RK4 with fixed dt, shedding events, vortex removal (MODEL.md 5-6).

State (world frame): heading theta, body-frame origin z0, camber zeta_y, controller states,
vortex positions Z_k with fixed strengths gamma_k. After the step that ends at each multiple of
the shedding interval a vortex is added (:func:`shed_vortex`); vortices that reach the body are
removed with their images and counted. The host owns the state and combines the body's RK4;
the wake's stages, RK4 sum and tests run on kernel buffers (:mod:`.wake_stepper`).
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..base import faults
from . import rk_state as rk
from .drag import Drag, DragLaw, make_drag
from .dynamics import Dynamics, Evaluation
from .inputs import Gait, Pose
from .load_recorder import LoadRecorder
from .local_wake import LocalWake
from .positions import HeldPositions
from .shape import Shape
from .shedding import shed_vortex
from .wake_stepper import GAP_MARGIN, RATIO_MARGIN, WakeStepper

#: A vortex closer than this to the circle (|zeta| - r_c) has reached the body (MODEL.md 5).
TOUCH_DISTANCE = 1e-5

BASE_COLUMNS = ("t", "x", "y", "theta", "zeta_y", "U", "V", "Omega", "n_vortices")

#: A relative momentum-balance residual above this stops the run (it is ~1e-15 when healthy).
RESIDUAL_TOLERANCE = 1e-8

#: A step that fails (a NaN/Inf) or that moves a vortex toward or away from the body by more
#: than RESOLVE_FRACTION of its distance to the body (in the circle plane: | |zeta_new| -
#: |zeta_old| | > RESOLVE_FRACTION (|zeta_old| - r_c)) is redone as 2, 4, ... RK4 substeps of
#: dt/2, dt/4, ..., up to this many. A vortex sliding past the body within a fraction of its
#: gap is where a fixed step breaks down: one carried into the body in a stage gives a NaN, or
#: a finite but absurd jump of the body velocities. Shedding and recording stay on the dt grid.
MAX_SUBSTEPS = 16
RESOLVE_FRACTION = 0.5

#: Refinement modes. "local" (default) substeps only the body and the vortices within
#: LOCAL_RADIUS r_c of the circle centre (circle plane); the rest of the wake takes one RK4
#: step of the full dt whose stages see the substepped body (:meth:`Simulation._step_local`).
#: "full" substeps everything. Where local refinement cannot be used (a far vortex is itself
#: unresolved, a vortex reaches the body mid-step, a NaN), the step is refined fully.
REFINEMENTS = ("local", "full")
LOCAL_RADIUS = 2.0


class _Unresolved(Exception):
    """A substep moved a vortex radially by ``ratio`` times RESOLVE_FRACTION of its gap."""

    def __init__(self, ratio: float):
        super().__init__(ratio)
        self.ratio = ratio


class _LocalFailed(Exception):
    """Local refinement does not apply to this step; refine it fully instead."""


class SimulationFault(RuntimeError):
    """A NaN/Inf, an invalid shape or a broken momentum balance; the state is the last good one."""

    def __init__(self, quantity: str, t: float, detail: str = ""):
        self.quantity = quantity
        self.t = t
        super().__init__(f"{quantity} became invalid at t = {t:.6g}" + (f": {detail}" if detail else ""))


@dataclass
class SimState:
    """The complete state of a run: enough to continue it bit for bit.

    The arrays are replaced, never written in place, by the simulation, and must be by anyone
    else between steps: the kernel buffers that mirror them (gamma's device copy, the end
    positions a shed and the next step reuse) are matched to them by identity.

    In the Taichi-owned layout the positions may be held in a kernel buffer between steps
    (:meth:`hold`, ``model.positions``): reading ``Z`` then brings them to the host (once;
    the array is read-only), and :attr:`n_vortices` counts them without that.
    """

    step: int = 0
    theta: float = 0.0
    z0: complex = 0j
    zeta_y: float = 0.0
    ctrl: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Z: np.ndarray = field(default_factory=lambda: np.zeros(0, np.complex128))
    gamma: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t_shed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_shed: int = 0
    n_removed: int = 0
    #: the drag's impulse states (MODEL.md section 10): world-frame linear impulse Pi and
    #: angular impulse Lambda about the world origin of body and fluid; zero without drag
    Pi: complex = 0j
    Lam: float = 0.0

    def copy(self) -> SimState:
        c = SimState(self.step, self.theta, self.z0, self.zeta_y, self.ctrl.copy(),
                     rk.NO_WAKE, self.gamma.copy(), self.t_shed.copy(), self.n_shed,
                     self.n_removed, self.Pi, self.Lam)
        if self._held is not None:  # shared: held positions never change (model.positions)
            c._held, c._Z = self._held, self._Z
        else:
            c._Z = self._Z.copy()
        return c

    def hold(self, positions: HeldPositions) -> None:
        """The positions are ``positions``, held in a kernel buffer until ``Z`` is read."""
        self._held, self._Z = positions, None

    @property
    def held(self) -> HeldPositions | None:
        """The positions' kernel-buffer copy, or None (they are a host array only)."""
        return self._held

    @property
    def positions(self) -> HeldPositions | np.ndarray:
        """The held positions if there are, else the host array ``Z`` (what a step starts from);
        set, either kind (held ones go through :meth:`hold`)."""
        return self._Z if self._held is None else self._held

    @positions.setter
    def positions(self, value: HeldPositions | np.ndarray) -> None:
        if isinstance(value, HeldPositions):
            self.hold(value)
        else:
            self.Z = value

    @property
    def n_vortices(self) -> int:
        return self._held.size if self._held is not None else self._Z.shape[0]

    def __getstate__(self) -> dict:
        """Pickled (or deep-copied) with the positions as a host array: a kernel buffer does not
        travel."""
        state = self.__dict__.copy()
        if self._held is not None:
            state["_Z"], state["_held"] = np.array(self.Z), None
        return state


def _get_Z(s: SimState) -> np.ndarray:
    if s._Z is None:
        s._Z = s._held.host()
    return s._Z


def _set_Z(s: SimState, Z: np.ndarray) -> None:
    s._Z, s._held = Z, None


# a property over the dataclass field: the constructor and ``state.Z = ...`` go through _set_Z
SimState.Z = property(_get_Z, _set_Z, doc="World-frame vortex positions (complex, host).")


class Simulation:
    """A swimmer run. ``step()`` advances one dt; ``run(t_end)`` advances to ``t_end``.

    Parameters are the physical model (``dynamics``), the shape input (``gait``), the time step
    ``dt`` and the shedding interval ``shed_interval`` (a whole multiple of dt; ``None`` turns
    shedding off), ``placement`` (lambda of zeta_n = lambda (alpha - zeta_c)),
    ``record_every`` (steps between trajectory rows), ``merge`` ((distance, tolerance) of
    far-wake merging after each shed, see :mod:`taichi_fish.vortex_sums.wake_management`; None: off),
    ``resolve_fraction`` (step refinement, see RESOLVE_FRACTION; None: that default, 0: off),
    ``refinement`` ("local" or "full", see REFINEMENTS) and ``forces`` (record the loads of
    :mod:`taichi_fish.model.loads` in every row; diagnostics only, the trajectory is the same)
    and ``drag`` (the drag law of MODEL.md section 10, or None; a law with every coefficient
    zero is None: the step then computes nothing of it and is the paper's, bit for bit).

    With drag, an RK state or rate tuple has a sixth slot: (Pi, Lambda) of the state, resp.
    their rates (F_w, dLambda/dt) (:mod:`taichi_fish.model.drag`); without, it has five.
    """

    def __init__(self, dynamics: Dynamics, gait: Gait, dt: float = 0.001,
                 shed_interval: float | None = 0.005, placement: float = 1.5,
                 record_every: int = 1, state: SimState | None = None,
                 merge: tuple[float, float] | None = None,
                 resolve_fraction: float | None = None, refinement: str = "local",
                 forces: bool = False, drag: DragLaw | None = None):
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"integrator.dt must be > 0, got {dt!r}")
        if refinement not in REFINEMENTS:
            raise ValueError(f"integrator.refinement must be one of {REFINEMENTS}, got {refinement!r}")
        self.dyn = dynamics
        self.gait = gait
        self.dt = float(dt)
        self.placement = float(placement)
        self.record_every = max(1, int(record_every))
        self.shed_every = shed_steps(shed_interval, dt) if shed_interval else 0
        if state is None:
            state = SimState()
            zeta_y0, ctrl0 = gait.initial(Pose(0.0, 0.0, 0j, 0.0))
            state.zeta_y = float(zeta_y0)
            state.ctrl = np.asarray(ctrl0, dtype=np.float64)
        self.state = state
        self.rows: list[list[float]] = []  # recorded, not yet taken by an output writer
        self.last_row_t: float | None = None  # time of the last row recorded (taken or not)
        self.extra_columns: list[str] | None = None
        self.max_residual = 0.0
        self.max_edge_velocity = 0.0
        self.stop_requested = False  # set (e.g. by a signal handler) to end run() after a step
        self.merge = merge  # (distance, tolerance) of far-wake merging, or None (off)
        self.n_merged = 0
        self.n_refined = 0  # steps that had to be redone in substeps (see MAX_SUBSTEPS)
        self.n_local = 0  # of those, steps finished by local refinement (see REFINEMENTS)
        self.refinement = refinement
        self._k1: tuple | None = None  # ((step, t), (k1, evaluation, pose), buffer generation)
        self._zeta_memo: list | None = None  # the last _circle_plane: [pose, Z copy, zeta, |zeta|]
        self._clear: tuple | None = None  # (pose, Z copy) of a state known clear of the body
        self._stepper: WakeStepper | None = None  # the wake's RK4 half (made at the first step)
        self._local: LocalWake | None = None  # a locally refined step's far wake (made when needed)
        #: radial step-refinement threshold (0: refine only on NaN/Inf)
        self.resolve_fraction = RESOLVE_FRACTION if resolve_fraction is None else float(resolve_fraction)
        #: loads (force, torque, power, shed impulses) per row, or None (off)
        self.loads = LoadRecorder() if forces else None
        #: the drag on the body (MODEL.md section 10), or None (off)
        self.drag: Drag | None = make_drag(drag)

    @property
    def t(self) -> float:
        return self.state.step * self.dt

    # --- one right-hand side -------------------------------------------------------------
    def _rhs(self, t: float, theta: float, z0: complex, zeta_y: float, ctrl: np.ndarray,
             Z: np.ndarray, *impulse):
        """Rates of (theta, z0, zeta_y, ctrl, Z[, impulse]) on host arrays, with the evaluation
        and the pose (the steps use :meth:`_rhs_first`, :meth:`_stage` and
        ``model.local_wake``'s buffers; this is the plain form, e.g. for checking their pieces)."""
        pose = Pose(t, theta, z0, zeta_y)
        Psi, dctrl = self.gait.rates(pose, ctrl)
        ev = self.dyn.evaluate(theta, z0, zeta_y, Psi, Z, self.state.gamma,
                               external=rk.external(self.drag, theta, z0, impulse))
        return rk.body_rates(self.drag, ev, theta, z0, Psi, dctrl, ev.dZ), ev, pose

    def _stage(self, t: float, y: tuple, S: np.ndarray, n: int) -> tuple:
        """Rates of an RK stage whose n vortices are at the kernel buffer ``S``; the vortex
        rates go to the stepper's K buffer (the tuple has an empty wake in their place)."""
        drag = self.drag  # (external and body_rates written out: this runs at 3 of 4 stages)
        theta, z0, zeta_y, ctrl = y[0], y[1], y[2], y[3]
        Psi, dctrl = self.gait.rates(Pose(t, theta, z0, zeta_y), ctrl)
        ev = self.dyn.evaluate_into(theta, z0, zeta_y, Psi, S, n, self.state.gamma, self._stepper.K,
                                    external=None if drag is None else drag.external(theta, z0, y[5]))
        k = rk.rates(ev.q, theta, Psi, dctrl, rk.NO_WAKE)
        return k if drag is None else k + (drag.rates(ev.system, theta, z0, ev.q, Psi),)

    def _rhs_first(self, t: float, theta: float, z0: complex, zeta_y: float, ctrl: np.ndarray,
                   Z: np.ndarray, *impulse) -> tuple:
        """:meth:`_rhs` of a step's k1 on the stepper's buffers: the rates (with an empty wake
        slot: dZ/dt is in ``WakeStepper.K1`` and read from ``ev.dZ`` on demand), the
        evaluation and the pose."""
        pose = Pose(t, theta, z0, zeta_y)
        Psi, dctrl = self.gait.rates(pose, ctrl)
        ws = self._wake_stepper()
        ws.load(Z)
        ev = self.dyn.evaluate_into(theta, z0, zeta_y, Psi, ws.Z, ws.n, self.state.gamma, ws.K1,
                                    first_wake=ws.wake1, external=rk.external(self.drag, theta, z0, impulse))
        ws.keep(ev)
        return rk.body_rates(self.drag, ev, theta, z0, Psi, dctrl, rk.NO_WAKE), ev, pose

    def _wake_stepper(self) -> WakeStepper:
        if self._stepper is None:  # made late: Taichi is started by then
            self._stepper = WakeStepper(self.dyn.owned)
        return self._stepper

    def step(self) -> None:
        """One dt: RK4 (refined into substeps if it fails), then shedding and vortex removal.

        A failed step is retried with 2, 4, ... MAX_SUBSTEPS substeps (counted in
        ``n_refined``): an unresolved vortex gets local refinement (REFINEMENTS, counted in
        ``n_local``) unless ``refinement`` is "full"; a fault, or a step where local refinement
        does not apply, is refined fully. If even that fails, :class:`SimulationFault` is
        raised with the state left at its value before the step: anything non-finite, the shape
        leaving |zeta_y| < r_c, or the momentum balance failing (relative residual above
        RESIDUAL_TOLERANCE).
        """
        good = self.state.copy()
        n_rows = len(self.rows)
        counters = (self.max_residual, self.max_edge_velocity, self.n_merged, self.last_row_t)
        pending = None if self.loads is None else self.loads.pending
        substeps, local = 1, False
        self._k1 = None
        while True:
            try:
                if local:
                    self._step_local(substeps)
                else:
                    self._step(substeps)
                faults.point("step")  # test hook: a hard kill mid-step (base/faults.py)
                self._check_finite(good.step * self.dt)
                self.n_local += local
                return
            except _Unresolved as exc:
                fault = None
                # the radial displacement scales with the step: aim straight at enough substeps
                need = substeps * exc.ratio
                # an unresolved vortex near the body: substep only the body and its neighbours
                next_local = self.refinement == "local" and (local or substeps == 1)
            except _LocalFailed:
                fault, need, next_local = None, substeps, False
            except SimulationFault as exc:
                fault, need, next_local = exc, 2 * substeps, False
            except (ValueError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError) as exc:
                fault = SimulationFault(_quantity_of(exc), good.step * self.dt, str(exc))
                fault.__cause__ = exc
                need, next_local = 2 * substeps, False
            self._restore(good, n_rows)
            self.max_residual, self.max_edge_velocity, self.n_merged, self.last_row_t = counters
            if pending is not None:
                self.loads.pending = pending
            if local and not next_local:
                local = False  # the same substeps again, everything refined
                continue
            if substeps >= MAX_SUBSTEPS:
                assert fault is not None  # _step does not raise _Unresolved at MAX_SUBSTEPS
                raise fault
            if substeps == 1:
                self.n_refined += 1
            local = next_local
            substeps *= 2
            while substeps < MAX_SUBSTEPS and substeps < need:
                substeps *= 2

    def _check_finite(self, t: float) -> None:
        s = self.state
        if not (math.isfinite(s.theta) and cmath.isfinite(s.z0) and math.isfinite(s.zeta_y)
                and np.isfinite(s.ctrl).all()):
            raise SimulationFault("body pose or camber (theta, z0, zeta_y)", t, "non-finite value")
        held = s.held
        finite_Z = held.finite if held is not None and held.finite else np.isfinite(s.Z).all()
        if not (finite_Z and np.isfinite(s.gamma).all()):
            raise SimulationFault("vortex positions/strengths (Z, gamma)", t, "non-finite value")

    def _restore(self, good: SimState, n_rows: int) -> None:
        self.state = good.copy()  # a copy: a retry must not edit the saved state
        del self.rows[n_rows:]

    def _begin_step(self) -> None:
        """Before a step (or a retry of it): drop vortices on the body, which have no finite
        velocity, and let the gait sample what it holds over the step."""
        self._remove_touching()
        self.gait.begin_step(self.state.step)

    def _end_step(self) -> None:
        """After a step: advance the step counter, let the gait update its discrete state (a
        mission's waypoint switch: before the shed, so the shed and the next step see the same
        field) and shed at multiples of the interval."""
        s = self.state
        s.step += 1
        if hasattr(self.gait, "after_step"):  # a non-finite pose (retried step) never switches
            self.gait.after_step(Pose(self.t, s.theta, s.z0, s.zeta_y))
        if self.shed_every and s.step % self.shed_every == 0:
            self._shed()

    def _step(self, substeps: int = 1) -> None:
        s = self.state
        self._begin_step()
        h = self.dt / substeps
        t0 = self.t
        # a local-refinement run foresees an unresolved step from k1 (see _rk4)
        predict = substeps == 1 and self.refinement == "local"
        for i in range(substeps):
            ev, tests = self._rk4(t0 + i * h, h, record=i == 0 and s.step % self.record_every == 0,
                                  predict=predict)
            self._end_check(ev, tests, radial=substeps < MAX_SUBSTEPS)
        self._end_step()

    def _end_check(self, ev: Evaluation, tests: tuple, radial: bool) -> None:
        """After an RK4 (sub)step with k1 ``ev``: the radial test (if
        ``radial``; raises _Unresolved) and the removal of vortices that reached the body.

        ``tests``: the step's kernel tests (``WakeStepper.end``), four numbers. Only a value
        within RATIO_MARGIN / GAP_MARGIN of its threshold, or a non-finite one, brings the
        host's own map of the new positions in, which then decides exactly as the host code
        always has."""
        s = self.state
        if not s.n_vortices:
            return
        radial = radial and self.resolve_fraction > 0
        ratio, gap, bad_Z, bad_ratio = tests
        if (bad_Z or (radial and (bad_ratio or ratio > 1.0 - RATIO_MARGIN))
                or gap < TOUCH_DISTANCE + GAP_MARGIN):
            zeta1, r1 = self._circle_radius()
            if radial:
                r0 = np.abs(ev.zeta)
                self._check_radial(r0, np.abs(r1 - r0))
            self._remove_touching(zeta1, r1)
        else:
            self._mark_clear()

    def _mark_clear(self) -> None:
        """Remember that no vortex of the current state touches the body (see _remove_touching)."""
        s = self.state
        # held positions by name (reading them would bring them to the host), else by value
        held = s.held
        Z = None if held is not None else s.Z.copy()
        self._clear = ((s.theta, s.z0, s.zeta_y), Z, None if held is None else held.serial)

    def _is_clear(self) -> bool:
        """The current state is the one _mark_clear saw (by value: an edit in place is seen;
        held positions, which nothing edits, by their serial)."""
        s = self.state
        c = self._clear
        if c is None or c[0] != (s.theta, s.z0, s.zeta_y):
            return False
        if s.held is not None:
            return c[2] == s.held.serial
        return c[1] is not None and c[1].shape == s.Z.shape and np.array_equal(c[1], s.Z)

    def _check_resolved(self, zeta0: np.ndarray, zeta1: np.ndarray) -> None:
        """Raise _Unresolved if a vortex moved radially (circle plane) by more than
        resolve_fraction of its gap |zeta0| - r_c to the body."""
        r0 = np.abs(zeta0)
        self._check_radial(r0, np.abs(np.abs(zeta1) - r0))

    def _check_radial(self, r0: np.ndarray, move: np.ndarray) -> None:
        """Raise _Unresolved if any radial move exceeds resolve_fraction of the vortex's gap
        r0 - r_c (``r0``: the radii |zeta0|; 0: no check)."""
        fraction = self.resolve_fraction
        if fraction > 0 and r0.size:
            ratio = float((move / (fraction * (r0 - self.dyn.r_c))).max())
            if not ratio <= 1.0:  # also catches NaN
                raise _Unresolved(ratio if np.isfinite(ratio) else MAX_SUBSTEPS)

    def _rk4(self, t: float, dt: float, record: bool, predict: bool = False) -> tuple[Evaluation, tuple]:
        """One classic RK4 step of length dt from time t (the state is updated in place).

        The body state (theta, z0, zeta_y, ctrl) is combined here; the wake's stage positions,
        rates and RK4 sum stay in the kernel buffers of :class:`WakeStepper`, which also keeps
        the start radii for :meth:`_end_check`. Returns k1's evaluation (its ``zeta``, read
        only if a test needs the host's numbers) and the kernel tests of the new positions
        (``WakeStepper.end``). With ``predict``, a step whose k1 already
        moves a vortex radially by more than resolve_fraction of its gap raises _Unresolved
        before stages 2-4 are spent (a local refinement costs no more than the full step it
        replaces, so a false alarm is cheap); as in :meth:`_end_check`, the kernel's ratio is
        rechecked by the host's :func:`radial_rate` near the threshold."""
        s = self.state
        k1, ev = self._first_stage(t, rk.state_tuple(s, self.drag, s.positions), record)
        ws = self._stepper
        n = ws.n
        fraction = self.resolve_fraction
        predict = predict and fraction > 0 and n > 0
        shape = ev.system.shape
        ratio, bad = ws.begin(0.5 * dt, shape, s.theta, k1, dt, fraction, predict)
        if predict and (bad or ratio > 1.0 - RATIO_MARGIN):
            rate = radial_rate(shape, s.theta, s.z0, ev.zeta, k1[:4] + (ev.dZ,))
            self._check_radial(np.abs(ev.zeta), np.abs(rate) * dt)
        y = rk.state_tuple(s, self.drag, rk.NO_WAKE)
        a = k1
        b = self._stage(t + 0.5 * dt, rk.shifted(y, a, 0.5 * dt), ws.S, n)
        ws.next(0.5 * dt)
        c = self._stage(t + 0.5 * dt, rk.shifted(y, b, 0.5 * dt), ws.S, n)
        ws.next(dt)
        d = self._stage(t + dt, rk.shifted(y, c, dt), ws.S, n)
        rk.set_body(s, self.drag, self._project(rk.rk4_combine(y, a, b, c, d, dt), t + dt))
        # Taichi-owned, the end positions stay on the device (held)
        s.positions, tests = ws.end(dt, self.dyn.shape(s.zeta_y), s.theta, s.z0, fraction)
        return ev, tests

    def _first_stage(self, t: float, y: tuple, record: bool,
                     on_buffers: bool = True) -> tuple[tuple, Evaluation]:
        """k1 of an RK4 step (all vortices, on the stepper's buffers: :meth:`_rhs_first`),
        with the momentum-balance check and the record. The rates' wake slot is empty: the
        vortex rates are ``ev.dZ``.

        The k1 at the start of a step is kept for the retries of that step (:meth:`step`
        restores the same state, so it is the same k1); ``on_buffers``: the caller needs it in
        the stepper's buffers too, so a kept k1 whose buffers a later k1 took is evaluated
        again (bit for bit the same; only a retried fully refined step does that)."""
        key = (self.state.step, t)
        kept = self._k1
        if (kept is not None and kept[0] == key
                and (not on_buffers or kept[2] == self._wake_stepper().generation)):
            k1, ev, pose = kept[1]
        else:
            k1, ev, pose = self._rhs_first(t, *y)
            if t == self.t:
                self._k1 = (key, (k1, ev, pose), self._stepper.generation)
        if not ev.residual <= RESIDUAL_TOLERANCE:
            raise SimulationFault("momentum-balance residual", t, f"{ev.residual:.3g}")
        if record:
            self._record(pose, ev, k1[3])
        return k1, ev

    def _project(self, y: tuple, t: float) -> tuple:
        """Apply the gait's projection (e.g. the ES clip of beta) after a step ending at ``t``."""
        project = getattr(self.gait, "project", None)
        if project is None:
            return y
        pose = (Pose(t, y[0], y[1], y[2]),) if getattr(self.gait, "project_reads_pose", False) else ()
        zeta_y, ctrl = project(y[2], y[3], *pose)
        return (y[0], y[1], zeta_y, ctrl) + tuple(y[4:])

    def _step_local(self, substeps: int) -> None:
        """One dt with only the body and the near wake substepped (REFINEMENTS, "local").

        The near set C (|zeta| < LOCAL_RADIUS r_c at the start) and the body state
        (theta, z0, zeta_y, ctrl) take ``substeps`` RK4 substeps; every evaluation there computes
        the impulse of all vortices but velocities for C only. The far set R takes one RK4 step
        of dt, its stages evaluated with the substepped body and C at t + dt/2 and t + dt:

        1. substep body and C with R moving on its initial velocity (a first-order guess);
        2. RK4 of R over dt against the body and C of pass 1;
        3. substep body and C again, with R on the cubic Hermite curve of pass 2 (ends and end
           velocities): the final body and C.

        The body pose agrees with full refinement down to a floor set by the far wake's
        coupling (1e-8 - 1e-7 at dt = 2.5e-3 - 5e-3, below an unrefined step's error)
        and far vortices are as accurate as in an unrefined step (docs/performance.md, "Local
        refinement"), for 3 full evaluations (k1 is kept from the rejected step) plus
        8 ``substeps`` - 2 near-set ones instead of 4 ``substeps`` - 1 full ones. Raises
        _Unresolved when C needs more substeps and _LocalFailed when R itself is unresolved or
        a near vortex reaches the body mid-step (the step is then refined fully).
        """
        s = self.state
        self._begin_step()
        t0, H = self.t, self.dt
        h = H / substeps
        zeta0, r0 = self._circle_radius()
        near = r0 < LOCAL_RADIUS * self.dyn.r_c
        if near.all():
            raise _LocalFailed
        C, R = np.flatnonzero(near).astype(np.int32), np.flatnonzero(~near).astype(np.int32)
        Z0 = s.Z
        y0 = rk.state_tuple(s, self.drag, Z0)
        k1, ev1 = self._first_stage(t0, y0, record=s.step % self.record_every == 0,
                                    on_buffers=False)
        dZ1 = ev1.dZ
        k1_fast = k1[:4] + (dZ1[C],) + k1[5:]
        lw = self._local_wake()
        lw.start(Z0, dZ1, C, R, r0)
        n, gamma = Z0.shape[0], s.gamma

        def rates(t: float, y: tuple, targets: np.ndarray, out) -> tuple:
            """Body rates at (t, y) with y's near positions and the far ones already in lw.P;
            vortex rates of ``targets`` into ``out``."""
            lw.near(y[4])
            theta, z0, zeta_y, ctrl = y[:4]
            Psi, dctrl = self.gait.rates(Pose(t, theta, z0, zeta_y), ctrl)
            ev = self.dyn.evaluate_into(theta, z0, zeta_y, Psi, lw.P, n, gamma, out,
                                        targets=targets, external=rk.external(self.drag, theta, z0, y[5:]))
            return ev, theta, z0, Psi, dctrl

        def fast_rates(t: float, y: tuple) -> tuple:
            ev, theta, z0, Psi, dctrl = rates(t, y, C, lw.VC)
            return rk.body_rates(self.drag, ev, theta, z0, Psi, dctrl, lw.near_rates())

        def substepped(far_at: Callable[[float], None]) -> dict[int, tuple]:
            """Body and C through the substeps (the far set placed by ``far_at(t)`` at each
            evaluation); their state after each substep (1-based)."""
            y = y0[:4] + (Z0[C],) + y0[5:]
            zeta = zeta0[C]
            out = {}
            for i in range(substeps):
                t = t0 + i * h
                if i == 0:
                    a = k1_fast
                else:
                    far_at(t)
                    a = fast_rates(t, y)
                far_at(t + 0.5 * h)
                b = fast_rates(t + 0.5 * h, rk.shifted(y, a, 0.5 * h))
                c = fast_rates(t + 0.5 * h, rk.shifted(y, b, 0.5 * h))
                far_at(t + h)
                d = fast_rates(t + h, rk.shifted(y, c, h))
                y = self._project(rk.rk4_combine(y, a, b, c, d, h), t + h)
                zeta1 = circle_plane(self.dyn, y[0], y[1], y[2], y[4])
                if substeps < MAX_SUBSTEPS:
                    self._check_resolved(zeta, zeta1)
                if zeta1.size and np.min(np.abs(zeta1)) - self.dyn.r_c < TOUCH_DISTANCE:
                    raise _LocalFailed  # removal mid-step: left to full refinement
                zeta = zeta1
                out[i + 1] = y
            return out

        # pass 1: the far set on its initial velocity
        first = substepped(lambda t: lw.far_line(t - t0))
        mid, end = first[substeps // 2], first[substeps]
        # pass 2: one RK4 step of the far set against the body and C of pass 1
        lw.far_line(0.5 * H)
        rates(t0 + 0.5 * H, mid, R, lw.VR)
        lw.far_stage(0.5 * H, first=True)
        rates(t0 + 0.5 * H, mid, R, lw.VR)
        lw.far_stage(H, first=False)
        rates(t0 + H, end, R, lw.VR)
        fraction = self.resolve_fraction
        ratio, bad_Z, bad_ratio = lw.far_end(H, self.dyn.shape(end[2]), end[0], end[1], fraction)
        if bad_Z or (fraction > 0 and (bad_ratio or ratio > 1.0 - RATIO_MARGIN)):
            # near the threshold or non-finite: the host's own map decides
            zetaR1 = circle_plane(self.dyn, *end[:3], lw.far_positions())
            try:
                self._check_resolved(zeta0[R], zetaR1)
            except _Unresolved:
                raise _LocalFailed from None
        # pass 3: body and C again, the far set on the Hermite curve of pass 2 (its end
        # velocity is that of the RK4 estimate of the end)
        y1 = substepped(lambda t: lw.far_hermite((t - t0) / H, H))[substeps]
        rk.set_body(s, self.drag, y1)
        Z = np.empty_like(Z0)
        Z[C], Z[R] = y1[4], lw.far_positions()
        s.Z = Z
        self._remove_touching()
        self._end_step()

    def _local_wake(self) -> LocalWake:
        if self._local is None:  # made late: Taichi is started by then
            self._local = LocalWake(self.dyn.owned)
        return self._local

    def _shed(self) -> None:
        s = self.state
        pose = Pose(self.t, s.theta, s.z0, s.zeta_y)
        Psi, _ = self.gait.rates(pose, s.ctrl)
        positions = s.positions
        held = self._stepper.holding(positions) if self._stepper is not None else None
        new = shed_vortex(self.dyn, s.theta, s.z0, s.zeta_y, Psi,
                          s.Z if held is None else positions, s.gamma, self.placement, held,
                          rk.external_now(self.drag, s))
        clear = self._is_clear()
        on_device = s.held is not None and s.held.on_device  # then the new one joins the tail
        s.positions = s.held.appended(new.Z) if on_device else np.append(s.Z, new.Z)
        s.gamma = np.append(s.gamma, new.gamma)
        s.t_shed = np.append(s.t_shed, self.t)
        s.n_shed += 1
        if clear and abs(new.zeta) - self.dyn.r_c >= TOUCH_DISTANCE + GAP_MARGIN:
            self._mark_clear()  # the new vortex is off the body too: no map at the next step
        self.max_edge_velocity = max(self.max_edge_velocity, abs(new.edge_velocity))
        if self.loads is not None:
            self.loads.on_shed(self.dyn.system(s.zeta_y), s.theta, new)
        if self.merge is not None:
            self._merge_far_wake()

    def _merge_far_wake(self) -> None:
        from ..vortex_sums.wake_management import merge_far_wake

        s = self.state
        zeta = self._circle_plane()
        zeta_new, gamma_new, keep, rep = merge_far_wake(zeta, s.gamma, self.dyn.r_c, *self.merge)
        if rep.n_after < rep.n_before:
            Z = s.Z[keep]
            moved = zeta_new != zeta[keep]  # only merged vortices move; the rest keep Z exactly
            Z[moved] = world_position(self.dyn, s.theta, s.z0, s.zeta_y, zeta_new[moved])
            s.Z = Z
            s.gamma = gamma_new
            s.t_shed = s.t_shed[keep]
            self.n_merged += rep.n_before - rep.n_after

    def _circle_plane(self) -> np.ndarray:
        """Circle-plane positions zeta_k of the current vortices (MODEL.md section 3), read-only.

        The last result is kept with a copy of its inputs: a step ends and the next one begins
        with the same state (the removal check of each), and comparing N positions is several
        times cheaper than mapping them. Compared by value, so a state edited in place is seen.
        """
        return self._circle_memo()[2]

    def _circle_radius(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_circle_plane` and the radii |zeta_k| (kept with it, read-only)."""
        memo = self._circle_memo()
        if memo[3] is None:
            r = np.abs(memo[2])
            r.flags.writeable = False
            memo[3] = r
        return memo[2], memo[3]

    def _circle_memo(self) -> list:
        """[pose, Z copy, zeta, |zeta| or None] of the current state (see :meth:`_circle_plane`)."""
        s = self.state
        memo = self._zeta_memo
        if (memo is not None and memo[0] == (s.theta, s.z0, s.zeta_y)
                and np.array_equal(memo[1], s.Z)):
            return memo
        zeta = circle_plane(self.dyn, s.theta, s.z0, s.zeta_y, s.Z)
        zeta.flags.writeable = False
        self._zeta_memo = memo = [(s.theta, s.z0, s.zeta_y), s.Z.copy(), zeta, None]
        return memo

    def _remove_touching(self, zeta: np.ndarray | None = None, r: np.ndarray | None = None) -> None:
        """Remove vortices within TOUCH_DISTANCE of the circle (``zeta``, ``r``: their
        circle-plane positions and radii, if already known)."""
        s = self.state
        if s.n_vortices == 0 or (r is None and zeta is None and self._is_clear()):
            return
        if r is None:
            r = np.abs(zeta) if zeta is not None else self._circle_radius()[1]
        keep = r - self.dyn.r_c >= TOUCH_DISTANCE
        if not keep.all():
            s.n_removed += int((~keep).sum())
            s.Z, s.gamma, s.t_shed = s.Z[keep], s.gamma[keep], s.t_shed[keep]

    def _record(self, pose: Pose, ev: Evaluation, dctrl: np.ndarray | None = None) -> None:
        s = self.state
        extra = self.gait.outputs(pose, s.ctrl)
        drag = self.drag
        if self.loads is not None:
            # with drag the balance's right-hand side has a rate (MODEL.md section 10)
            rate = None if drag is None else drag.external_rate(
                ev.system, pose.theta, pose.z0, (s.Pi, s.Lam), ev.q, ev.Psi)
            extra.update(self.loads.columns(self.gait, pose, s.ctrl, s.gamma, ev, rate, dctrl))
        if drag is not None:
            extra.update(drag.columns(ev.system, pose.theta, ev.q, ev.Psi))
        if self.extra_columns is None:
            self.extra_columns = list(extra)
        self.max_residual = max(self.max_residual, ev.residual)
        self.last_row_t = pose.t
        self.rows.append(
            [pose.t, pose.z0.real, pose.z0.imag, pose.theta, pose.zeta_y, ev.U, ev.V, ev.Omega,
             float(s.n_vortices), ev.residual] + [extra[k] for k in self.extra_columns]
        )

    def evaluate_now(self) -> tuple[Pose, Evaluation]:
        """The pose and a full evaluation (all vortices) of the current state."""
        s = self.state
        pose = Pose(self.t, s.theta, s.z0, s.zeta_y)
        Psi, _ = self.gait.rates(pose, s.ctrl)
        return pose, self.dyn.evaluate(s.theta, s.z0, s.zeta_y, Psi, s.Z, s.gamma,
                                       external=rk.external_now(self.drag, s))

    def record_now(self) -> None:
        """Record the current state (used at the end of a run)."""
        self._record(*self.evaluate_now())

    def run(self, t_end: float, callback: Callable[[Simulation], None] | None = None) -> None:
        """Advance to ``t_end`` (rounded to whole steps) and record the final state."""
        n_end = int(round(t_end / self.dt))
        while self.state.step < n_end and not self.stop_requested:
            self.step()
            if callback is not None:
                callback(self)
        if self.last_row_t != self.t:
            self.record_now()

    def row_columns(self) -> list[str]:
        """The names of a recorded row's entries: BASE_COLUMNS, 'residual', then the extras."""
        return list(BASE_COLUMNS) + ["residual"] + list(self.extra_columns or [])

    def trajectory(self) -> dict[str, np.ndarray]:
        """Recorded rows as named columns (:meth:`row_columns`)."""
        names = self.row_columns()
        data = np.array(self.rows, dtype=np.float64).reshape(-1, len(names))
        return {name: data[:, i] for i, name in enumerate(names)}


def circle_plane(dyn: Dynamics, theta: float, z0: complex, zeta_y: float, Z: np.ndarray) -> np.ndarray:
    """Circle-plane positions zeta = F^-1(e^{-i theta} (Z - z0)) of world-frame vortices Z."""
    return dyn.shape(zeta_y).F_inv(cmath.exp(-1j * theta) * (Z - z0))


def radial_rate(shape: Shape, theta: float, z0: complex, zeta: np.ndarray, k: tuple) -> np.ndarray:
    """d|zeta_k|/dt of each vortex in the circle plane from the rates ``k`` of the state
    (Omega, dz0/dt, Psi, dctrl/dt, dZ/dt), MODEL.md section 5: body frame
    zdot = e^{-i theta}(dZ - dz0) - i Omega z, then dzeta/dt = (zdot - dF/dzeta_y Psi)/F'(zeta)."""
    Omega, dz0, Psi, _, dZ = k
    rot = np.exp(-1j * theta)
    # shape.F, shape.dF and shape.dF_dzeta_y with zeta + zeta_c formed once (the same operations)
    s = zeta + shape.zeta_c
    a2 = shape.alpha**2
    z = s + a2 / s
    dF = 1.0 - a2 / s**2
    dF_dzeta_y = dF * shape.dzeta_c + 2.0 * shape.alpha / s * shape.dalpha
    zdot = rot * (dZ - dz0) - 1j * Omega * z
    zeta_dot = (zdot - dF_dzeta_y * Psi) / dF
    return (np.conj(zeta) * zeta_dot).real / np.abs(zeta)


def world_position(dyn: Dynamics, theta: float, z0: complex, zeta_y: float, zeta: np.ndarray) -> np.ndarray:
    """World-frame positions Z = z0 + e^{i theta} F(zeta) of circle-plane points (the inverse
    of :func:`circle_plane`)."""
    return z0 + np.exp(1j * theta) * dyn.shape(zeta_y).F(zeta)


def _quantity_of(exc: BaseException) -> str:
    text = str(exc)
    if "zeta_y" in text:
        return "camber zeta_y"
    if "Psi" in text or "field J" in text:
        return "shape input Psi / signal J"
    return type(exc).__name__


def shed_steps(interval: float, dt: float) -> int:
    """Number of steps between sheds; the interval must be a whole multiple of dt."""
    if not (np.isfinite(interval) and interval > 0):
        raise ValueError(f"shedding.interval must be > 0, got {interval!r}")
    ratio = interval / dt
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(
            f"shedding.interval = {interval} must be a whole multiple of integrator.dt = {dt} "
            f"(ratio {ratio:.6g})"
        )
    return n
