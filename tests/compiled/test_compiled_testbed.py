"""The testbed's per-step kernels against NumPy and the documented formulas — the torque
saturation (the core's dqa::saturate, through dqadmittance.compiled.testbed) and the C++ core's sensor model, estimator,
state monitor and motor limit (dqadmittance._core.testbed) — and the Safety / estimator objects
built on them."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from dqadmittance._core import testbed as core
from dqadmittance.compiled import testbed as kernel
from dqadmittance.errors import DivergenceError, InvalidInputError
from dqadmittance.sim.estimator import BackwardDifference
from dqadmittance.sim.safety import LIMIT_MARGIN, Safety
from dqadmittance.sim.testbed import lwr4_model

PROPERTY = settings(max_examples=50, deadline=None)
TAU_MAX = np.array([176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0])
seeds = st.integers(0, 2**32 - 1)


@pytest.fixture(scope="module")
def robot():
    return lwr4_model()


# -- saturation ----------------------------------------------------------------------------


@PROPERTY
@given(seed=seeds, spread=st.sampled_from([0.1, 0.9, 1.5, 5.0]))
def test_saturate_equals_clip_and_counts_clipped_joints(seed, spread):
    rng = np.random.default_rng(seed)
    tau = spread * TAU_MAX * rng.uniform(-1, 1, size=7)
    j = rng.integers(7)
    tau[j] = TAU_MAX[j] * rng.choice([-1.0, 1.0])  # one joint exactly at its limit: not clipped
    counts = rng.integers(0, 5, size=7).astype(np.int64)
    before = counts.copy()
    out, clipped, finite = kernel.saturate(tau, TAU_MAX, counts)
    expected = np.clip(tau, -TAU_MAX, TAU_MAX)
    assert finite is True
    assert np.array_equal(out, expected)
    over = np.abs(tau) > TAU_MAX
    assert clipped is bool(over.any())
    assert np.array_equal(counts - before, over.astype(np.int64))
    assert out is not tau


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_saturate_non_finite_counts_nothing(bad):
    tau = np.array([500.0, 0, 0, 0, 0, 0, 0])
    tau[3] = bad
    counts = np.zeros(7, dtype=np.int64)
    out, clipped, finite = kernel.saturate(tau, TAU_MAX, counts)
    assert finite is False and clipped is False
    assert np.array_equal(out, tau, equal_nan=True) and out is not tau
    assert not counts.any()


# -- monitoring ----------------------------------------------------------------------------


@PROPERTY
@given(seed=seeds, speed=st.sampled_from([0.0, 0.5, 2.0]), near=st.booleans())
def test_monitor_equals_numpy(robot, seed, speed, near):
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.q_min + 0.01, robot.q_max - 0.01)
    if near:  # put one joint within (or just outside) the margin of a limit
        j = rng.integers(7)
        q[j] = (robot.q_max[j] if rng.random() < 0.5 else robot.q_min[j]) + rng.uniform(-2, 2) * LIMIT_MARGIN
    dq = speed * robot.qd_max * rng.uniform(-1, 1, size=7)
    inv = 1.0 / robot.qd_max
    monitor = core.JointMonitor(robot.q_min, robot.q_max, robot.qd_max, 1e9, False, LIMIT_MARGIN)
    code = monitor.check(q, dq)
    r = np.abs(dq) * inv
    assert code == core.MONITOR_OK
    assert monitor.ratio == r.max() == monitor.max_speed_ratio
    assert monitor.joint == (int(np.argmax(r)) if r.max() > 0 else 0)
    at_limit = bool(np.any((q <= robot.q_min + LIMIT_MARGIN) | (q >= robot.q_max - LIMIT_MARGIN)))
    assert monitor.at_limit is at_limit and monitor.limit_steps == int(at_limit)
    assert monitor.overspeed_steps == int(r.max() > 1.0)


@pytest.mark.parametrize("which", ["q", "dq"])
def test_monitor_non_finite_state(robot, which):
    q, dq = np.zeros(7), np.zeros(7)
    (q if which == "q" else dq)[4] = np.nan
    monitor = core.JointMonitor(robot.q_min, robot.q_max, robot.qd_max, 5.0, False, LIMIT_MARGIN)
    assert monitor.check(q, dq) == core.MONITOR_NON_FINITE
    assert monitor.limit_steps == monitor.overspeed_steps == 0 and monitor.max_speed_ratio == 0.0


# -- estimator -----------------------------------------------------------------------------


@PROPERTY
@given(seed=seeds, alpha=st.sampled_from([0.0, 0.3, 0.85]), Ts=st.sampled_from([0.001, 0.005]))
def test_backward_difference_equals_formula(seed, alpha, Ts):
    rng = np.random.default_rng(seed)
    q0, q_prev, q = (rng.normal(size=7) for _ in range(3))
    est = core.BackwardDifference(7, Ts, alpha)
    for sample in (q0, q_prev):  # q̇₋, q̈₋ from two earlier samples
        est.update(sample)
    assert not est.ddq.flags.writeable  # a read-only view of the estimator's state
    dq_prev, ddq_prev = est.dq.copy(), est.ddq.copy()
    est.update(q)
    dq, ddq = est.dq, est.ddq
    # the estimator's docstring: q̇ = a q̇₋ + (1 − a)(q − q₋)/Ts ; q̈ = a q̈₋ + (1 − a)(q̇ − q̇₋)/Ts
    dq_exp = alpha * dq_prev + (1 - alpha) * (q - q_prev) / Ts
    ddq_exp = alpha * ddq_prev + (1 - alpha) * (dq_exp - dq_prev) / Ts
    assert np.allclose(dq, dq_exp, rtol=1e-12, atol=1e-12 / Ts)
    assert np.allclose(ddq, ddq_exp, rtol=1e-12, atol=1e-12 / Ts**2)


def test_estimator_on_a_quadratic_is_exact_and_filter_converges_on_a_ramp():
    Ts = 0.01
    est = BackwardDifference(3, Ts=Ts)
    c = np.array([1.0, -2.0, 0.5])
    outs = [est.update(c * (k * Ts) ** 2) for k in range(6)]
    for k in range(2, 6):  # q = c t²: q̇_k = c (2k − 1) Ts, q̈_k = 2 c
        _, dq, ddq = outs[k]
        assert np.allclose(dq, c * (2 * k - 1) * Ts, rtol=1e-12)
        assert np.allclose(ddq, 2 * c, rtol=1e-9)
    filt = BackwardDifference(1, Ts=Ts, cutoff_hz=5.0)
    a = np.exp(-2 * np.pi * 5.0 * Ts)
    assert filt.alpha == pytest.approx(a, rel=1e-15)
    v = [filt.update(np.array([0.7 * k * Ts]))[1][0] for k in range(300)]
    # first-order response to a velocity step 0.7 starting at sample 1: 0.7 (1 − a^k)
    assert np.allclose(v[1:], 0.7 * (1 - a ** np.arange(1, 300)), rtol=1e-9, atol=1e-12)


# -- F/T reading ---------------------------------------------------------------------------


@PROPERTY
@given(seed=seeds, c=st.floats(0.0, 0.1))
def test_ft_wrench_equals_formula(seed, c):
    rng = np.random.default_rng(seed)
    R = Rotation.random(random_state=seed % 2**31).as_matrix()
    sensordata = rng.normal(size=14)
    fa, ta = int(rng.integers(0, 4)), int(rng.integers(7, 11))
    weight = rng.uniform(0.1, 2.0) * np.array([0.0, 0.0, -9.81])
    out = core.ft_wrench(R.ravel().copy(), sensordata, fa, ta, weight, c)
    f_local = R.T @ weight  # site_xmat maps the site frame to the world
    expected = -np.concatenate((sensordata[fa:fa + 3], sensordata[ta:ta + 3])) \
        - np.concatenate((f_local, np.cross([0.0, 0.0, c], f_local)))
    assert np.allclose(out, expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("enc_noise, ft_std, alpha", [(0.0, 0.0, 0.0), (2e-6, 0.06, 0.0), (2e-6, 0.06, 0.8), (0.0, 0.06, 0.5)])
def test_read_sensors_equals_formula(enc_noise, ft_std, alpha):
    """Encoders: q + σ_e n then quantised; F/T: ς + bias + σ n (next draws), then the low-pass."""
    rng = np.random.default_rng(3)
    n, res = 7, 1e-5
    qpos = rng.normal(size=9)
    R = Rotation.random(random_state=3).as_matrix()
    sensordata, fa, ta, c = rng.normal(size=6), 0, 3, 0.005
    weight, bias = np.array([0.0, 0.0, -0.981]), rng.normal(size=6) * 0.01
    std = np.full(6, ft_std)
    normals = rng.normal(size=13)
    sensor = core.SensorModel(n, enc_noise, res, weight, c, bias, std, alpha, 0, fa, ta)
    k = n if enc_noise > 0 else 0
    assert sensor.normals_per_reading == k + (6 if ft_std > 0 else 0)
    # a first reading initialises the filter: its state is then that reading
    first = rng.normal(size=6)
    q1, w1, _ = sensor.read(qpos, R.ravel().copy(), first, normals)
    prev = sensor.filter_state
    assert np.array_equal(prev, w1) if alpha > 0 else not prev.any()
    q, w, w_true = sensor.read(qpos, R.ravel().copy(), sensordata, normals)
    q_exp = res * np.rint((qpos[:n] + enc_noise * normals[:n]) / res)
    w_true_exp = core.ft_wrench(R.ravel().copy(), sensordata, fa, ta, weight, c)
    w_exp = w_true_exp + bias + std * normals[k:k + 6]
    if alpha > 0:
        w_exp = alpha * prev + (1 - alpha) * w_exp
        assert np.allclose(sensor.filter_state, w_exp, rtol=0, atol=1e-13)  # the filter state is the reading
    else:
        assert np.array_equal(sensor.filter_state, prev)  # untouched without a filter
    sensor.reset()  # the next reading restarts the filter
    _, w_again, _ = sensor.read(qpos, R.ravel().copy(), sensordata, normals)
    assert np.array_equal(w_again, w_true_exp + bias + std * normals[k:k + 6])
    assert np.allclose(q, q_exp, rtol=0, atol=1e-15)
    assert np.array_equal(w_true, w_true_exp)
    assert np.allclose(w, w_exp, rtol=0, atol=1e-13)


# -- Safety --------------------------------------------------------------------------------


def test_safety_counters_equal_numpy_bookkeeping(robot):
    """A random sequence of commands and states: every counter as recomputed with NumPy."""
    rng = np.random.default_rng(21)
    safety = Safety.for_robot(robot)
    sat_steps, per_joint, limit_steps, over_steps, max_ratio = 0, np.zeros(7, dtype=np.int64), 0, 0, 0.0
    for k in range(300):
        tau = 1.2 * robot.tau_max * rng.uniform(-1, 1, size=7)
        out = safety.filter(tau, k)
        assert np.array_equal(out, np.clip(tau, -robot.tau_max, robot.tau_max))
        over = np.abs(tau) > robot.tau_max
        sat_steps += bool(over.any())
        per_joint += over
        assert safety.last_saturated is bool(over.any())
        q = rng.uniform(robot.q_min, robot.q_max)
        if rng.random() < 0.2:  # one joint within the margin of a limit
            j = rng.integers(7)
            q[j] = robot.q_max[j] - 0.5 * LIMIT_MARGIN if rng.random() < 0.5 else robot.q_min[j] + 0.5 * LIMIT_MARGIN
        dq = rng.uniform(0, 1.4) * robot.qd_max * rng.uniform(-1, 1, size=7)
        safety.check(q, dq, k)
        r = np.abs(dq) / robot.qd_max
        max_ratio = max(max_ratio, r.max())
        over_steps += bool(r.max() > 1.0)
        limit_steps += bool(np.any((q <= robot.q_min + LIMIT_MARGIN) | (q >= robot.q_max - LIMIT_MARGIN)))
    assert safety.saturated_steps == sat_steps > 0
    assert np.array_equal(safety.saturated_per_joint, per_joint)
    assert safety.limit_steps == limit_steps > 0
    assert safety.overspeed_steps == over_steps > 0
    assert safety.max_speed_ratio == pytest.approx(max_ratio, rel=1e-15)
    summary = safety.summary()
    assert summary["saturated_per_joint"] == [int(v) for v in per_joint]
    assert summary["limit_steps"] == limit_steps and summary["overspeed_steps"] == over_steps
    safety.reset()
    assert safety.saturated_steps == safety.limit_steps == safety.overspeed_steps == 0
    assert not safety.saturated_per_joint.any() and safety.max_speed_ratio == 0.0


def test_safety_divergence_and_bad_inputs(robot):
    safety = Safety.for_robot(robot, speed_bound_factor=3.0)
    q = 0.5 * (robot.q_min + robot.q_max)
    dq = np.zeros(7)
    dq[4] = 3.5 * robot.qd_max[4]
    with pytest.raises(DivergenceError, match="joint 5 speed") as info:
        safety.check(q, dq, step=9)
    assert info.value.step == 9
    assert safety.overspeed_steps == 1 and safety.max_speed_ratio == pytest.approx(3.5)
    dq[4] = 2.9 * robot.qd_max[4]  # over the limit, below the bound: counted, not raised
    safety.check(q, dq, step=10)
    assert safety.overspeed_steps == 2
    with pytest.raises(DivergenceError, match="non-finite joint state"):
        safety.check(np.full(7, np.nan), np.zeros(7), step=11)
    with pytest.raises(DivergenceError, match="non-finite torque"):
        safety.filter(np.array([0, 0, np.inf, 0, 0, 0, 0.0]), step=12)
    assert safety.saturated_steps == 0 and not safety.saturated_per_joint.any()
    with pytest.raises(InvalidInputError):
        safety.filter(np.zeros(6))
    with pytest.raises(InvalidInputError):
        safety.check(np.zeros(7), np.zeros((7, 1)))
    with pytest.raises(InvalidInputError):
        safety.check(np.zeros(8), np.zeros(8))


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-300.0, 300.0), min_size=7, max_size=7))
def test_clip_finite_matches_numpy_clip(values):
    tau = np.array(values)
    tau_max = np.array([176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0])
    out, finite = core.clip_finite(tau, tau_max)
    assert finite
    assert np.array_equal(out, np.clip(tau, -tau_max, tau_max))


@pytest.mark.parametrize("bad", (np.nan, np.inf, -np.inf))
def test_clip_finite_flags_non_finite(bad):
    tau = np.zeros(7)
    tau[4] = bad
    _, finite = core.clip_finite(tau, np.ones(7))
    assert not finite
