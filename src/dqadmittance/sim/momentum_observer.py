"""The generalized-momentum observer of the external joint torque, and the effector wrench it
implies (issue 21): the wrench input of an arm with no wrist F/T sensor (the Franka, most
research arms), estimated from its joint torques.

References: A. De Luca, R. Mattone, "Sensorless robot collision detection and hybrid
force/motion control", ICRA 2005; S. Haddadin, A. De Luca, A. Albu-Schäffer, "Robot collisions:
a survey on detection, isolation, and identification", IEEE T-RO 33(6), 2017.

Continuous law, p = M q̇ the generalized momentum:

    r = K_O (p(t) − p(0) − ∫₀ᵗ (τ + Cᵀq̇ − g + r) ds),   so   ṙ = K_O (τ_ext − r)

(from ṗ = τ + Cᵀq̇ − g + τ_ext, since Ṁ = C + Cᵀ): a first-order filtered τ_ext with no q̈ and
no M⁻¹. As implemented, per control period Ts (k = 0 the first sample):

    k = 0:  p₀ = M₀ q̇₀,  I₀ = 0,  r₀ = 0
    k ≥ 1:  τ_f = F_v ⊙ q̇_k + F_c ⊙ tanh(q̇_k / v_c)          (the friction model; none by default)
            I_k = I_{k−1} + Ts (τ_k − τ_f + C_kᵀ q̇_k − g_k + r_{k−1})
            r_k = K_d (M_k q̇_k − p₀ − I_k),    K_d = (1 − e^{−K_O Ts}) / Ts

τ_k is the measured joint torque over the period that ends at sample k. With the momentum
balance over one period this is r_k = r_{k−1} + (1 − e^{−K_O Ts}) (τ_ext − r_{k−1}): the
continuous lag e^{−K_O t} sampled exactly (K_d → K_O as Ts → 0). A bias taken at rest
(:meth:`MomentumObserver.take_bias`) is subtracted from the output only: r_out = r_k − r_bias.

The wrench ``[f; m]`` on the effector [N, N m] — the effector frame, m about its origin: the
frame of the F/T sensor's reading and of the admittance's input (the admittance rotates it into
the compliant frame by r_c* r_eff, ``admittance._rotate_wrench``) — from τ_ext = Jᵀ [f; m], J the
6×n Jacobian of the effector twist ``[v; ω]`` in the effector frame (:func:`effector_jacobian`,
Pinocchio's LOCAL frame Jacobian), by the damped least-squares (singularity-robust) inverse of
Jᵀ through one SVD J = Σ σ_k u_k v_kᵀ:

    [f; m] = Σ_{σ_k > rcond σ₁} σ_k / (σ_k² + λ²) u_k (v_kᵀ r_out),
    λ² = (1 − (σ_min/ε)²) λ_max²  for σ_min < ε, else 0     (controllers.base.dls_damping)

σ_min the min(6, n)-th singular value; defaults ε = λ_max = 0.05 (J's singular values are in m
and 1 for the translation and rotation rows): away from a singularity the exact least-squares
wrench (J⁺ᵀ r), near one damped.

Two implementations, tested equal: this module's NumPy reference (``backend="numpy"``) and the
compiled core's ``dqa::MomentumObserver`` (``cpp/include/dqadmittance/observer.hpp``,
``backend="compiled"``, the default), which allocates nothing per sample.
"""

from __future__ import annotations

import math

import numpy as np

from ..controllers.base import dls_damping
from ..errors import InvalidInputError

DEFAULT_GAIN = 50.0  # K_O [1/s]
DEFAULT_DLS_EPSILON = 0.05
DEFAULT_DLS_LAMBDA_MAX = 0.05
DEFAULT_FRICTION_VELOCITY = 0.01  # v_c [rad/s]
RCOND = 1e-10
TASK_RANK = 6


def effector_jacobian(robot, q) -> np.ndarray:
    """The 6×n Jacobian of the effector twist ``[v; ω]`` in the effector frame at q [rad]
    (Pinocchio's LOCAL frame Jacobian of ``robot.effector_frame_id``): τ = Jᵀ [f; m] for a wrench
    ``[f; m]`` on the effector in its own frame, m about its origin. A new array."""
    import pinocchio as pin

    model, data = robot.pin_model, robot.pin_data
    q = np.asarray(q, dtype=float)
    return pin.computeFrameJacobian(model, data, q, robot.effector_frame_id, pin.LOCAL).copy()


class MomentumObserver:
    """The generalized-momentum observer (module docstring) of an n-joint arm.

    Args:
        n: number of joints.
        Ts: control period [s] > 0.
        gain: K_O, the observer's bandwidth [1/s] > 0 (default 50).
        friction_viscous: F_v per joint [N m s/rad] ≥ 0, or None (no viscous model).
        friction_coulomb: F_c per joint [N m] ≥ 0, or None (no Coulomb model).
        friction_velocity: v_c of the Coulomb model's tanh(q̇/v_c) [rad/s] > 0 (default 0.01).
        dls_epsilon, dls_lambda_max: ε and λ_max of the wrench's damping (≥ 0; defaults 0.05).
        backend: ``"compiled"`` (the C++ core, default) or ``"numpy"`` (this reference).
    """

    def __init__(
        self, n: int, Ts: float, gain: float = DEFAULT_GAIN, *, friction_viscous=None, friction_coulomb=None,
        friction_velocity: float = DEFAULT_FRICTION_VELOCITY, dls_epsilon: float = DEFAULT_DLS_EPSILON,
        dls_lambda_max: float = DEFAULT_DLS_LAMBDA_MAX, backend: str = "compiled",
    ):
        if backend not in ("compiled", "numpy"):
            raise InvalidInputError(f"backend must be 'compiled' or 'numpy', got {backend!r}")
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise InvalidInputError(f"n must be a positive integer, got {n!r}")
        n = int(n)

        def number(x, what, positive):
            try:
                v = float(x)
            except (TypeError, ValueError):
                raise InvalidInputError(f"{what} must be a number, got {x!r}") from None
            if not math.isfinite(v) or (v <= 0.0 if positive else v < 0.0):
                raise InvalidInputError(f"{what} must be {'> 0' if positive else '>= 0'} and finite, got {x!r}")
            return v

        def per_joint(x, what):
            if x is None:
                return np.zeros(0)
            a = np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy() if np.ndim(x) == 0 else np.asarray(x, dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)) or np.any(a < 0.0):
                raise InvalidInputError(f"{what} must be {n} numbers >= 0 (or one), got {x!r}")
            return a.copy()

        self.n, self.backend = n, backend
        self.Ts = number(Ts, "Ts", True)
        self.gain = number(gain, "the observer gain K_O", True)
        self.friction_velocity = number(friction_velocity, "friction_velocity", True)
        self.dls_epsilon = number(dls_epsilon, "dls_epsilon", False)
        self.dls_lambda_max = number(dls_lambda_max, "dls_lambda_max", False)
        self._fv = per_joint(friction_viscous, "friction_viscous")
        self._fc = per_joint(friction_coulomb, "friction_coulomb")
        self.discrete_gain = -math.expm1(-self.gain * self.Ts) / self.Ts
        if backend == "compiled":
            from .._core import observer as _obs

            self._core = _obs.MomentumObserver(
                n, self.Ts, self.gain, self._fv, self._fc, self.friction_velocity, self.dls_epsilon, self.dls_lambda_max,
                RCOND,
            )
        self._bias = np.zeros(n)
        self.reset()

    # -- state -------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the past (the next update is sample 0); the bias is kept."""
        if self.backend == "compiled":
            self._core.reset()
            return
        self._started = False
        self._p0 = np.zeros(self.n)
        self._I = np.zeros(self.n)
        self._r_raw = np.zeros(self.n)

    @property
    def started(self) -> bool:
        return self._core.started if self.backend == "compiled" else self._started

    @property
    def r(self) -> np.ndarray:
        """r_out = r − bias: the estimate of τ_ext [N m] (a new array)."""
        if self.backend == "compiled":
            return np.asarray(self._core.r)
        return self._r_raw - self._bias

    @property
    def r_raw(self) -> np.ndarray:
        return np.asarray(self._core.r_raw) if self.backend == "compiled" else self._r_raw.copy()

    @property
    def bias(self) -> np.ndarray:
        return np.asarray(self._core.bias) if self.backend == "compiled" else self._bias.copy()

    def take_bias(self) -> None:
        """Take the current r as the bias (call it with the arm at rest, after ~5/K_O)."""
        if self.backend == "compiled":
            self._core.take_bias()
        else:
            self._bias = self._r_raw.copy()

    def clear_bias(self) -> None:
        if self.backend == "compiled":
            self._core.clear_bias()
        else:
            self._bias = np.zeros(self.n)

    # -- the law -----------------------------------------------------------------------------
    def update(self, dq, tau, M, C, g) -> np.ndarray:
        """One sample: q̇ [rad/s], the measured joint torque τ over the period that ends now
        [N m], and the model's M, C, g at this sample. Returns r_out (a new array). A non-finite
        q̇ or τ raises :class:`InvalidInputError` and updates nothing."""
        dq = np.asarray(dq, dtype=float)
        tau = np.asarray(tau, dtype=float)
        M, C, g = (np.asarray(a, dtype=float) for a in (M, C, g))
        n = self.n
        if dq.shape != (n,) or tau.shape != (n,) or g.shape != (n,) or M.shape != (n, n) or C.shape != (n, n):
            raise InvalidInputError(f"dq, tau, g need shape ({n},) and M, C ({n}, {n})")
        if self.backend == "compiled":
            if self._core.update(dq, tau, M, C, g) != 0:
                raise InvalidInputError(f"dq and tau must be finite, got {dq}, {tau}")
            return self.r
        if not (np.all(np.isfinite(dq)) and np.all(np.isfinite(tau))):
            raise InvalidInputError(f"dq and tau must be finite, got {dq}, {tau}")
        mom = M @ dq
        if not self._started:
            self._p0 = mom
            self._I = np.zeros(n)
            self._r_raw = np.zeros(n)
            self._started = True
            return self.r
        t = tau
        if self._fv.size or self._fc.size:
            fv = self._fv if self._fv.size else np.zeros(n)
            fc = self._fc if self._fc.size else np.zeros(n)
            t = tau - (fv * dq + fc * np.tanh(dq * (1.0 / self.friction_velocity)))
        beta = t + C.T @ dq - g + self._r_raw
        self._I = self._I + self.Ts * beta
        self._r_raw = self.discrete_gain * (mom - self._p0 - self._I)
        return self.r

    def wrench(self, J) -> tuple[np.ndarray, float]:
        """``([f; m], λ²)``: the effector wrench [N, N m] (effector frame) from r_out through the
        DLS inverse of Jᵀ, J the 6×n effector-frame Jacobian (:func:`effector_jacobian`)."""
        J = np.asarray(J, dtype=float)
        if J.shape != (6, self.n):
            raise InvalidInputError(f"J must have shape (6, {self.n}), got {J.shape}")
        if self.backend == "compiled":
            w, lam2 = self._core.wrench(J)
            return np.asarray(w), float(lam2)
        U, s, Vt = np.linalg.svd(J, full_matrices=False)
        sigma_min = s[min(TASK_RANK, s.size) - 1]
        lam2 = dls_damping(sigma_min, self.dls_epsilon, self.dls_lambda_max) if self.dls_epsilon > 0.0 else 0.0
        keep = s > RCOND * s[0]
        gk = np.where(keep, (1.0 / np.where(keep, s, 1.0)) if lam2 == 0.0 else s / (s * s + lam2), 0.0)
        w = U @ (gk * (Vt @ self.r))
        return w, lam2
