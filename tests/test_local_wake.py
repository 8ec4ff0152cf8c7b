"""A locally refined step's far wake on kernel buffers (``model.local_wake``).

The far-set kernels against the numpy expressions of the local step they replace (bit for bit,
serial and parallel), the far radial test against the host's own, the Taichi-owned layout
against numpy's, and whole locally refined steps against the same steps with every far-set
operation done by those numpy expressions.
"""

import numpy as np
import pytest

from taichi_fish.model import buffers, simulation
from taichi_fish.model.buffers import complex_view
from taichi_fish.model.dynamics import Dynamics
from taichi_fish.model.local_wake import LocalWake
from taichi_fish.model.simulation import circle_plane
from taichi_fish.model.wake_stepper import SERIAL_BELOW


def _complex(rng, n):
    return rng.standard_normal(n) + 1j * rng.standard_normal(n)


def _bits(a):
    return np.ascontiguousarray(a).view(np.uint64)


def _started(rng, n, owned=False):
    """A LocalWake after start() on a random wake with a random near set of ~n/10."""
    dyn = Dynamics()
    shape = dyn.shape(0.2)
    zeta = shape.r_c * rng.uniform(1.01, 4.0, n) * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z0 = 1.0 - 2.0j + np.exp(0.4j) * shape.F(zeta)
    V0 = _complex(rng, n)
    near = rng.random(n) < 0.1
    near[0], near[-1] = True, False
    C, R = np.flatnonzero(near).astype(np.int32), np.flatnonzero(~near).astype(np.int32)
    lw = LocalWake(owned)
    lw.start(Z0, V0, C, R, np.abs(zeta))
    return lw, dyn, Z0, V0, C, R, zeta


def _P(lw):
    return buffers.to_complex(lw.P, lw.n)


def _set(lw, name, values):
    if lw.owned:
        buf = buffers.empty_vec2(lw.capacity, True)
        buffers.load(buf, values, values.shape[0])
        getattr(lw, name).copy_from(buf)
    else:
        complex_view(getattr(lw, name))[: values.shape[0]] = values


@pytest.mark.parametrize("n", [2, 300, 2 * SERIAL_BELOW + 7])
def test_far_kernels_equal_the_numpy_local_step_bit_for_bit(n, rng):
    """The far positions of all three passes, the far RK4 sum and the end rates, as
    ``Simulation._step_local`` wrote them in numpy (n = 2 * SERIAL_BELOW + 7: parallel loops)."""
    lw, dyn, Z0, V0, C, R, _ = _started(rng, n)
    ZR0, vR0, H = Z0[R], V0[R], 5e-3
    lw.far_line(0.37 * H)  # pass 1: ZR0 + (t - t0) vR0
    assert np.array_equal(_bits(_P(lw)[R]), _bits(ZR0 + 0.37 * H * vR0))
    lw.far_line(0.5 * H)
    vR2, vR3, vR4 = (_complex(rng, R.size) for _ in range(3))
    _set(lw, "VR", vR2)
    lw.far_stage(0.5 * H, first=True)
    assert np.array_equal(_bits(_P(lw)[R]), _bits(ZR0 + 0.5 * H * vR2))
    _set(lw, "VR", vR3)
    lw.far_stage(H, first=False)
    assert np.array_equal(_bits(_P(lw)[R]), _bits(ZR0 + H * vR3))
    _set(lw, "VR", vR4)
    lw.far_end(H, dyn.shape(0.2), 0.41, 1.0 - 2.0j, 0.5)
    ZR1 = ZR0 + H / 6.0 * (vR0 + 2.0 * vR2 + 2.0 * vR3 + vR4)
    assert np.array_equal(_bits(lw.far_positions()), _bits(ZR1))
    assert np.array_equal(_bits(buffers.to_complex(lw.V1, R.size)), _bits(vR4))
    for u in (0.25, 0.5, 0.75, 1.0):  # pass 3: the Hermite curve
        lw.far_hermite(u, H)
        ref = ((1 + 2 * u) * (1 - u) ** 2 * ZR0 + u * (1 - u) ** 2 * H * vR0
               + u * u * (3 - 2 * u) * ZR1 - u * u * (1 - u) * H * vR4)
        assert np.array_equal(_bits(_P(lw)[R]), _bits(ref))
    ZC = _complex(rng, C.size)
    lw.near(ZC)
    assert np.array_equal(_P(lw)[C], ZC)
    _set(lw, "VC", ZC[::-1].copy())
    assert np.array_equal(lw.near_rates(), ZC[::-1])


def test_far_radial_test_is_the_hosts(rng):
    """far_end's ratio against the host's circle-plane map of the same end positions, and its
    counts of non-finite positions and ratios."""
    n, H, f = 500, 5e-3, 0.5
    lw, dyn, Z0, V0, C, R, zeta = _started(rng, n)
    theta, z0, shape = 0.41, 1.0 - 2.0j, dyn.shape(0.2)
    _set(lw, "VR", 20.0 * _complex(rng, R.size))  # large rates: some ratios well above 0
    lw.far_line(0.5 * H)
    lw.far_stage(0.5 * H, first=True)
    lw.far_stage(H, first=False)
    ratio, bad_Z, bad_ratio = lw.far_end(H, shape, theta, z0, f)
    r0 = np.abs(zeta[R])
    r1 = np.abs(circle_plane(dyn, theta, z0, 0.2, lw.far_positions()))
    host = float((np.abs(r1 - r0) / (f * (r0 - dyn.r_c))).max())
    assert ratio == pytest.approx(host, rel=1e-12) and ratio > 0
    assert (bad_Z, bad_ratio) == (0, 0)
    assert lw.far_end(H, shape, theta, z0, 0.0)[0] == 0.0  # no radial test asked for
    V = buffers.to_complex(lw.VR, R.size)
    V[3] = np.nan
    _set(lw, "VR", V)
    _, bad_Z, bad_ratio = lw.far_end(H, shape, theta, z0, f)
    assert bad_Z == 1 and bad_ratio == 1


def test_taichi_owned_layout_equals_numpy_layout(rng):
    """The same far-set operations on Taichi ndarrays (the GPU layout, forced on the CPU) give
    the numpy layout's bits (element-wise kernels: no order to change)."""
    seed = int(rng.integers(1 << 30))
    results = []
    for owned in (False, True):
        r = np.random.default_rng(seed)
        lw, dyn, Z0, V0, C, R, _ = _started(r, 400, owned)
        out = []
        lw.near(_complex(r, C.size))  # P fully written (numpy's buffer starts uninitialised)
        lw.far_line(1e-3)
        out.append(_P(lw))
        for first, h in ((True, 2.5e-3), (False, 5e-3)):
            _set(lw, "VR", _complex(r, R.size))
            lw.far_stage(h, first)
            out.append(_P(lw))
        _set(lw, "VR", _complex(r, R.size))
        out.append(np.array(lw.far_end(5e-3, dyn.shape(0.2), 0.4, 1.0 - 2.0j, 0.5)))
        out.append(lw.far_positions())
        lw.far_hermite(0.3, 5e-3)
        lw.near(_complex(r, C.size))
        out.append(_P(lw))
        _set(lw, "VC", _complex(r, C.size))
        out.append(lw.near_rates())
        results.append(out)
    for a, b in zip(*results, strict=True):
        assert np.array_equal(a, b)


class NumpyLocalWake(LocalWake):
    """The far-set operations as the numpy code of ``_step_local`` wrote them (the reference)."""

    def start(self, Z0, V0, C, R, r0):
        super().start(Z0, V0, C, R, r0)
        self._ZR0, self._vR0, self._r0R = Z0[R], V0[R], r0[R]

    def _put_far(self, ZR):
        complex_view(self.P)[self.R] = ZR

    def _VR(self):
        return complex_view(self.VR)[: self.mR].copy()

    def far_line(self, s, by_target=False):
        self._put_far(self._ZR0 + s * (self._VR() if by_target else self._vR0))

    def far_stage(self, h, first):
        V = self._VR()
        self._v = (self._vR0, V) if first else self._v + (V,)
        self._put_far(self._ZR0 + h * V)

    def far_end(self, dt, shape, theta, z0, fraction):
        vR0, vR2, vR3 = self._v
        vR4 = self._VR()
        self._ZR1, self._vR1 = self._ZR0 + dt / 6.0 * (vR0 + 2.0 * vR2 + 2.0 * vR3 + vR4), vR4
        zeta = shape.F_inv(np.exp(-1j * theta) * (self._ZR1 - z0))  # circle_plane's map
        return float((np.abs(np.abs(zeta) - self._r0R) / (fraction * (self._r0R - shape.r_c))).max()), 0, 0

    def far_hermite(self, u, dt):
        self._put_far((1 + 2 * u) * (1 - u) ** 2 * self._ZR0 + u * (1 - u) ** 2 * dt * self._vR0
                      + u * u * (3 - 2 * u) * self._ZR1 - u * u * (1 - u) * dt * self._vR1)

    def near(self, ZC):
        complex_view(self.P)[self.C] = ZC

    def near_rates(self):
        return complex_view(self.VC)[: self.mC].copy()

    def far_positions(self):
        return self._ZR1.copy()


def test_locally_refined_steps_equal_the_numpy_far_wake(monkeypatch):
    """Locally refined steps (2 and 4 substeps, a shed after each) of the Fig. 4 swimmer at
    1.5 s (300 vortices, some near the body) on the far-set kernels give the same bits as with
    every far-set operation in numpy."""
    from taichi_fish.running.runner import build

    cfg = {"gait": {"kind": "source_seeking", "a": 0.3, "omega": 20.0},
           "controller": {"c": 0.3, "h": 10.0, "beta_max": 0.25, "beta_rate_max": 0.5},
           "field": {"kind": "quadratic", "q_r": 10.2, "target": [10.0, 10.0]},
           "integrator": {"dt": 0.0025}, "run": {"t_end": 1.5}}
    base = build(cfg)
    base.run(1.5)
    near = np.abs(base._circle_plane()) < simulation.LOCAL_RADIUS * base.dyn.r_c
    assert 0 < near.sum() < near.size
    outcomes = []
    for cls in (LocalWake, NumpyLocalWake):
        monkeypatch.setattr(simulation, "LocalWake", cls)
        sim = simulation.Simulation(base.dyn, base.gait, dt=base.dt, state=base.state.copy(),
                                    shed_interval=2 * base.dt)
        out = []
        for substeps in (2, 4, 4):
            try:
                sim._step_local(substeps)
                s = sim.state
                out.append((_bits(s.Z).tolist(), s.gamma.tolist(), s.theta, s.z0, s.zeta_y))
            except (simulation._LocalFailed, simulation._Unresolved) as exc:
                out.append(type(exc).__name__)
        outcomes.append(out)
    assert sum(isinstance(o, tuple) for o in outcomes[0]) >= 2  # steps were taken, not refused
    assert outcomes[0] == outcomes[1]
