"""Time stepping: classic RK4 with fixed dt, shedding events, vortex removal (MODEL.md 5-6).

State (world frame): heading theta, body-frame origin z0, camber zeta_y, controller states,
vortex positions Z_k with fixed strengths gamma_k. After the step that ends at each multiple of
the shedding interval a vortex is added (:func:`shed_vortex`); vortices that reach the body are
removed with their images and counted.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .dynamics import Dynamics, Evaluation
from .gaits import Gait, Pose
from .shape import Shape
from .shedding import shed_vortex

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


class _Unresolved(Exception):
    """A substep moved a vortex radially by ``ratio`` times RESOLVE_FRACTION of its gap."""

    def __init__(self, ratio: float):
        super().__init__(ratio)
        self.ratio = ratio


class SimulationFault(RuntimeError):
    """A NaN/Inf, an invalid shape or a broken momentum balance; the state is the last good one."""

    def __init__(self, quantity: str, t: float, detail: str = ""):
        self.quantity = quantity
        self.t = t
        super().__init__(f"{quantity} became invalid at t = {t:.6g}" + (f": {detail}" if detail else ""))


@dataclass
class SimState:
    """The complete state of a run: enough to continue it bit for bit."""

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

    def copy(self) -> SimState:
        return SimState(self.step, self.theta, self.z0, self.zeta_y, self.ctrl.copy(),
                        self.Z.copy(), self.gamma.copy(), self.t_shed.copy(), self.n_shed,
                        self.n_removed)


class Simulation:
    """A swimmer run. ``step()`` advances one dt; ``run(t_end)`` advances to ``t_end``.

    Parameters are the physical model (``dynamics``), the shape input (``gait``), the time step
    ``dt`` and the shedding interval ``shed_interval`` (a whole multiple of dt; ``None`` turns
    shedding off), ``placement`` (lambda of zeta_n = lambda (alpha - zeta_c)),
    ``record_every`` (steps between trajectory rows), ``merge`` ((distance, tolerance) of
    far-wake merging after each shed, see :mod:`taichi_fish.wake_management`; None: off) and
    ``resolve_fraction`` (step refinement, see RESOLVE_FRACTION; None: that default, 0: off).
    """

    def __init__(self, dynamics: Dynamics, gait: Gait, dt: float = 0.001,
                 shed_interval: float | None = 0.005, placement: float = 1.5,
                 record_every: int = 1, state: SimState | None = None,
                 merge: tuple[float, float] | None = None,
                 resolve_fraction: float | None = None):
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"integrator.dt must be > 0, got {dt!r}")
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
        self.rows: list[list[float]] = []
        self.extra_columns: list[str] | None = None
        self.max_residual = 0.0
        self.max_edge_velocity = 0.0
        self.stop_requested = False  # set (e.g. by a signal handler) to end run() after a step
        self.merge = merge  # (distance, tolerance) of far-wake merging, or None (off)
        self.n_merged = 0
        self.n_refined = 0  # steps that had to be redone in substeps (see MAX_SUBSTEPS)
        #: radial step-refinement threshold (0: refine only on NaN/Inf)
        self.resolve_fraction = RESOLVE_FRACTION if resolve_fraction is None else float(resolve_fraction)

    @property
    def t(self) -> float:
        return self.state.step * self.dt

    # --- one right-hand side -------------------------------------------------------------
    def _rhs(self, t: float, theta: float, z0: complex, zeta_y: float, ctrl: np.ndarray,
             Z: np.ndarray):
        pose = Pose(t, theta, z0, zeta_y)
        Psi, dctrl = self.gait.rates(pose, ctrl)
        ev = self.dyn.evaluate(theta, z0, zeta_y, Psi, Z, self.state.gamma)
        dz0 = np.exp(1j * theta) * complex(ev.U, ev.V)
        return (ev.Omega, dz0, Psi, np.asarray(dctrl, dtype=np.float64), ev.dZ), ev, pose

    def step(self) -> None:
        """One dt: RK4 (refined into substeps if it fails), then shedding and vortex removal.

        A failed step is retried with 2, 4, ... MAX_SUBSTEPS substeps (counted in
        ``n_refined``). If even that fails, :class:`SimulationFault` is raised with the state
        left at its value before the step: anything non-finite, the shape leaving
        |zeta_y| < r_c, or the momentum balance failing (relative residual above
        RESIDUAL_TOLERANCE).
        """
        good = self.state.copy()
        n_rows = len(self.rows)
        counters = (self.max_residual, self.max_edge_velocity, self.n_merged)
        substeps = 1
        while True:
            try:
                self._step(substeps)
                self._check_finite(good.step * self.dt)
                return
            except _Unresolved as exc:
                fault = None
                # the radial displacement scales with the step: aim straight at enough substeps
                need = substeps * exc.ratio
            except SimulationFault as exc:
                fault, need = exc, 2 * substeps
            except (ValueError, FloatingPointError, ZeroDivisionError, np.linalg.LinAlgError) as exc:
                fault, need = SimulationFault(_quantity_of(exc), good.step * self.dt, str(exc)), 2 * substeps
                fault.__cause__ = exc
            self._restore(good, n_rows)
            self.max_residual, self.max_edge_velocity, self.n_merged = counters
            if substeps >= MAX_SUBSTEPS:
                assert fault is not None  # _step does not raise _Unresolved at MAX_SUBSTEPS
                raise fault
            if substeps == 1:
                self.n_refined += 1
            substeps *= 2
            while substeps < MAX_SUBSTEPS and substeps < need:
                substeps *= 2

    def _check_finite(self, t: float) -> None:
        s = self.state
        if not (np.isfinite(s.theta) and np.isfinite(s.z0) and np.isfinite(s.zeta_y)
                and np.isfinite(s.ctrl).all()):
            raise SimulationFault("body pose or camber (theta, z0, zeta_y)", t, "non-finite value")
        if not (np.isfinite(s.Z).all() and np.isfinite(s.gamma).all()):
            raise SimulationFault("vortex positions/strengths (Z, gamma)", t, "non-finite value")

    def _restore(self, good: SimState, n_rows: int) -> None:
        self.state = good.copy()  # a copy: a retry must not edit the saved state
        del self.rows[n_rows:]

    def _step(self, substeps: int = 1) -> None:
        s = self.state
        self._remove_touching()  # before the step: a vortex on the body has no finite velocity
        self.gait.begin_step(s.step)
        h = self.dt / substeps
        t0 = self.t
        for i in range(substeps):
            zeta0 = self._rk4(t0 + i * h, h, record=i == 0 and s.step % self.record_every == 0)
            zeta1 = self._circle_plane()
            fraction = self.resolve_fraction
            if substeps < MAX_SUBSTEPS and zeta0.size and fraction > 0:
                gap0 = np.abs(zeta0) - self.dyn.r_c
                ratio = float(np.max(np.abs(np.abs(zeta1) - np.abs(zeta0)) / (fraction * gap0)))
                if not ratio <= 1.0:  # also catches NaN
                    raise _Unresolved(ratio if np.isfinite(ratio) else MAX_SUBSTEPS)
            self._remove_touching(zeta1)
        s.step += 1
        if self.shed_every and s.step % self.shed_every == 0:
            self._shed()

    def _rk4(self, t: float, dt: float, record: bool) -> np.ndarray:
        """One classic RK4 step of length dt from time t (the state is updated in place).

        Returns the circle-plane vortex positions at the start of the step."""
        s = self.state
        y = (s.theta, s.z0, s.zeta_y, s.ctrl, s.Z)
        k1, ev, pose = self._rhs(t, *y)
        if not ev.residual <= RESIDUAL_TOLERANCE:
            raise SimulationFault("momentum-balance residual", t, f"{ev.residual:.3g}")
        if record:
            self._record(pose, ev)

        def shifted(k, h):
            return tuple(yi + h * ki for yi, ki in zip(y, k, strict=True))

        k2, _, _ = self._rhs(t + 0.5 * dt, *shifted(k1, 0.5 * dt))
        k3, _, _ = self._rhs(t + 0.5 * dt, *shifted(k2, 0.5 * dt))
        k4, _, _ = self._rhs(t + dt, *shifted(k3, dt))
        new = tuple(
            yi + dt / 6.0 * (a + 2.0 * b + 2.0 * c + d)
            for yi, a, b, c, d in zip(y, k1, k2, k3, k4, strict=True)
        )
        s.theta, s.z0, s.zeta_y, s.ctrl, s.Z = float(new[0]), complex(new[1]), float(new[2]), \
            new[3], new[4]
        project = getattr(self.gait, "project", None)
        if project is not None:  # e.g. the ES saturation clip of beta
            s.zeta_y, s.ctrl = project(s.zeta_y, s.ctrl)
        return ev.zeta

    def _shed(self) -> None:
        s = self.state
        pose = Pose(self.t, s.theta, s.z0, s.zeta_y)
        Psi, _ = self.gait.rates(pose, s.ctrl)
        new = shed_vortex(self.dyn, s.theta, s.z0, s.zeta_y, Psi, s.Z, s.gamma, self.placement)
        s.Z = np.append(s.Z, new.Z)
        s.gamma = np.append(s.gamma, new.gamma)
        s.t_shed = np.append(s.t_shed, self.t)
        s.n_shed += 1
        self.max_edge_velocity = max(self.max_edge_velocity, abs(new.edge_velocity))
        if self.merge is not None:
            self._merge_far_wake()

    def _merge_far_wake(self) -> None:
        from .wake_management import merge_far_wake

        s = self.state
        shape = Shape(s.zeta_y, self.dyn.r_c, self.dyn.mu)
        rot = np.exp(1j * s.theta)
        zeta = shape.F_inv(np.conj(rot) * (s.Z - s.z0))
        zeta_new, gamma_new, keep, rep = merge_far_wake(zeta, s.gamma, shape.r_c, *self.merge)
        if rep.n_after < rep.n_before:
            Z = s.Z[keep]
            moved = zeta_new != zeta[keep]  # only merged vortices move; the rest keep Z exactly
            Z[moved] = s.z0 + rot * shape.F(zeta_new[moved])
            s.Z = Z
            s.gamma = gamma_new
            s.t_shed = s.t_shed[keep]
            self.n_merged += rep.n_before - rep.n_after

    def _circle_plane(self) -> np.ndarray:
        """Circle-plane positions zeta_k of the current vortices (MODEL.md section 3)."""
        s = self.state
        shape = Shape(s.zeta_y, self.dyn.r_c, self.dyn.mu)
        return shape.F_inv(np.exp(-1j * s.theta) * (s.Z - s.z0))

    def _remove_touching(self, zeta: np.ndarray | None = None) -> None:
        """Remove vortices within TOUCH_DISTANCE of the circle (``zeta``: their circle-plane
        positions, if already known)."""
        s = self.state
        if s.Z.size == 0:
            return
        if zeta is None:
            zeta = self._circle_plane()
        keep = np.abs(zeta) - self.dyn.r_c >= TOUCH_DISTANCE
        if not keep.all():
            s.n_removed += int((~keep).sum())
            s.Z, s.gamma, s.t_shed = s.Z[keep], s.gamma[keep], s.t_shed[keep]

    def _record(self, pose: Pose, ev: Evaluation) -> None:
        s = self.state
        extra = self.gait.outputs(pose, s.ctrl)
        if self.extra_columns is None:
            self.extra_columns = list(extra)
        self.max_residual = max(self.max_residual, ev.residual)
        self.rows.append(
            [pose.t, pose.z0.real, pose.z0.imag, pose.theta, pose.zeta_y, ev.U, ev.V, ev.Omega,
             float(s.Z.size), ev.residual] + [extra[k] for k in self.extra_columns]
        )

    def record_now(self) -> None:
        """Record the current state (used at the end of a run)."""
        s = self.state
        pose = Pose(self.t, s.theta, s.z0, s.zeta_y)
        Psi, _ = self.gait.rates(pose, s.ctrl)
        ev = self.dyn.evaluate(s.theta, s.z0, s.zeta_y, Psi, s.Z, s.gamma)
        self._record(pose, ev)

    def run(self, t_end: float, callback: Callable[[Simulation], None] | None = None) -> None:
        """Advance to ``t_end`` (rounded to whole steps) and record the final state."""
        n_end = int(round(t_end / self.dt))
        while self.state.step < n_end and not self.stop_requested:
            self.step()
            if callback is not None:
                callback(self)
        if not self.rows or self.rows[-1][0] != self.t:
            self.record_now()

    def trajectory(self) -> dict[str, np.ndarray]:
        """Recorded rows as named columns (BASE_COLUMNS, 'residual', then the gait's extras)."""
        names = list(BASE_COLUMNS) + ["residual"] + list(self.extra_columns or [])
        data = np.array(self.rows, dtype=np.float64).reshape(-1, len(names))
        return {name: data[:, i] for i, name in enumerate(names)}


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
