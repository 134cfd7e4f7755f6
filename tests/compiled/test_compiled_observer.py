"""The momentum observer's two implementations (issue 21): the compiled core
(``dqa::MomentumObserver``, observer.hpp) equals the NumPy reference
(:mod:`dqadmittance.sim.momentum_observer`) to round-off along a trajectory of the LWR4+ and
the Panda (friction model on, a bias taken, the wrench's damping active near a singularity),
and allocates nothing per sample (the C++ program test_alloc_observer)."""

import subprocess

import numpy as np
import pytest

from dqadmittance.errors import InvalidInputError
from dqadmittance.sim.momentum_observer import MomentumObserver, effector_jacobian
from dqadmittance.sim.testbed import robot_model

from .test_native import native_program

# poses away from a singularity (σ_min of the effector Jacobian ≈ 0.18, 0.20)
Q0 = {"lwr4": np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0]),
      "panda": np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])}


def _trajectory(robot, steps, Ts, singular=False):
    """(dq, tau, M, C, g, J) per sample along a smooth joint trajectory of the model."""
    rng = np.random.default_rng(3)
    q0 = Q0[robot.name] if robot.name in Q0 else 0.5 * (robot.q_min + robot.q_max)
    if singular:
        q0 = np.zeros(robot.n)  # the stretched arm: the wrench's damping is active
    w = rng.uniform(0.5, 2.0, robot.n)
    out = []
    for k in range(steps):
        t = k * Ts
        q = q0 + 0.3 * np.sin(w * t)
        dq = 0.3 * w * np.cos(w * t)
        T = robot.terms(q, dq)
        tau = T.g + 2.0 * np.sin(3.0 * t + np.arange(robot.n)) + rng.normal(0.0, 0.1, robot.n)
        out.append((dq, tau, T.M, T.C, T.g, effector_jacobian(robot, q)))
    return out


@pytest.mark.parametrize("name", ["lwr4", "panda"])
@pytest.mark.parametrize("singular", [False, True])
@pytest.mark.parametrize("midpoint", [False, True])
def test_compiled_equals_numpy_along_a_trajectory(name, singular, midpoint):
    robot = robot_model(name)
    Ts = 0.001
    kw = dict(friction_viscous=np.linspace(0.1, 0.7, 7), friction_coulomb=0.3, friction_velocity=0.02, midpoint=midpoint)
    a = MomentumObserver(7, Ts, 40.0, backend="compiled", **kw)
    b = MomentumObserver(7, Ts, 40.0, backend="numpy", **kw)
    assert a.discrete_gain == b.discrete_gain == pytest.approx((1.0 - np.exp(-40.0 * Ts)) / Ts, rel=1e-15)
    worst_r = worst_w = 0.0
    damped = 0
    for k, (dq, tau, M, C, g, J) in enumerate(_trajectory(robot, 1500, Ts, singular)):
        ra, rb = a.update(dq, tau, M, C, g), b.update(dq, tau, M, C, g)
        if k == 700:
            a.take_bias()
            b.take_bias()
        (wa, la), (wb, lb) = a.wrench(J), b.wrench(J)
        assert la == pytest.approx(lb, rel=1e-9, abs=1e-15)
        damped += la > 0.0
        scale_r = max(1.0, np.abs(rb).max())
        worst_r = max(worst_r, np.abs(ra - rb).max() / scale_r)
        worst_w = max(worst_w, np.abs(wa - wb).max() / max(1.0, np.abs(wb).max()))
    assert np.array_equal(a.bias, b.bias) or np.abs(a.bias - b.bias).max() < 1e-12 * max(1.0, np.abs(b.bias).max())
    assert worst_r < 1e-12, worst_r
    assert worst_w < 1e-10, worst_w
    assert (damped > 0) == singular


def test_observer_law_written_out():
    """Two samples of the law computed by hand: r₁ = K_d (M₁q̇₁ − M₀q̇₀ − Ts(τ̄ − τ_f + C₁ᵀq̇₁ − g₁)),
    τ̄ = τ₁, or ½ (τ₁ + τ₀) with midpoint."""
    rng = np.random.default_rng(0)
    n, Ts, K = 3, 0.002, 25.0
    A = rng.normal(size=(n, n))
    M0, M1 = A @ A.T + np.eye(n), A @ A.T + 2 * np.eye(n)
    C1, g1 = rng.normal(size=(n, n)), rng.normal(size=n)
    dq0, dq1, tau = rng.normal(size=n), rng.normal(size=n), rng.normal(size=n)
    fv, fc, vc = np.array([0.1, 0.2, 0.3]), np.array([0.5, 0.0, 1.0]), 0.05
    kd = (1.0 - np.exp(-K * Ts)) / Ts
    tf = fv * dq1 + fc * np.tanh(dq1 / vc)
    r1 = kd * (M1 @ dq1 - M0 @ dq0 - Ts * (tau - tf + C1.T @ dq1 - g1))
    tau0 = rng.normal(size=n)
    r1_mid = kd * (M1 @ dq1 - M0 @ dq0 - Ts * (0.5 * (tau + tau0) - tf + C1.T @ dq1 - g1))
    for backend in ("numpy", "compiled"):
        o = MomentumObserver(n, Ts, K, friction_viscous=fv, friction_coulomb=fc, friction_velocity=vc, backend=backend)
        assert np.all(o.update(dq0, tau, M0, C1, g1) == 0.0)
        np.testing.assert_allclose(o.update(dq1, tau, M1, C1, g1), r1, rtol=1e-13, atol=1e-13)
        o = MomentumObserver(n, Ts, K, friction_viscous=fv, friction_coulomb=fc, friction_velocity=vc, midpoint=True,
                             backend=backend)
        o.update(dq0, tau0, M0, C1, g1)
        np.testing.assert_allclose(o.update(dq1, tau, M1, C1, g1), r1_mid, rtol=1e-13, atol=1e-13)


def test_wrench_is_the_least_squares_solution_and_damped_near_a_singularity():
    """Away from a singularity the wrench solves Jᵀ w = r in least squares (numpy.linalg.lstsq);
    near one, it equals (J Jᵀ + λ² I)⁻¹ J r with λ² = (1 − (σ_min/ε)²) λ_max²."""
    rng = np.random.default_rng(1)
    J = rng.normal(size=(6, 7))
    for backend in ("numpy", "compiled"):
        o = MomentumObserver(7, 0.001, 50.0, backend=backend)
        o.update(np.zeros(7), np.zeros(7), np.eye(7), np.zeros((7, 7)), np.zeros(7))
        o.update(np.full(7, 0.1), np.zeros(7), np.eye(7), np.zeros((7, 7)), np.zeros(7))
        r = o.r
        w, lam2 = o.wrench(J)
        assert lam2 == 0.0
        np.testing.assert_allclose(w, np.linalg.lstsq(J.T, r, rcond=None)[0], rtol=1e-10, atol=1e-12)
        Js = J.copy()
        U, s, Vt = np.linalg.svd(Js, full_matrices=False)
        s[-1] = 0.01  # σ_min = 0.01 < ε = 0.05
        Js = U @ np.diag(s) @ Vt
        w, lam2 = o.wrench(Js)
        assert lam2 == pytest.approx((1.0 - (0.01 / 0.05) ** 2) * 0.05**2, rel=1e-9)
        np.testing.assert_allclose(w, np.linalg.solve(Js @ Js.T + lam2 * np.eye(6), Js @ r), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("backend", ["numpy", "compiled"])
def test_bad_inputs(backend):
    for kw in (dict(Ts=0.0), dict(gain=-1.0), dict(gain=np.nan), dict(friction_viscous=[1.0, 2.0]),
               dict(friction_coulomb=-1.0), dict(friction_velocity=0.0), dict(dls_epsilon=-1.0)):
        args = dict(Ts=0.001, gain=50.0) | kw
        with pytest.raises(InvalidInputError):
            MomentumObserver(7, backend=backend, **args)
    o = MomentumObserver(7, 0.001, backend=backend)
    o.update(np.zeros(7), np.zeros(7), np.eye(7), np.zeros((7, 7)), np.zeros(7))
    before = o.r_raw
    bad = np.zeros(7)
    bad[2] = np.nan
    with pytest.raises(InvalidInputError, match="finite"):
        o.update(bad, np.zeros(7), np.eye(7), np.zeros((7, 7)), np.zeros(7))
    assert np.array_equal(o.r_raw, before)
    with pytest.raises(InvalidInputError, match="shape"):
        o.wrench(np.zeros((6, 6)))


def test_observer_step_allocates_nothing():
    """10,000 samples of update() + wrench() (friction, bias, damping on some samples), N = 7 and
    Dynamic: zero heap allocations, with a canary the counter must see."""
    out = subprocess.run([str(native_program("test_alloc_observer"))], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "N=7: 10000 samples, 2000 damped, 0 allocations" in out.stdout
    assert "N=Dynamic: 10000 samples, 2000 damped, 0 allocations" in out.stdout
    assert out.stdout.rstrip().endswith("PASS: zero heap allocations in update() and wrench()")
