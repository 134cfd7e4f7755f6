"""The C++ testbed kernels (dqadmittance._core.testbed: sensors.hpp, estimator.hpp, safety.hpp)
against NumPy re-statements of their arithmetic, step by step over sequences (state carried
across steps), and the C++ allocation test (cpp/tests/test_alloc_testbed.cpp) run as a binary."""

import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dqadmittance._core import testbed as core


# -- sensor model ---------------------------------------------------------------------------


@pytest.mark.parametrize("enc_noise, res, ft_std, alpha", [(0.0, 0.0, 0.0, 0.0), (2e-6, 1e-5, 0.06, 0.0),
                                                           (2e-6, 1e-5, 0.06, 0.85), (0.0, 1e-5, 0.0, 0.5)])
def test_sensor_model_sequence_equals_numpy(enc_noise, res, ft_std, alpha):
    rng = np.random.default_rng(4)
    n, T, fa, ta, c = 7, 60, 2, 9, 0.005
    weight, bias = np.array([0.0, 0.0, -0.981]), rng.normal(size=6) * 0.01
    std = np.array([ft_std] * 3 + [ft_std / 60] * 3)
    sensor = core.SensorModel(n, enc_noise, res, weight, c, bias, std, alpha, 0, fa, ta)
    per = sensor.normals_per_reading
    normals = rng.standard_normal((T, per))
    w_filt = None
    for k in range(T):
        qpos = rng.normal(size=n + 2)
        R = Rotation.random(random_state=k).as_matrix()
        sensordata = rng.normal(size=14) * 5
        q, w, w_true = sensor.read(qpos, R.ravel().copy(), sensordata, normals[k])
        # NumPy, the same operations in the same order
        q_exp = qpos[:n].copy()
        if enc_noise > 0:
            q_exp = q_exp + enc_noise * normals[k, :n]
        if res > 0:
            q_exp = res * np.rint(q_exp / res)
        f = np.array([R[0, 0] * weight[0] + R[1, 0] * weight[1] + R[2, 0] * weight[2],
                                                 R[0, 1] * weight[0] + R[1, 1] * weight[1] + R[2, 1] * weight[2],
                                                 R[0, 2] * weight[0] + R[1, 2] * weight[1] + R[2, 2] * weight[2]])
        true_exp = np.array([-sensordata[fa] - f[0], -sensordata[fa + 1] - f[1], -sensordata[fa + 2] - f[2],
                             -sensordata[ta] + c * f[1], -sensordata[ta + 1] - c * f[0], -sensordata[ta + 2]])
        w_exp = true_exp + bias
        if ft_std > 0:
            w_exp = w_exp + std * normals[k, per - 6:]
        if alpha > 0:
            if w_filt is not None:
                w_exp = alpha * w_filt + (1.0 - alpha) * w_exp
            w_filt = w_exp
        assert np.array_equal(q, q_exp) and np.array_equal(w_true, true_exp) and np.array_equal(w, w_exp), k
        assert np.array_equal(sensor.q, q) and np.array_equal(sensor.wrench, w)  # the views show the same


def test_sensor_model_reads_mjdata_of_a_plant():
    from dqadmittance.sim.mujoco_plant import MujocoPlant

    plant = MujocoPlant("lwr4", seed=2)
    meas = plant.measure()
    d, s = plant.data, plant._sensor
    w_true = core.ft_wrench(d.site_xmat[plant._site].copy(), d.sensordata.copy(), plant._fa, plant._ta,
                            plant._tool_weight, plant._tool_com[2])
    assert np.array_equal(plant.last_true_wrench, w_true)
    assert np.abs(meas.q - d.qpos[:7]).max() < 1e-4 and s.filter_started
    assert np.array_equal(s.q, meas.q) and np.array_equal(s.wrench, meas.wrench)


def test_sensor_model_refuses_bad_parameters():
    z3, z6 = np.zeros(3), np.zeros(6)
    with pytest.raises(ValueError):
        core.SensorModel(0, 0.0, 0.0, z3, 0.0, z6, z6, 0.0)
    with pytest.raises(ValueError):
        core.SensorModel(7, -1.0, 0.0, z3, 0.0, z6, z6, 0.0)
    with pytest.raises(ValueError):
        core.SensorModel(7, 0.0, 0.0, z3, 0.0, z6, z6, 1.5)
    with pytest.raises(ValueError):
        core.SensorModel(7, 0.0, 0.0, np.zeros(4), 0.0, z6, z6, 0.0)
    s = core.SensorModel(7, 1e-6, 0.0, z3, 0.0, z6, z6, 0.0)
    with pytest.raises(ValueError, match="normals"):
        s.read(np.zeros(7), np.eye(3).ravel(), np.zeros(6), np.zeros(3))  # 7 draws needed
    with pytest.raises(TypeError):  # no silent conversion: float64, contiguous only
        s.read(np.zeros(7, dtype=np.float32), np.eye(3).ravel(), np.zeros(6), np.zeros(7))


# -- estimator ------------------------------------------------------------------------------


@pytest.mark.parametrize("n, alpha", [(7, 0.0), (3, 0.0), (7, 0.73), (1, 0.2)])
def test_estimator_sequence_equals_numpy(n, alpha):
    rng = np.random.default_rng(n)
    Ts = 0.005
    inv = 1.0 / Ts
    est = core.BackwardDifference(n, Ts, alpha)
    q_prev = dq = ddq = None
    for k in range(50):
        q = rng.normal(size=n)
        est.update(q)
        if q_prev is None:
            dq, ddq = np.zeros(n), np.zeros(n)
        else:
            v = (q - q_prev) * inv
            if alpha > 0:
                v = alpha * dq + (1.0 - alpha) * v
                ddq = alpha * ddq + (1.0 - alpha) * (v - dq) * inv
            else:
                ddq = (v - dq) * inv
            dq = v
        q_prev = q
        assert np.array_equal(est.q, q) and np.array_equal(est.dq, dq) and np.array_equal(est.ddq, ddq), k
    est.reset()
    est.update(np.ones(n))
    assert not est.dq.any() and not est.ddq.any() and est.started
    with pytest.raises(ValueError):
        core.BackwardDifference(3, 0.0, 0.0)
    with pytest.raises(ValueError):
        est.update(np.zeros(n + 1))


# -- monitor --------------------------------------------------------------------------------


@pytest.mark.parametrize("reflex", [False, True])
def test_monitor_sequence_equals_numpy(reflex):
    rng = np.random.default_rng(9)
    n, margin, factor = 7, 1e-3, 3.0
    q_min, q_max = -rng.uniform(1, 3, n), rng.uniform(1, 3, n)
    qd_max = rng.uniform(1, 4, n)
    mon = core.JointMonitor(q_min, q_max, qd_max, factor, reflex, margin)
    over = limit = 0
    top = 0.0
    for k in range(400):
        q = rng.uniform(q_min, q_max)
        if rng.random() < 0.2:
            j = rng.integers(n)
            q[j] = (q_max[j] if rng.random() < 0.5 else q_min[j]) + rng.uniform(-2, 2) * margin
        dq = rng.uniform(0, 1.5 if k % 50 else 4.0) * qd_max * rng.uniform(-1, 1, n)
        if rng.random() < 0.03:
            (q if rng.random() < 0.5 else dq)[rng.integers(n)] = np.nan
        code = mon.check(q, dq)
        ok = np.isfinite(q) & np.isfinite(dq)
        r = np.where(ok, np.abs(dq) * (1.0 / qd_max), 0.0)
        if not ok.all():
            assert code == core.MONITOR_NON_FINITE
        else:
            top = max(top, r.max())
            if r.max() > 1.0:
                over += 1
            if r.max() > factor:
                assert code == core.MONITOR_SPEED_BOUND
            elif r.max() > 1.0 and reflex:
                assert code == core.MONITOR_SPEED_REFLEX
            else:
                assert code == core.MONITOR_OK
                limit += bool(np.any((q <= q_min + margin) | (q >= q_max - margin)))
        assert mon.ratio == r.max() and mon.joint == (int(np.argmax(r)) if r.max() > 0 else 0)
        assert (mon.overspeed_steps, mon.limit_steps, mon.max_speed_ratio) == (over, limit, top), k
    assert over > 0 and limit > 0
    with pytest.raises(ValueError):
        core.JointMonitor(q_max, q_min, qd_max, factor, reflex, margin)  # q_min > q_max


# -- sensor guard ---------------------------------------------------------------------------


def _numpy_guard(q, w, k, faults, frozen, lim, hold_max, good, held):
    """The guard's documented arithmetic in NumPy/plain Python (fault injection, then the
    checks of each sensor); returns (bits, out, events) with events[s] = (channel, value, why, held)."""
    n = q.shape[0]
    out = np.concatenate((q, w))
    code = 0
    for f, (kind, k0, k1, ch, mag) in enumerate(faults):
        if not k0 <= k < k1:
            continue
        code |= core.INJECTED
        kind, ch = int(kind), int(ch)
        if kind in (core.FAULT_ENCODER_GLITCH, core.FAULT_ENCODER_FREEZE):
            idx = range(n) if ch < 0 else [ch]
            for i in idx:
                if kind == core.FAULT_ENCODER_GLITCH:
                    out[i] += mag
                else:
                    if k == k0:
                        frozen[f, i] = out[i]
                    out[i] = frozen[f, i]
        else:
            for i in (range(6) if ch < 0 else [ch]):
                out[n + i] = np.nan if kind == core.FAULT_FT_DROPOUT else out[n + i] + mag
    events = [(0, 0.0, 0, 0), (0, 0.0, 0, 0)]
    for s, (at, size, held_bit, fault_bit) in enumerate(((0, n, core.ENC_HELD, core.ENC_FAULT), (n, 6, core.FT_HELD, core.FT_FAULT))):
        seen = held[n + 6 + s] != 0
        recorded = fault = False
        for c in range(size):
            i = at + c
            v = out[i]
            why = 0
            if not np.isfinite(v):
                why = core.WHY_NONFINITE
            elif v < lim[0, i] or v > lim[1, i]:
                why = core.WHY_RANGE
            elif seen and abs(v - good[i]) > (held[i] + 1) * lim[2, i] + lim[3, i]:
                why = core.WHY_JUMP
            if why == 0:
                held[i], good[i] = 0, v
                continue
            stop = not seen or held[i] >= hold_max
            if not recorded or (stop and not fault):
                events[s] = (c, v, why, int(held[i]))
                recorded = True
            if stop:
                fault = True
            else:
                held[i] += 1
                out[i] = good[i]
                code |= held_bit
        if fault:
            code |= fault_bit
        held[n + 6 + s] = 1
    return code, out, events


@pytest.mark.parametrize("seed", range(4))
def test_guard_with_faults_equals_numpy(seed):
    rng = np.random.default_rng(seed)
    n, T, hold_max = 7, 400, 3
    lim = np.empty((4, n + 6))
    lim[0, :n], lim[1, :n], lim[2, :n], lim[3, :n] = -3.0, 3.0, 0.05, 3e-5
    lim[0, n:], lim[1, n:], lim[2, n:], lim[3, n:] = -100.0, 100.0, 20.0, 0.6
    faults = []
    for _ in range(12):
        kind = int(rng.integers(5))
        k0 = int(rng.integers(1, T - 20))
        size = n if kind >= 3 else 6
        ch = int(rng.integers(-1, size))
        mag = 0.0 if kind in (1, 4) else float(rng.choice([0.01, 0.3, 1e3]) * rng.choice([-1, 1]))
        faults.append((kind, k0, k0 + int(rng.integers(1, 8)), ch, mag))
    faults.append((0, 10, 2**62, 4, 0.2))  # to the end (k_end as the Python guard sets it)
    table = np.array(faults, dtype=float)
    guard = core.SensorGuard(n, lim, hold_max, table)
    frozen, good, held = np.zeros((len(faults), n)), np.zeros(n + 6), np.zeros(n + 8, dtype=np.int64)
    q = np.cumsum(rng.normal(0, 0.005, (T, n)), axis=0)
    w = np.cumsum(rng.normal(0, 2.0, (T, 6)), axis=0) * 0.2
    failures = held_readings = 0
    for k in range(T):
        bits = guard.read(q[k], w[k], k)
        ref_bits, ref_out, ref_events = _numpy_guard(q[k], w[k], k, faults, frozen, lim, hold_max, good, held)
        assert bits == ref_bits, k
        assert np.array_equal(np.concatenate((guard.q_out, guard.w_out)), ref_out, equal_nan=True), k
        assert np.array_equal(guard.good, good), k
        for s in (0, 1):
            got, exp = guard.event(s), ref_events[s]
            assert got[0] == exp[0] and got[2] == exp[2] and got[3] == exp[3], (k, s)
            assert got[1] == exp[1] or (np.isnan(got[1]) and np.isnan(exp[1])), (k, s)
        held_readings += bool(bits & (core.ENC_HELD | core.FT_HELD))
        if bits & (core.ENC_FAULT | core.FT_FAULT):
            failures += 1
            guard.reset()
            frozen[:], good[:], held[:] = 0.0, 0.0, 0
    assert held_readings > 0, failures  # the hold path ran
    with pytest.raises(ValueError):
        core.SensorGuard(n, lim[:, :-1].copy(), hold_max, table)
    with pytest.raises(ValueError):
        core.SensorGuard(n, lim, hold_max, np.array([[7.0, 0, 1, 0, 0]]))  # unknown kind
    with pytest.raises(ValueError):
        core.SensorGuard(n, lim, hold_max, np.array([[0.0, 0, 1, 6, 0]]))  # F/T channel 6


# -- allocation test (C++) ------------------------------------------------------------------


def _alloc_binary() -> Path:
    """The package's _native/ first, then build/dev/ (dqadmittance.core.native_binary); a
    missing binary fails the test (it is part of the build), never skips it."""
    from dqadmittance.core import native_binary

    try:
        return native_binary("test_alloc_testbed")
    except FileNotFoundError as err:
        pytest.fail(f"{err} (pip install . or make core-dev builds it)")


def test_cpp_testbed_kernels_allocate_nothing_per_step():
    proc = subprocess.run([str(_alloc_binary())], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "canary: " in proc.stdout and "PASS: zero heap allocations" in proc.stdout
    assert proc.stdout.count(" 0 allocations") == 2  # N = 7 and N = Dynamic
