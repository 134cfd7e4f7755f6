"""The compiled outer loop (the C++ core's dqa::Admittance, dqadmittance._core) against the NumPy reference path of
:class:`~dqadmittance.admittance.Admittance` and its Python scalar helpers, and against
independent computations (dqrobotics, dqadmittance.dq, SciPy rotations)."""

import numpy as np
import pytest
from dqrobotics import DQ, P, exp, k_, vec4, vec8
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dqadmittance import dq as dqh
from dqadmittance.admittance import Admittance, _exp_and_derivatives, _gamma_log, _rotate_wrench
from dqadmittance import _core as kernel
from dqadmittance.errors import InvalidInputError, NonFiniteError

X_D = exp(dqh.vec6_inv(np.array([0.2, -0.3, 0.1, 0.25, -0.1, 0.3])))
ZERO8 = np.zeros(8)
PROPERTY = settings(max_examples=50, deadline=None)

# |θ| scales: far below the series threshold (1e-9), around it, and large (several turns)
THETA_SCALES = [0.0, 1e-9, 1e-6, 0.5 * dqh._SERIES_BELOW, 1.5 * dqh._SERIES_BELOW, 0.3, 1.0, 3.0, 10.0]
vec6 = st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6).map(np.array)


def _close(a, b, tol):
    """max |a − b| ≤ tol · max(1, max |b|) (absolute for O(1) values, relative for large ones)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = max(1.0, float(np.abs(b).max()))
    err = float(np.abs(a - b).max())
    assert err <= tol * scale, (err, scale)


def _with_theta_norm(y, norm):
    """y with its rotational part rescaled to |θ| = norm (direction kept; a fixed one if zero)."""
    y = y.copy()
    theta = y[:3]
    length = np.linalg.norm(theta)
    direction = theta / length if length > 0 else np.array([0.6, -0.48, 0.64])
    y[:3] = norm * direction
    return y


@PROPERTY
@given(y=vec6, y_dot=vec6, y_ddot=vec6, scale=st.sampled_from(THETA_SCALES))
def test_exp_and_derivatives_equals_python_helper(y, y_dot, y_ddot, scale):
    y = _with_theta_norm(y, scale)
    out = kernel.exp_and_derivatives(y, y_dot, y_ddot)
    ref = _exp_and_derivatives(y, y_dot, y_ddot)
    assert out.shape == (3, 8) and ref.shape == (8, 3)
    _close(out, ref.T, 1e-14)


@pytest.mark.parametrize("scale", [1e-9, 0.3, 3.0])
def test_exp_and_derivatives_independent_reference(scale):
    """Row 0 is vec8 exp(y) (dqrobotics), rows 1–2 are Q8 ẏ and Q̇8 ẏ + Q8 ÿ (dqadmittance.dq),
    also for |θ| far below the series threshold."""
    rng = np.random.default_rng(int(scale * 1e9) % 2**32)
    for _ in range(10):
        y = _with_theta_norm(rng.normal(size=6), scale)
        y_dot, y_ddot = rng.normal(size=6), rng.normal(size=6)
        if scale < dqh._SERIES_BELOW:
            assert np.linalg.norm(y[:3]) < dqh._SERIES_BELOW  # the series branch is the one tested
        out = kernel.exp_and_derivatives(y, y_dot, y_ddot)
        _close(out[0], vec8(exp(dqh.vec6_inv(y))), 1e-14)
        _close(out[1], dqh.q8_log(y) @ y_dot, 1e-13)
        _close(out[2], dqh.q8_dot_log(y, y_dot) @ y_dot + dqh.q8_log(y) @ y_ddot, 1e-12)


@pytest.mark.parametrize("s", [1e-9, dqh._SERIES_BELOW * (1 - 1e-9), dqh._SERIES_BELOW * (1 + 1e-9), 1.0, 3.0])
def test_theta_functions_equal_python_and_closed_form(s):
    """Θ, f, f'/s of the kernel equal dqadmittance.dq's on both sides of the series threshold,
    and the closed forms where those can be evaluated (cancellation limits the accuracy of the
    closed forms at small s: ~eps/s² for f, ~eps/s⁴ for f'/s)."""
    out = np.array(kernel.theta_functions(s))
    assert np.allclose(out, dqh._theta_functions(s), rtol=1e-15, atol=0)
    if s < 1e-3:
        assert np.allclose(out, [1.0, -1.0 / 3.0, 1.0 / 15.0], rtol=0, atol=1e-16)
        return
    closed = [np.sin(s) / s, (s * np.cos(s) - np.sin(s)) / s**3,
              (3 * np.sin(s) - 3 * s * np.cos(s) - s * s * np.sin(s)) / s**5]
    assert out[0] == pytest.approx(closed[0], abs=1e-13)
    assert out[1] == pytest.approx(closed[1], abs=1e-11)
    assert out[2] == pytest.approx(closed[2], abs=1e-8)


@PROPERTY
@given(y=vec6, wrench=vec6, scale=st.sampled_from(THETA_SCALES))
def test_gamma_log_equals_python_helper_and_g_log(y, wrench, scale):
    y = _with_theta_norm(y, scale)
    wrench = 10.0 * wrench
    out = kernel.gamma_log(y, wrench)
    _close(out, _gamma_log(y, wrench), 1e-14)
    _close(out, dqh.g_log_from_log(y).T @ wrench, 1e-12)  # eq. 17 with G_log formed


@PROPERTY
@given(
    quat=st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1),
    wrench=vec6,
)
def test_rotate_wrench_equals_python_helper_and_rotation_matrix(quat, wrench):
    q = np.array(quat) / np.linalg.norm(quat)  # (w, x, y, z)
    wrench = 10.0 * wrench
    out = kernel.rotate_wrench(q, wrench)
    _close(out, _rotate_wrench(q, wrench), 1e-14)
    R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()  # SciPy: scalar last
    _close(out, np.concatenate((R @ wrench[:3], R @ wrench[3:])), 1e-13)


# -- the whole step, side by side ----------------------------------------------------------


def _moving_x_d(t, h=1e-4):
    """A smooth moving x_d(t) with vec8 ẋ_d, ẍ_d by central differences."""
    w = np.array([0.3, -0.2, 0.4, 0.1, 0.05, -0.1])
    f = lambda s: X_D * exp(dqh.vec6_inv(w * np.sin(3.0 * s)))  # noqa: E731
    v = lambda s: vec8(f(s))  # noqa: E731
    return f(t), (v(t + h) - v(t - h)) / (2 * h), (v(t + h) - 2 * v(t) + v(t - h)) / h**2


def _far_start():
    """x_c0 with x_c0* x_d a rotation of 1.2π (> π) about z plus a translation."""
    x_c0 = X_D * exp(dqh.vec6_inv(np.array([0.0, 0.0, 0.0, 0.1, -0.05, 0.2])))
    x_d = x_c0 * (np.cos(0.6 * np.pi) + k_ * np.sin(0.6 * np.pi))
    return x_d, x_c0


@pytest.mark.parametrize("moving", [False, True], ids=["static_xd", "moving_xd"])
@pytest.mark.parametrize("shortest_path", [False, True])
def test_compiled_step_equals_numpy_step_along_a_trajectory(moving, shortest_path):
    x_d0, x_c0 = _far_start()
    assert vec4(P(x_c0.conj() * x_d0))[0] < 0  # the initial displacement exceeds π
    adms = {b: Admittance(Ts=0.005, shortest_path=shortest_path, backend=b) for b in ("compiled", "numpy")}
    for adm in adms.values():
        adm.reset(x_d0, x_c0)
    assert adms["compiled"]._sign == adms["numpy"]._sign == (-1.0 if shortest_path else 1.0)
    rng = np.random.default_rng(11)
    moved = 0.0
    for k in range(200):
        if moving:
            x_d, x_d_dot, x_d_ddot = _moving_x_d(k * 0.005)
            assert np.abs(x_d_dot).max() > 0 and np.abs(x_d_ddot).max() > 0
        else:
            x_d, x_d_dot, x_d_ddot = x_d0, ZERO8, ZERO8
        wrench = np.concatenate((5.0 * rng.normal(size=3), 0.5 * rng.normal(size=3)))
        # the effector lags the compliant frame by a small random rotation
        r_eff = P(adms["numpy"]._x_c) * P(exp(dqh.vec6_inv(np.concatenate((0.05 * rng.normal(size=3), np.zeros(3))))))
        refs = {b: adm.step(x_d, x_d_dot.copy(), x_d_ddot.copy(), wrench.copy(), r_eff) for b, adm in adms.items()}
        a, b = refs["compiled"], refs["numpy"]
        _close(a.x_c_vec, b.x_c_vec, 1e-12)
        _close(vec8(a.x_c), b.x_c_vec, 1e-12)
        _close(a.x_c_dot, b.x_c_dot, 1e-12)
        _close(a.x_c_ddot, b.x_c_ddot, 1e-12)
        _close(a.y, b.y, 1e-12)
        _close(a.y_dot, b.y_dot, 1e-12)
        _close(a.wrench_c, b.wrench_c, 1e-12)
        moved = max(moved, float(np.abs(b.x_c_ddot).max()))
    _close(adms["compiled"]._state, adms["numpy"]._state, 1e-12)
    _close(adms["compiled"]._x_c_vec, adms["numpy"]._x_c_vec, 1e-12)
    assert moved > 1.0  # the trajectory is not trivial


def test_invalid_backend_raises():
    with pytest.raises(InvalidInputError, match="backend"):
        Admittance(backend="fortran")


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_wrench_raises_and_leaves_state(backend, bad):
    adm = Admittance(backend=backend)
    x_d, x_c0 = _far_start()
    adm.reset(x_d, x_c0)
    adm.step(x_d, ZERO8, ZERO8, np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3]), P(x_c0))
    state, x_c = adm._state.copy(), adm._x_c_vec.copy()
    wrench = np.array([0.0, 1.0, 0.0, bad, 0.0, 0.0])
    with pytest.raises(NonFiniteError) as info:
        adm.step(x_d, ZERO8, ZERO8, wrench, P(x_c0))
    assert info.value.what == "wrench"
    assert np.array_equal(adm._state, state) and np.array_equal(adm._x_c_vec, x_c)


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_wrong_shapes_raise(backend):
    adm = Admittance(backend=backend)
    adm.reset(X_D, X_D)
    with pytest.raises(InvalidInputError, match="x_d_dot"):
        adm.step(X_D, np.zeros(6), ZERO8, np.zeros(6), P(X_D))
    with pytest.raises(InvalidInputError, match="x_d_dot"):
        adm.step(X_D, ZERO8, np.zeros((8, 1)), np.zeros(6), P(X_D))
    with pytest.raises(InvalidInputError, match="wrench_eff"):
        adm.step(X_D, ZERO8, ZERO8, np.zeros(7), P(X_D))
    # nothing was advanced by the rejected calls
    assert np.array_equal(adm._x_c_vec, vec8(X_D)) and np.abs(adm._state).max() < 1e-16


def test_unit_dual_quaternion_kept_by_the_compiled_step():
    """x_c of the compiled step stays a unit DQ (|P| = 1, P·D = 0) along a forced trajectory."""
    x_d, x_c0 = _far_start()
    adm = Admittance()
    adm.reset(x_d, x_c0)
    rng = np.random.default_rng(5)
    for _ in range(300):
        ref = adm.step(x_d, ZERO8, ZERO8, 3.0 * rng.normal(size=6), P(adm._x_c))
        r, d = ref.x_c_vec[:4], ref.x_c_vec[4:]
        assert abs(r @ r - 1.0) < 1e-12 and abs(r @ d) < 1e-12
    assert isinstance(ref.x_c, DQ)


@pytest.mark.parametrize("backend", ("compiled", "numpy"))
@pytest.mark.parametrize("which", ("x_d_dot", "x_d_ddot"))
def test_non_finite_desired_motion_is_refused(backend, which):
    from dqrobotics import DQ

    from dqadmittance.admittance import Admittance
    from dqadmittance.errors import NonFiniteError

    adm = Admittance(backend=backend)
    x = DQ([1.0, 0, 0, 0, 0, 0.1, 0.2, 0.3])
    adm.reset(x, x)
    rates = {"x_d_dot": np.zeros(8), "x_d_ddot": np.zeros(8)}
    rates[which][3] = np.inf
    with pytest.raises(NonFiniteError) as info:
        adm.step(x, rates["x_d_dot"], rates["x_d_ddot"], np.zeros(6), DQ([1.0, 0, 0, 0]))
    assert info.value.what == which
    assert np.array_equal(adm.y, np.zeros(6))  # nothing advanced


def test_admittance_state_is_a_view_of_the_core():
    """The compiled Admittance's _state and _x_c_vec are the C++ object's memory: the step
    advances them in place, a reset writes into them."""
    x_d, x_c0 = _far_start()
    adm = Admittance(shortest_path=True)
    state, x_c = adm._state, adm._x_c_vec
    adm.reset(x_d, x_c0)
    assert adm._state is state and adm._x_c_vec is x_c and adm._core.sign == adm._sign == -1.0
    assert np.array_equal(adm._core.state, state) and np.abs(state).max() > 0
    before = state.copy()
    ref = adm.step(x_d, ZERO8, ZERO8, np.array([1.0, 0, 0, 0, 0, 0.1]), P(x_c0))
    assert np.array_equal(ref.y, before[:6]) and not np.array_equal(state, before)
    assert np.array_equal(x_c, ref.x_c_vec) and np.array_equal(adm._core.x_c, x_c)
