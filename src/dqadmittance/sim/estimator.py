"""Joint velocity and acceleration from the measured angles (Section 5: only q is measured).

``q̇_k = (q_k − q_{k−1}) / Ts`` and ``q̈_k = (q̇_k − q̇_{k−1}) / Ts`` (backward differences, the
paper's choice). Optional first-order low-pass (documented extension, off by default): with
``a = exp(−2π f_c Ts)`` the velocity is ``q̇_k = a q̇_{k−1} + (1 − a) (q_k − q_{k−1}) / Ts``
(a discretised ``1 / (τ s + 1)``, τ = 1/(2π f_c)), and q̈ is the backward difference of the
filtered q̇ passed through the same filter. The first sample gives q̇ = q̈ = 0 (the arm starts at
rest).
"""

from __future__ import annotations

import numpy as np

from .._core import testbed as _core
from ..validation import control_period, positive_number
from ..errors import InvalidInputError


class BackwardDifference:
    """State estimator from joint angles.

    Args:
        n: number of joints.
        Ts: sample period [s].
        cutoff_hz: low-pass cut-off f_c [Hz] or ``None`` (no filter, default).
    """

    def __init__(self, n: int = 7, Ts: float = 0.005, cutoff_hz: float | None = None):
        if int(n) < 1:
            raise InvalidInputError(f"n must be >= 1, got {n}")
        Ts = control_period(Ts)
        if cutoff_hz is not None:
            cutoff_hz = positive_number(cutoff_hz, "cutoff_hz", "frequency in Hz (or None)")
        self.n, self.Ts, self.cutoff_hz = int(n), Ts, cutoff_hz
        self.alpha = 0.0 if cutoff_hz is None else float(np.exp(-2.0 * np.pi * cutoff_hz * Ts))
        self._inv_ts = 1.0 / Ts
        # the state and the arithmetic live in the C++ core (dqadmittance/estimator.hpp)
        self._core = _core.BackwardDifference(self.n, Ts, self.alpha)
        self._views = (self._core.q, self._core.dq, self._core.ddq)  # read-only views of its state

    def reset(self) -> None:
        """Forget the past samples (the next update gives q̇ = q̈ = 0)."""
        self._core.reset()

    def update(self, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Take the new angles q [rad] (shape (n,)); return (q, q̇ [rad/s], q̈ [rad/s²]), copies."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise InvalidInputError(f"q must have shape ({self.n},), got {q.shape}")
        if not q.flags.c_contiguous:
            q = np.ascontiguousarray(q)
        self._core.update(q)
        q, dq, ddq = self._views
        return q.copy(), dq.copy(), ddq.copy()


__all__ = ["BackwardDifference"]
