"""The plant interface: the controller never sees the plant, only measurements.

A plant holds a torque constant over one control period ``Ts`` (zero-order hold) and is
sub-stepped by its physics.  Implementations: :class:`~dqadmittance.sim.ideal.IdealPlant`
(exact model, Pinocchio ABA) and the MuJoCo plant (:mod:`dqadmittance.sim.mujoco_plant`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Measurement:
    """What the robot's sensors give at one control instant.

    Attributes:
        t: time [s].
        q: encoder joint angles [rad], shape (n,).
        wrench: wrench applied by the environment to the effector, ``[f; m]`` in the sensor
            (effector) frame [N, N m], shape (6,), with the tool's own weight removed.
    """

    t: float
    q: np.ndarray
    wrench: np.ndarray


class Plant(ABC):
    """A torque-driven arm. ``Ts`` is the control period [s]."""

    n: int
    Ts: float

    @abstractmethod
    def reset(self, q0: np.ndarray, dq0: np.ndarray | None = None) -> None:
        """Put the arm at rest (or at ``dq0``) at ``q0``; time restarts at 0."""

    @abstractmethod
    def measure(self) -> Measurement:
        """Sensor readings at the current instant."""

    @abstractmethod
    def apply(self, tau: np.ndarray) -> np.ndarray:
        """Hold ``tau`` [N m] over one period Ts and advance; returns the torque actually applied."""

    @abstractmethod
    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The true (q, q̇), for logging and tests only — never for the controller."""

    @property
    @abstractmethod
    def time(self) -> float:
        """Current time [s]."""
