"""Shared pieces of the inner loops: pseudoinverse, gain mapping (eqs. 27/28)."""

import numpy as np
import pytest

from dqadmittance.admittance import Admittance
from dqadmittance.controllers import make_controller
from dqadmittance.controllers.base import PINV_RCOND, pinv


def test_pinv_equals_numpy_svd_pinv_on_rank_six_jacobians(arm):
    worst = 0.0
    for q in arm.random_configurations(100, seed=4):
        J = arm.terms(q, np.zeros(7)).J
        s = np.linalg.svd(J, compute_uv=False)
        assert s[6] < 1e-12 * s[0] and s[5] > 1e-6  # rank 6 as documented
        ref = np.linalg.pinv(J, rcond=PINV_RCOND)
        # relative to the largest entry: entries reach ~1e3 near σ₆ ≈ 1e-3, where an absolute
        # 1e-12 is below one unit in the last place
        worst = max(worst, np.abs(pinv(J) - ref).max() / np.abs(ref).max())
    assert worst < 1e-14


def test_pinv_penrose_conditions(arm):
    J = arm.terms(arm.random_configurations(1, seed=9)[0], np.zeros(7)).J
    X = pinv(J)
    assert np.allclose(J @ X @ J, J, atol=1e-12)
    assert np.allclose(X @ J @ X, X, atol=1e-12)
    assert np.allclose((J @ X).T, J @ X, atol=1e-12)
    assert np.allclose((X @ J).T, X @ J, atol=1e-12)


@pytest.mark.parametrize("name, mapping", [("tidfl", "pinv"), ("tpid", "pinv"), ("tac", "transpose")])
def test_vector_gain_application_equals_mapped_matrices(arm, name, mapping):
    """a_x from the step equals ẍ_c − K_D ẋ̃ − K_P x̃ − K_I ∫x̃ with the 8×8 matrices of eq. 27/28."""
    rng = np.random.default_rng(1)
    q = arm.random_configurations(1, seed=2)[0]
    dq = rng.normal(size=7)
    terms = arm.terms(q, dq)
    x_d = arm.fkm(q + 0.1)
    adm = Admittance()
    adm.reset(x_d, arm.fkm(q + 0.05))
    from dqrobotics import P

    ref = adm.step(x_d, np.zeros(8), np.zeros(8), np.zeros(6), P(terms.x))
    ctrl = make_controller(name, K_Pq=np.arange(1.0, 8.0), K_Dq=2.0, K_Iq=np.linspace(0.5, 3, 7))
    assert ctrl.gain_mapping == mapping
    J_pinv = pinv(terms.J)
    a_x, x_err, x_err_dot = ctrl.task_acceleration(ref, terms, dq, J_pinv)
    K_P, K_D, K_I = ctrl.task_gains(terms.J, J_pinv)
    left = terms.J if mapping == "pinv" else J_pinv.T
    assert np.allclose(K_P, left @ np.diag(np.arange(1.0, 8.0)) @ J_pinv)
    expected = ref.x_c_ddot - K_D @ x_err_dot - K_P @ x_err - K_I @ ctrl.integral
    assert np.abs(a_x - expected).max() < 1e-12
