"""Stream function psi = Im W (MODEL.md sections 1-3) and flow snapshots.

Kernel against the numpy reference, the no-penetration condition on the foil, the interior mask
against the outline polygon (cusp included), psi against the velocity field, snapshot files.
"""

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from taichi_fish.flow.snapshots import (
    Snapshot,
    SnapshotRecorder,
    load_snapshots,
    nearest,
    snapshot_files,
    snapshot_steps,
)
from taichi_fish.flow.stream import (
    body_laurent,
    boundary_stream_function,
    circle_coordinates,
    foil_mask,
    stream_at,
    stream_function,
    stream_reference,
)
from taichi_fish.model.shape import Shape
from taichi_fish.running.runner import build


def synthetic(rng, n=300, zeta_y=0.12, theta=0.7, z0=1.5 - 0.8j, q=(0.4, 0.9, -0.3, 1.1)):
    """A snapshot with n vortices placed outside the circle (circle plane -> world)."""
    sh = Shape(zeta_y)
    r = rng.uniform(1.05, 6.0, n)
    zeta = r * np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    Z = z0 + np.exp(1j * theta) * sh.F(zeta)
    return Snapshot(t=1.0, theta=theta, z0=z0, zeta_y=zeta_y, Omega=q[0], U=q[1], V=q[2],
                    Psi=q[3], Z=Z, gamma=rng.normal(0, 0.2, n))


@pytest.fixture(scope="module")
def sim_snapshot():
    sim = build({"run": {"t_end": 0.05}})
    sim.run(0.05)
    return Snapshot.from_simulation(sim), sim


def random_points(rng, snap, n=3000, half=6.0):
    return snap.z0 + rng.uniform(-half, half, n) + 1j * rng.uniform(-half, half, n)


@pytest.mark.parametrize("n", [0, 1, 300])
def test_kernel_matches_numpy_reference(rng, n):
    snap = synthetic(rng, n)
    P = random_points(rng, snap)
    a = stream_at(snap, P)
    b = stream_reference(snap, P)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.isnan(a).sum() > 20  # some points fell inside the foil
    assert np.nanmax(np.abs(a - b)) < 1e-10


def test_kernel_matches_reference_on_simulated_state(rng, sim_snapshot):
    snap, _ = sim_snapshot
    assert snap.n_vortices == 10
    P = random_points(rng, snap, half=3.0)
    a, b = stream_at(snap, P), stream_reference(snap, P)
    assert np.array_equal(np.isnan(a), np.isnan(b))
    assert np.nanmax(np.abs(a - b)) < 1e-10


def test_grid_kernel_equals_point_kernel(rng):
    snap = synthetic(rng, 50)
    x = np.linspace(-3, 5, 37)
    y = np.linspace(-4, 2, 23)
    psi = stream_function(snap, x, y)
    assert psi.shape == (23, 37)
    X, Y = np.meshgrid(x, y)
    pts = stream_at(snap, X + 1j * Y)
    assert np.array_equal(np.isnan(psi), np.isnan(pts))
    assert np.nanmax(np.abs(psi - pts)) == 0.0
    with pytest.raises(ValueError, match="x must be"):
        stream_function(snap, np.zeros((2, 2)), y)


def outline_just_outside(snap, n=400, eps=1e-9):
    sh = Shape(snap.zeta_y, snap.r_c, snap.mu)
    phi = 2 * np.pi * np.arange(n) / n
    return snap.z0 + np.exp(1j * snap.theta) * sh.F(snap.r_c * (1 + eps) * np.exp(1j * phi))


@pytest.mark.parametrize("evaluate", [stream_at, stream_reference], ids=["kernel", "numpy"])
def test_vortex_part_is_constant_on_the_foil(rng, evaluate):
    """With the body at rest the foil is a streamline of the vortices and their images."""
    snap = synthetic(rng, 200, q=(0.0, 0.0, 0.0, 0.0))
    psi = evaluate(snap, outline_just_outside(snap))
    assert np.all(np.isfinite(psi))
    assert np.ptp(psi) < 1e-7 * max(1.0, np.abs(psi).max())
    assert np.abs(psi).max() > 0.1  # the constant itself is not trivially zero


@pytest.mark.parametrize("evaluate", [stream_at, stream_reference], ids=["kernel", "numpy"])
def test_no_penetration_with_moving_deforming_body(rng, evaluate, sim_snapshot):
    """psi on the foil = U y - V x - Omega |z|^2/2 + Psi psi_s + const (MODEL.md section 3):
    the flow crosses the outline exactly as fast as the moving, deforming body does."""
    for snap in (synthetic(rng, 200), sim_snapshot[0]):
        n = 512
        pts, body_psi = boundary_stream_function(snap, n)
        psi = evaluate(snap, outline_just_outside(snap, n))
        diff = psi - body_psi
        assert np.ptp(diff) < 1e-7
        assert np.ptp(psi) > 1e-2  # psi itself is far from constant on a moving body


def test_psi_vanishes_at_infinity(rng):
    snap = synthetic(rng, 100)
    far = snap.z0 + 1e5 * np.exp(1j * np.linspace(0, 2 * np.pi, 16, endpoint=False))
    assert np.abs(stream_at(snap, far)).max() < 1e-3


def test_psi_gradient_is_the_velocity(rng):
    """Central differences of psi give the world velocity e^{i theta} conj(w'(zeta)/F'(zeta))
    (u = dpsi/dy, v = -dpsi/dx): checks signs of the basis and the vortex term."""
    snap = synthetic(rng, 40)
    sh = Shape(snap.zeta_y, snap.r_c, snap.mu)
    P = random_points(rng, snap, 200, 4.0)
    zeta = circle_coordinates(snap, P)
    P = P[np.abs(zeta) > 1.2 * snap.r_c]
    zeta = circle_coordinates(snap, P)
    zk = circle_coordinates(snap, snap.Z)
    near = np.min(np.abs(zeta[:, None] - zk[None, :]), axis=1) > 0.2
    P, zeta = P[near], zeta[near]
    img = snap.r_c**2 / np.conj(zk)
    dw = body_laurent(snap).derivative(zeta) + (
        1j * snap.gamma * (1 / (zeta[:, None] - zk) - 1 / (zeta[:, None] - img))
    ).sum(axis=1)
    vel = np.exp(1j * snap.theta) * np.conj(dw / sh.dF(zeta))
    h = 1e-5
    dpsi_dx = (stream_at(snap, P + h) - stream_at(snap, P - h)) / (2 * h)
    dpsi_dy = (stream_at(snap, P + 1j * h) - stream_at(snap, P - 1j * h)) / (2 * h)
    assert P.size > 50
    np.testing.assert_allclose(dpsi_dy + 1j * -dpsi_dx, vel, atol=1e-6)


def _distance_to_outline(points, outline):
    d = np.full(points.shape, np.inf)
    for k in range(0, outline.size, 2000):
        d = np.minimum(d, np.abs(points[..., None] - outline[k:k + 2000]).min(axis=-1))
    return d


@pytest.mark.parametrize("zeta_y", [0.0, 0.35, -0.2])
def test_mask_is_the_foil_interior(rng, zeta_y):
    snap = synthetic(rng, 0, zeta_y=zeta_y, theta=0.4, z0=0.3 + 0.2j)
    sh = Shape(zeta_y)
    outline = snap.z0 + np.exp(1j * snap.theta) * sh.boundary(20000)
    poly = MplPath(np.column_stack([outline.real, outline.imag]))
    z_te = snap.z0 + np.exp(1j * snap.theta) * sh.z_te
    # a coarse view of the whole foil, and a fine one around the trailing-edge cusp
    for cx, cy, half, n in ((snap.z0.real, snap.z0.imag, 2.5, 160),
                            (z_te.real, z_te.imag, 0.15, 120)):
        x = cx + np.linspace(-half, half, n)
        y = cy + np.linspace(-half, half, n)
        X, Y = np.meshgrid(x, y)
        P = X + 1j * Y
        inside_poly = poly.contains_points(np.column_stack([X.ravel(), Y.ravel()])).reshape(
            X.shape)
        mask = foil_mask(snap, x, y)
        kernel_nan = np.isnan(stream_function(snap, x, y))
        pixel = 2 * half / (n - 1)
        differ = mask != inside_poly
        assert mask.any() and (~mask).any()
        if differ.any():
            assert _distance_to_outline(P[differ], outline).max() < pixel
        kdiff = kernel_nan != mask
        if kdiff.any():
            assert _distance_to_outline(P[kdiff], outline).max() < 1e-6


# --- snapshots ---------------------------------------------------------------------------


def test_snapshot_round_trip(tmp_path, rng):
    snap = synthetic(rng, 25)
    snap.t_shed = np.linspace(0, 1, 25)
    snap.ctrl = np.array([0.1, 0.2, 0.3])
    path = snap.save(tmp_path / "s.npz")
    back = Snapshot.load(path)
    for name in ("t", "theta", "z0", "zeta_y", "Omega", "U", "V", "Psi", "r_c", "mu", "rho",
                 "rho_b", "step", "n_shed", "n_removed"):
        assert getattr(back, name) == getattr(snap, name), name
    for name in ("Z", "gamma", "t_shed", "ctrl"):
        assert np.array_equal(getattr(back, name), getattr(snap, name)), name
    P = random_points(rng, snap, 100)
    assert np.array_equal(stream_at(back, P), stream_at(snap, P), equal_nan=True)


def test_recorder_writes_on_the_interval(tmp_path):
    sim = build({"run": {"t_end": 0.05}})
    rec = SnapshotRecorder(tmp_path, every_steps=snapshot_steps(0.01, sim.dt))
    assert rec.every_steps == 10
    rec(sim)  # t = 0
    sim.run(0.045, rec)
    rec.finish(sim)  # t = 0.045, off the interval
    rec.finish(sim)  # no duplicate
    files = snapshot_files(tmp_path)
    assert [int(p.stem[5:]) for p in files] == [0, 10, 20, 30, 40, 45]
    snaps = load_snapshots(tmp_path)
    assert [s.t for s in snaps] == pytest.approx([0, 0.01, 0.02, 0.03, 0.04, 0.045])
    last = snaps[-1]
    assert last.n_vortices == sim.state.Z.size == 9
    assert np.array_equal(last.Z, sim.state.Z)
    # body velocities equal the run's final trajectory row (same evaluation as record_now)
    tr = sim.trajectory()
    assert (last.Omega, last.U, last.V) == pytest.approx(
        (tr["Omega"][-1], tr["U"][-1], tr["V"][-1]), abs=1e-14)
    assert nearest(tmp_path, 0.021).step == 20
    assert nearest(tmp_path / "snapshots", 1e9).step == 45
    with pytest.raises(FileNotFoundError):
        nearest(tmp_path / "nothing", 0.0)
    assert not any(p.name.startswith(".") for p in (tmp_path / "snapshots").iterdir())
    # a rerun into the same folder starts clean
    SnapshotRecorder.from_seconds(tmp_path, 0.01, sim.dt, clear_existing=True)
    assert snapshot_files(tmp_path) == []


def test_recorder_rejects_bad_intervals(tmp_path):
    with pytest.raises(ValueError, match="whole number of steps"):
        SnapshotRecorder(tmp_path, 1.5)
    with pytest.raises(ValueError, match="snapshot_every"):
        snapshot_steps(-1.0, 0.001)
    assert snapshot_steps(0.0, 0.001) == 0
    assert not SnapshotRecorder(tmp_path, 0).enabled
