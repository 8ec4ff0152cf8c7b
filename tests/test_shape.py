"""MODEL.md section 2: the map, its inverse, and the body moments (closed form vs quadrature)."""

import numpy as np
import pytest

from taichi_fish.model.shape import Shape, nose_x, polar_moment_series

ZETA_YS = [-0.6, -0.2, 0.0, 0.2, 0.5, 0.8]


@pytest.mark.parametrize("zy", ZETA_YS)
def test_circle_passes_through_alpha_and_edge_is_cusp(zy):
    s = Shape(zy)
    assert abs(abs(s.zeta_c - s.alpha) - s.r_c) < 1e-14
    assert abs(s.dF(s.zeta_te)) < 1e-14
    assert abs(s.F(s.zeta_te) - 2 * s.alpha) < 1e-14


@pytest.mark.parametrize("zy", ZETA_YS)
def test_inverse_map_round_trip(zy, rng):
    s = Shape(zy, r_c=1.3, mu=0.6)
    zeta = s.r_c * rng.uniform(1.0001, 6, 500) * np.exp(1j * rng.uniform(0, 2 * np.pi, 500))
    assert np.abs(s.F_inv(s.F(zeta)) - zeta).max() < 1e-12


def _green_area_moments(s, n=4096):
    """Area and first moment by Green's theorem on the outline (independent of the closed form)."""
    theta = 2 * np.pi * np.arange(n) / n
    zeta = s.r_c * np.exp(1j * theta)
    z = s.F(zeta)
    dz = 1j * zeta * s.dF(zeta)
    x, y, dx, dy = z.real, z.imag, dz.real, dz.imag
    area = np.mean(x * dy - y * dx) * np.pi  # (1/2) closed-int (x dy - y dx)
    mx = np.mean(x * x * dy) * 2 * np.pi / 2  # int x dA = (1/2) closed-int x^2 dy
    my = -np.mean(y * y * dx) * 2 * np.pi / 2  # int y dA = -(1/2) closed-int y^2 dx
    return area, complex(mx, my)


@pytest.mark.parametrize("zy", ZETA_YS)
def test_area_is_constant_and_centroid_closed_form(zy):
    s = Shape(zy)
    area, moment = _green_area_moments(s)
    assert area == pytest.approx(np.pi * (1 - 0.74**2), rel=1e-12)
    assert s.area == pytest.approx(area, rel=1e-12)
    assert abs(s.z_cm - moment / area) < 1e-12


def test_centroid_rate_matches_finite_difference():
    h = 1e-6
    s = Shape(0.3)
    fd = (Shape(0.3 + h).z_cm - Shape(0.3 - h).z_cm) / (2 * h)
    assert abs(s.dz_cm - fd) < 1e-8


def test_shape_rate_matches_finite_difference():
    s = Shape(0.25)
    h = 1e-6
    zeta = np.array([1.5 + 0.5j, -2.0 + 0.1j])
    fd = (Shape(0.25 + h).F(zeta) - Shape(0.25 - h).F(zeta)) / (2 * h)
    assert np.abs(s.dF_dzeta_y(zeta) - fd).max() < 1e-8


def test_reference_body_moments():
    s = Shape(0.0)
    assert s.z_cm.real == pytest.approx(0.464138, abs=1e-6)
    assert s.z_cm.imag == 0.0
    assert s.I_cm(1.0) == pytest.approx(0.842707, abs=1e-6)
    assert nose_x(1.0, 0.74) == pytest.approx(1.77885, abs=1e-5)


@pytest.mark.parametrize("r_c, mu", [(1.0, 0.74), (1.3, 0.6), (0.7, 0.2), (2.0, 0.9)])
def test_polar_moment_closed_form_equals_the_series(r_c, mu):
    """The closed form of int |z|^2 dA sums the Laurent series it replaced."""
    for zy in np.linspace(-0.9, 0.9, 19) * r_c:
        s = Shape(zy, r_c, mu)
        assert s.polar_moment == pytest.approx(polar_moment_series(s), rel=1e-13, abs=0)


def test_polar_moment_converged():
    """int |z|^2 dA agrees with a very fine trapezoid rule on the outline (Green's theorem)."""
    for zy in (0.0, 0.7, 0.9):
        s = Shape(zy)
        n = 20000
        theta = 2 * np.pi * np.arange(n) / n
        zeta = np.exp(1j * theta)
        z = s.F(zeta)
        dz = 1j * zeta * s.dF(zeta)
        fine = np.mean((z.real**3 * dz.imag - z.imag**3 * dz.real) / 3) * 2 * np.pi
        assert s.polar_moment == pytest.approx(fine, rel=1e-12)
        assert polar_moment_series(s) == pytest.approx(fine, rel=1e-12)


@pytest.mark.parametrize("kw", [dict(zeta_y=1.0), dict(zeta_y=-1.2), dict(zeta_y=0, mu=1.0),
                                dict(zeta_y=0, mu=0.0), dict(zeta_y=0, r_c=-1.0),
                                dict(zeta_y=float("nan"))])
def test_invalid_shape_raises(kw):
    with pytest.raises(ValueError, match="zeta_y|mu|r_c"):
        Shape(**kw)


def test_shape_of_a_checked_foil_is_the_same_shape():
    """Shape.of_checked_foil (the per-stage constructor) gives the dataclass's object."""
    for zy in (0.0, -0.0, 0.37, -0.9):
        a, b = Shape(zy, 1.3, 0.6), Shape.of_checked_foil(zy, 1.3, 0.6)
        assert a == b and hash(a) == hash(b) and list(vars(a)) == list(vars(b))
        for x, y in zip(vars(a).values(), vars(b).values(), strict=True):
            assert np.array(x).tobytes() == np.array(y).tobytes()
    with pytest.raises(ValueError, match="zeta_y"):
        Shape.of_checked_foil(1.3, 1.3, 0.6)
