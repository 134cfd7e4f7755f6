"""The outer loop against analytic expectations (eq. 18)."""

import numpy as np
import pytest
from dqrobotics import DQ, E_, P, conj, exp, k_, log, rotation_angle, translation, vec4, vec6, vec8

from dqadmittance import dq as dqh
from dqadmittance.admittance import Admittance
from dqadmittance.errors import InvalidInputError, NonFiniteError

X_D = exp(dqh.vec6_inv(np.array([0.2, -0.3, 0.1, 0.25, -0.1, 0.3])))
ZERO8 = np.zeros(8)


def _run(adm, x_d, steps, wrench_base=None, x_d_fn=None):
    """Step the loop; the robot tracks x_c perfectly (r_eff = r_c); the wrench is given in the
    base frame and measured in the effector frame."""
    refs = []
    x_c = None
    for k in range(steps):
        xd, xd_dot, xd_ddot = (x_d, ZERO8, ZERO8) if x_d_fn is None else x_d_fn(k * adm.Ts)
        r = P(x_c) if x_c is not None else P(adm._x_c)
        w = np.zeros(6) if wrench_base is None else dqh.rotate_wrench(conj(r), wrench_base)
        ref = adm.step(xd, xd_dot, xd_ddot, w, r)
        x_c = ref.x_c
        refs.append(ref)
    return refs


def test_stays_exactly_at_desired_with_zero_wrench():
    adm = Admittance()
    adm.reset(X_D, X_D)
    refs = _run(adm, X_D, 500)
    # log(x_d* x_d) carries ~1e-17 of round-off; it must not grow
    for ref in refs:
        assert np.abs(ref.y).max() < 1e-16
        assert np.abs(ref.x_c_vec - vec8(X_D)).max() < 1e-15
        assert np.abs(ref.x_c_dot).max() < 1e-14 and np.abs(ref.x_c_ddot).max() < 1e-12


def test_constant_force_settles_to_static_equilibrium():
    """K_d y = −Γ_log: for K_d = 100 I and f_z = −4.3 N the compliant frame sinks ≈ 0.172 m."""
    adm = Admittance()
    adm.reset(X_D, X_D)
    f = np.array([0.0, 0.0, -4.3, 0.0, 0.0, 0.0])
    refs = _run(adm, X_D, int(60 / adm.Ts), wrench_base=f)
    last = refs[-1]
    gamma = dqh.g_log_from_log(last.y).T @ last.wrench_c
    assert np.abs(adm.K_d @ last.y + gamma).max() < 1e-6
    sink = vec4(translation(last.x_c))[3] - vec4(translation(X_D))[3]
    # K_d t = −2 f with t = p/2: p = −4 f / K_d = −0.172 m along z (the robot sinks)
    assert sink == pytest.approx(-4 * 4.3 / 100, rel=1e-4)
    assert np.linalg.norm(last.y_dot) < 1e-6


def test_constant_moment_settles_to_static_equilibrium():
    adm = Admittance()
    adm.reset(X_D, X_D)
    m = np.array([0.0, 0.0, 0.0, 0.5, -0.3, 0.8])
    last = _run(adm, X_D, int(60 / adm.Ts), wrench_base=m)[-1]
    gamma = dqh.g_log_from_log(last.y).T @ last.wrench_c
    assert np.abs(adm.K_d @ last.y + gamma).max() < 1e-6
    assert np.linalg.norm(last.y[:3]) > 1e-3  # it did rotate


def test_step_response_matches_poles_of_the_impedance():
    """Under a constant force the translational log coordinates obey the linear ODE exactly:
    1.5 ẗ + 300 ṫ + 100 t = −2 f (Γ_t = 2 f), solved in closed form from the roots s1, s2."""
    adm = Admittance()
    roots = np.roots([1.5, 300.0, 100.0])
    assert np.allclose(np.sort(adm.continuous_poles.real), np.sort(np.repeat(roots, 6)), rtol=1e-9)
    adm.reset(X_D, X_D)
    f = np.array([0.3, -0.2, 0.5])
    refs = _run(adm, X_D, 800, wrench_base=np.concatenate((f, np.zeros(3))))
    s1, s2 = roots
    for k in (1, 10, 100, 400, 799):
        t = k * adm.Ts
        shape = 1 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2)
        # f in the compliant frame equals the base-frame f rotated by r_c* (constant: θ stays 0)
        f_c = refs[k].wrench_c[:3]
        expected = -2 * f_c / 100 * shape
        assert np.abs(refs[k].y[3:] - expected).max() < 1e-12
        assert np.abs(refs[k].y[:3]).max() < 1e-15


def test_derivatives_agree_with_finite_differences_of_x_c():
    """ẋ_c, ẍ_c vs central differences of x_c, with a moving x_d and an active wrench."""
    Ts = 1e-4
    adm = Admittance(Ts=Ts)
    w_d = np.array([0.3, -0.2, 0.4, 0.1, 0.05, -0.1])

    def x_d_fn(t, h=1e-4):
        f = lambda s: X_D * exp(dqh.vec6_inv(w_d * np.sin(s)))  # noqa: E731
        v = lambda s: vec8(f(s))  # noqa: E731
        return f(t), (v(t + h) - v(t - h)) / (2 * h), (v(t + h) - 2 * v(t) + v(t - h)) / h**2

    x_c0 = exp(dqh.vec6_inv(np.array([0.1, 0.2, -0.1, 0.0, 0.1, 0.2]))) * X_D
    adm.reset(X_D, x_c0)
    refs = _run(adm, X_D, 3000, wrench_base=np.array([1.0, 2.0, -3.0, 0.1, 0.2, 0.3]), x_d_fn=x_d_fn)
    xs = np.array([r.x_c_vec for r in refs])
    for k in (1500, 2500):  # after the fast pole (−200 1/s) has died out
        fd1 = (xs[k + 1] - xs[k - 1]) / (2 * Ts)
        fd2 = (xs[k + 1] - 2 * xs[k] + xs[k - 1]) / Ts**2
        scale1 = np.abs(refs[k].x_c_dot).max()
        scale2 = np.abs(refs[k].x_c_ddot).max()
        assert np.abs(refs[k].x_c_dot - fd1).max() < 1e-3 * scale1
        assert np.abs(refs[k].x_c_ddot - fd2).max() < 2e-2 * scale2
        assert abs(np.linalg.norm(xs[k][:4]) - 1) < 1e-12  # x_c stays a unit DQ


def _rotation_path_length(refs):
    return sum(rotation_angle(P(conj(a.x_c) * b.x_c)) for a, b in zip(refs[:-1], refs[1:]))


def test_shortest_path_removes_unwinding():
    """x_d is 1.2π about z from x_c(0): the paper's loop turns 1.2π, shortest_path turns 0.8π."""
    x_c0 = X_D
    x_d = x_c0 * (np.cos(0.6 * np.pi) + k_ * np.sin(0.6 * np.pi))
    lengths = {}
    for flag in (False, True):
        adm = Admittance(shortest_path=flag)
        adm.reset(x_d, x_c0)
        refs = _run(adm, x_d, int(30 / adm.Ts))
        assert np.abs(refs[0].x_c_vec - vec8(x_c0)).max() < 1e-12  # starts at x_c(0), same sign
        lengths[flag] = _rotation_path_length(refs)
        final = refs[-1].x_c
        assert min(np.abs(vec8(final) - vec8(x_d)).max(), np.abs(vec8(final) + vec8(x_d)).max()) < 1e-3
    assert lengths[False] == pytest.approx(1.2 * np.pi, rel=2e-3)
    assert lengths[True] == pytest.approx(0.8 * np.pi, rel=2e-3)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"M_d": -1.0}, "M_d must be positive definite"),
        ({"B_d": np.ones((6, 6)) + np.triu(np.ones((6, 6)))}, "B_d must be symmetric"),
        ({"K_d": np.zeros(5)}, "K_d must be a scalar"),
        ({"K_d": np.full(6, np.nan)}, "K_d must be finite"),
        ({"Ts": 0.0}, "Ts must be"),
    ],
)
def test_bad_parameters(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        Admittance(**kwargs)


def test_non_finite_wrench_raises():
    adm = Admittance()
    adm.reset(X_D, X_D)
    with pytest.raises(NonFiniteError, match="wrench"):
        adm.step(X_D, ZERO8, ZERO8, np.array([0, 0, np.nan, 0, 0, 0.0]), P(X_D))


@pytest.mark.parametrize("scale", [1.0, 1e-3, 1e-8, 0.0])
def test_fused_hot_path_equals_the_dq_helpers(scale):
    """The admittance step's fused exp/Q8/Q̇8/G_log equals the reference helpers of dqadmittance.dq
    (themselves checked against dqrobotics and finite differences)."""
    from dqadmittance.admittance import _exp_and_derivatives, _gamma_log

    rng = np.random.default_rng(int(scale * 1e3))
    for _ in range(20):
        y, yd, ydd = rng.normal(size=6), rng.normal(size=6), rng.normal(size=6)
        y[:3] *= scale
        out = _exp_and_derivatives(y, yd, ydd)
        assert np.abs(out[:, 0] - vec8(exp(dqh.vec6_inv(y)))).max() < 1e-14
        assert np.abs(out[:, 1] - dqh.q8_log(y) @ yd).max() < 1e-13
        assert np.abs(out[:, 2] - (dqh.q8_dot_log(y, yd) @ yd + dqh.q8_log(y) @ ydd)).max() < 1e-12
        wrench = rng.normal(size=6)
        assert np.abs(_gamma_log(y, wrench) - dqh.g_log_from_log(y).T @ wrench).max() < 1e-13


def test_hot_path_wrench_rotation_equals_reference():
    from dqadmittance.admittance import _rotate_wrench

    rng = np.random.default_rng(2)
    for _ in range(20):
        r = P(exp(dqh.vec6_inv(np.concatenate((rng.normal(size=3), np.zeros(3))))))
        w = rng.normal(size=6)
        assert np.abs(_rotate_wrench(vec4(r), w) - dqh.rotate_wrench(r, w)).max() < 1e-14
