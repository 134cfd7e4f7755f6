"""dqadmittance: dual-quaternion-log task-space admittance control with adaptive inertia-matrix
conditioning (TAC) and the TIDFL/TPID baselines, on a simulated KUKA LWR4+.
"""

from __future__ import annotations

from . import dq
from .errors import (
    ConfigError,
    DivergenceError,
    DQAdmittanceError,
    InvalidInputError,
    NonFiniteError,
    UnknownNameError,
)
from .model import ModelTerms, RobotModel
from .robots import lwr4, robot

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "DQAdmittanceError",
    "DivergenceError",
    "InvalidInputError",
    "ModelTerms",
    "NonFiniteError",
    "RobotModel",
    "UnknownNameError",
    "dq",
    "lwr4",
    "robot",
    "__version__",
]
