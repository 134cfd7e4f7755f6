"""Sensor faults as the user meets them: each scheduled fault gives the documented status, reason,
partial log and counts (``dqadmittance.sim.safety``, "Faults"); the guard's arithmetic against an
independent re-implementation; the event counts in campaign records and metrics.csv."""

import json

import numpy as np
import pandas as pd
import pytest
from dqrobotics import DQ

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from dqadmittance.errors import ConfigError, InvalidInputError
from dqadmittance.experiments.campaign import campaign_pairs, run_campaign
from dqadmittance.experiments.config import load_config
from dqadmittance.experiments.executors import SerialExecutor
from dqadmittance.experiments.sim_adapter import to_trial_spec
from dqadmittance.experiments.store import ResultsStore
from dqadmittance.sim.plant import Measurement
from dqadmittance.sim.safety import SensorFault, SensorGuard
from dqadmittance.sim.testbed import Payload, get_preset, lwr4_model
from dqadmittance.sim.trial import TrialSpec, run_trial

LWR4 = get_preset("lwr4")
UNCHECKED = LWR4.replace(sensor_checks=False)
Q_D = [0.3, 0.3, 1.2, -1.2, 0.3, 0.6, 0.3]  # a short motion from the paper's q0
EVENT_KEYS = {"saturated_steps", "overspeed_steps", "joint_limit_steps", "sensor_events"}


def _trial(controller="tidfl", duration=1.0, faults=(), testbed=LWR4, **kwargs):
    spec = TrialSpec(controller=controller, duration=duration, testbed=testbed, sensor_faults=faults, **kwargs)
    return run_trial(spec, on_divergence="return")


def _speed_ratio(log) -> float:
    return log.meta["safety"]["max_speed_ratio"]


# -- F/T spike, encoder glitch: held, the trial is "ok", counted ------------------------------


@pytest.mark.parametrize("controller", ["tidfl", "tpid"])
def test_ft_spike_is_held_trial_ok_and_counted(controller):
    spike = SensorFault("ft_spike", time=0.5, duration=0.005, channel=2, magnitude=1000.0)  # one reading
    log = _trial(controller, faults=[spike])
    assert log.meta["status"] == "ok" and len(log) == 200 and log.meta["reason"] == ""
    assert set(log.meta["events"]) == EVENT_KEYS
    assert log.meta["events"]["sensor_events"] == 1
    (event,) = log.meta["sensor"]["first_events"]
    assert event["step"] == 100 and event["sensor"] == "ft" and event["channel"] == 2 and event["why"] == "out of range"
    # the spike + the reading it was added to: the same trial without the fault reads that at
    # step 100 (same seeds; identical up to the fault)
    clean = _trial(controller)
    assert event["value"] == pytest.approx(1000.0 + clean.wrench_eff[100, 2], rel=1e-12)
    assert log.wrench_eff[100, 2] == log.wrench_eff[99, 2]  # the last good value was used
    assert np.abs(log.wrench_eff).max() < 5.0
    assert _speed_ratio(log) < 0.1
    # what the check prevents: unchecked, the same spike drives the arm ~3x beyond its speed
    # limit, and the trial would still read "ok"
    unchecked = _trial(controller, faults=[spike], testbed=UNCHECKED)
    assert unchecked.meta["status"] == "ok" and unchecked.meta["events"]["sensor_events"] == 0
    assert _speed_ratio(unchecked) > 2.5 and unchecked.meta["events"]["overspeed_steps"] > 5


@pytest.mark.parametrize("magnitude, why", [(1.0, "jump"), (1e6, "out of range")])
def test_encoder_glitch_is_held(magnitude, why):
    glitch = SensorFault("encoder_glitch", time=0.5, duration=0.005, channel=1, magnitude=magnitude)
    log = _trial("tidfl", faults=[glitch])
    assert log.meta["status"] == "ok" and len(log) == 200
    assert log.meta["events"]["sensor_events"] == 1
    assert log.meta["sensor"]["first_events"] == [
        {"step": 100, "sensor": "encoder", "channel": 1, "value": log.meta["sensor"]["first_events"][0]["value"], "why": why}
    ]
    assert log.meta["sensor"]["first_events"][0]["value"] == pytest.approx(log.q_true[100, 1] + magnitude, abs=1e-4)
    assert log.q[100, 1] == log.q[99, 1]
    assert np.abs(log.q - log.q_true).max() < 1e-3
    assert _speed_ratio(log) < 0.1
    unchecked = _trial("tidfl", faults=[glitch], testbed=UNCHECKED)
    assert unchecked.meta["status"] != "sensor_fault" and _speed_ratio(unchecked) > 2.5


# -- F/T dropout: short held, long "sensor_fault" (never "diverged") --------------------------


def test_ft_dropout_short_is_held():
    log = _trial("tac", duration=0.5, faults=[SensorFault("ft_dropout", time=0.25, duration=0.01)])  # 2 readings
    assert log.meta["status"] == "ok" and len(log) == 100
    assert log.meta["events"]["sensor_events"] == 2  # one per held reading (all 6 channels each)
    assert [e["step"] for e in log.meta["sensor"]["first_events"]] == [50, 51]
    assert np.all(np.isfinite(log.wrench_eff))
    assert np.array_equal(log.wrench_eff[50], log.wrench_eff[49]) and np.array_equal(log.wrench_eff[51], log.wrench_eff[49])


@pytest.mark.parametrize("controller", ["tidfl", "tpid", "tac"])
def test_ft_dropout_long_stops_as_sensor_fault_not_diverged(controller):
    dropout = SensorFault("ft_dropout", time=0.3, duration=0.1)  # 20 readings from step 60
    spec = TrialSpec(controller=controller, duration=1.0, testbed=LWR4, sensor_faults=[dropout])
    log = run_trial(spec)  # on_divergence="raise": a sensor fault is returned, not raised
    assert log.meta["status"] == "sensor_fault"
    assert log.meta["reason"] == (
        "F/T channel fx (w[0]) implausible after 4 held readings (hold limit 4 = 0.02 s): value nan N, non-finite"
    )
    # the partial log: readings 60-63 held, reading 64 stopped the trial before its step ran
    assert len(log) == 64 and log.meta["steps"] == 64 and log.meta["stop_step"] == 64
    assert log.meta["events"]["sensor_events"] == 4
    assert np.all(log.wrench_eff[60:64] == log.wrench_eff[59])
    clean = run_trial(spec.replace(sensor_faults=(), duration=0.3))
    for key in log.fields:
        assert np.array_equal(log[key][:60], clean[key]), key


def test_hold_time_is_the_configured_bound():
    dropout = SensorFault("ft_dropout", time=0.3, duration=0.1)  # 20 readings
    longer = _trial(duration=0.6, faults=[dropout], testbed=LWR4.replace(sensor_hold_time=0.05))
    assert longer.meta["status"] == "sensor_fault" and longer.meta["stop_step"] == 60 + 10
    assert longer.meta["events"]["sensor_events"] == 10 and longer.meta["sensor"]["hold_max"] == 10
    bridged = _trial(duration=0.6, faults=[dropout], testbed=LWR4.replace(sensor_hold_time=0.1))
    assert bridged.meta["status"] == "ok" and bridged.meta["events"]["sensor_events"] == 20
    none = _trial(duration=0.6, faults=[dropout], testbed=LWR4.replace(sensor_hold_time=0.0))
    assert none.meta["status"] == "sensor_fault" and none.meta["stop_step"] == 60
    assert "with no hold allowed" in none.meta["reason"]


def test_implausible_first_reading_has_nothing_to_hold():
    log = _trial(duration=0.2, faults=[SensorFault("encoder_glitch", time=0.0, duration=0.005, channel=3, magnitude=1e6)])
    assert log.meta["status"] == "sensor_fault" and len(log) == 0 and log.meta["stop_step"] == 0
    assert log.meta["reason"].startswith("encoder of joint 4 (q[3]) implausible at the first reading (no good value to hold)")


# -- F/T bias step within range: not detectable, passed on as a real force --------------------


def test_ft_bias_step_within_range_is_passed_through_and_moves_the_admittance():
    bias = SensorFault("ft_bias_step", time=0.2, duration=None, channel=2, magnitude=2.0)  # +2 N on fz
    log = _trial("tac", duration=1.5, faults=[bias])
    clean = _trial("tac", duration=1.5)
    assert log.meta["status"] == "ok" and log.meta["events"]["sensor_events"] == 0
    for key in log.fields:  # identical up to the first biased reading (step 40)
        assert np.array_equal(log[key][:40], clean[key][:40]), key
    assert np.allclose(log.wrench_eff[40] - clean.wrench_eff[40], [0, 0, 2.0, 0, 0, 0], rtol=0, atol=1e-12)
    # the admittance yields along the (world-frame) direction of the biased force, as to a real one

    def position(vec):
        return DQ(vec).translation().vec3()

    r = DQ(log.x[40]).P()
    f_world = (r * DQ([0, 0, 0, 1.0]) * r.conj()).vec3()  # the sensor z axis in the world frame
    shift = position(log.x_c[-1]) - position(clean.x_c[-1])
    assert shift @ f_world > 1e-3  # > 1 mm along the force
    assert np.linalg.norm(shift - (shift @ f_world) * f_world) < 0.2 * abs(shift @ f_world)


# -- encoder freeze: plausible reading by reading; its thaw is detected -----------------------


def test_encoder_freeze_is_not_detected_while_frozen_and_its_thaw_is():
    freeze = SensorFault("encoder_freeze", time=0.2, duration=0.5, channel=5)  # steps 40-139
    log = _trial("tac", duration=1.5, faults=[freeze], q_d=Q_D)
    clean = _trial("tac", duration=0.205, q_d=Q_D)
    assert np.all(log.q[40:140, 5] == clean.q[40, 5])  # stuck at its reading at the start
    events = log.meta["sensor"]["first_events"]
    assert all(e["step"] >= 140 for e in events)  # nothing while frozen
    # blind on joint 6, the controller drove it ~2 rad away; when the encoder thaws the reading
    # jumps further than the joint can move in the hold time: a sensor fault, not a divergence
    assert abs(log.q_true[139, 5] - clean.q[40, 5]) > 1.0
    assert log.meta["status"] == "sensor_fault" and log.meta["stop_step"] == 144
    assert log.meta["reason"].startswith("encoder of joint 6 (q[5]) implausible after 4 held readings")
    assert "from the last good value" in log.meta["reason"]
    # a joint that stays put while frozen: nothing detectable, nothing happens
    still = _trial("tac", duration=1.0, faults=[SensorFault("encoder_freeze", time=0.2, duration=0.5, channel=0)], q_d=Q_D)
    assert still.meta["status"] == "ok" and still.meta["events"]["sensor_events"] == 0


# -- torque saturation, singular pose, huge payload, speed reflex ---------------------------


def test_torque_saturation_is_counted():
    log = _trial("tpid", duration=0.3, q_d=Q_D, controller_options={"K_Pq": 4000.0})
    saturated = int(np.any(log.tau_cmd != log.tau_applied, axis=1).sum())
    assert saturated > 0
    assert log.meta["events"]["saturated_steps"] == saturated == log.meta["saturated_steps"]
    assert log.meta["status"] in ("ok", "diverged") and log.meta["events"]["sensor_events"] == 0


def test_near_singular_campaign_pair_diverges_and_is_recorded_as_such():
    """Pair s1-d04 of the default seed (rejected by the kinematic screen) meets a singularity:
    every controller diverges — recorded "diverged" with the speed reason, never as a sensor
    fault (the encoder jump bound is twice the divergence bound)."""
    pairs = {p.label: p for p in campaign_pairs(load_config(overrides={"campaign.screen": False}))}
    pair = pairs["s1-d04"]
    for controller in ("tidfl", "tpid", "tac"):
        log = _trial(controller, duration=2.0, q0=pair.q0, q_d=pair.q_d, seed=pair.noise_seed)
        assert log.meta["status"] == "diverged", controller
        assert "beyond the bound" in log.meta["reason"] and "(5 x the limit)" in log.meta["reason"]
        assert log.meta["events"]["sensor_events"] == 0 and log.meta["events"]["overspeed_steps"] > 0
        assert 100 < len(log) < 400


def test_huge_payload_saturates_and_the_outcome_is_recorded_with_its_reason():
    payload = Payload(20.0, 0.06, t_on=0.2)  # 20 kg: beyond the LWR4+'s 7 kg and the Mini45's range
    log = _trial("tidfl", duration=2.0, payload=payload)
    assert log.meta["events"]["saturated_steps"] > 10
    # the F/T sensor (ATI Mini45 SI-145-5 range: 290 N on fz) is overloaded: a sensor fault
    assert log.meta["status"] == "sensor_fault"
    assert log.meta["reason"].startswith("F/T channel fz (w[2]) implausible after 4 held readings")
    # with a sensor of a larger range the controller's own outcome shows: it cannot hold 20 kg
    big = _trial("tidfl", duration=2.0, payload=payload, testbed=LWR4.replace(ft_range=(2000.0,) * 3 + (100.0,) * 3))
    assert big.meta["status"] == "diverged" and "beyond the bound" in big.meta["reason"]
    assert big.meta["events"]["saturated_steps"] > 10 and big.meta["events"]["sensor_events"] == 0


def test_speed_reflex_stops_the_trial_as_the_real_arm_would():
    off = _trial("tpid", duration=0.2, q_d=Q_D)
    assert off.meta["status"] == "ok" and off.meta["events"]["overspeed_steps"] >= 1  # counted, runs on
    on = _trial("tpid", duration=0.2, q_d=Q_D, testbed=LWR4.replace(speed_reflex=True))
    assert on.meta["status"] == "safety_stop"
    assert on.meta["reason"].startswith("speed reflex: joint 6 speed")
    assert "beyond its limit 3.21 rad/s" in on.meta["reason"]
    assert len(on) == on.meta["stop_step"] == 1
    for key in on.fields:
        assert np.array_equal(on[key], off[key][:1]), key
    assert on.meta["safety"]["speed_reflex"] is True and off.meta["safety"]["speed_reflex"] is False


# -- the guard against an independent implementation --------------------------------------


def _reference_guard(readings, lower, upper, step, margin, hold_max):
    """Plain-Python reading of the documented rule, one sensor: per channel, implausible if
    non-finite, outside [lower, upper] or farther than (held + 1) step + margin from the last
    good value; held up to hold_max times. Returns (the values passed on, the fault step or None)."""
    good, held, out = None, None, []
    for k, x in enumerate(readings):
        row = []
        for i, v in enumerate(x):
            bad = not np.isfinite(v) or v < lower[i] or v > upper[i]
            if not bad and good is not None:
                bad = abs(v - good[i]) > (held[i] + 1) * step[i] + margin[i]
            if bad:
                if good is None or held[i] >= hold_max:
                    return out, k
                row.append(good[i])
                held[i] += 1
            else:
                row.append(v)
                if good is not None:
                    good[i], held[i] = v, 0
        if good is None:
            good, held = list(x), [0] * len(x)
        out.append(row)
    return out, None


@pytest.mark.parametrize("seed", range(6))
def test_guard_matches_an_independent_reference(seed):
    rng = np.random.default_rng(seed)
    robot = lwr4_model()
    cfg = LWR4.replace(sensor_hold_time=0.015)  # hold_max 3
    guard = SensorGuard(robot, 0.005, cfg)
    T = 300
    q = np.cumsum(rng.normal(0, 0.01, (T, 7)), axis=0) * 0.5
    w = np.cumsum(rng.normal(0, 3.0, (T, 6)), axis=0) * 0.2
    for _ in range(25):  # corrupt some readings: NaN, out of range, jumps
        k, i, kind = rng.integers(1, T), rng.integers(0, 7), rng.integers(0, 3)
        q[k, i] = (np.nan, 1e6, q[k, i] + rng.choice([-1, 1]) * rng.uniform(0.05, 0.5))[kind]
        k, i = rng.integers(1, T), rng.integers(0, 6)
        w[k, i] = (np.nan, 1e4, w[k, i] + rng.choice([-1, 1]) * rng.uniform(20.0, 200.0))[kind]
    ref_q, fault_q = _reference_guard(q, guard.lim_q[0], guard.lim_q[1], guard.lim_q[2], guard.lim_q[3], guard.hold_max)
    ref_w, fault_w = _reference_guard(w, guard.lim_w[0], guard.lim_w[1], guard.lim_w[2], guard.lim_w[3], guard.hold_max)
    stop = min(s for s in (fault_q, fault_w, T) if s is not None)
    got_q, got_w = [], []
    fault = None
    for k in range(T):
        try:
            m = guard.read(Measurement(k * 0.005, q[k].copy(), w[k].copy()), k)
        except Exception as err:  # noqa: BLE001 - checked below
            fault = (k, err)
            break
        got_q.append(m.q)
        got_w.append(m.wrench)
    assert (fault[0] if fault else T) == stop
    if fault:
        assert type(fault[1]).__name__ == "SensorFaultError" and fault[1].step == stop
        assert fault[1].sensor == ("encoder" if fault_q == stop else "ft")
    assert np.array_equal(np.array(got_q), np.array(ref_q[:stop]))
    assert np.array_equal(np.array(got_w), np.array(ref_w[:stop]))
    assert guard.events == sum(
        int(not np.array_equal(a, b)) for a, b in zip(np.array(got_q), q[:stop])
    ) + sum(int(not np.array_equal(a, b)) for a, b in zip(np.array(got_w), w[:stop]))


def test_auto_bounds_derived_from_limits_filter_and_ts():
    robot = lwr4_model()
    guard = SensorGuard(robot, 0.005, LWR4)
    a = np.exp(-2 * np.pi * 5.0 * 0.005)
    assert np.allclose(guard.lim_w[2], (1 - a) * 2 * np.array([145, 145, 290, 5, 5, 5]), rtol=1e-15)
    assert np.allclose(guard.lim_w[2][:3], [42.16, 42.16, 84.31], atol=0.01)
    assert np.allclose(guard.lim_q[2], 10 * robot.qd_max * 0.005, rtol=1e-15)
    assert np.allclose(guard.lim_q[3], 1e-5 + 10 * 2e-6)
    assert np.allclose(guard.lim_q[1] - robot.q_max, 1.0) and guard.hold_max == 4
    unfiltered = SensorGuard(robot, 0.005, LWR4.replace(ft_filter_hz=0.0))
    assert np.all(np.isinf(unfiltered.lim_w[2]))  # the range check alone
    fixed = SensorGuard(robot, 0.002, LWR4.replace(ft_rate_limit=(1e4,) * 3 + (100.0,) * 3))
    assert np.allclose(fixed.lim_w[2], [20.0] * 3 + [0.2] * 3) and fixed.hold_max == 10


# -- validation, JSON round trip ------------------------------------------------------------


def test_sensor_fault_validation():
    ok = SensorFault("ft_spike", 0.1, 0.005, 2, 50)
    assert ok.magnitude == 50.0 and ok.window(0.005) == (20, 21)
    assert SensorFault("encoder_freeze", 0.1, None, None).window(0.005)[1] > 2**40
    bad = [
        dict(kind="ft_glitch", time=0.0),
        dict(kind="ft_spike", time=-1.0),
        dict(kind="ft_spike", time=float("nan")),
        dict(kind="ft_spike", time=0.0, duration=0.0),
        dict(kind="ft_spike", time=0.0, channel=6),
        dict(kind="encoder_glitch", time=0.0, channel=7),
        dict(kind="encoder_glitch", time=0.0, channel=True),
        dict(kind="encoder_glitch", time=0.0, channel=1.0),
        dict(kind="ft_dropout", time=0.0, magnitude=1.0),
        dict(kind="encoder_freeze", time=0.0, magnitude=0.1),
        dict(kind="ft_spike", time=0.0, magnitude=float("inf")),
    ]
    for kwargs in bad:
        with pytest.raises(InvalidInputError):
            SensorFault(**kwargs)
    with pytest.raises(InvalidInputError, match="starts after the trial"):
        TrialSpec(duration=0.1, sensor_faults=[SensorFault("ft_spike", 0.1, 0.005, 0, 1.0)])
    with pytest.raises(InvalidInputError, match="sensor_faults"):
        TrialSpec(duration=0.1, sensor_faults=SensorFault("ft_spike", 0.0))
    with pytest.raises(InvalidInputError, match="bad sensor fault"):
        TrialSpec(duration=0.1, sensor_faults=[{"kind": "ft_spike", "when": 0.0}])


def test_trial_spec_with_faults_round_trips_through_json():
    faults = [SensorFault("ft_spike", 0.1, 0.005, 2, 50.0), {"kind": "encoder_freeze", "time": 0.2, "channel": 3}]
    spec = TrialSpec(duration=0.5, sensor_faults=faults, testbed=LWR4.replace(speed_reflex=1, sensor_hold_time=0.01))
    d = json.loads(json.dumps(spec.to_dict()))
    assert d["sensor_faults"][1] == {"kind": "encoder_freeze", "time": 0.2, "duration": None, "channel": 3, "magnitude": 0.0}
    back = TrialSpec.from_dict(d)
    assert back.sensor_faults == spec.sensor_faults and back.testbed_config == spec.testbed_config
    assert back.testbed_config.speed_reflex is True


def test_testbed_threshold_fields_are_validated_and_sweepable():
    for key, value in [("sensor_hold_time", -0.01), ("encoder_range_margin", float("nan")), ("encoder_jump_factor", 0.0),
                       ("ft_range", (1.0,) * 5), ("ft_range", (0.0,) * 6), ("ft_rate_limit", "fast"),
                       ("ft_rate_limit", (-1.0,) * 6), ("speed_reflex", 2), ("sensor_checks", "yes")]:
        with pytest.raises(InvalidInputError):
            LWR4.replace(**{key: value})
    cfg = load_config(overrides={"sim.testbed": {"speed_reflex": 1, "sensor_hold_time": 0.03, "ft_range": [200] * 6}})
    tb = cfg.sim.testbed_config()
    assert tb.speed_reflex is True and tb.sensor_hold_time == 0.03 and tb.ft_range == (200.0,) * 6
    with pytest.raises(ConfigError, match="sim.testbed.ft_rate_limit"):
        load_config(overrides={"sim.testbed": {"ft_rate_limit": "fast"}})
    # a jump bound at or below the divergence bound would call a running joint a sensor fault
    with pytest.raises(InvalidInputError, match="encoder_jump_factor"):
        run_trial(TrialSpec(duration=0.01, testbed=LWR4.replace(encoder_jump_factor=5.0)))
    with pytest.raises(InvalidInputError, match="encoder_jump_factor"):
        run_trial(TrialSpec(duration=0.01, speed_bound_factor=12.0))


# -- campaign records and metrics.csv -------------------------------------------------------


def faulty_simulate(request):
    """The real trial function, with a long F/T dropout in every TPID trial."""
    spec = to_trial_spec(request)
    if request.controller == "tpid":
        spec = spec.replace(sensor_faults=(SensorFault("ft_dropout", 0.05, None),))
    return run_trial(spec, plant=request.plant)


def test_campaign_records_and_metrics_carry_events_and_statuses(tmp_path):
    cfg = load_config(quick=True, overrides={"campaign.duration": 0.2, "campaign.trials_per_start": 1})
    store, summary = run_campaign(cfg, tmp_path / "out", trial_fn=faulty_simulate, executor=SerialExecutor(),
                                  metrics_fn=None, progress=False)
    records = list(ResultsStore(tmp_path / "out").records())
    n_tpid = sum(r["controller"] == "tpid" for r in records)
    assert n_tpid >= 1 and summary.complete
    assert summary.sensor_fault == n_tpid and f"{n_tpid} sensor faults" in summary.line()
    for rec in records:
        # TAC's trials also count the steps with M + D̄ not positive definite
        assert set(rec["events"]) == EVENT_KEYS | ({"md_indefinite_steps"} if rec["controller"] == "tac" else set())
        if rec["controller"] == "tpid":
            assert rec["status"] == "sensor_fault" and rec["events"]["sensor_events"] == 4
            assert rec["reason"].startswith("F/T channel fx (w[0]) implausible")
        else:
            assert rec["status"] == "ok" and rec["events"]["sensor_events"] == 0
    df = pd.read_csv(tmp_path / "out" / "metrics.csv")
    assert {f"events_{k}" for k in EVENT_KEYS} <= set(df.columns)
    assert sorted(df["status"].unique()) == ["ok", "sensor_fault"]
    assert (df.loc[df["controller"] == "tpid", "events_sensor_events"] == 4).all()
