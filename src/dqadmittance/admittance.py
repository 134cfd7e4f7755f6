"""The outer loop: dual-quaternion-log admittance (eq. 18, Section 3.1).

State ``y = vec6(log x_dc)`` with ``x_dc = x_c* x_d`` and ``ẏ``; the imposed apparent impedance
is ``M_d ÿ + B_d ẏ + K_d y = −Γ_log^c`` with ``Γ_log^c = G_logᵀ(x_dc) ς^c`` (eq. 17) and ``ς^c``
the measured wrench rotated from the effector into the compliant frame.  The linear part is
integrated exactly over each control period (zero-order hold on Γ), so the discrete poles are
``exp(s Ts)`` of the roots of ``M_d s² + B_d s + K_d``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from dqrobotics import DQ, P, conj, exp, haminus8, hamiplus8, log, vec4, vec6, vec8

from . import dq as dqh
from .errors import InvalidInputError, NonFiniteError

_CONJ8 = np.array([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])

PAPER_M_D = 1.5
PAPER_B_D = 300.0
PAPER_K_D = 100.0


def spd_matrix(value, n: int, name: str) -> np.ndarray:
    """Validate a gain: scalar (× I), diagonal (n,) or full (n, n) symmetric positive definite."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(n)
    elif arr.shape == (n,):
        arr = np.diag(arr)
    if arr.shape != (n, n):
        raise InvalidInputError(f"{name} must be a scalar, shape ({n},) or ({n}, {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr}")
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * max(1.0, np.abs(arr).max())):
        raise InvalidInputError(f"{name} must be symmetric")
    if np.linalg.eigvalsh(0.5 * (arr + arr.T)).min() <= 0:
        raise InvalidInputError(f"{name} must be positive definite (eigenvalues {np.linalg.eigvalsh(arr)})")
    return 0.5 * (arr + arr.T)


@dataclass(frozen=True)
class CompliantReference:
    """The outer loop's output at one control instant (base frame).

    Attributes:
        x_c: compliant pose, unit DQ.  x_c_vec, x_c_dot, x_c_ddot: ``vec8`` of x_c, ẋ_c, ẍ_c, shape (8,).
        y, y_dot: ``vec6 log(x_c* x_d)`` and its rate, shape (6,).
        wrench_c: the measured wrench in the compliant frame ``[f; m]``, shape (6,).
    """

    x_c: DQ
    x_c_vec: np.ndarray
    x_c_dot: np.ndarray
    x_c_ddot: np.ndarray
    y: np.ndarray
    y_dot: np.ndarray
    wrench_c: np.ndarray


class Admittance:
    """Dual-quaternion-log admittance controller (eq. 18).

    Args:
        M_d, B_d, K_d: apparent inertia, damping, stiffness, 6×6 SPD (scalar → × I₆; shape (6,)
            → diagonal). Defaults: the paper's 1.5 I, 300 I, 100 I. Units: the log coordinates
            ``y = [θ; t]`` are [rad] (half the rotation angle) and [m] (half the translation).
        Ts: control period [s].
        shortest_path: if True, the initial displacement is taken from the representative of
            ``x_c* x_d`` with non-negative real rotation part, removing the unwinding the paper
            admits to (Section 6). Default False (the paper).
    """

    def __init__(self, M_d=PAPER_M_D, B_d=PAPER_B_D, K_d=PAPER_K_D, Ts: float = 0.005, shortest_path: bool = False):
        self.M_d = spd_matrix(M_d, 6, "M_d")
        self.B_d = spd_matrix(B_d, 6, "B_d")
        self.K_d = spd_matrix(K_d, 6, "K_d")
        if not (np.isfinite(Ts) and Ts > 0):
            raise InvalidInputError(f"Ts must be a positive finite time in s, got {Ts}")
        self.Ts = float(Ts)
        self.shortest_path = bool(shortest_path)
        m_inv = np.linalg.inv(self.M_d)
        a = np.zeros((12, 12))
        a[:6, 6:] = np.eye(6)
        a[6:, :6] = -m_inv @ self.K_d
        a[6:, 6:] = -m_inv @ self.B_d
        b = np.zeros((12, 6))
        b[6:] = -m_inv
        # exact zero-order-hold discretisation of [y; ẏ]' = A [y; ẏ] + B Γ
        big = np.zeros((18, 18))
        big[:12, :12] = a * self.Ts
        big[:12, 12:] = b * self.Ts
        e = scipy.linalg.expm(big)
        self._ad, self._bd = e[:12, :12], e[:12, 12:]
        self._m_inv = m_inv
        self._a = a
        self.y = np.zeros(6)
        self.y_dot = np.zeros(6)
        self._x_c = DQ([1.0, 0, 0, 0, 0, 0, 0, 0])
        self._sign = 1.0

    def reset(self, x_d: DQ, x_c0: DQ) -> None:
        """Start from ``x_c(0) = x_c0`` at rest (``ẏ = 0``): ``y = vec6 log(x_c0* x_d)``."""
        x_dc = conj(x_c0) * x_d
        self._sign = 1.0
        if self.shortest_path and vec4(P(x_dc))[0] < 0:
            # −x_dc is the same displacement the short way round; x_c = −x_d x_dc* keeps
            # x_c(0) = x_c0 (same DQ sign as the robot's pose) and ends at −x_d (= pose x_d)
            x_dc = -1.0 * x_dc
            self._sign = -1.0
        self.y = vec6(log(x_dc)).copy()
        self.y_dot = np.zeros(6)
        self._x_c = x_c0

    def step(self, x_d: DQ, x_d_dot, x_d_ddot, wrench_eff, r_eff: DQ) -> CompliantReference:
        """One control period: returns x_c, ẋ_c, ẍ_c now and advances y, ẏ by Ts.

        Args:
            x_d: desired pose (unit DQ). x_d_dot, x_d_ddot: ``vec8`` of ẋ_d, ẍ_d, shape (8,).
            wrench_eff: wrench ``[f; m]`` applied by the environment, effector frame, shape (6,).
            r_eff: orientation of the effector (unit quaternion) in the base frame.
        """
        w = np.asarray(wrench_eff, dtype=float)
        if w.shape != (6,):
            raise InvalidInputError(f"wrench_eff must have shape (6,), got {w.shape}")
        if not np.isfinite(w).all():
            raise NonFiniteError("wrench", w)
        y, y_dot = self.y, self.y_dot
        # wrench in the compliant frame: r_eff^c = r_c* r_eff (eq. after 18)
        r_c = P(self._x_c)
        wrench_c = dqh.rotate_wrench(conj(r_c) * r_eff, w)
        gamma = dqh.g_log_from_log(y).T @ wrench_c
        y_ddot = self._m_inv @ (-self.B_d @ y_dot - self.K_d @ y - gamma)
        # x_dc and derivatives (eq. 11 and its derivative)
        x_dc = exp(dqh.vec6_inv(y))
        q8 = dqh.q8_log(y)
        x_dc_dot = q8 @ y_dot
        x_dc_ddot = dqh.q8_dot_log(y, y_dot) @ y_dot + q8 @ y_ddot
        # x_c = x_d x_dc*, and the product rule (Section 3.1)
        xdc_conj = vec8(conj(x_dc))
        hp_xd = self._sign * hamiplus8(x_d)
        x_c_vec = hp_xd @ xdc_conj
        x_d_dot = np.asarray(x_d_dot, dtype=float)
        x_d_ddot = np.asarray(x_d_ddot, dtype=float)
        hm_xdc = haminus8(DQ(xdc_conj))
        dconj = _CONJ8 * x_dc_dot
        ddconj = _CONJ8 * x_dc_ddot
        x_c_dot = self._sign * (hm_xdc @ x_d_dot) + hp_xd @ dconj
        x_c_ddot = self._sign * (hm_xdc @ x_d_ddot) + 2.0 * self._sign * (hamiplus8(DQ(x_d_dot)) @ dconj) + hp_xd @ ddconj
        x_c = DQ(x_c_vec)
        ref = CompliantReference(x_c, x_c_vec, x_c_dot, x_c_ddot, y.copy(), y_dot.copy(), wrench_c)
        # advance the state exactly over Ts with Γ held
        state = self._ad @ np.concatenate((y, y_dot)) + self._bd @ gamma
        self.y, self.y_dot = state[:6], state[6:]
        self._x_c = x_c
        return ref

    @property
    def continuous_poles(self) -> np.ndarray:
        """Eigenvalues of the continuous linear dynamics (roots of ``det(M_d s² + B_d s + K_d)``)."""
        return np.linalg.eigvals(self._a)
