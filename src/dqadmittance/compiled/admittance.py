"""Compiled (Numba) step of the outer loop: :meth:`dqadmittance.admittance.Admittance.step`.

The same arithmetic as the NumPy reference path of :class:`~dqadmittance.admittance.Admittance`
(``backend="numpy"``; tested equal to round-off along trajectories): the wrench rotated into
the compliant frame, ``Γ_log`` (eq. 17), ``ÿ`` of eq. 18, ``x_dc = exp(y)`` with ``ẋ_dc = Q8 ẏ``
and ``ẍ_dc = Q̇8 ẏ + Q8 ÿ`` (eq. 11 and its derivative), ``x_c = σ x_d x_dc*`` by the product
rule, and the exact zero-order-hold update of ``[y; ẏ]`` over Ts — in one call.
"""

from __future__ import annotations

import math

import numpy as np
from . import kernel

from .. import dq as dqh
from .linalg import mv


#: ``Θ(s)``, ``f(s)``, ``f'(s)/s``: :func:`dqadmittance.dq._theta_functions`, compiled as is
theta_functions = kernel(dqh._theta_functions)


@kernel
def _qmul(a, b, out, o):
    """out[o:o+4] = a ⊗ b (Hamilton product; a, b of length 4)."""
    a0, a1, a2, a3 = a[0], a[1], a[2], a[3]
    b0, b1, b2, b3 = b[0], b[1], b[2], b[3]
    out[o] = a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3
    out[o + 1] = a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2
    out[o + 2] = a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1
    out[o + 3] = a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0


@kernel
def _dq_mul(a, b):
    """vec8 of the dual-quaternion product a b (both vec8): ``P = Pa Pb``, ``D = Pa Db + Da Pb``."""
    out = np.empty(8)
    tmp = np.empty(4)
    _qmul(a[:4], b[:4], out, 0)
    _qmul(a[:4], b[4:], out, 4)
    _qmul(a[4:], b[:4], tmp, 0)
    for i in range(4):
        out[4 + i] += tmp[i]
    return out


@kernel
def _pure_mul(u1, u2, u3, q0, q1, q2, q3, out, o, scale):
    """out[o:o+4] += scale · (0, u) ⊗ q."""
    out[o] += scale * -(u1 * q1 + u2 * q2 + u3 * q3)
    out[o + 1] += scale * (q0 * u1 + u2 * q3 - u3 * q2)
    out[o + 2] += scale * (q0 * u2 + u3 * q1 - u1 * q3)
    out[o + 3] += scale * (q0 * u3 + u1 * q2 - u2 * q1)


@kernel
def exp_and_derivatives(y, y_dot, y_ddot):
    """(3, 8): vec8 of x = exp(y), ẋ = Q8 ẏ, ẍ = Q̇8 ẏ + Q8 ÿ (rows), as
    :func:`dqadmittance.admittance._exp_and_derivatives` (its columns)."""
    a, b, c = y[0], y[1], y[2]
    ad, bd, cd = y_dot[0], y_dot[1], y_dot[2]
    add, bdd, cdd = y_ddot[0], y_ddot[1], y_ddot[2]
    s = math.sqrt(a * a + b * b + c * c)
    big_theta, f, fp = theta_functions(s)
    th_thd = a * ad + b * bd + c * cd
    thd_thd = ad * ad + bd * bd + cd * cd
    th_thdd = a * add + b * bdd + c * cdd
    big_theta_dot = f * th_thd
    f_dot = fp * th_thd
    out = np.zeros((3, 8))
    out[0, 0] = math.cos(s)
    out[0, 1] = big_theta * a
    out[0, 2] = big_theta * b
    out[0, 3] = big_theta * c
    k1 = f * th_thd
    out[1, 0] = -big_theta * th_thd
    out[1, 1] = k1 * a + big_theta * ad
    out[1, 2] = k1 * b + big_theta * bd
    out[1, 3] = k1 * c + big_theta * cd
    k2 = f_dot * th_thd + f * thd_thd
    k3 = f * th_thd + big_theta_dot
    k4 = f * th_thdd
    out[2, 0] = -big_theta_dot * th_thd - big_theta * thd_thd - big_theta * th_thdd
    out[2, 1] = k2 * a + k3 * ad + k4 * a + big_theta * add
    out[2, 2] = k2 * b + k3 * bd + k4 * b + big_theta * bdd
    out[2, 3] = k2 * c + k3 * cd + k4 * c + big_theta * cdd
    # dual parts with p = 2t pure: ½ p r ; ½ (ṗ r + p ṙ) ; ½ (p̈ r + 2 ṗ ṙ + p r̈)  (½·2 = 1)
    p1, p2, p3 = y[3], y[4], y[5]
    pd1, pd2, pd3 = y_dot[3], y_dot[4], y_dot[5]
    pdd1, pdd2, pdd3 = y_ddot[3], y_ddot[4], y_ddot[5]
    r0, r1, r2, r3 = out[0, 0], out[0, 1], out[0, 2], out[0, 3]
    rd0, rd1, rd2, rd3 = out[1, 0], out[1, 1], out[1, 2], out[1, 3]
    rdd0, rdd1, rdd2, rdd3 = out[2, 0], out[2, 1], out[2, 2], out[2, 3]
    row0, row1, row2 = out[0], out[1], out[2]
    _pure_mul(p1, p2, p3, r0, r1, r2, r3, row0, 4, 1.0)
    _pure_mul(pd1, pd2, pd3, r0, r1, r2, r3, row1, 4, 1.0)
    _pure_mul(p1, p2, p3, rd0, rd1, rd2, rd3, row1, 4, 1.0)
    _pure_mul(pdd1, pdd2, pdd3, r0, r1, r2, r3, row2, 4, 1.0)
    _pure_mul(pd1, pd2, pd3, rd0, rd1, rd2, rd3, row2, 4, 2.0)
    _pure_mul(p1, p2, p3, rdd0, rdd1, rdd2, rdd3, row2, 4, 1.0)
    return out


@kernel
def rotate_wrench(q, w):
    """``[r f r*; r m r*]`` for the unit quaternion q = vec4 r and w = [f; m] (shape (6,))."""
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    out = np.empty(6)
    for k in (0, 3):
        vx, vy, vz = w[k], w[k + 1], w[k + 2]
        cx, cy, cz = qy * vz - qz * vy, qz * vx - qx * vz, qx * vy - qy * vx
        out[k] = vx + 2.0 * (qw * cx + qy * cz - qz * cy)
        out[k + 1] = vy + 2.0 * (qw * cy + qz * cx - qx * cz)
        out[k + 2] = vz + 2.0 * (qw * cz + qx * cy - qy * cx)
    return out


@kernel
def gamma_log(y, wrench_c):
    """``Γ_log = G_logᵀ(exp y) ς`` (eq. 17), as :func:`dqadmittance.admittance._gamma_log`."""
    a, b, c = y[0], y[1], y[2]
    s = math.sqrt(a * a + b * b + c * c)
    big_theta, f, _ = theta_functions(s)
    w, x1, x2, x3 = math.cos(s), big_theta * a, big_theta * b, big_theta * c
    m1, m2, m3 = wrench_c[3], wrench_c[4], wrench_c[5]
    v0 = -m1 * x1 - m2 * x2 - m3 * x3
    v1 = m1 * w + m2 * x3 - m3 * x2
    v2 = -m1 * x3 + m2 * w + m3 * x1
    v3 = m1 * x2 - m2 * x1 + m3 * w
    proj = f * (a * v1 + b * v2 + c * v3) - big_theta * v0
    out = np.empty(6)
    out[0] = 2.0 * (proj * a + big_theta * v1)
    out[1] = 2.0 * (proj * b + big_theta * v2)
    out[2] = 2.0 * (proj * c + big_theta * v3)
    out[3] = 2.0 * wrench_c[0]
    out[4] = 2.0 * wrench_c[1]
    out[5] = 2.0 * wrench_c[2]
    return out


_CONJ8 = np.array([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])


@kernel
def admittance_step(state, sign, x_d, x_d_dot, x_d_ddot, x_c_prev, r_eff, wrench, a_low, m_inv, ad, bd):
    """One outer-loop period.

    Args:
        state: ``[y; ẏ]`` (12,), updated in place to the next period.
        sign: σ = ±1 (see ``shortest_path``).
        x_d, x_d_dot, x_d_ddot: vec8 of x_d, ẋ_d, ẍ_d.
        x_c_prev: vec8 of the previous compliant pose (8,), overwritten with the new x_c.
        r_eff: vec4 of the effector's orientation P(x).
        wrench: ``[f; m]`` on the effector, effector frame (6,).
        a_low: rows 6..11 of the continuous system matrix (6, 12); m_inv = M_d⁻¹ (6, 6);
        ad (12, 12), bd (12, 6): the exact ZOH discretisation.

    Returns:
        (xc (3, 8): rows x_c, ẋ_c, ẍ_c; wrench_c (6,); y_old (12,): [y; ẏ] before the update).
    """
    # wrench in the compliant frame: r_c* r_eff
    rc_conj = np.empty(4)
    rc_conj[0] = x_c_prev[0]
    rc_conj[1] = -x_c_prev[1]
    rc_conj[2] = -x_c_prev[2]
    rc_conj[3] = -x_c_prev[3]
    rel = np.empty(4)
    _qmul(rc_conj, r_eff, rel, 0)
    wrench_c = rotate_wrench(rel, wrench)
    y = state[:6]
    y_dot = state[6:]
    gamma = gamma_log(y, wrench_c)
    y_ddot = mv(a_low, state) - mv(m_inv, gamma)
    xdc = exp_and_derivatives(y, y_dot, y_ddot)
    xc = np.empty((3, 8))
    conj = np.empty((3, 8))
    for r in range(3):
        for i in range(8):
            conj[r, i] = _CONJ8[i] * xdc[r, i]
        prod = _dq_mul(x_d, conj[r])
        for i in range(8):
            xc[r, i] = sign * prod[i]
    moving = False
    for i in range(8):
        if x_d_dot[i] != 0.0 or x_d_ddot[i] != 0.0:
            moving = True
    if moving:  # product rule with ẋ_d, ẍ_d
        t1 = _dq_mul(x_d_dot, conj[0])
        t2 = _dq_mul(x_d_ddot, conj[0])
        t3 = _dq_mul(x_d_dot, conj[1])
        for i in range(8):
            xc[1, i] += sign * t1[i]
            xc[2, i] += sign * (t2[i] + 2.0 * t3[i])
    y_old = state.copy()
    new = mv(ad, y_old) + mv(bd, gamma)
    state[:] = new
    x_c_prev[:] = xc[0]
    return xc, wrench_c, y_old
