"""MODEL.md sections 3-4: basis potentials and added mass (closed forms vs the FFT recipe)."""

import numpy as np
import pytest

from taichi_fish.model.basis import (
    added_mass,
    added_mass_from_coefficients,
    basis,
    boundary_stream_functions,
    fft_coefficients,
)
from taichi_fish.model.shape import Shape

ZETA_YS = [-0.5, 0.0, 0.2, 0.6]


@pytest.mark.parametrize("zy", ZETA_YS)
def test_closed_forms_equal_fft_recipe(zy):
    s = Shape(zy)
    c_fft = fft_coefficients(s, n=512)
    for j, w in enumerate(basis(s)):
        c = w.coefficients(c_fft.shape[1])
        assert np.abs(c - c_fft[j]).max() < 1e-13, j


@pytest.mark.parametrize("zy", ZETA_YS)
def test_stream_function_on_circle(zy):
    """Im w_j equals the boundary stream function psi_j (up to a constant; w_Omega exactly)."""
    s = Shape(zy)
    theta, psi = boundary_stream_functions(s, 256)
    zeta = s.r_c * np.exp(1j * theta)
    for j, w in enumerate(basis(s)):
        im = np.imag(w(zeta))
        diff = im - psi[j]
        if j == 0:  # w_Omega carries the constant: exact
            assert np.abs(diff).max() < 1e-12
        else:
            assert np.ptp(diff) < 1e-12, j


@pytest.mark.parametrize("zy", ZETA_YS)
def test_derivative_matches_finite_difference(zy):
    s = Shape(zy)
    zeta = np.array([1.7 + 0.4j, -1.2 - 1.1j])
    h = 1e-6
    for w in basis(s):
        fd = (w(zeta + h) - w(zeta - h)) / (2 * h)
        assert np.abs(w.derivative(zeta) - fd).max() < 1e-7


@pytest.mark.parametrize("zy", ZETA_YS)
def test_added_mass_closed_form_vs_series(zy):
    s = Shape(zy)
    M = added_mass(s, 1.3)
    M_fft = added_mass_from_coefficients(fft_coefficients(s, 1024), s.r_c, 1.3)
    assert np.abs(M - M_fft).max() < 1e-10
    assert np.abs(M - M.T).max() < 1e-12
    assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("zy", [0.0, 0.3])
def test_added_mass_equals_lamb_boundary_integral(zy):
    """M_jk = -rho closed-int phi_j dpsi_k: Lamb's -rho int phi dphi/dn ds, in the circle plane."""
    s = Shape(zy)
    n = 2048
    theta, psi = boundary_stream_functions(s, n)
    zeta = s.r_c * np.exp(1j * theta)
    phi = np.array([np.real(w(zeta)) for w in basis(s)])
    k = np.fft.fftfreq(n, 1.0 / n)
    dpsi = np.real(np.fft.ifft(1j * k * np.fft.fft(psi, axis=1), axis=1))
    lamb = -(phi @ dpsi.T) * (2 * np.pi / n)
    assert np.abs(lamb - added_mass(s)).max() < 1e-10


def test_reference_added_mass():
    M = added_mass(Shape(0.0))
    ref = np.array([[3.46189, 0, 0.455812, 0.635959], [0, 0.316187, 0, 0],
                    [0.455812, 0, 9.407671, 12.324233], [0.635959, 0, 12.324233, 16.712367]])
    assert np.abs(M - ref).max() < 1e-5
    M2 = added_mass(Shape(0.2))
    assert M2[0, 0] == pytest.approx(2.958009, abs=1e-6)
    assert M2[0, 1] == pytest.approx(0.635713, abs=1e-6)
    assert M2[1, 1] == pytest.approx(0.498016, abs=1e-6)
    assert M2[1, 3] == pytest.approx(-0.022386, abs=1e-6)
    assert M2[2, 2] == pytest.approx(9.225841, abs=1e-6)
