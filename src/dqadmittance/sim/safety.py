"""Safety layer between the controller and the plant: torque saturation and state monitoring.

* :meth:`Safety.filter` clips the command to ±τ_max (the LWR4+ limits) and counts the steps in
  which any joint was clipped (and how often each joint was).
* :meth:`Safety.check` watches the true joint state after each period: it counts steps at a
  joint limit and steps over the published speed limits (the real robot would stop there; the
  simulation goes on and records it) and stops the trial with
  :class:`~dqadmittance.errors.DivergenceError` on a non-finite state or a speed beyond
  ``speed_bound_factor × q̇_max`` — far beyond what a working controller reaches, so it detects
  divergence rather than enforcing the speed limit.
"""

from __future__ import annotations

import numpy as np

from ..compiled import testbed as _kernel
from ..validation import positive_number
from ..errors import DivergenceError, InvalidInputError

DEFAULT_SPEED_BOUND_FACTOR = 5.0
LIMIT_MARGIN = 1e-3  # [rad]: "at a joint limit" means within this of it


class Safety:
    """Torque saturation and joint-limit / speed monitoring.

    Args:
        tau_max: torque limits [N m], shape (n,).
        q_min, q_max: joint limits [rad], shape (n,).
        qd_max: published speed limits [rad/s], shape (n,).
        speed_bound_factor: divergence bound as a multiple of ``qd_max`` (default 5).

    Attributes (counters since :meth:`reset`): saturated_steps, saturated_per_joint (n,),
    limit_steps, overspeed_steps, max_speed_ratio (max |q̇|/q̇_max seen).
    """

    def __init__(self, tau_max, q_min, q_max, qd_max, speed_bound_factor: float = DEFAULT_SPEED_BOUND_FACTOR):
        self.tau_max = np.asarray(tau_max, dtype=float).copy()
        n = self.tau_max.shape[0]
        self.q_min = np.asarray(q_min, dtype=float).copy()
        self.q_max = np.asarray(q_max, dtype=float).copy()
        self.qd_max = np.asarray(qd_max, dtype=float).copy()
        for name, v in (("tau_max", self.tau_max), ("qd_max", self.qd_max)):
            if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise InvalidInputError(f"{name} must be {n} positive finite numbers, got {v}")
        if self.q_min.shape != (n,) or self.q_max.shape != (n,) or np.any(self.q_min >= self.q_max):
            raise InvalidInputError(f"q_min < q_max required, shape ({n},), got {self.q_min}, {self.q_max}")
        f = positive_number(speed_bound_factor, "speed_bound_factor")
        self.n = n
        self.speed_bound_factor = f
        self.speed_bound = f * self.qd_max
        self._inv_qd_max = 1.0 / self.qd_max
        self.reset()

    @classmethod
    def for_robot(cls, robot, speed_bound_factor: float = DEFAULT_SPEED_BOUND_FACTOR) -> "Safety":
        """From a :class:`~dqadmittance.model.RobotModel`'s limits."""
        return cls(robot.tau_max, robot.q_min, robot.q_max, robot.qd_max, speed_bound_factor)

    def reset(self) -> None:
        self.saturated_steps = 0
        self.saturated_per_joint = np.zeros(self.n, dtype=np.int64)
        self.limit_steps = 0
        self.overspeed_steps = 0
        self.max_speed_ratio = 0.0
        self.last_saturated = False

    def filter(self, tau, step: int = -1) -> np.ndarray:
        """The torque actually sent: ``tau`` clipped to ±τ_max (a new array).

        Raises:
            DivergenceError: if ``tau`` is not finite (the controller's state has diverged).
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n,):
            raise InvalidInputError(f"tau must have shape ({self.n},), got {tau.shape}")
        out, clipped, finite = _kernel.saturate(tau, self.tau_max, self.saturated_per_joint)
        if not finite:
            raise DivergenceError(f"non-finite torque command {tau}", step)
        self.record_saturation(clipped)
        return out

    def record_saturation(self, clipped: bool) -> None:
        """Count a step whose command was (or was not) clipped; the per-joint counts are kept
        by the clipping itself (:func:`dqadmittance.compiled.testbed.saturate`)."""
        self.last_saturated = clipped
        if clipped:
            self.saturated_steps += 1

    def check(self, q, dq, step: int = -1) -> None:
        """Monitor the (true) state; raise :class:`DivergenceError` if it is non-finite or too fast."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        if q.shape != (self.n,) or dq.shape != (self.n,):
            raise InvalidInputError(f"q and dq must have shape ({self.n},), got {q.shape} and {dq.shape}")
        finite, r, j, at_limit = _kernel.monitor(q, dq, self._inv_qd_max, self.q_min, self.q_max, LIMIT_MARGIN)
        if not finite:
            raise DivergenceError("non-finite joint state", step)
        if r > self.max_speed_ratio:
            self.max_speed_ratio = r
        if r > 1.0:
            self.overspeed_steps += 1
            if r > self.speed_bound_factor:
                raise DivergenceError(
                    f"joint {j + 1} speed {dq[j]:.3g} rad/s beyond the bound {self.speed_bound[j]:.3g} rad/s "
                    f"({self.speed_bound_factor:g} x the limit)",
                    step,
                )
        if at_limit:
            self.limit_steps += 1

    def summary(self) -> dict:
        """JSON-able counters."""
        return {
            "saturated_steps": int(self.saturated_steps),
            "saturated_per_joint": [int(v) for v in self.saturated_per_joint],
            "limit_steps": int(self.limit_steps),
            "overspeed_steps": int(self.overspeed_steps),
            "max_speed_ratio": float(self.max_speed_ratio),
            "speed_bound_factor": self.speed_bound_factor,
        }


__all__ = ["DEFAULT_SPEED_BOUND_FACTOR", "Safety"]
