"""Small dense helpers for the compiled kernels (Numba): matrix–vector products by loops
(cheaper than a BLAS call at these sizes), the pseudoinverse by one SVD, and the symmetric
fill of an upper-triangular mass matrix."""

from __future__ import annotations

import numpy as np
from . import kernel


@kernel
def mv(A, x):
    """A @ x by loops: for these 6–12-sized operands cheaper than a BLAS call."""
    m, n = A.shape
    out = np.zeros(m)
    for i in range(m):
        acc = 0.0
        for j in range(n):
            acc += A[i, j] * x[j]
        out[i] = acc
    return out


@kernel
def mtv(A, x):
    """Aᵀ @ x by loops."""
    m, n = A.shape
    out = np.zeros(n)
    for i in range(m):
        xi = x[i]
        for j in range(n):
            out[j] += A[i, j] * xi
    return out


@kernel
def pinv(J, rcond):
    """Moore–Penrose pseudoinverse (n, m) of J (m, n) by one SVD."""
    u, s, vt = np.linalg.svd(J, full_matrices=False)
    m, n = J.shape
    out = np.zeros((n, m))
    tol = rcond * s[0]
    for k in range(s.shape[0]):
        if s[k] > tol:
            inv = 1.0 / s[k]
            for i in range(n):
                v = vt[k, i] * inv
                for j in range(m):
                    out[i, j] += v * u[j, k]
    return out


@kernel
def symmetrize_upper(M):
    """Copy the upper triangle of the square M onto its lower one, in place (Pinocchio's
    ``crba`` fills the upper triangle only)."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i):
            M[i, j] = M[j, i]
    return M
