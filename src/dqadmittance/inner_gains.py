"""Inner-loop gains designed for an arm: ``design_gains(robot, Ts, controller, ...)``.

The paper's joint gains (``K_Pq = 25, K_Dq = 10, K_Iq = 10`` × I₇, Section 5.1) were tuned for
the LWR4+ behind its torque loop at Ts = 5 ms. On an arm with other inertias they are neither
fast nor stiff enough (a Panda's effector yields twice as far as its compliant frame under a
push), and raised by hand they drive the light wrist joints past the sampled loop's stability
limit (the torque then chatters at its limit). This module chooses them from the arm's model and
the control period by one rule (docs/GAINS.md, *Inner-loop gains designed for an arm*), and
reports the checks of the result.

**The linearised loop.** About a configuration q at rest, with the controller's model equal to
the plant's, x_c held, and ``e`` the joint error (``J⁺ x̃ = P δq``, ``P = J⁺J``), each law of
eqs. 20–28 gives (τ_ext an external torque)::

    M ë + G_D ė + G_P e + G_I ∫e = τ_ext,
    TIDFL  G_X = M P K_Xq P                 (u = M J⁺ a_x + …; eq. 27's K = J K_q J⁺)
    TPID   G_X = P K_Xq P                   (u = J⁺ a_x + g)
    TAC    G_X = P K_Xq P,  G_D += α M P    (u = Jᵀ a_x + M q̈_r + …, q̈_r ∋ −α J⁺ ẋ̃; eq. 28)

plus ``k_n (I − P)`` in G_D with a null-space damping k_n. (TAC's conditioning term ``D̄ q̈_r``
adds ``α D̄ P`` to G_D; the design takes â = 0, the report says so.)

**The rule.** Three scalars from a bandwidth ω [rad/s], a damping ratio ζ and an integral pole
``p = ω / integral_ratio``, the coefficients of ``(s + p)(s² + 2ζω s + ω²)``::

    k_P = ω² + 2ζω p,   k_D = 2ζω + p,   k_I = ω² p

By default ζ = 1 and ``integral_ratio = 1``: all three poles at −ω, ``k_P = 3ω², k_D = 3ω,
k_I = ω³``. Of the critically damped family ``(s + p)(s + ω)²`` with a given stiffness k_P (what
the torque budget below limits) this is the one whose slowest pole, ``min(p, ω)``, is fastest:
the quickest return of the effector to x_c under a sustained push.

* TIDFL: ``K_Xq = k_X I`` — the loop is ``ë + k_D ė + k_P e + k_I ∫e = M⁻¹τ_ext`` in every
  task direction, its poles are exactly ``−p`` and ``−ζω ± ω√(ζ² − 1)``.
* TPID, TAC: ``K_Xq = k_X d``, ``d = diag(M(q)) / λ_min``: each joint's gain in proportion to
  its own inertia (the Jacobi choice), scaled by the smallest modal gain ``λ_min`` of the pencil
  ``(P diag(M) P, M)`` on the task directions, so that the mode of the smallest gain has exactly
  the poles above. Every other mode has its gains ×λ > 1: one pole moves out, the other two go
  towards the zeros of ``k_D s² + k_P s + k_I`` — for the default ``(s + ω)³`` at ``|s| = ω/√3``,
  ζ = √3/2, so no task pole is slower than 0.58 ω or less damped than 0.87 (the report gives
  each direction's). The spread ``λ_max/λ_min`` (7 to 17 on the arms here) is reported: the
  projector P carries the heavy joints' gains onto the light wrist, and no diagonal does
  markedly better (the diagonal minimising the spread, found numerically, gives 6.7–14 where
  the Jacobi choice gives 7.0–17).
* ``bandwidth="auto"`` (default): the largest ω that passes the sampling and the torque checks
  below (and at most ``max_bandwidth``). An explicit ω is only checked.

**The checks** (:class:`GainReport`), on the linearised loop at q with the full 7×7 matrices:

* *bandwidth and damping per direction*: the continuous closed-loop poles (the null-space
  mode of a redundant arm, uncontrolled by every law, gives poles at 0 unless damped);
* *discrete stability at Ts*: the loop as it runs — ``q`` sampled every Ts, ``q̇`` by the backward
  difference, the integral by the rectangle rule, the torque held over the period (zero-order
  hold on the exact plant) — its spectral radius, and the ω-margin ``ω_limit / ω``, ``ω_limit``
  the bandwidth at which the rule's own gains make the sampled loop unstable (bisection). The
  rule asks ``ω_limit / ω ≥ sample_margin`` (default 2);
* *torque*: the worst-case feedback torque ``G_P J_g⁺ [δp; δφ]`` over every direction of a
  stated error ``‖δp‖ ≤ torque_error[0]`` [m], ``‖δφ‖ ≤ torque_error[1]`` [rad] (J_g the
  geometric Jacobian), plus gravity at q, must stay within ``torque_fraction × τ_max`` on every
  joint (default 1 cm, 0.05 rad, 0.8);
* *admittance*: the inner loop's slowest bandwidth over the admittance's (the −3 dB frequency of
  ``1/(m s² + b s + k)`` on its fastest axis), asked ≥ ``bandwidth_ratio`` (default 5) when an
  admittance is given.

Every number the rule uses is a named argument; the report keeps them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import InvalidInputError
from .validation import control_period, real_array, real_number

#: the laws the rule designs for (``tac_nodbar``, TAC without D̄, has TAC's linear loop: the design takes â = 0)
CONTROLLERS = ("tidfl", "tpid", "tac", "tac_nodbar")
#: rank of the pose Jacobian (6 task directions)
TASK_RANK = 6
#: defaults of the rule (documented in the module docstring and docs/GAINS.md)
DEFAULT_DAMPING = 1.0
DEFAULT_INTEGRAL_RATIO = 1.0
DEFAULT_SAMPLE_MARGIN = 2.0
DEFAULT_TORQUE_ERROR = (0.01, 0.05)
DEFAULT_TORQUE_FRACTION = 0.8
DEFAULT_BANDWIDTH_RATIO = 5.0
DEFAULT_MAX_BANDWIDTH = 100.0
#: TAC's α (the paper's), used in the linear model of TAC when no other is given
PAPER_ALPHA = 0.5


# -- kinematic helpers ------------------------------------------------------------------------

def _hm4(b: np.ndarray) -> np.ndarray:
    w, x, y, z = b
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def _haminus8(x: np.ndarray) -> np.ndarray:
    p, d = _hm4(x[:4]), _hm4(x[4:])
    return np.block([[p, np.zeros((4, 4))], [d, p]])


_CONJ8 = np.array([1.0, -1.0, -1.0, -1.0, 1.0, -1.0, -1.0, -1.0])


def geometric_jacobian(x_vec: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The 6×n geometric Jacobian ``[ṗ; ω] = J_g q̇`` (base frame) from the unit DQ ``x`` and
    its pose Jacobian ``J`` (``vec8 ẋ = J q̇``).

    ``ẋ = ½ ξ x`` with the twist ``ξ = ω + ε (ṗ + p × ω)``, so ``vec8 ξ = 2 H⁻(x*) J q̇``; its
    primary part is ω, its dual part ``v = ṗ + p × ω``, hence ``ṗ = v − p × ω``.
    """
    x_vec = np.asarray(x_vec, dtype=float)
    xi = 2.0 * _haminus8(x_vec * _CONJ8) @ J  # vec8 of the twist per joint
    omega, v = xi[1:4], xi[5:8]
    from .tasks.trajectory import position_of

    p = position_of(x_vec)
    p_dot = v - np.cross(p, omega.T).T
    return np.vstack([p_dot, omega])


# -- the linearised loop -----------------------------------------------------------------------

@dataclass(frozen=True)
class LinearLoop:
    """``M ë + G_D ė + G_P e + G_I ∫e = τ_ext`` of one law at one configuration (joint space).

    Attributes:
        M: the plant's inertia (= the controller's model) [kg m²], (n, n).
        G_P, G_D, G_I: the feedback matrices [N m/rad, N m s/rad, N m/(rad s)], (n, n).
        P: ``J⁺J``, the projector on the task directions (its null space: self-motion).
    """

    M: np.ndarray
    G_P: np.ndarray
    G_D: np.ndarray
    G_I: np.ndarray
    P: np.ndarray

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def _bases(self) -> tuple[np.ndarray, np.ndarray]:
        """``(V, W)``: V an orthonormal basis of the task directions (range of P); W the basis
        the velocity needs: V when nothing acts on the self-motion (``G_D (I − P) = 0``), else I.

        The self-motion's position (and integral) never feeds back (``G_X P = G_X``), so it is
        left out of the state: its eigenvalue 1 (pole 0) is structural, not a stability verdict.
        Undamped, so is its velocity (it keeps its speed); damped, the velocity stays in."""
        w, U = np.linalg.eigh(self.P)
        V = U[:, w > 0.5]
        free = np.linalg.norm(self.G_D @ (np.eye(self.n) - self.P)) <= 1e-12 * max(1.0, np.linalg.norm(self.G_D))
        return V, (V if free else np.eye(self.n))

    def continuous_matrix(self) -> np.ndarray:
        """The state matrix of ``[s; ν; σ]``, ``s = Vᵀ e`` (task coordinates), ``v = W ν``,
        ``σ = ∫ s`` (see :meth:`_bases`)."""
        V, W = self._bases()
        r, m = V.shape[1], W.shape[1]
        Minv = np.linalg.inv(self.M)
        row = lambda G, B: W.T @ Minv @ G @ B  # noqa: E731
        return np.block([
            [np.zeros((r, r)), V.T @ W, np.zeros((r, r))],
            [-row(self.G_P, V), -row(self.G_D, W), -row(self.G_I, V)],
            [np.eye(r), np.zeros((r, m)), np.zeros((r, r))],
        ])

    def continuous_poles(self) -> np.ndarray:
        """The closed-loop poles (the self-motion's structural ones left out, :meth:`_bases`)."""
        return np.linalg.eigvals(self.continuous_matrix())

    def sampled_matrix(self, Ts: float) -> np.ndarray:
        """The matrix of the loop as it is run, state ``[s_k, ν_k, δ_k, σ_{k−1}]`` with
        ``s = Vᵀ q``, ``v = W ν``, ``q_k − q_{k−1} = W δ_k``, ``σ = Vᵀ I`` (:meth:`_bases`).

        The controller reads ``q_k``, estimates ``q̇_k = (q_k − q_{k−1})/Ts``, updates
        ``I_k = I_{k−1} + Ts q_k`` and holds ``τ_k = −G_D q̇_k − G_P q_k − G_I I_k`` over the
        period; the plant ``M q̈ = τ`` is integrated exactly over it (zero-order hold):
        ``q_{k+1} = q_k + Ts v_k + ½ Ts² M⁻¹τ_k``, ``v_{k+1} = v_k + Ts M⁻¹τ_k``.
        """
        V, W = self._bases()
        r, m = V.shape[1], W.shape[1]
        Minv = np.linalg.inv(self.M)
        # tau_k as a row block on [s, nu, delta, sigma]
        tau = np.hstack([-(self.G_P + Ts * self.G_I) @ V, np.zeros((self.n, m)), -self.G_D @ W / Ts, -self.G_I @ V])
        a = Minv @ tau  # joint accelerations
        nu_row = np.hstack([np.zeros((m, r)), np.eye(m), np.zeros((m, m)), np.zeros((m, r))])
        dq = Ts * (W @ nu_row) + 0.5 * Ts * Ts * a  # q_{k+1} - q_k in joint space
        s_next = np.hstack([np.eye(r), np.zeros((r, m)), np.zeros((r, m)), np.zeros((r, r))]) + V.T @ dq
        nu_next = nu_row + Ts * (W.T @ a)
        delta_next = W.T @ dq
        sigma_next = np.hstack([Ts * np.eye(r), np.zeros((r, m)), np.zeros((r, m)), np.eye(r)])
        return np.vstack([s_next, nu_next, delta_next, sigma_next])

    def spectral_radius(self, Ts: float) -> float:
        """Of :meth:`sampled_matrix` (< 1: the sampled loop is stable)."""
        return float(np.max(np.abs(np.linalg.eigvals(self.sampled_matrix(Ts)))))


def rule_coefficients(bandwidth: float, damping: float, integral_ratio: float) -> tuple[float, float, float]:
    """``(k_P, k_D, k_I)``: the coefficients of ``(s + p)(s² + 2ζω s + ω²)``, ``p = ω/integral_ratio``."""
    w, z = float(bandwidth), float(damping)
    p = w / integral_ratio
    return w * w + 2.0 * z * w * p, 2.0 * z * w + p, w * w * p


def modal_gains(D: np.ndarray, M: np.ndarray, J: np.ndarray) -> np.ndarray:
    """The task-direction eigenvalues λ of the pencil ``(P D P, M)`` (ascending; the null space
    of a redundant arm, λ = 0, left out), ``P = J⁺J``, ``D`` diagonal (n,)."""
    _, s, vt = np.linalg.svd(J)
    r = min(TASK_RANK, int(np.count_nonzero(s > 1e-10 * s[0])))
    V = vt[:r].T  # orthonormal basis of the task directions (row space of J)
    A = V.T @ np.diag(D) @ V
    B = V.T @ np.linalg.solve(M, V)
    return np.sort(np.linalg.eigvals(A @ B).real)


def linear_loop(controller: str, M: np.ndarray, J: np.ndarray, K_Pq, K_Dq, K_Iq, null_space_damping: float = 0.0,
                alpha: float = PAPER_ALPHA) -> LinearLoop:
    """The :class:`LinearLoop` of ``controller`` with joint gains ``K_Xq`` (scalars or (n,)) at a
    configuration with inertia ``M`` and pose Jacobian ``J`` (module docstring)."""
    if controller not in CONTROLLERS:
        raise InvalidInputError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
    n = M.shape[0]
    from .controllers.base import pinv

    P = pinv(J) @ J
    kq = [np.broadcast_to(np.asarray(k, dtype=float), (n,)) for k in (K_Pq, K_Dq, K_Iq)]
    G = [P @ np.diag(k) @ P for k in kq]
    if controller == "tidfl":
        G = [M @ g for g in G]
    G_P, G_D, G_I = G
    if controller in ("tac", "tac_nodbar"):
        G_D = G_D + alpha * M @ P
    if null_space_damping:
        G_D = G_D + null_space_damping * (np.eye(n) - P)
    return LinearLoop(M=M, G_P=G_P, G_D=G_D, G_I=G_I, P=P)


# -- the admittance's bandwidth -----------------------------------------------------------------

def admittance_bandwidth(M_d, B_d, K_d) -> float:
    """The −3 dB frequency [rad/s] of ``k / (m s² + b s + k)`` on the admittance's fastest axis
    (the DQ-log or the SI gains: the factor 4 cancels), from the diagonals of M_d, B_d, K_d
    (scalars or 6 values or diagonal 6×6)."""
    diag = []
    for name, v in (("M_d", M_d), ("B_d", B_d), ("K_d", K_d)):
        a = real_array(v, name, "a number, 6 numbers or a diagonal 6x6 matrix")
        if a.ndim == 2:
            if a.shape != (6, 6) or np.any(a - np.diag(np.diag(a))):
                raise InvalidInputError(f"{name} must be diagonal for the admittance bandwidth, got {a}")
            a = np.diag(a)
        diag.append(np.broadcast_to(a, (6,)).astype(float))
    m, b, k = diag
    c = b * b - 2.0 * k * m
    w2 = (-c + np.sqrt(c * c + 4.0 * m * m * k * k)) / (2.0 * m * m)
    return float(np.sqrt(w2).max())


# -- the report ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class GainReport:
    """The checks of a gain set (module docstring); every field SI.

    Attributes:
        controller, Ts, q: the law, the control period [s], the configuration [rad].
        bandwidth, damping, integral_pole: the rule's ω [rad/s], ζ, p [rad/s].
        modal_gains: λ of each task direction (TIDFL: all 1), ascending.
        poles: continuous closed-loop poles of the linearised loop, full n×n matrices [1/s].
        mode_bandwidth, mode_damping: per task direction (modal gain λ), the slowest pole |s| and
            the least damping ratio ``−Re s/|s|`` of its cubic ``s³ + (λ k_D [+ α]) s² + λ k_P s
            + λ k_I`` (TAC's ``α M P`` taken as ``α`` per mode) [rad/s, -].
        slowest_bandwidth: min of mode_bandwidth [rad/s]; min_damping: min of mode_damping.
        omega_Ts: ω Ts; omega_Ts_limit: ω_limit Ts, where the rule's gains make the sampled
            loop unstable; omega_margin: ω_limit / ω.
        spectral_radius: of the sampled loop at the design (< 1: stable).
        torque_error: the stated error (m, rad); torque_worst: worst-case feedback torque per
            joint for it [N m]; gravity: |g(q)| [N m]; tau_max [N m];
            torque_use: (|g| + torque_worst) / tau_max per joint.
        admittance_bandwidth: of the admittance given [rad/s] (None: none given);
            bandwidth_ratio: slowest_bandwidth / admittance_bandwidth.
        limits: which limit set ω (``"sampling"``, ``"torque"``, ``"max_bandwidth"`` or ``"given"``).
        requirements: the asked ``sample_margin``, ``torque_fraction``, ``bandwidth_ratio``.
        notes: what the linear model leaves out.
    """

    controller: str
    Ts: float
    q: tuple
    bandwidth: float
    damping: float
    integral_pole: float
    modal_gains: tuple
    poles: tuple
    mode_bandwidth: tuple
    mode_damping: tuple
    slowest_bandwidth: float
    min_damping: float
    omega_Ts: float
    omega_Ts_limit: float
    omega_margin: float
    spectral_radius: float
    torque_error: tuple
    torque_worst: tuple
    gravity: tuple
    tau_max: tuple
    torque_use: tuple
    admittance_bandwidth: float | None
    bandwidth_ratio: float | None
    limits: str
    requirements: dict
    notes: tuple = ()

    @property
    def passed(self) -> dict:
        """Each check against its requirement: ``{"sampling", "torque", "admittance"}`` → bool
        (``admittance`` None without an admittance)."""
        r = self.requirements
        adm = None if self.bandwidth_ratio is None else bool(self.bandwidth_ratio >= r["bandwidth_ratio"] - 1e-9)
        return {
            "stable": bool(self.spectral_radius < 1.0),
            "sampling": bool(self.omega_margin >= r["sample_margin"] - 1e-9),
            "torque": bool(max(self.torque_use) <= r["torque_fraction"] + 1e-9),
            "admittance": adm,
        }

    def table(self) -> str:
        """The report as text lines."""
        lines = [
            f"{self.controller} at Ts = {self.Ts * 1e3:g} ms, q = [{', '.join(f'{v:.3f}' for v in self.q)}] rad",
            f"  rule: omega = {self.bandwidth:.2f} rad/s ({self.limits}), zeta = {self.damping:g}, integral pole p = {self.integral_pole:.2f} rad/s",
            f"  task modes: modal gains {', '.join(f'{v:.3g}' for v in self.modal_gains)} (spread {self.modal_gains[-1] / self.modal_gains[0]:.3g})",
            f"  slowest task bandwidth {self.slowest_bandwidth:.2f} rad/s, least damping {self.min_damping:.3f}",
            f"  sampling: omega Ts = {self.omega_Ts:.4f}, limit {self.omega_Ts_limit:.4f} (margin {self.omega_margin:.2f}, asked >= {self.requirements['sample_margin']:g}); spectral radius {self.spectral_radius:.6f}",
            f"  torque for an error of {self.torque_error[0] * 1e3:g} mm / {self.torque_error[1]:g} rad (+ gravity), of tau_max: "
            + ", ".join(f"{u:.2f}" for u in self.torque_use) + f" (asked <= {self.requirements['torque_fraction']:g})",
        ]
        if self.admittance_bandwidth is not None:
            lines.append(f"  admittance bandwidth {self.admittance_bandwidth:.2f} rad/s: ratio {self.bandwidth_ratio:.2f} (asked >= {self.requirements['bandwidth_ratio']:g})")
        for note in self.notes:
            lines.append(f"  note: {note}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        out = {}
        for f in self.__dataclass_fields__:
            v = getattr(self, f)
            if f == "poles":
                v = [[float(c.real), float(c.imag)] for c in v]
            elif isinstance(v, tuple):
                v = list(v)
            out[f] = v
        out["passed"] = self.passed
        return out


@dataclass(frozen=True)
class InnerGains:
    """Designed gains of one law: the controller options / configuration ``gains.*`` values.

    Attributes:
        controller: ``"tidfl" | "tpid" | "tac"``.
        K_Pq, K_Dq, K_Iq: per-joint diagonals [N m/rad, N m s/rad, N m/(rad s)] (TPID, TAC) or
            [1/s², 1/s, 1/s³] (TIDFL: task accelerations, multiplied by M in the law).
        null_space_damping: [N m s/rad] (0: none, the paper's).
        report: the checks, :class:`GainReport`.
    """

    controller: str
    K_Pq: tuple
    K_Dq: tuple
    K_Iq: tuple
    null_space_damping: float
    report: GainReport

    def options(self) -> dict[str, Any]:
        """Keyword options of ``make_controller(controller, ...)`` / ``TrialSpec.controller_options``
        (JSON-able), the same names as the configuration's ``gains.*`` keys."""
        return {
            "K_Pq": list(self.K_Pq),
            "K_Dq": list(self.K_Dq),
            "K_Iq": list(self.K_Iq),
            "null_space_damping": float(self.null_space_damping),
        }


# -- the design ---------------------------------------------------------------------------------

def _positive(value, name: str) -> float:
    v = real_number(value, name, "a finite number > 0")
    if not v > 0 or not math.isfinite(v):
        raise InvalidInputError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def _model_at(robot, q):
    """``(M, J, x_vec, g, tau_max, q)`` of a RobotModel at q."""
    from .model import RobotModel

    if not isinstance(robot, RobotModel):
        raise InvalidInputError(
            f"robot must be a RobotModel (dqadmittance.robot(...), with the armature the controller's model has), "
            f"got {type(robot).__name__}"
        )
    if q is None:
        raise InvalidInputError("q (the configuration the gains are designed at, e.g. the start configuration) must be given")
    q = real_array(q, "q", f"{robot.n} joint angles [rad]")
    if q.shape != (robot.n,) or not np.all(np.isfinite(q)):
        raise InvalidInputError(f"q must be {robot.n} finite joint angles [rad], got {q!r}")
    t = robot.terms(q, np.zeros(robot.n))
    return t.M.copy(), t.J.copy(), t.x_vec.copy(), t.g.copy(), np.asarray(robot.tau_max, dtype=float).copy(), q


def _gains(controller: str, w: float, damping: float, integral_ratio: float, d: np.ndarray):
    kP, kD, kI = rule_coefficients(w, damping, integral_ratio)
    return kP * d, kD * d, kI * d


def _stable(controller, M, J, d, w, damping, integral_ratio, kn_per_w, alpha, Ts) -> bool:
    kp, kd, ki = _gains(controller, w, damping, integral_ratio, d)
    loop = linear_loop(controller, M, J, kp, kd, ki, kn_per_w * w, alpha)
    return loop.spectral_radius(Ts) < 1.0


def sampling_limit(controller, M, J, d, damping, integral_ratio, Ts, *, null_damping_per_bandwidth=0.0,
                   alpha=PAPER_ALPHA, rtol=1e-6) -> float:
    """ω_limit [rad/s]: the bandwidth above which the rule's gains (``d`` the per-joint factors)
    make the sampled loop unstable, by bisection (from a stable small ω upwards, doubling)."""
    lo = 1e-3 / Ts
    if not _stable(controller, M, J, d, lo, damping, integral_ratio, null_damping_per_bandwidth, alpha, Ts):
        raise InvalidInputError("the sampled loop is unstable even at a bandwidth of 1e-3/Ts: no gains of this form work")
    hi = 2.0 * lo
    while _stable(controller, M, J, d, hi, damping, integral_ratio, null_damping_per_bandwidth, alpha, Ts):
        lo, hi = hi, 2.0 * hi
        if hi > 1e3 / Ts:  # pragma: no cover - the loop is always unstable well before this
            raise InvalidInputError("no sampling limit found below 1e3/Ts")
    while hi - lo > rtol * lo:
        mid = 0.5 * (lo + hi)
        if _stable(controller, M, J, d, mid, damping, integral_ratio, null_damping_per_bandwidth, alpha, Ts):
            lo = mid
        else:
            hi = mid
    return lo


def worst_case_torque(G_P: np.ndarray, x_vec: np.ndarray, J: np.ndarray, error) -> np.ndarray:
    """Per joint, the largest ``|(G_P J_g⁺ [δp; δφ])_i|`` over ``‖δp‖ ≤ error[0]``, ``‖δφ‖ ≤ error[1]``
    (exact: the sum of the row norms of the translation and rotation blocks times the radii)."""
    Jg = geometric_jacobian(x_vec, J)
    T = G_P @ np.linalg.pinv(Jg)
    return error[0] * np.linalg.norm(T[:, :3], axis=1) + error[1] * np.linalg.norm(T[:, 3:], axis=1)


def design_gains(
    robot,
    Ts: float,
    controller: str = "tac",
    *,
    q=None,
    bandwidth: float | str = "auto",
    damping: float = DEFAULT_DAMPING,
    integral_ratio: float = DEFAULT_INTEGRAL_RATIO,
    sample_margin: float = DEFAULT_SAMPLE_MARGIN,
    torque_error=DEFAULT_TORQUE_ERROR,
    torque_fraction: float = DEFAULT_TORQUE_FRACTION,
    max_bandwidth: float = DEFAULT_MAX_BANDWIDTH,
    null_space_damping: float = 0.0,
    admittance=None,
    bandwidth_ratio: float = DEFAULT_BANDWIDTH_RATIO,
    alpha: float = PAPER_ALPHA,
) -> InnerGains:
    """Joint gains of ``controller`` for ``robot`` at the control period ``Ts`` (module docstring).

    Args:
        robot: the controller's :class:`~dqadmittance.model.RobotModel` (with its armature).
        Ts: the control period [s].
        controller: ``"tidfl" | "tpid" | "tac"``.
        q: the configuration of the design [rad] (the arm's start configuration).
        bandwidth: ω [rad/s] of the slowest task mode, or ``"auto"``: the largest ω within
            ``max_bandwidth`` that passes the sampling and torque checks.
        damping: ζ of the slowest task mode (default 1: critically damped).
        integral_ratio: ω / p, p the integral pole (default 4).
        sample_margin: required ω_limit / ω of the sampled loop (default 2).
        torque_error: the stated error (m, rad) of the torque check (default 1 cm, 0.05 rad).
        torque_fraction: its budget, (|g| + worst-case feedback torque) / τ_max (default 0.8).
        max_bandwidth: the largest ω ``"auto"`` chooses [rad/s] (default 100).
        null_space_damping: joint damping on the self-motion [N m s/rad] (default 0, the paper's).
        admittance: ``(M_d, B_d, K_d)`` (or an :class:`~dqadmittance.gains.AdmittanceGains`) for
            the bandwidth-ratio check; None: not checked.
        bandwidth_ratio: the required inner / admittance bandwidth (default 5).
        alpha: TAC's α of the linear model (default the paper's 0.5).

    Raises:
        InvalidInputError: a bad argument; gravity alone beyond ``torque_fraction × τ_max``;
            ``"auto"`` finding no ω that passes the checks.
    """
    if controller not in CONTROLLERS:
        from .errors import UnknownNameError

        raise UnknownNameError("controller", str(controller), list(CONTROLLERS))
    Ts = control_period(Ts)
    damping = _positive(damping, "damping")
    integral_ratio = _positive(integral_ratio, "integral_ratio")
    sample_margin = _positive(sample_margin, "sample_margin")
    torque_fraction = _positive(torque_fraction, "torque_fraction")
    max_bandwidth = _positive(max_bandwidth, "max_bandwidth")
    bandwidth_ratio = _positive(bandwidth_ratio, "bandwidth_ratio")
    alpha = _positive(alpha, "alpha")
    err = real_array(torque_error, "torque_error", "2 numbers (m, rad)")
    if err.shape != (2,) or not np.all(np.isfinite(err)) or np.any(err < 0) or not np.any(err > 0):
        raise InvalidInputError(f"torque_error must be 2 finite numbers >= 0, not both 0 (m, rad), got {torque_error!r}")
    kn = real_number(null_space_damping, "null_space_damping", "a finite number >= 0")
    if kn < 0:
        raise InvalidInputError(f"null_space_damping must be >= 0, got {null_space_damping!r}")
    M, J, x_vec, g, tau_max, q = _model_at(robot, q)
    n = M.shape[0]

    if controller == "tidfl":
        d = np.ones(n)
        lam = np.ones(TASK_RANK)
    else:
        d0 = np.diag(M).copy()
        lam0 = modal_gains(d0, M, J)
        d = d0 / lam0[0]
        lam = lam0 / lam0[0]

    # the torque limit: (|g| + c_i k_P) <= f tau_max, k_P = omega^2 (1 + 2 zeta / ratio)
    base = linear_loop(controller, M, J, d, 0.0 * d, 0.0 * d, 0.0, alpha)  # G_P per unit k_P
    c = worst_case_torque(base.G_P, x_vec, J, err)
    room = torque_fraction * tau_max - np.abs(g)
    if np.any(room <= 0):
        i = int(np.argmin(room))
        raise InvalidInputError(
            f"gravity at q alone uses {abs(g[i]) / tau_max[i]:.2f} of joint {i + 1}'s torque limit "
            f"({abs(g[i]):.3g} of {tau_max[i]:.3g} N m), beyond torque_fraction = {torque_fraction:g}"
        )
    kP_max = float(np.min(room / c))
    w_torque = math.sqrt(kP_max / (1.0 + 2.0 * damping / integral_ratio))
    w_limit = sampling_limit(controller, M, J, d, damping, integral_ratio, Ts, alpha=alpha)
    if bandwidth == "auto":
        w_sampling = w_limit / sample_margin
        candidates = {"sampling": w_sampling, "torque": w_torque, "max_bandwidth": max_bandwidth}
        limits = min(candidates, key=candidates.get)
        w = candidates[limits]
    else:
        w = _positive(bandwidth, "bandwidth")
        limits = "given"
    kP, kD, kI = rule_coefficients(w, damping, integral_ratio)
    K_P, K_D, K_I = kP * d, kD * d, kI * d
    loop = linear_loop(controller, M, J, K_P, K_D, K_I, kn, alpha)
    poles = loop.continuous_poles()
    if kn != 0.0:  # the null-space damping changes the sampled loop: its own limit
        w_limit = sampling_limit(controller, M, J, d, damping, integral_ratio, Ts,
                                 null_damping_per_bandwidth=kn / w, alpha=alpha)
    extra = alpha if controller in ("tac", "tac_nodbar") else 0.0  # TAC's alpha M P term, taken per mode
    modes = [mode_poles(lk * kD + extra, lk * kP, lk * kI) for lk in lam]
    mode_bw = tuple(m[0] for m in modes)
    mode_damping = tuple(m[1] for m in modes)
    worst = c * kP
    use = (np.abs(g) + worst) / tau_max
    adm_bw = ratio = None
    if admittance is not None:
        M_d, B_d, K_d = tuple(admittance)
        adm_bw = admittance_bandwidth(M_d, B_d, K_d)
        ratio = min(mode_bw) / adm_bw
    notes = ["linearised at rest at q, the controller's model = the plant, x_c held; TAC with a_hat = 0"]
    if n > TASK_RANK and kn == 0.0:
        notes.append(f"the {n - TASK_RANK}-dimensional self-motion is not controlled by the law (poles at 0); "
                     "null_space_damping damps it")
    report = GainReport(
        controller=controller, Ts=Ts, q=tuple(float(v) for v in q), bandwidth=float(w), damping=float(damping),
        integral_pole=float(w / integral_ratio), modal_gains=tuple(float(v) for v in lam),
        poles=tuple(complex(p) for p in poles), mode_bandwidth=mode_bw, mode_damping=mode_damping,
        slowest_bandwidth=min(mode_bw), min_damping=min(mode_damping),
        omega_Ts=float(w * Ts), omega_Ts_limit=float(w_limit * Ts), omega_margin=float(w_limit / w),
        spectral_radius=loop.spectral_radius(Ts), torque_error=(float(err[0]), float(err[1])),
        torque_worst=tuple(float(v) for v in worst), gravity=tuple(float(v) for v in np.abs(g)),
        tau_max=tuple(float(v) for v in tau_max), torque_use=tuple(float(v) for v in use),
        admittance_bandwidth=adm_bw, bandwidth_ratio=ratio, limits=limits,
        requirements={"sample_margin": sample_margin, "torque_fraction": torque_fraction, "bandwidth_ratio": bandwidth_ratio},
        notes=tuple(notes),
    )
    return InnerGains(controller=controller, K_Pq=tuple(float(v) for v in K_P), K_Dq=tuple(float(v) for v in K_D),
                      K_Iq=tuple(float(v) for v in K_I), null_space_damping=float(kn), report=report)


#: the value of a gain key (``K_Pq``, ``K_Dq``, ``K_Iq``) that asks for the designed gain
AUTO = "auto"
#: the joint-gain keys the rule designs (controller options and ``gains.*`` configuration keys)
GAIN_KEYS = ("K_Pq", "K_Dq", "K_Iq")


def resolve_auto(options, *, controller: str, robot="lwr4", effector=None, Ts: float, q0, testbed) -> dict:
    """``options`` (controller options) with each of ``K_Pq``, ``K_Dq``, ``K_Iq`` that is
    ``"auto"`` replaced by :func:`design_gains`' value for the trial's arm: the controller's
    model as the trial builds it (the testbed's controller armature and link scale), at the
    trial's ``Ts`` and start configuration ``q0``, the rule's defaults (TAC's ``alpha`` from
    ``options``). Other keys are kept; without an ``"auto"`` the options are returned as given."""
    options = dict(options)
    keys = [k for k in GAIN_KEYS if isinstance(options.get(k), str) and options[k] == AUTO]
    if not keys:
        return options
    from .sim import robot_choice
    from .sim.testbed import get_preset

    cfg = get_preset(testbed)
    armature = cfg.controller_armature_vector(robot_choice.rotor_inertia(robot, effector))
    model = robot_choice.robot_model(robot, effector, armature=armature, link_scale=cfg.link_scale)
    designed = design_gains(model, Ts, controller, q=q0, alpha=options.get("alpha", PAPER_ALPHA))
    for key in keys:
        options[key] = list(getattr(designed, key))
    return options


def mode_poles(a: float, b: float, c: float) -> tuple[float, float]:
    """``(slowest |s|, least −Re s/|s|)`` of the roots of ``s³ + a s² + b s + c`` (one task mode)."""
    roots = np.roots([1.0, a, b, c])
    mag = np.abs(roots)
    return float(mag.min()), float(np.min(-roots.real / mag))


__all__ = [
    "AUTO", "GAIN_KEYS", "resolve_auto", "CONTROLLERS", "GainReport", "InnerGains", "LinearLoop", "admittance_bandwidth", "design_gains",
    "geometric_jacobian", "linear_loop", "modal_gains", "mode_poles", "rule_coefficients", "sampling_limit", "worst_case_torque",
]
