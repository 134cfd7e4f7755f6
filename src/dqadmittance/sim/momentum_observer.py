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
            I_k = I_{k−1} + Ts (τ̄_k − τ_f + C_kᵀ q̇_k − g_k + r_{k−1})
            r_k = K_d (M_k q̇_k − p₀ − I_k),    K_d = (1 − e^{−K_O Ts}) / Ts
            τ̄_k = τ_k, or with ``midpoint`` ½ (τ_k + τ_{k−1})

τ_k is the measured joint torque over the period that ends at sample k. With the momentum
balance over one period this is r_k = r_{k−1} + (1 − e^{−K_O Ts}) (τ_ext − r_{k−1}): the
continuous lag e^{−K_O t} sampled exactly (K_d → K_O as Ts → 0). A bias taken at rest
(:meth:`MomentumObserver.take_bias`) is subtracted from the output only: r_out = r_k − r_bias.

``midpoint``: for a q̇ that is the backward difference (q_k − q_{k−1})/Ts — the mean velocity of
the last period, the velocity at t_k − Ts/2 — p_k is the momentum at t_k − Ts/2, and the balance
between two such instants takes half of each of the last two periods' torques. Without it such a
q̇ makes r respond to the acceleration (≈ −K_O (Ts/2) M q̈), which on the testbed at 5 ms
destabilises the admittance loop (measured: TIDFL on the ideal LWR4+ diverged within 0.15 s at
rest); with it the pairing error is O(Ts²). A trial's observer (:class:`ObserverWrench`) uses it.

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
        midpoint: pair τ as ½ (τ_k + τ_{k−1}) (module docstring; default False).
        backend: ``"compiled"`` (the C++ core, default) or ``"numpy"`` (this reference).
    """

    def __init__(
        self, n: int, Ts: float, gain: float = DEFAULT_GAIN, *, friction_viscous=None, friction_coulomb=None,
        friction_velocity: float = DEFAULT_FRICTION_VELOCITY, dls_epsilon: float = DEFAULT_DLS_EPSILON,
        dls_lambda_max: float = DEFAULT_DLS_LAMBDA_MAX, midpoint: bool = False, backend: str = "compiled",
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
        if not isinstance(midpoint, (bool, np.bool_)):
            raise InvalidInputError(f"midpoint must be True or False, got {midpoint!r}")
        self.midpoint = bool(midpoint)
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
                RCOND, self.midpoint,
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
        self._tau_prev = np.zeros(self.n)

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
            self._tau_prev = tau.copy()
            self._I = np.zeros(n)
            self._r_raw = np.zeros(n)
            self._started = True
            return self.r
        t = 0.5 * (tau + self._tau_prev) if self.midpoint else tau
        self._tau_prev = tau.copy()
        if self._fv.size or self._fc.size:
            fv = self._fv if self._fv.size else np.zeros(n)
            fc = self._fc if self._fc.size else np.zeros(n)
            t = t - (fv * dq + fc * np.tanh(dq * (1.0 / self.friction_velocity)))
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


#: v_c of the Coulomb model of ``observer_friction = "plant"`` [rad/s]
PLANT_FRICTION_VELOCITY = DEFAULT_FRICTION_VELOCITY
#: offset of the joint-torque noise's seed from the trial's (its own stream: the F/T and encoder
#: draws of a trial are those of the F/T trial)
TORQUE_NOISE_SEED_OFFSET = 2_100_021


class ObserverWrench:
    """The wrench input of a trial with ``sim.testbed.wrench_source = "observer"`` (run_trial):
    at each control period it replaces the F/T reading of the measurement by the observer's
    estimate, from the guarded encoder reading (its own backward difference with the trial's
    estimator settings: the same q̇ as the controller's), the controller's model M, C, g at
    (q, q̇), the effector Jacobian, and the measured joint torques: the torque the drive applied
    over the last period (:meth:`applied`, called by the loop with each period's torque) plus the
    testbed's ``joint_torque_noise``. With ``observer_bias_time`` > 0 the estimate is zero until
    that period, where its bias is taken (the arm at rest, no push yet). Logs the F/T reading
    (``wrench_ft``), the estimate the admittance got (``wrench_observer``) and the measured
    torques (``tau_measured``)."""

    def __init__(self, model, plant, cfg, Ts: float, T: int, velocity_filter_hz: float, seed: int):
        from .estimator import BackwardDifference

        n = model.n
        fv = fc = None
        if cfg.observer_friction == "plant":
            robot = getattr(plant, "robot", model)
            fv = cfg.friction_viscous_fraction * np.asarray(robot.viscous, dtype=float)
            fc = cfg.friction_coulomb_fraction * np.asarray(robot.coulomb, dtype=float)
        self.observer = MomentumObserver(
            n, Ts, cfg.observer_gain, friction_viscous=fv, friction_coulomb=fc, friction_velocity=PLANT_FRICTION_VELOCITY,
            midpoint=True,
        )
        self.model, self.Ts, self.n = model, Ts, n
        self.estimator = BackwardDifference(n, Ts, velocity_filter_hz)
        self.noise = float(cfg.joint_torque_noise)
        self.rng = np.random.default_rng(int(seed) + TORQUE_NOISE_SEED_OFFSET)
        bias_time = float(cfg.observer_bias_time)
        self.bias_step = int(math.ceil(bias_time / Ts - 1e-9)) if bias_time > 0 else None
        # before the first period the arm is held at rest: by the plant's gravity torque on the
        # MuJoCo testbed (MujocoPlant.reset), else taken as the model's g(q0)
        data = getattr(plant, "data", None)
        ctrl = getattr(data, "ctrl", None)
        self.tau = np.array(ctrl[:n], dtype=float) if ctrl is not None and len(ctrl) >= n else None
        self.wrench_ft = np.zeros((T, 6))
        self.wrench_observer = np.zeros((T, 6))
        self.tau_measured = np.zeros((T, n))

    def applied(self, tau) -> None:
        """The torque applied over the period that starts now [N m]."""
        self.tau = np.array(tau, dtype=float)

    def replace(self, meas, k: int):
        """The measurement with its wrench replaced by the estimate at period k."""
        q, dq, _ = self.estimator.update(meas.q)
        terms = self.model.terms(q, dq)
        if self.tau is None:
            self.tau = terms.g.copy()
        tau = self.tau + (self.noise * self.rng.standard_normal(self.n) if self.noise > 0 else 0.0)
        self.observer.update(dq, tau, terms.M, terms.C, terms.g)
        if self.bias_step is not None and k == self.bias_step:
            self.observer.take_bias()
        if self.bias_step is not None and k < self.bias_step:
            w = np.zeros(6)  # settling at rest, before its bias is taken: the admittance gets no wrench
        else:
            w, _ = self.observer.wrench(effector_jacobian(self.model, q))
        if k < len(self.wrench_ft):
            self.wrench_ft[k] = meas.wrench
            self.wrench_observer[k] = w
            self.tau_measured[k] = tau
        return type(meas)(meas.t, meas.q, w)

    def arrays(self, rows: int) -> dict[str, np.ndarray]:
        return {"wrench_ft": self.wrench_ft[:rows].copy(), "wrench_observer": self.wrench_observer[:rows].copy(),
                "tau_measured": self.tau_measured[:rows].copy()}
