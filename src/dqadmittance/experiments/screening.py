"""Kinematic screen of a campaign pair: can the compliant reference be followed at all?

The paper draws q_d ~ N(q0, 0.5²) and rejects draws outside the joint limits. Measured here:
some draws lie inside the limits, yet the straight log-space path that the outer loop
generates from x(0) to x_d can only be followed by the pseudoinverse resolution (which all
three inner loops share, none controls the null space) through a kinematic singularity —
the trial then diverges for every controller alike within the first second (pairs
s1-d04 and s2-d00 of the default seed: σ₆(J) → 0, joint speeds beyond 5× their limits).
Such a pair measures nothing about the inner loops.

The screen integrates, kinematically and without any controller, the closed-loop
resolved-rate tracking of that reference, ``q̇ = J⁺ (ẋ_c − k (x − x_c))``, and rejects the draw
if the 6th singular value of the pose Jacobian falls below ``sigma_min`` or the path leaves the
joint limits. It uses only the robot's kinematics and the outer loop, so it is the same for
every controller (common random numbers are kept).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dqrobotics import P, vec8

from ..admittance import Admittance
from ..controllers.base import pinv


@dataclass(frozen=True)
class ScreenResult:
    ok: bool
    min_sigma6: float
    reason: str


def kinematic_screen(
    robot,
    q0: np.ndarray,
    q_d: np.ndarray,
    *,
    M_d=1.5,
    B_d=300.0,
    K_d=100.0,
    horizon: float = 12.0,
    Ts: float = 0.02,
    gain: float = 20.0,
    sigma_min: float = 0.02,
) -> ScreenResult:
    """Follow the free-motion compliant reference from x(q0) to x(q_d) kinematically.

    Args:
        robot: :class:`dqadmittance.model.RobotModel`.
        q0, q_d: initial and desired joint angles [rad].
        M_d, B_d, K_d: the outer loop's impedance (the reference's shape).
        horizon: simulated time [s] (the outer loop's slow pole is −0.33 1/s: 12 s covers 98 % of
            the path; the measured failures all happen within the first second).
        Ts: integration step [s]. gain: closed-loop IK gain [1/s] (gain·Ts = 0.4).
            Measured on the default seed: horizon 25 s / Ts 0.01 s flags the same 4 of 30 pairs.
        sigma_min: reject below this 6th singular value of J.
    """
    kin = robot.kinematics
    x_d = kin.fkm(q_d)
    adm = Admittance(M_d=M_d, B_d=B_d, K_d=K_d, Ts=Ts)
    adm.reset(x_d, kin.fkm(q0))
    q = np.asarray(q0, dtype=float).copy()
    zero8, zero6 = np.zeros(8), np.zeros(6)
    worst = np.inf
    for _ in range(int(round(horizon / Ts))):
        x = kin.fkm(q)
        ref = adm.step(x_d, zero8, zero8, zero6, P(x))
        J = kin.pose_jacobian(q)
        s6 = np.linalg.svd(J, compute_uv=False)[5]
        worst = min(worst, float(s6))
        if s6 < sigma_min:
            return ScreenResult(False, worst, f"the reference path meets a kinematic singularity (sigma6 = {s6:.2g} < {sigma_min})")
        q = q + Ts * (pinv(J) @ (ref.x_c_dot - gain * (vec8(x) - ref.x_c_vec)))
        if np.any(q < robot.q_min) or np.any(q > robot.q_max):
            return ScreenResult(False, worst, "the reference path leaves the joint limits")
    return ScreenResult(True, worst, "")
