"""Dual-quaternion helpers that dqrobotics lacks.

Conventions (as dqrobotics): ``vec8 = [w x y z | w' x' y' z']``; a unit DQ is
``x = r + ε ½ p r``; ``vec6(log x) = [θ; t]`` with ``θ = vec3(n φ/2)`` and ``t = vec3(p)/2``;
wrench ``ς = [f; m]``, twist ``[v; ω]``.  Everything else (``log``, ``exp``, ``Q4``, ``Q8``,
Hamilton operators) comes from dqrobotics.
"""

from __future__ import annotations

import numpy as np
from dqrobotics import DQ, Q4, P, D, conj, haminus4, hamiplus4, log, vec4, vec6, vec8

from .errors import InvalidInputError

__all__ = [
    "vec6_inv",
    "vec8_inv",
    "q4_log",
    "q8_log",
    "q8_dot",
    "q8_dot_log",
    "g_log",
    "rotate_wrench",
    "quat_to_matrix",
]

_SERIES_BELOW = 2e-2  # |θ| below which the small-angle series is used (error < 1e-13)
_QP = np.vstack([np.zeros((1, 3)), np.eye(3)])  # eq. 13
_IBAR = np.hstack([np.zeros((3, 1)), np.eye(3)])  # Ī = [0 I₃]


def _as_vector(value, size: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,):
        raise InvalidInputError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr}")
    return arr


def vec6_inv(v) -> DQ:
    """Inverse of vec6 (eq. 8): ``[b1..b6] -> î b1 + ĵ b2 + k̂ b3 + ε(î b4 + ĵ b5 + k̂ b6)``."""
    b = _as_vector(v, 6, "v")
    return DQ([0.0, b[0], b[1], b[2], 0.0, b[3], b[4], b[5]])


def vec8_inv(u) -> DQ:
    """Inverse of vec8 (eq. 7)."""
    return DQ(_as_vector(u, 8, "u"))


def _theta_functions(s: float) -> tuple[float, float, float]:
    """Return ``Θ(s) = sin s / s``, ``f(s) = (s cos s − sin s)/s³`` and ``f'(s)/s``.

    ``s = φ/2 = |θ|``.  ``f`` is both ``γ/s²`` (eq. 15) and ``Θ'(s)/s``, so every entry of Q4
    and its derivative is a smooth function of θ; below ``_SERIES_BELOW`` Taylor series are used.
    """
    if s < _SERIES_BELOW:
        s2 = s * s
        theta = 1.0 - s2 / 6.0 + s2 * s2 / 120.0 - s2**3 / 5040.0
        f = -1.0 / 3.0 + s2 / 30.0 - s2 * s2 / 840.0 + s2**3 / 45360.0
        fp_over_s = 1.0 / 15.0 - s2 / 210.0 + s2 * s2 / 7560.0 - s2**3 / 498960.0
        return theta, f, fp_over_s
    sn, cs = np.sin(s), np.cos(s)
    theta = sn / s
    f = (s * cs - sn) / s**3
    fp_over_s = (3.0 * sn - 3.0 * s * cs - s * s * sn) / s**5
    return theta, f, fp_over_s


def q4_log(theta_vec: np.ndarray) -> np.ndarray:
    """Q4 (eq. 14) as a function of ``θ = vec3(nφ/2)``: ``vec4 ṙ = Q4 θ̇``. Shape (4, 3).

    Equal to dqrobotics' ``Q4(r)`` for ``r = exp(θ)``, and safe at ``φ = 0``.
    """
    s = float(np.linalg.norm(theta_vec))
    big_theta, f, _ = _theta_functions(s)
    out = np.empty((4, 3))
    out[0] = -big_theta * theta_vec
    out[1:] = f * np.outer(theta_vec, theta_vec) + big_theta * np.eye(3)
    return out


def _q4_log_dot(theta_vec: np.ndarray, theta_dot: np.ndarray) -> np.ndarray:
    """Time derivative of :func:`q4_log` along ``θ̇`` (eq. after 3.1, small-angle safe)."""
    s = float(np.linalg.norm(theta_vec))
    big_theta, f, fp_over_s = _theta_functions(s)
    proj = float(theta_vec @ theta_dot)  # s ṡ
    big_theta_dot = f * proj  # Θ'(s) ṡ = (Θ'/s)(s ṡ)
    f_dot = fp_over_s * proj
    out = np.empty((4, 3))
    out[0] = -big_theta_dot * theta_vec - big_theta * theta_dot
    outer = np.outer(theta_vec, theta_dot)
    out[1:] = f_dot * np.outer(theta_vec, theta_vec) + f * (outer + outer.T) + big_theta_dot * np.eye(3)
    return out


def _rotation_from_log(theta_vec: np.ndarray) -> np.ndarray:
    s = float(np.linalg.norm(theta_vec))
    big_theta, _, _ = _theta_functions(s)
    return np.concatenate(([np.cos(s)], big_theta * theta_vec))


def _hp4(v: np.ndarray) -> np.ndarray:
    w, a, b, c = v
    return np.array([[w, -a, -b, -c], [a, w, -c, b], [b, c, w, -a], [c, -b, a, w]])


def _hm4(v: np.ndarray) -> np.ndarray:
    w, a, b, c = v
    return np.array([[w, -a, -b, -c], [a, w, c, -b], [b, -c, w, a], [c, b, -a, w]])


def q8_log(y: np.ndarray) -> np.ndarray:
    """Q8 (eq. 12) at ``x = exp(vec6⁻¹ y)``, from y directly: ``vec8 ẋ = Q8 ẏ``. Shape (8, 6)."""
    theta_vec, t = y[:3], y[3:]
    r = _rotation_from_log(theta_vec)
    q4 = q4_log(theta_vec)
    p = np.concatenate(([0.0], 2.0 * t))
    out = np.zeros((8, 6))
    out[:4, :3] = q4
    out[4:, :3] = 0.5 * _hp4(p) @ q4
    out[4:, 3:] = _hm4(r) @ _QP
    return out


def q8_dot_log(y: np.ndarray, y_dot: np.ndarray) -> np.ndarray:
    """Time derivative of Q8 (Section 3.1) given ``y = vec6 log x`` and ``ẏ``. Shape (8, 6).

    Lower-right block ``H⁻₄(ṙ) Q_p`` (the reading notes); safe at and near ``φ = 0``.
    """
    theta_vec, t = y[:3], y[3:]
    theta_dot, t_dot = y_dot[:3], y_dot[3:]
    q4 = q4_log(theta_vec)
    q4d = _q4_log_dot(theta_vec, theta_dot)
    r_dot = q4 @ theta_dot
    p = np.concatenate(([0.0], 2.0 * t))
    p_dot = np.concatenate(([0.0], 2.0 * t_dot))
    out = np.zeros((8, 6))
    out[:4, :3] = q4d
    out[4:, :3] = 0.5 * (_hp4(p_dot) @ q4 + _hp4(p) @ q4d)
    out[4:, 3:] = _hm4(r_dot) @ _QP
    return out


def _y_and_ydot(x: DQ, x_dot) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(x, DQ):
        raise InvalidInputError(f"x must be a dqrobotics DQ, got {type(x).__name__}")
    xv = vec8(x)
    if not np.all(np.isfinite(xv)) or abs(np.linalg.norm(xv[:4]) - 1.0) > 1e-9:
        raise InvalidInputError(f"x must be a finite unit dual quaternion, got {xv}")
    xd = _as_vector(vec8(x_dot) if isinstance(x_dot, DQ) else x_dot, 8, "x_dot")
    y = vec6(log(x))
    q8 = q8_log(y)
    y_dot, *_ = np.linalg.lstsq(q8, xd, rcond=None)
    return y, y_dot


def q8_dot(x: DQ, x_dot) -> np.ndarray:
    """Time derivative of dqrobotics' ``Q8(x)`` along ``ẋ`` (eq. after 3.1). Shape (8, 6).

    Args:
        x: unit dual quaternion.
        x_dot: its time derivative, a DQ or ``vec8`` (shape (8,)); it must be tangent to the
            unit DQ group at x (it is recovered as ``ẏ = Q8⁺ vec8 ẋ``).

    Safe at and near ``φ = 0``; accurate up to ``φ → 2π`` where the logarithm itself is
    singular.
    """
    y, y_dot = _y_and_ydot(x, x_dot)
    return q8_dot_log(y, y_dot)


def g_log(x: DQ) -> np.ndarray:
    """G_log (after eq. 17): ``[v; ω] = G_log(x) ẏ`` with ``y = vec6 log x``. Shape (6, 6).

    ``G_log = [[0₃, 2 I₃], [2 Ī H⁻₄(r*) Q₄(r), 0₃]]`` (reading notes), so ``v = ṗ`` and
    ``ω = 2 vec3(ṙ r*)``; the log-space generalised wrench is ``Γ_log = G_logᵀ ς`` (eq. 17).
    """
    if not isinstance(x, DQ):
        raise InvalidInputError(f"x must be a dqrobotics DQ, got {type(x).__name__}")
    return g_log_from_log(vec6(log(x)))


def g_log_from_log(y: np.ndarray) -> np.ndarray:
    """:func:`g_log` evaluated from ``y = vec6 log x`` (no logarithm taken; hot path)."""
    theta_vec = y[:3]
    r = _rotation_from_log(theta_vec)
    r_conj = r * np.array([1.0, -1.0, -1.0, -1.0])
    out = np.zeros((6, 6))
    out[:3, 3:] = 2.0 * np.eye(3)
    out[3:, :3] = 2.0 * _IBAR @ _hm4(r_conj) @ q4_log(theta_vec)
    return out


def quat_to_matrix(r) -> np.ndarray:
    """Rotation matrix (3×3) of a unit quaternion given as DQ or ``vec4`` ``[w x y z]``."""
    w, a, b, c = vec4(r) if isinstance(r, DQ) else _as_vector(r, 4, "r")
    return np.array(
        [
            [1 - 2 * (b * b + c * c), 2 * (a * b - w * c), 2 * (a * c + w * b)],
            [2 * (a * b + w * c), 1 - 2 * (a * a + c * c), 2 * (b * c - w * a)],
            [2 * (a * c - w * b), 2 * (b * c + w * a), 1 - 2 * (a * a + b * b)],
        ]
    )


def rotate_wrench(r, wrench) -> np.ndarray:
    """Rotate a wrench ``[f; m]`` by the unit quaternion r: ``[vec3(r f r*); vec3(r m r*)]``.

    The paper's ``ς^c = vec6(r_eff^c (vec6⁻¹ ς^eff) r_eff^c*)`` (eq. after 18) with
    ``r = r_eff^c = r_c* r_eff``.  Shape (6,).
    """
    w = _as_vector(wrench, 6, "wrench")
    rot = quat_to_matrix(r)
    return np.concatenate((rot @ w[:3], rot @ w[3:]))
