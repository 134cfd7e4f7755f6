"""DQ helpers vs dqrobotics and finite differences; property tests near identity."""

import numpy as np
import pytest
from dqrobotics import DQ, P, Q8, conj, exp, log, vec4, vec6, vec8
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dqadmittance import dq
from dqadmittance.errors import InvalidInputError

finite = st.floats(-3.0, 3.0, allow_nan=False)
vec6s = arrays(np.float64, 6, elements=finite)
scales = st.sampled_from([1.0, 1e-3, 1e-7, 1e-10, 0.0])


def _exp6(y):
    return exp(dq.vec6_inv(y))


def _traj(y0, y1, t):
    """A smooth curve in log space: y(t) = y0 + sin(t) y1 (so ẏ, ÿ are known)."""
    return y0 + np.sin(t) * y1, np.cos(t) * y1


@given(vec6s, scales)
def test_vec6_inv_roundtrip(v, s):
    assert np.array_equal(vec6(dq.vec6_inv(v * s)), v * s)


@given(vec6s, scales)
@settings(max_examples=200)
def test_q8_log_equals_dqrobotics_q8(y, s):
    y = y.copy()
    y[:3] *= s
    y[:3] = np.clip(y[:3], -1.5, 1.5)  # |θ| < π: the principal branch of log
    assert np.abs(dq.q8_log(y) - Q8(_exp6(y))).max() < 1e-12


@pytest.mark.parametrize("phi", [1.0, 1e-3, 1e-6, 1e-8, 1e-10, 0.0, 2 * np.pi - 1e-2])
def test_q8_dot_matches_finite_differences_of_dqrobotics_q8(phi):
    rng = np.random.default_rng(int(phi * 1e6) % 1000)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    y0 = np.concatenate((axis * phi / 2, rng.normal(size=3) * 0.3))
    # the rotational excursion stays well inside |θ| < π (the principal branch of log)
    rot_scale = min(1e-2, max(phi, 1e-9), (2 * np.pi - phi) / 20)
    y1 = np.concatenate((rng.normal(size=3) * rot_scale, rng.normal(size=3) * 0.1))
    h = 1e-5 if phi > np.pi else 1e-6  # dqrobotics' Q8 carries ~1e-13 rounding near φ = 2π
    for t in (0.3, 1.1):
        y, _ = _traj(y0, y1, t)
        x = _exp6(y)
        assert np.abs(vec6(log(x)) - y).max() < 1e-6  # still on the principal branch (a jump is O(1))
        x_dot = Q8(x) @ (np.cos(t) * y1)
        fd = (Q8(_exp6(_traj(y0, y1, t + h)[0])) - Q8(_exp6(_traj(y0, y1, t - h)[0]))) / (2 * h)
        got = dq.q8_dot(x, x_dot)
        assert np.all(np.isfinite(got))
        assert np.abs(got - fd).max() < 1e-6, np.abs(got - fd).max()
        # the log-space form used in the admittance loop agrees
        assert np.abs(dq.q8_dot_log(y, np.cos(t) * y1) - got).max() < 1e-6


@pytest.mark.parametrize("gap", [1e-3, 1e-4])
def test_q8_dot_very_near_two_pi(gap):
    """Closer to φ = 2π than 1e-2, dqrobotics' own log/Q8 lose digits (acos near −1: measured
    5e-10 in log at a gap of 1e-3), so the reference is the finite difference of the closed-form
    Q8 (``q8_log``, equal to dqrobotics' Q8 to 1e-12 elsewhere)."""
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    y = np.concatenate((axis * (2 * np.pi - gap) / 2, [0.1, 0.2, 0.3]))
    y_dot = np.concatenate((rng.normal(size=3) * 1e-4, [0.1, -0.2, 0.3]))
    h = 1e-5
    fd = (dq.q8_log(y + h * y_dot) - dq.q8_log(y - h * y_dot)) / (2 * h)
    assert np.abs(dq.q8_dot_log(y, y_dot) - fd).max() < 1e-9


def test_q8_dot_at_exact_identity_is_finite_and_right():
    y_dot = np.array([0.1, -0.2, 0.3, 0.4, 0.5, -0.6])
    x = DQ([1.0, 0, 0, 0, 0, 0, 0, 0])
    h = 1e-7
    fd = (Q8(_exp6(h * y_dot)) - Q8(_exp6(-h * y_dot))) / (2 * h)
    got = dq.q8_dot(x, Q8(x) @ y_dot)
    assert np.abs(got - fd).max() < 1e-6


@given(vec6s, scales, vec6s)
def test_g_log_power_identity(y, s, sigma):
    """ς·[v; ω] (twist by finite differences of p and r) equals Γ_logᵀ ẏ with Γ_log = G_logᵀ ς."""
    y = y.copy()
    y[:3] = np.clip(y[:3] * s, -1.4, 1.4)
    y_dot = np.array([0.3, -0.1, 0.2, 0.05, -0.4, 0.1])
    h = 1e-6
    xp, xm, x = _exp6(y + h * y_dot), _exp6(y - h * y_dot), _exp6(y)
    p = lambda z: vec4(2 * (z.D() * conj(z.P())))[1:]  # noqa: E731
    v = (p(xp) - p(xm)) / (2 * h)
    r_dot = (vec4(P(xp)) - vec4(P(xm))) / (2 * h)
    omega = 2 * vec4(DQ(r_dot) * conj(P(x)))[1:]
    twist = np.concatenate((v, omega))
    gamma = dq.g_log(x).T @ sigma
    assert abs(sigma @ twist - gamma @ y_dot) < 1e-6 * (1 + np.abs(sigma).sum())
    # and G_log maps ẏ to the twist itself
    assert np.abs(dq.g_log(x) @ y_dot - twist).max() < 1e-6


def test_g_log_translational_part_is_two_f():
    x = _exp6(np.array([0.2, -0.1, 0.3, 0.1, 0.2, 0.3]))
    sigma = np.array([1.0, -2.0, 3.0, 0.0, 0.0, 0.0])
    assert np.allclose((dq.g_log(x).T @ sigma)[3:], 2 * sigma[:3])


@given(arrays(np.float64, 3, elements=finite), scales, vec6s)
def test_rotate_wrench_matches_quaternion_product(axis_angle, s, w):
    r = P(_exp6(np.concatenate((np.clip(axis_angle * s, -1.5, 1.5), np.zeros(3)))))
    got = dq.rotate_wrench(r, w)
    f = vec4(r * DQ([0.0, *w[:3]]) * conj(r))[1:]
    m = vec4(r * DQ([0.0, *w[3:]]) * conj(r))[1:]
    assert np.allclose(got, np.concatenate((f, m)), atol=1e-12)
    assert np.isclose(np.linalg.norm(got[:3]), np.linalg.norm(w[:3]))


def test_bad_inputs_raise_package_error():
    with pytest.raises(InvalidInputError, match="shape"):
        dq.vec6_inv(np.zeros(5))
    with pytest.raises(InvalidInputError, match="finite"):
        dq.rotate_wrench(np.array([1.0, 0, 0, 0]), np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(InvalidInputError, match="unit dual quaternion"):
        dq.q8_dot(DQ([2.0, 0, 0, 0, 0, 0, 0, 0]), np.zeros(8))
    with pytest.raises(InvalidInputError, match="DQ"):
        dq.g_log(np.zeros(8))
