"""The C++ callers' admittance discretisation (dqa::admittance_matrices, Eigen's matrix
exponential) against the Python Admittance's (SciPy's expm), and its refusals."""

import numpy as np
import pytest

from dqadmittance.admittance import Admittance
from dqadmittance.core import _core


@pytest.mark.parametrize("gains", [
    {},  # the paper's
    {"M_d": np.diag([0.5, 0.5, 0.5, 2.0, 2.0, 2.0]), "B_d": np.diag([3.0, 3, 3, 40, 40, 40]),
     "K_d": np.diag([5.0, 5, 5, 400, 400, 400])},
    {"K_d": 1e-3 * np.eye(6)},  # nearly pure damping
])
@pytest.mark.parametrize("Ts", [0.001, 0.005, 0.02])
def test_matrices_equal_scipys_expm(gains, Ts):
    py = Admittance(Ts=Ts, backend="numpy", **gains)
    ad, bd, a_low, m_inv = _core.admittance_matrices(py.M_d, py.B_d, py.K_d, Ts)
    for ours, ref in ((ad, py._ad), (bd, py._bd), (a_low, py._a_low), (m_inv, py._m_inv)):
        scale = max(np.abs(ref).max(), 1e-300)
        assert np.abs(ours - ref).max() <= 1e-13 * scale


@pytest.mark.parametrize("Ts", [0.0, -0.005, float("nan"), float("inf")])
def test_bad_period_refused(Ts):
    py = Admittance(backend="numpy")
    with pytest.raises(ValueError, match="Ts must be a positive finite period"):
        _core.admittance_matrices(py.M_d, py.B_d, py.K_d, Ts)


def test_singular_or_non_finite_gains_refused():
    py = Admittance(backend="numpy")
    with pytest.raises(ValueError, match="M_d must be invertible"):
        _core.admittance_matrices(np.zeros((6, 6)), py.B_d, py.K_d, 0.005)
    bad = py.K_d.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ValueError, match="must be finite"):
        _core.admittance_matrices(py.M_d, py.B_d, bad, 0.005)
