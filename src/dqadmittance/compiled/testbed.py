"""Compiled (Numba) per-step helpers of the simulated testbed: the F/T reading of
:class:`~dqadmittance.sim.mujoco_plant.MujocoPlant` and the checks of
:class:`~dqadmittance.sim.safety.Safety` — a handful of 3- to 7-element operations each, which
cost more as separate NumPy calls than as one compiled one.
"""

from __future__ import annotations

import math

import numpy as np
from . import kernel
from . import native


@kernel
def ft_wrench(xmat, sensordata, fa, ta, tool_weight, c):
    """Wrench of the environment on the effector, sensor frame, the tool's weight removed:
    ``ς = −[f_s; τ_s] − [Rᵀ m_tool g; c × Rᵀ m_tool g]`` with the tool's CoM at ``(0, 0, c)``.

    Args:
        xmat: the sensor site's rotation, row-major (9,) (MuJoCo ``site_xmat`` row).
        sensordata: MuJoCo's sensor array; fa, ta: addresses of the force and torque sensors.
        tool_weight: m_tool g in the world frame (3,) [N]; c: CoM height on the flange z [m].
    """
    f0 = xmat[0] * tool_weight[0] + xmat[3] * tool_weight[1] + xmat[6] * tool_weight[2]
    f1 = xmat[1] * tool_weight[0] + xmat[4] * tool_weight[1] + xmat[7] * tool_weight[2]
    f2 = xmat[2] * tool_weight[0] + xmat[5] * tool_weight[1] + xmat[8] * tool_weight[2]
    w = np.empty(6)
    w[0] = -sensordata[fa] - f0
    w[1] = -sensordata[fa + 1] - f1
    w[2] = -sensordata[fa + 2] - f2
    # c × f = c (−f_y, f_x, 0)
    w[3] = -sensordata[ta] + c * f1
    w[4] = -sensordata[ta + 1] - c * f0
    w[5] = -sensordata[ta + 2]
    return w


def saturate(tau, tau_max, per_joint):
    """(τ clipped to ±τ_max (new array), any clipped, τ finite); ``per_joint`` (int64) counts
    the clipped joints in place. A non-finite τ is returned unclipped and counts nothing. The
    C++ core's ``dqa::saturate`` (the one the fused step uses)."""
    return native().saturate(tau, tau_max, per_joint)


@kernel
def monitor(q, dq, inv_qd_max, q_min, q_max, margin):
    """(state finite, max |q̇ᵢ|/q̇_max,i, its joint, any joint within ``margin`` of a limit)."""
    finite = True
    ratio, worst, at_limit = 0.0, 0, False
    for i in range(q.shape[0]):
        if not (math.isfinite(q[i]) and math.isfinite(dq[i])):
            finite = False
            continue
        r = abs(dq[i]) * inv_qd_max[i]
        if r > ratio:
            ratio, worst = r, i
        if q[i] <= q_min[i] + margin or q[i] >= q_max[i] - margin:
            at_limit = True
    return finite, ratio, worst, at_limit


@kernel
def read_sensors(qpos, n, enc_noise, enc_res, xmat, sensordata, fa, ta, tool_weight, c, bias, ft_std, normals, alpha, w_filt, filt_started):
    """One reading of the encoders and the F/T sensor (see
    :meth:`~dqadmittance.sim.mujoco_plant.MujocoPlant.measure`).

    ``normals`` holds the standard normal draws of this reading: the first n for the encoders
    (if ``enc_noise > 0``), the next 6 for the F/T sensor (if any ``ft_std > 0``). The F/T
    low-pass state ``w_filt`` (6,) is updated in place when ``alpha > 0``.

    Returns:
        (q (n,) [rad], the F/T reading (6,), the noise-free, unfiltered wrench (6,)).
    """
    q = qpos[:n].copy()
    k = 0
    if enc_noise > 0.0:
        for i in range(n):
            q[i] += enc_noise * normals[i]
        k = n
    if enc_res > 0.0:
        for i in range(n):
            q[i] = enc_res * np.rint(q[i] / enc_res)
    w_true = ft_wrench(xmat, sensordata, fa, ta, tool_weight, c)
    w = w_true + bias
    noisy = False
    for i in range(6):
        if ft_std[i] > 0.0:
            noisy = True
    if noisy:
        for i in range(6):
            w[i] += ft_std[i] * normals[k + i]
    if alpha > 0.0:
        if filt_started:
            for i in range(6):
                w[i] = alpha * w_filt[i] + (1.0 - alpha) * w[i]
        w_filt[:] = w
    return q, w, w_true


@kernel
def backward_difference(q, q_prev, dq_prev, ddq_prev, inv_ts, alpha):
    """(q̇, q̈) by backward differences, optionally through the first-order low-pass of
    :class:`~dqadmittance.sim.estimator.BackwardDifference` (``alpha = exp(−2π f_c Ts)``, 0: none)."""
    dq = dq_prev.copy()
    ddq = ddq_prev.copy()
    backward_difference_step(q, q_prev.copy(), dq, ddq, inv_ts, alpha)
    return dq, ddq


@kernel
def backward_difference_step(q, q_prev, dq, ddq, inv_ts, alpha):
    """:func:`backward_difference` in place: ``dq``, ``ddq`` (the previous values on entry)
    become the new ones and ``q_prev`` becomes ``q`` (no arrays allocated or returned)."""
    for i in range(q.shape[0]):
        v = (q[i] - q_prev[i]) * inv_ts
        if alpha > 0.0:
            v = alpha * dq[i] + (1.0 - alpha) * v
            ddq[i] = alpha * ddq[i] + (1.0 - alpha) * (v - dq[i]) * inv_ts
        else:
            ddq[i] = (v - dq[i]) * inv_ts
        dq[i] = v
        q_prev[i] = q[i]


@kernel
def clip_finite(tau, tau_max):
    """(τ clipped to ±τ_max (new array), τ finite) — the plant's own motor limit."""
    n = tau.shape[0]
    out = np.empty(n)
    for i in range(n):
        v = tau[i]
        if not math.isfinite(v):
            return out, False
        hi = tau_max[i]
        out[i] = hi if v > hi else (-hi if v < -hi else v)
    return out, True


# -- sensor fault injection and plausibility checks (SensorGuard of dqadmittance.sim.safety) --

#: fault kinds (column 0 of the fault table of :func:`guard_readings`)
FAULT_FT_SPIKE, FAULT_FT_DROPOUT, FAULT_FT_BIAS_STEP, FAULT_ENCODER_GLITCH, FAULT_ENCODER_FREEZE = 0, 1, 2, 3, 4
#: result bits of :func:`guard_readings`
ENC_HELD, FT_HELD, ENC_FAULT, FT_FAULT, INJECTED = 1, 2, 4, 8, 16
#: why a channel is implausible (``info``)
WHY_NONFINITE, WHY_RANGE, WHY_JUMP = 1, 2, 3


@kernel
def _check_channels(at, size, seen_at, lim, hold_max, good, held, out, info, io):
    """Check one sensor's channels ``out[at:at + size]`` in place (see :func:`guard_readings`);
    returns (any channel held, the sensor failed)."""
    seen = held[seen_at] != 0
    any_held, fault, recorded = False, False, False
    for c in range(size):
        i = at + c
        v = out[i]
        why = 0
        if not math.isfinite(v):
            why = WHY_NONFINITE
        elif v < lim[0, i] or v > lim[1, i]:
            why = WHY_RANGE
        elif seen and abs(v - good[i]) > (held[i] + 1) * lim[2, i] + lim[3, i]:
            why = WHY_JUMP
        if why == 0:
            held[i] = 0
            good[i] = v
            continue
        stop = (not seen) or held[i] >= hold_max
        if not recorded or (stop and not fault):  # the first implausible channel, or the one that stops
            info[io] = c
            info[io + 1] = v
            info[io + 2] = why
            info[io + 3] = held[i]
            recorded = True
        if stop:
            fault = True
        else:
            held[i] += 1
            out[i] = good[i]
            any_held = True
    held[seen_at] = 1
    return any_held, fault


@kernel
def guard_readings(q, w, k, faults, frozen, lim, hold_max, good, held, info, out):
    """Inject the scheduled faults into reading k, then check it channel by channel.

    Args:
        q (n,), w (6,): the readings of the encoders [rad] and the F/T sensor [N, N m].
        k: the control step.
        faults: (m, 5) table ``[kind, k_start, k_end, channel (−1: all), magnitude]``, active
            for ``k_start ≤ k < k_end``; ``frozen`` (m, n): the values a freeze holds (set at
            its k_start).
        lim (4, n + 6): per channel (the encoders, then the F/T channels), rows lower bound,
            upper bound, change per period, margin [rad; N, N m].
        hold_max: consecutive implausible readings a channel may be held for.
        good (n + 6): last plausible value per channel (updated in place).
        held (n + 6 + 2): consecutive held count per channel, then one flag per sensor "has a
            good value" (updated in place).
        info (8): written for the first implausible channel of each sensor (or the one that
            ends the trial): ``[channel, value, why, held before]`` for the encoders, then F/T.
        out (n + 6): the readings passed on (faulted, held where implausible): q, then w.

    A channel is implausible if its value is non-finite, outside ``[lower, upper]``, or differs
    from its last good value by more than ``(held + 1) × per-period + margin`` (the sensor's
    physical rate; the bound grows while the channel is held). It is replaced by its last good
    value, for at most ``hold_max`` consecutive readings; beyond, or with no good value yet
    (the first reading), the sensor has failed.

    Returns:
        bits: ENC_HELD, FT_HELD, ENC_FAULT, FT_FAULT, INJECTED (any fault active at k).
    """
    n = q.shape[0]
    code = 0
    for i in range(n):
        out[i] = q[i]
    for i in range(6):
        out[n + i] = w[i]
    for f in range(faults.shape[0]):
        if k < faults[f, 1] or k >= faults[f, 2]:
            continue
        code |= INJECTED
        kind = int(faults[f, 0])
        ch = int(faults[f, 3])
        mag = faults[f, 4]
        if kind == FAULT_ENCODER_GLITCH or kind == FAULT_ENCODER_FREEZE:
            lo, hi = (0, n) if ch < 0 else (ch, ch + 1)
            for i in range(lo, hi):
                if kind == FAULT_ENCODER_GLITCH:
                    out[i] += mag
                else:
                    if k == faults[f, 1]:
                        frozen[f, i] = out[i]
                    out[i] = frozen[f, i]
        else:
            lo, hi = (0, 6) if ch < 0 else (ch, ch + 1)
            for i in range(lo, hi):
                if kind == FAULT_FT_DROPOUT:
                    out[n + i] = np.nan
                else:
                    out[n + i] += mag
    for i in range(8):
        info[i] = 0.0
    h, fault = _check_channels(0, n, n + 6, lim, hold_max, good, held, out, info, 0)
    if h:
        code |= ENC_HELD
    if fault:
        code |= ENC_FAULT
    h, fault = _check_channels(n, 6, n + 7, lim, hold_max, good, held, out, info, 4)
    if h:
        code |= FT_HELD
    if fault:
        code |= FT_FAULT
    return code
