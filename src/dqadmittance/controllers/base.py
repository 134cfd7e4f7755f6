"""One interface for the inner motion loops (Section 4), and what they share.

Every inner loop takes the measured q, the estimated q̇, the compliant reference of the outer
loop and the model terms of this step, and returns a :class:`Command` (torque + diagnostics).
Shared here: gain validation, the task-space gain mapping (eqs. 27/28, read consistently:
``K = J K_q J⁺`` for the pseudoinverse-based laws, ``K = J⁺ᵀ K_q J⁺`` for the transpose-based
one), the pose error and the saturated integral of ``vec8 x̃`` (Section 5), and the
pseudoinverse every law uses: the paper's Moore–Penrose one (default) or, as an option, a
damped least-squares inverse whose damping rises only near a singularity (:func:`dls_pinv`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg.lapack import dgesvd as _dgesvd
from scipy.linalg.lapack import dsyevd as _dsyevd

from ..admittance import CompliantReference
from ..compiled import BACKENDS, KINDS, native
from ..validation import TOO_LARGE, control_period, integer, real_array, real_number, show
from ..errors import InvalidInputError, NonFiniteError
from ..model import ModelTerms

PAPER_KP_Q = 25.0
PAPER_KD_Q = 10.0
PAPER_KI_Q = 10.0
PAPER_INTEGRAL_LIMIT = (1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06)
#: upper bound of every gain and positive parameter of the inner loops (K_Pq, K_Dq, K_Iq, α,
#: L, Λ, â(0), integral_limit, null_space_damping): far beyond any tuning, and below the values
#: whose products overflow in the control law
MAX_GAIN = 1e12
#: the most joints an inner loop is built for
MAX_JOINTS = 64
PINV_RCOND = 1e-10  # the 8×7 pose Jacobian has rank 6: its 7th singular value is ~1e-17
#: the pseudoinverse of every inner loop: "paper" (Moore–Penrose) or "dls" (damped near σ₆ < ε)
PINV_MODES = ("paper", "dls")
#: rank of the pose Jacobian of a unit dual quaternion (8 coefficients on a 6-dimensional manifold)
TASK_RANK = 6
#: default ε of the damped inverse: 1.5× the campaign's kinematic screen (σ₆ ≥ 0.02), so the
#: damping is already acting where the screen would call a path singular (a swept parameter)
DEFAULT_DLS_EPSILON = 0.03
#: default λ_max: = ε, the value for which the gain of the weakest direction, σ/(σ² + λ²),
#: is σ/ε² below ε — monotone and never above its undamped value 1/ε at the threshold
DEFAULT_DLS_LAMBDA_MAX = 0.03


@dataclass(frozen=True)
class Command:
    """Output of one inner-loop step.

    Attributes:
        tau: joint torque command u [N m], shape (n,).
        diagnostics: named values for the log (``cond_M`` always; TAC adds more).
    """

    tau: np.ndarray
    diagnostics: dict = field(default_factory=dict)


def diagonal_gain(value, n: int, name: str, allow_zero: bool = False) -> np.ndarray:
    """A joint-space gain as an (n, n) diagonal matrix: scalar, (n,) or diagonal (n, n), each
    entry > 0 (``>= 0`` with ``allow_zero``) and at most :data:`MAX_GAIN`."""
    arr = real_array(value, name, f"a number, {n} numbers or a diagonal {n}x{n} matrix")
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    elif arr.shape == (n, n):
        if np.any(arr - np.diag(np.diag(arr))):
            raise InvalidInputError(f"{name} must be diagonal (joint-space gains are uncoupled, eq. 29), got {arr}")
        arr = np.diag(arr).copy()
    if arr.shape != (n,):
        raise InvalidInputError(f"{name} must be a scalar, shape ({n},) or diagonal ({n}, {n}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be finite, got {arr}")
    if np.any(arr < 0) or (not allow_zero and np.any(arr == 0)) or np.any(arr > MAX_GAIN):
        raise InvalidInputError(f"{name} must be {'>= 0' if allow_zero else '> 0'} and <= {MAX_GAIN:g}, got {arr}")
    return np.diag(arr)


def bounded_number(value, name: str, allow_zero: bool = False) -> float:
    """A scalar parameter in (0, MAX_GAIN] (``[0, MAX_GAIN]`` with ``allow_zero``)."""
    rule = f"{'>= 0' if allow_zero else '> 0'} and <= {MAX_GAIN:g}"
    v = real_number(value, name, f"a finite number {rule}")
    if v < 0 or (not allow_zero and v == 0) or v > MAX_GAIN:
        raise InvalidInputError(f"{name} must be a finite number {rule}, got {show(value)}")
    return v


def _svd(J: np.ndarray):
    u, s, vt, info = _dgesvd(J, full_matrices=0)  # SciPy's LAPACK, without numpy's wrapper cost
    if info != 0:
        u, s, vt = np.linalg.svd(J, full_matrices=False)
    return u, s, vt


def _pinv_from_svd(u, s, vt) -> np.ndarray:
    k = int(np.count_nonzero(s > PINV_RCOND * s[0]))
    return (vt[:k].T / s[:k]) @ u[:, :k].T


def pinv(J: np.ndarray) -> np.ndarray:
    """Moore–Penrose pseudoinverse by one SVD, singular values below ``PINV_RCOND·σ₁`` dropped.

    The same as ``np.linalg.pinv(J, rcond=PINV_RCOND)`` (tested) without its generic overhead;
    for the 8×7 pose Jacobian (rank 6) the 7th singular value (~1e-17) is dropped.
    """
    return _pinv_from_svd(*_svd(J))


def dls_damping(sigma_min: float, epsilon: float, lambda_max: float) -> float:
    """λ² of the damped inverse (Nakamura & Hanafusa 1986, Chiaverini 1997): 0 for
    ``σ_min ≥ ε``, ``(1 − (σ_min/ε)²) λ_max²`` below (continuous at ``σ_min = ε``)."""
    if sigma_min >= epsilon:
        return 0.0
    r = sigma_min / epsilon
    return (1.0 - r * r) * (lambda_max * lambda_max)


def dls_pinv(J: np.ndarray, epsilon: float, lambda_max: float) -> tuple[np.ndarray, float]:
    """Damped least-squares inverse of J by one SVD, and its λ².

    ``Σ_k σ_k/(σ_k² + λ²) v_k u_kᵀ`` over the singular values above ``PINV_RCOND·σ₁``, with
    λ² = :func:`dls_damping` of ``σ_min = σ_r``, the smallest singular value of the task
    (``r = min(6, n)``: the pose Jacobian has rank 6). With λ² > 0 this is
    ``Jᵀ (J Jᵀ + λ² I)⁻¹`` (tested), with the ~1e-17 seventh direction dropped. For
    ``σ_min ≥ ε`` (λ² = 0) it *is* :func:`pinv`, the same arithmetic to the bit (tested).
    """
    u, s, vt = _svd(J)
    lam2 = dls_damping(float(s[min(TASK_RANK, s.shape[0]) - 1]), epsilon, lambda_max)
    if lam2 == 0.0:
        return _pinv_from_svd(u, s, vt), 0.0
    k = int(np.count_nonzero(s > PINV_RCOND * s[0]))
    return (vt[:k].T * (s[:k] / (s[:k] * s[:k] + lam2))) @ u[:, :k].T, lam2


def _state_vector(value, n: int, name: str) -> np.ndarray:
    """A writable, contiguous float64 copy of a controller state vector of shape (n,)."""
    arr = np.array(real_array(value, name, f"{n} finite numbers"))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be {n} finite numbers, got {value!r}")
    return arr


def _check_finite(value: np.ndarray, what: str, step: int | None) -> None:
    if not np.isfinite(value).all():
        raise NonFiniteError(what, value, step)


class InnerController(ABC):
    """Base of the inner motion loops.

    Args:
        n: number of joints.
        Ts: control period [s] (for the integral).
        K_Pq, K_Dq, K_Iq: joint-space gains (eq. 29), scalar / (n,) / diagonal; paper 25, 10, 10.
        integral_limit: symmetric saturation of each of the 8 coefficients of ``∫ vec8 x̃ dt``;
            paper [1, 1, 1, 1, 0.06, 0.06, 0.06, 0.06].
        null_space_damping: optional joint damping [N m s/rad] projected on the null space of J
            (``−k (I − J⁺J) q̇``); 0 (default) is the paper (no null-space term).
        pinv: the pseudoinverse J⁺ of every use in the law (task gains of eq. 27/28, ``a_x``,
            the law's own J⁺ and the null-space term): ``"paper"`` (default, Moore–Penrose) or
            ``"dls"`` (damped least squares, :func:`dls_pinv`: undamped while σ₆(J) ≥
            ``dls_epsilon``, damping rising to ``dls_lambda_max`` as σ₆ → 0).
        dls_epsilon: ε of ``"dls"``, a threshold on σ₆ of the 8×n pose Jacobian
            (dimensionless like J); default :data:`DEFAULT_DLS_EPSILON`. Unused with ``"paper"``.
        dls_lambda_max: λ_max of ``"dls"``; default :data:`DEFAULT_DLS_LAMBDA_MAX`.
        backend: ``"compiled"`` (default: the whole law in one call into the C++ core,
            ``dqa::InnerLoop<N>`` of ``cpp/include/dqadmittance/inner.hpp``, which holds the
            integral and â; :attr:`integral` and ``TAC.a_hat`` are views of them) or
            ``"numpy"`` (the readable reference path, :meth:`_torque`; the two are tested equal).
    """

    name = "base"
    #: which mapping of eqs. 27/28: "pinv" → K = J K_q J⁺, "transpose" → K = J⁺ᵀ K_q J⁺
    gain_mapping = "pinv"

    def __init__(
        self,
        n: int = 7,
        Ts: float = 0.005,
        K_Pq=PAPER_KP_Q,
        K_Dq=PAPER_KD_Q,
        K_Iq=PAPER_KI_Q,
        integral_limit=PAPER_INTEGRAL_LIMIT,
        null_space_damping: float = 0.0,
        backend: str = "compiled",
        pinv: str = "paper",
        dls_epsilon: float = DEFAULT_DLS_EPSILON,
        dls_lambda_max: float = DEFAULT_DLS_LAMBDA_MAX,
    ):
        if not isinstance(backend, str) or backend not in BACKENDS:
            raise InvalidInputError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.backend = backend
        self.n = integer(n, "n", lo=1, hi=MAX_JOINTS)
        self.Ts = control_period(Ts)
        self.K_Pq = diagonal_gain(K_Pq, self.n, "K_Pq")
        self.K_Dq = diagonal_gain(K_Dq, self.n, "K_Dq")
        self.K_Iq = diagonal_gain(K_Iq, self.n, "K_Iq", allow_zero=True)
        lim = np.array(real_array(integral_limit, "integral_limit", "8 positive finite numbers"))
        if lim.shape != (8,) or not np.all(np.isfinite(lim)) or np.any(lim <= 0) or np.any(lim > MAX_GAIN):
            raise InvalidInputError(f"integral_limit must be 8 finite values > 0 and <= {MAX_GAIN:g}, got {show(integral_limit)}")
        self.integral_limit = lim
        self.null_space_damping = bounded_number(null_space_damping, "null_space_damping", allow_zero=True)
        if pinv not in PINV_MODES:
            raise InvalidInputError(f"pinv must be one of {PINV_MODES}, got {pinv!r}")
        for key, value in (("dls_epsilon", dls_epsilon), ("dls_lambda_max", dls_lambda_max)):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not (
                math.isfinite(value) and value > 0
            ):
                raise InvalidInputError(f"{key} must be a positive finite number, got {value!r}")
        self.pinv = pinv
        self.dls_epsilon = float(dls_epsilon)
        self.dls_lambda_max = float(dls_lambda_max)
        # the kernels' (rcond, ε, λ_max): ε = 0 is the paper's inverse (σ₆ ≥ 0 always: λ² = 0)
        self._pinv_args = (PINV_RCOND, self.dls_epsilon if pinv == "dls" else 0.0, self.dls_lambda_max)
        self._kp, self._kd, self._ki = (np.diag(K).copy() for K in (self.K_Pq, self.K_Dq, self.K_Iq))
        self._kq_stack = np.vstack([self._kp, self._kd, self._ki]).T  # (n, 3)
        self._core = None
        if backend == "compiled" and self.name in KINDS:
            # the C++ inner loop (fixed size for 7 joints); its state is viewed by integral / a_hat
            core = native()
            cls = core.InnerLoop7 if self.n == 7 else core.InnerLoopX
            self._core = cls(KINDS[self.name], self.Ts, self._kp, self._kd, self._ki, self.integral_limit,
                             *self._pinv_args, self.null_space_damping, np.zeros(self.n))
            self._integral = self._core.integral
        self.integral = np.zeros(8)

    def reset(self) -> None:
        """Clear the integral (and any adaptive state)."""
        self.integral = np.zeros(8)

    @property
    def integral(self) -> np.ndarray:
        """The saturated ``∫ vec8 x̃ dt``, shape (8,). With the compiled backend this array is a
        view of the C++ loop's state, updated in place by each step (copy it to keep a value);
        assigning validates and stores a float64 copy (into that state)."""
        return self._integral

    @integral.setter
    def integral(self, value) -> None:
        arr = _state_vector(value, 8, "integral")
        if getattr(self, "_core", None) is not None:
            self._integral[:] = arr  # the core's memory
        else:
            self._integral = arr

    def pseudoinverse(self, J: np.ndarray) -> np.ndarray:
        """The J⁺ of this controller's law (NumPy path): :func:`pinv` or :func:`dls_pinv`."""
        if self.pinv == "dls":
            return dls_pinv(J, self.dls_epsilon, self.dls_lambda_max)[0]
        return pinv(J)

    def task_gains(self, J: np.ndarray, J_pinv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(K_P, K_D, K_I), each 8×8, from the joint-space gains (eq. 27 or 28).

        For reference and tests; the control step applies them without forming the matrices
        (``K v = J (K_q (J⁺ v))`` or ``J⁺ᵀ (K_q (J⁺ v))``).
        """
        left = J if self.gain_mapping == "pinv" else J_pinv.T
        return tuple(left @ Kq @ J_pinv for Kq in (self.K_Pq, self.K_Dq, self.K_Iq))

    def task_acceleration(self, ref: CompliantReference, terms: ModelTerms, dq: np.ndarray, J_pinv: np.ndarray):
        """``a_x`` of eq. 22, with the error ``x̃`` and its rate; updates the saturated integral.

        ``a_x = vec8 ẍ_c − K_D vec8 ẋ̃ − K_P vec8 x̃ − K_I ∫ vec8 x̃ dt`` with the task gains of
        eq. 27/28 applied as ``left (K_q (J⁺ [x̃ ẋ̃ ∫x̃]))`` (``left = J`` or ``J⁺ᵀ``).
        """
        J = terms.J
        x_err = terms.x_vec - ref.x_c_vec
        x_err_dot = J @ dq - ref.x_c_dot
        lim = self.integral_limit
        self.integral = np.minimum(np.maximum(self.integral + self.Ts * x_err, -lim), lim)
        joint = J_pinv @ np.array((x_err, x_err_dot, self.integral)).T  # (n, 3)
        combined = (joint * self._kq_stack).sum(axis=1)  # K_Pq e + K_Dq ė + K_Iq ∫e
        left = J if self.gain_mapping == "pinv" else J_pinv.T
        a_x = ref.x_c_ddot - left @ combined
        return a_x, x_err, x_err_dot

    def step(self, q, dq, ref: CompliantReference, terms: ModelTerms, step: int | None = None) -> Command:
        """Compute the torque for this control step.

        Args:
            q: measured joint angles [rad], shape (n,).
            dq: estimated joint velocities [rad/s], shape (n,).
            ref: the compliant reference from the outer loop.
            terms: the controller model's terms at (q, dq).
            step: control step index (carried by errors).

        Raises:
            NonFiniteError: a non-finite input, or a non-finite computed torque.
        """
        if type(q) is not np.ndarray or q.dtype != np.float64:
            q = real_array(q, "q", f"{self.n} numbers [rad]")
        if type(dq) is not np.ndarray or dq.dtype != np.float64:
            dq = real_array(dq, "dq", f"{self.n} numbers [rad/s]")
        if q.shape != (self.n,) or dq.shape != (self.n,):
            raise InvalidInputError(f"q and dq must have shape ({self.n},), got {q.shape} and {dq.shape}")
        if not isinstance(ref, CompliantReference) or not isinstance(terms, ModelTerms):
            name, value = ("ref", ref) if not isinstance(ref, CompliantReference) else ("terms", terms)
            raise InvalidInputError(f"{name} must be a {'CompliantReference' if name == 'ref' else 'ModelTerms'}, got {type(value).__name__}")
        checks = (("q", q), ("dq", dq), ("x_c", ref.x_c_vec), ("x_c_dot", ref.x_c_dot), ("x_c_ddot", ref.x_c_ddot), ("wrench", ref.wrench_c))
        if self.backend == "compiled":
            # the kernel checks its inputs before touching any state (q is read only through
            # the model terms); the per-array test only to name the offender
            if not math.hypot(*q.tolist(), *dq.tolist()) <= TOO_LARGE:
                _check_finite(q, "q", step)
                _check_finite(dq, "dq", step)
                raise InvalidInputError(f"q and dq too large (norm beyond {TOO_LARGE:g}): {q}, {dq}")
            out = self._torque_compiled(dq, ref, terms)
            if out is None:
                for what, arr in checks:
                    _check_finite(arr, what, step)
                raise NonFiniteError("controller input", dq, step)  # pragma: no cover - the kernel's test is exact
            tau, diag = out
        else:
            # one cheap test (a sum of squares is finite iff every entry is, barring overflow);
            # the per-array test only to name the offender
            if not math.hypot(*(v for _, arr in checks for v in arr.tolist())) <= TOO_LARGE:
                for what, arr in checks:
                    _check_finite(arr, what, step)
                if not math.hypot(*q.tolist(), *dq.tolist()) <= TOO_LARGE:  # as the compiled path
                    raise InvalidInputError(f"q and dq too large (norm beyond {TOO_LARGE:g}): {q}, {dq}")
            with np.errstate(over="ignore", invalid="ignore"):  # an overflow ends as the torque's NonFiniteError
                J_pinv = self.pseudoinverse(terms.J)
                tau, diag = self._torque(q, dq, ref, terms, J_pinv)
                if self.null_space_damping:
                    tau = tau - self.null_space_damping * (dq - J_pinv @ (terms.J @ dq))
        # the fused loop's test, in the same order (Python floats overflow to inf without a warning)
        squares = 0.0
        for v in tau.tolist():
            squares += v * v
        if not math.isfinite(squares):
            _check_finite(tau, "torque", step)
            raise NonFiniteError("torque (overflow)", tau, step)
        return Command(tau, diag)

    @abstractmethod
    def _torque(self, q, dq, ref, terms, J_pinv) -> tuple[np.ndarray, dict]:
        """The control law, NumPy reference path; returns (τ, diagnostics)."""

    @abstractmethod
    def _torque_compiled(self, dq, ref, terms) -> tuple[np.ndarray, dict] | None:
        """The control law incl. the null-space term, one compiled call; returns (τ, diagnostics),
        or None (nothing updated) if an input is not finite."""


def condition_number(M: np.ndarray) -> float:
    """cond(M) = σ₁/σₙ of a symmetric positive definite matrix."""
    s, _, info = _dsyevd(M, compute_v=0)
    if info != 0:
        s = np.linalg.eigvalsh(M)
    return float(s[-1] / s[0])
