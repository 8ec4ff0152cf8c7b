"""The far wake of a locally refined step on kernel buffers.

A locally refined step (``taichi_fish.model.simulation.Simulation._step_local``) substeps the
body and the near set C and takes one RK4 step of dt for the far set R. Every evaluation there
needs all N positions: the far ones on a straight line or a cubic Hermite curve in time, the
near ones from the host's substep state. These kernels write the far positions straight into
the evaluation buffer ``P`` (indices ``R``), combine the far set's RK4 stages and test its
radial motion, so per evaluation only the m near positions go in and their m rates come out
(``taichi_fish.model.local_wake``).

Rounding: each line is the numpy expression it replaces, operand for operand (a real scalar
times a complex array is numpy's complex product with an imaginary part 0, the same bits for
finite values); the RK4 sum is a running sum of two-operand updates as in ``kernels.stepping``.
The results equal the numpy code's bit for bit (tests/test_local_wake.py).

Arrays indexed by ``i`` < m are in R's order (the far rates a subset evaluation writes); those
indexed by ``k = R[i]`` hold all vortices (start positions ``Z0``, k1's rates ``V0``, ``P``).
"""

import taichi as ti

from .cauchy import V2
from .stepping import circle_radius, end_pose, max_or_count, nonfinite
from .wake import F1, I1


@ti.kernel
def far_line(Z0: V2, V: V2, R: I1, s: ti.f64, m: ti.i32, P: V2, by_target: ti.template(),
             serial: ti.template()):
    """P[R[i]] = Z0[R[i]] + s V, with V = V[R[i]] (k1's rates of all vortices) or, with
    ``by_target``, V[i] (far rates in R's order): the far set moved on a straight line."""
    ti.loop_config(serialize=serial)
    for i in range(m):
        k = R[i]
        if ti.static(by_target):
            P[k] = Z0[k] + s * V[i]
        else:
            P[k] = Z0[k] + s * V[k]


@ti.kernel
def far_stage(Z0: V2, V0: V2, V: V2, R: I1, h: ti.f64, c: ti.f64, m: ti.i32, P: V2, acc: V2,
              first: ti.template(), serial: ti.template()):
    """After the far set's stage 2 (``first``) or 3, rates V in R's order: acc = V0[R] + c V
    (``first``) or acc + c V, and the next stage's far positions P[R] = Z0[R] + h V."""
    ti.loop_config(serialize=serial)
    for i in range(m):
        k = R[i]
        if ti.static(first):
            acc[i] = V0[k] + c * V[i]
        else:
            acc[i] = acc[i] + c * V[i]
        P[k] = Z0[k] + h * V[i]


@ti.kernel
def far_last(Z0: V2, V: V2, acc: V2, R: I1, w: ti.f64, r0: F1, p: F1, m: ti.i32, Z1: V2, V1: V2,
             out: F1, radial: ti.template(), serial: ti.template()):
    """After stage 4 (rates V in R's order): the far set's RK4 result Z1 = Z0[R] + w (acc + V)
    (w = dt/6), its end rates V1 = V (the Hermite curve's end slope), and its radial test at
    the step's end pose: out[0] = max_i | |zeta_i| - r0_i | / (fraction (r0_i - r_c)) with
    ``radial``, out[1] the count of non-finite positions, out[2] of non-finite ratios.

    ``p``: the end pose (``kernels.stepping.end_pose``); ``r0``: the host's start radii |zeta|
    of the far set, in R's order.
    """
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    z0, rot_inv, zeta_c, alpha, r_c, fraction = end_pose(p)
    ti.loop_config(serialize=serial)
    for i in range(m):
        Zi = Z0[R[i]] + w * (acc[i] + V[i])
        Z1[i] = Zi
        V1[i] = V[i]
        if nonfinite(Zi[0]) + nonfinite(Zi[1]):
            ti.atomic_add(out[1], 1.0)
        if ti.static(radial):
            r = circle_radius(Zi, z0, rot_inv, zeta_c, alpha)
            max_or_count(ti.abs(r - r0[i]) / (fraction * (r0[i] - r_c)), out, 0, 2)


@ti.kernel
def far_hermite(Z0: V2, V0: V2, Z1: V2, V1: V2, R: I1, c0: ti.f64, c1: ti.f64, c2: ti.f64,
                c3: ti.f64, m: ti.i32, P: V2, serial: ti.template()):
    """P[R[i]] = c0 Z0[R[i]] + c1 V0[R[i]] + c2 Z1[i] - c3 V1[i]: the far set on its cubic
    Hermite curve (ends Z0, Z1, end rates V0, V1; the c's are the basis times dt at u)."""
    ti.loop_config(serialize=serial)
    for i in range(m):
        k = R[i]
        P[k] = c0 * Z0[k] + c1 * V0[k] + c2 * Z1[i] - c3 * V1[i]


@ti.kernel
def scatter(src: V2, C: I1, m: ti.i32, P: V2):
    """P[C[i]] = src[i]: the near positions of a substep state into the evaluation buffer."""
    ti.loop_config(serialize=True)
    for i in range(m):
        P[C[i]] = src[i]
