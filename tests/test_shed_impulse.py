"""The shed impulse of the loads' diagnostics in Python scalars against its numpy form."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from taichi_fish.model import loads as ld
from taichi_fish.model.momentum import MomentumSystem, vortex_impulse
from taichi_fish.model.shape import Shape


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=-0.6, max_value=0.6), st.floats(min_value=1.01, max_value=5.0),
       st.floats(min_value=-np.pi, max_value=np.pi), st.floats(min_value=-2.0, max_value=2.0))
def test_shed_impulse_in_scalars_equals_its_array_form(zeta_y, radius, angle, theta):
    """The shed impulse in Python scalars against its numpy form (M @ dq, vortex_impulse of a
    one-element wake) at a vortex anywhere outside the circle."""
    system = MomentumSystem(Shape(zeta_y))
    zeta = radius * system.shape.r_c * np.exp(1j * angle)
    A, P = ld.unit_vortex_impulse(system, complex(zeta))
    A_ref, P_ref = vortex_impulse(system, np.array([zeta]), np.array([1.0]))
    assert abs(A - A_ref) <= 1e-13 * (1 + abs(A_ref)) and abs(P - P_ref) <= 1e-13 * (1 + abs(P_ref))
    q0, q1, gamma_n = np.array([0.3, -0.2, 0.1]), np.array([0.25, -0.1, 0.3]), 0.07
    J, L = ld.shed_impulse(system, theta, q0, q1, gamma_n, complex(zeta))
    M, dq = system.M, q1 - q0
    dP = complex(M[1, :3] @ dq, M[2, :3] @ dq) + gamma_n * P_ref
    dA = float(M[0, :3] @ dq) + gamma_n * A_ref
    J_ref = -np.exp(1j * theta) * dP
    L_ref = -dA + float(np.imag(np.conj(system.shape.z_cm) * dP))
    assert abs(J - J_ref) <= 1e-13 * (1 + abs(J_ref)) and abs(L - L_ref) <= 1e-13 * (1 + abs(L_ref))
