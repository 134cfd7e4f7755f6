"""What is left of the Numba dense helpers: the symmetric fill of Pinocchio's upper-triangular
mass matrix, used by :mod:`dqadmittance.model` until the core computes the model terms (the
pseudoinverse and the products of the control laws are in the C++ core now)."""

from __future__ import annotations

from . import kernel


@kernel
def symmetrize_upper(M):
    """Copy the upper triangle of the square M onto its lower one, in place (Pinocchio's
    ``crba`` fills the upper triangle only)."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i):
            M[i, j] = M[j, i]
    return M
