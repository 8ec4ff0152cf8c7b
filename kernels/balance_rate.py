"""The body's accelerations from the time-differentiated momentum balance, inside a kernel.

``ti.func`` forms, in complex scalar arithmetic on ``vec2``, of the host functions the reference
path of the loads uses (``taichi_fish.model.loads.body_acceleration``), so that the node pass of a
recorded row (``kernels.load_row.circle_loads``) needs no host algebra between its inputs and the
nodes (MODEL.md section 4, docs/forces.md section 2):

- :func:`coefficient_rates`: d/dzeta_y of the basis coefficients (``model.basis.coefficient_rates``;
  :func:`log_rate` its log term's alone);
- :func:`shape_rate_product`: dT/dzeta_y q, fluid and body (``model.basis.added_mass_rate`` as the
  Gram form Re(C' G C^H + C G' C^H + C G C'^H), and the body's impulse rows differentiated);
- :func:`solve3`: the factored 3x3 solve of ``model.momentum.MomentumSystem.solve``.

The same expressions in the same order as the host code, with divisions by zeta_c's powers taken
as products with its inverse: the same values to rounding (tests/test_load_row.py).
"""

import taichi as ti

from .complex_ops import cconj, cinv1, mul_i, re_mul, vec2
from .complex_ops import cmul as _c


@ti.func
def coefficient_rates(r2: ti.f64, al: ti.f64, zc: vec2, mu: ti.f64, dzc: vec2, dal: ti.f64,
                      d2zc: ti.f64, d2al: ti.f64):
    """The non-zero rates of ``model.basis.coefficient_rates``: w_Omega's (a', b', const'),
    w_U's b' = a2' (w_V's is -i a2') and w_s's (A1', A2', A3')."""
    a2, da2, d2a2 = al * al, 2.0 * al * dal, 2.0 * (dal * dal + al * d2al)
    izc = cinv1(zc)
    izc2 = _c(izc, izc)
    izc3 = _c(izc2, izc)
    zc2 = _c(zc, zc)
    mu2, muzc = mu * mu, mu * zc
    imuzc = izc / mu
    Z2 = zc[0] * zc[0] + zc[1] * zc[1]
    dZ2 = 2.0 * (zc[0] * dzc[0] + zc[1] * dzc[1])
    den = r2 - Z2
    da_O = -r2 * mul_i(dzc + da2 * izc - a2 * _c(dzc, izc2))
    db_O = (da2 * mul_i(muzc + a2 * imuzc)
            + a2 * mul_i(mu * dzc + da2 * imuzc - a2 * _c(dzc, _c(imuzc, izc))))
    dconst_O = vec2(0.0, -0.5 * (dZ2 + 2.0 * a2 * da2 / den + a2 * a2 * dZ2 / (den * den)))
    dzc2 = _c(dzc, dzc)
    dA1 = -r2 * (vec2(d2zc, 0.0) + d2a2 * izc - da2 * _c(dzc, izc2)
                 - _c(da2 * dzc + vec2(a2 * d2zc, 0.0), izc2) + 2.0 * a2 * _c(dzc2, izc3))
    dA2 = (r2 * d2zc * (a2 * izc2 - vec2(mu2, 0.0))
           + r2 * _c(dzc, da2 * izc2 - 2.0 * a2 * _c(dzc, izc3))
           + d2zc * (vec2(a2, 0.0) - mu2 * zc2) + _c(cconj(dzc), vec2(da2, 0.0) - 2.0 * mu2 * _c(zc, dzc))
           - mu * (d2a2 * zc + da2 * dzc))
    return da_O, db_O, dconst_O, da2, dA1, dA2, log_rate(r2, al, zc, dzc, dal, d2zc, d2al)


@ti.func
def log_rate(r2: ti.f64, al: ti.f64, zc: vec2, dzc: vec2, dal: ti.f64, d2zc: ti.f64, d2al: ti.f64) -> vec2:
    """w_s's A3', the rate of the coefficient of log(s/zeta) (:func:`coefficient_rates`' last;
    apart, so that the loads' vortex pass, which needs only it, inlines only it)."""
    a2, da2, d2a2 = al * al, 2.0 * al * dal, 2.0 * (dal * dal + al * d2al)
    izc = cinv1(zc)
    izc2 = _c(izc, izc)
    izc3 = _c(izc2, izc)
    izc4 = _c(izc2, izc2)
    dzc2 = _c(dzc, dzc)
    return r2 * (d2a2 * izc2 - 2.0 * da2 * _c(dzc, izc3) - 2.0 * _c(da2 * dzc + vec2(a2 * d2zc, 0.0), izc3)
                 + 6.0 * a2 * _c(dzc2, izc4))


@ti.func
def shape_rate_product(r2: ti.f64, rho: ti.f64, zc: vec2, dzc: vec2, mu: ti.f64, d2zc: ti.f64,
                       q: ti.math.vec4, body_a: vec2, body_b: vec2, body_d: vec2, dv_a: vec2,
                       dv_b: vec2, dv_d: vec2, wO_a: vec2, wO_b: vec2, a2: ti.f64, da_O: vec2,
                       db_O: vec2, da2: ti.f64, m_b: ti.f64, z_cm: vec2, dz_cm: vec2):
    """dT/dzeta_y q, rows (A, P_x, P_y), of ``model.loads.ShapeRates.total @ q``: the fluid part
    Re(C' G C^H q + C G' C^H q + C G C'^H q) rho pi / r_c^2 with C^H q = conj(v) (v the body
    potential's (a, b, d)) and C'^H q = conj(dv) (dv = sum q_j (a_j', b_j', d_j')), and the body
    part m_b (Im(conj(z_cm') e q + conj(z_cm) e' q), e' q) with e q = i z_cm Omega + U + i V +
    z_cm' Psi, e' q = i z_cm' Omega + z_cm'' Psi (G, G' as ``model.basis.added_mass_rate`` forms them)."""
    Om, U, V, Psi = q[0], q[1], q[2], q[3]
    qq, dqq = -zc, -dzc
    x = (qq[0] * qq[0] + qq[1] * qq[1]) / r2
    dx = 2.0 * (qq[0] * dqq[0] + qq[1] * dqq[1]) / r2
    g = 1.0 / (1.0 - x)
    dg = g * g * dx
    qc, dqc = cconj(qq), cconj(dqq)
    ca, cb, cd = cconj(body_a), cconj(body_b), cconj(body_d)
    ea, eb, ed = cconj(dv_a), cconj(dv_b), cconj(dv_d)
    Gv0 = ca + cb - _c(qc, cd)
    Gv1 = ca + g * g * cb - g * _c(qc, cd)
    Hv0 = -_c(dqc, cd) + ea + eb - _c(qc, ed)
    Hv1 = (2.0 * g * dg * cb - _c(g * dqc + dg * qc, cd) + ea + g * g * eb - g * _c(qc, ed))
    scale = rho * 3.141592653589793 / r2
    # rows j of C' (a', b', d'): Omega (da_O, db_O, 0), U (0, a2', 0), V (0, -i a2', 0); of C
    # (a, b, d): w_Omega (wO_a, wO_b, 0), w_U (-r2, a2, 0), w_V (-i r2, -i a2, 0); no row has a
    # d or d', so the third entries of G conj(v) and of its rate are not needed
    f0 = scale * (re_mul(da_O, Gv0) + re_mul(db_O, Gv1) + re_mul(wO_a, Hv0) + re_mul(wO_b, Hv1))
    f1 = scale * (da2 * Gv1[0] - r2 * Hv0[0] + a2 * Hv1[0])
    f2 = scale * (da2 * Gv1[1] + r2 * Hv0[1] + a2 * Hv1[1])
    d2z_cm = d2zc * (1.0 + mu * mu * mu) / (1.0 - mu * mu)
    eq = Om * mul_i(z_cm) + vec2(U, V) + Psi * dz_cm
    deq = Om * mul_i(dz_cm) + vec2(d2z_cm * Psi, 0.0)
    t = _c(cconj(dz_cm), eq) + _c(cconj(z_cm), deq)
    return f0 + m_b * t[1], f1 + m_b * deq[0], f2 + m_b * deq[1]


@ti.func
def solve3(par: ti.template(), i: ti.i32, y0: ti.f64, y1: ti.f64, y2: ti.f64):
    """(x0, x1, x2) of I x = y from the factors par[i:i+9] = (a01, a02, l10, l20, l21, d0, d1,
    d2, u12) of ``model.momentum._factor_spd3``, as ``MomentumSystem.solve`` eliminates."""
    a01, a02, l10, l20, l21 = par[i], par[i + 1], par[i + 2], par[i + 3], par[i + 4]
    d0, d1, d2, u12 = par[i + 5], par[i + 6], par[i + 7], par[i + 8]
    y1 -= l10 * y0
    x2 = (y2 - l20 * y0 - l21 * y1) / d2
    x1 = (y1 - u12 * x2) / d1
    return (y0 - a01 * x1 - a02 * x2) / d0, x1, x2
