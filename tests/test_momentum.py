"""MODEL.md section 4: impulse and the 3x3 balance, with the section 9 reference values."""

import numpy as np
import pytest

from taichi_fish.model.momentum import MomentumSystem, vortex_impulse
from taichi_fish.model.shape import Shape

REF_ZETA = np.array([1.8 * np.exp(2.6j), 2.4 * np.exp(-2.2j)])
REF_GAMMA = np.array([0.3, -0.5])


def test_reference_vortex_impulse_and_body_velocity():
    sysm = MomentumSystem(Shape(0.0))
    A_v, P_v = vortex_impulse(sysm, REF_ZETA, REF_GAMMA)
    assert P_v.real == pytest.approx(-6.246823, abs=1e-6)
    assert P_v.imag == pytest.approx(1.656824, abs=1e-6)
    assert A_v == pytest.approx(-3.647355, abs=1e-6)
    q = sysm.solve(0.7, A_v, P_v)
    assert q == pytest.approx([0.842808, 3.595412, -1.157261], abs=1e-6)
    assert sysm.residual(q, 0.7, A_v, P_v) < 1e-13


def test_linear_impulse_of_vortex_matches_far_field():
    """P_v of one vortex from its potential's 1/zeta coefficient: i gamma log(...) has
    c_1 = i gamma (r^2/conj zeta_k - zeta_k), and the impulse is 2 pi i rho gamma (zeta_k - image);
    check the impulse equals -2 pi rho * i * c_1-style far-field by a contour integral of
    zeta * w' on a large circle (the dipole moment)."""
    sysm = MomentumSystem(Shape(0.0))
    zk, g = 1.7 + 0.9j, 0.4
    img = 1.0 / np.conj(zk)
    R, n = 50.0, 4096
    zeta = R * np.exp(2j * np.pi * np.arange(n) / n)
    wprime = 1j * g * (1 / (zeta - zk) - 1 / (zeta - img))
    # w' = -c_1/zeta^2 + ... ; c_1 = -(1/2 pi i) closed-int zeta w' dzeta
    c1 = -np.mean(zeta * wprime * zeta)  # (1/2 pi i) int f dzeta = mean(f * zeta)
    assert abs(c1 - 1j * g * (img - zk)) < 1e-10
    _, P = vortex_impulse(sysm, np.array([zk]), np.array([g]))
    assert abs(P - (-2 * np.pi * c1)) < 1e-10


def test_body_inertia_symmetric_positive():
    for zy in (0.0, 0.4, -0.3):
        sysm = MomentumSystem(Shape(zy), 1.0, 2.0)
        assert np.abs(sysm.I - sysm.I.T).max() < 1e-12
        assert np.linalg.eigvalsh(sysm.I).min() > 0


def test_body_impulse_matches_area_quadrature():
    """Body impulse of a rigid motion = rho_b int v dA and rho_b int z x v dA, evaluated on a
    pixel grid inside the outline (independent of the Green's-theorem moments)."""
    from matplotlib.path import Path

    shape = Shape(0.35)
    rho_b = 1.7
    sysm = MomentumSystem(shape, 1.0, rho_b)
    out = shape.boundary(2000)
    h = 0.004
    xs = np.arange(out.real.min() - h, out.real.max() + h, h)
    ys = np.arange(out.imag.min() - h, out.imag.max() + h, h)
    X, Y = np.meshgrid(xs, ys)
    inside = Path(np.column_stack([out.real, out.imag])).contains_points(
        np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    z = (X + 1j * Y)[inside]
    q = np.array([0.3, -0.2, 0.5])  # rigid motion (Omega, U, V)
    v = q[1] + 1j * q[2] + 1j * q[0] * z
    P = rho_b * v.sum() * h * h
    A = rho_b * np.imag(np.conj(z) * v).sum() * h * h
    body = sysm.body.impulse_matrix()[:, :3] @ q
    assert body == pytest.approx([A, P.real, P.imag], rel=2e-3, abs=2e-3)


@pytest.mark.parametrize("zy", [-0.6, 0.0, 0.35, 0.8])
def test_scalar_solve_matches_lapack(zy):
    """The once-factored scalar elimination against numpy's pivoted LAPACK solve."""
    sysm = MomentumSystem(Shape(zy), 1.3, 0.7)
    assert sysm._factors is not None  # I is positive definite: the unpivoted path is taken
    for Psi, A_v, P_v in [(0.7, -3.6, -6.2 + 1.7j), (-2.0, 0.0, 0j), (0.0, 40.0, 3 - 25j)]:
        q = sysm.solve(Psi, A_v, P_v)
        ref = np.linalg.solve(sysm.I, -(sysm.b * Psi + np.array([A_v, P_v.real, P_v.imag])))
        assert np.abs(q - ref).max() <= 1e-14 * (1 + np.abs(ref).max())
        assert sysm.residual(q, Psi, A_v, P_v) < 1e-15


def test_solve_falls_back_to_lapack_without_positive_pivots():
    sysm = MomentumSystem(Shape(0.2))
    sysm._factors = None  # what a matrix with a pivot <= 0 gets
    q = sysm.solve(0.5, 1.0, 2 - 1j)
    assert sysm.residual(q, 0.5, 1.0, 2 - 1j) < 1e-15


def test_residual_of_non_finite_input_is_inf():
    sysm = MomentumSystem(Shape(0.0))
    assert sysm.residual(np.array([np.nan, 0.0, 0.0]), 0.0, 0.0, 0j) == float("inf")
    assert sysm.residual(np.zeros(3), 0.0, float("inf"), 0j) == float("inf")


def test_added_mass_is_exactly_symmetric():
    for zy in (-0.5, 0.0, 0.3):
        M = MomentumSystem(Shape(zy)).M
        assert np.array_equal(M, M.T)


@pytest.mark.parametrize("r_c, mu, rho, rho_b", [(1.0, 0.74, 1.0, 1.0), (1.3, 0.6, 1.3, 0.7)])
def test_inlined_system_equals_the_reference_assembly_bit_for_bit(r_c, mu, rho, rho_b):
    """MomentumSystem inlines basis, added_mass_rows and BodyMass: the same values,
    to the bit, as assembling it from those functions."""
    for zy in [0.0, -0.0, 1e-300, 0.5] + list(np.random.default_rng(3).uniform(-0.95, 0.95, 200)):
        shape = Shape(zy * r_c, r_c, mu)
        a, b = MomentumSystem(shape, rho, rho_b), MomentumSystem.reference(shape, rho, rho_b)
        assert np.array_equal(a.M, b.M) and np.array_equal(a.I, b.I) and np.array_equal(a.b, b.b)
        assert a._factors == b._factors and a.body == b.body
        for w in ("w_Omega", "w_U", "w_V", "w_s"):
            assert getattr(a, w) == getattr(b, w)
        for x, y in zip(a._rows + a._M + list(a._body), b._rows + b._M + list(b._body), strict=True):
            assert np.array(x).tobytes() == np.array(y).tobytes()  # signed zeros too
