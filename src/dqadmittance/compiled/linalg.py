"""The symmetric fill of Pinocchio's upper-triangular mass matrix (``pin.crba`` from Python
fills the upper triangle only), for :meth:`dqadmittance.model.RobotModel.mass_matrix` and the
dqrobotics-backed model terms; the core's ``RobotModel`` does the same in C++."""

from __future__ import annotations

import numpy as np


def symmetrize_upper(M: np.ndarray) -> np.ndarray:
    """Copy the upper triangle of the square M onto its lower one, in place; returns M."""
    lower = np.tril_indices(M.shape[0], -1)
    M[lower] = M.T[lower]
    return M
