"""``sim.testbed.wrench_source`` (issue 21, item 3): a trial's admittance fed by the
momentum observer's estimate instead of the F/T sensor.

Closed loop: a 10 N step push for 1.5 s against an SI 500 N/m admittance (x_c yields 20 mm) on
the MuJoCo testbed — the LWR4+ (``ideal``, 5 ms) and the Panda (``panda-ideal``, 1 ms), the
designed gains, from the hold pose (benchmarks/inner_gains_table.py's push) — the effector
yields with the observer within 10 % of what it yields with the F/T sensor, for TIDFL, TPID and
TAC. The default is the F/T sensor (the reproduction unchanged) and the log records the estimate.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dqadmittance.errors import InvalidInputError
from dqadmittance.sim import testbed
from dqadmittance.sim.testbed import get_preset
from dqadmittance.sim.trial import run_trial
from dqadmittance.tasks.wrench_profile import WrenchProfile
from tests.benchmark_scripts import load_benchmark

PRESET = {"lwr4": "ideal", "panda": "panda-ideal"}
T_PUSH, PUSH, SETTLE = 0.5, 1.5, 0.3


@pytest.fixture(scope="module")
def igt():
    return load_benchmark("inner_gains_table")


def _yield(igt, name, controller, source):
    Ts = igt.ROBOTS[name][3]
    cfg = dataclasses.replace(get_preset(PRESET[name]), wrench_source=source, observer_bias_time=0.3)
    push = WrenchProfile(kind="step", t=T_PUSH, f=(10.0, 0.0, 0.0), t_off=T_PUSH + PUSH)
    spec = igt._spec(name, controller, "designed", T_PUSH + PUSH + SETTLE, push=(push,)).replace(testbed=cfg)
    log = run_trial(spec, on_divergence="return")
    assert log.meta["status"] == "ok", log.meta["reason"]
    px = igt._positions(log.x)
    k0, k1 = int(round(T_PUSH / Ts)), int(round((T_PUSH + PUSH) / Ts)) - 1
    window = slice(k1 + 1 - int(round(0.1 / Ts)), k1 + 1)
    return float((px[window] - px[k0])[:, 0].mean()), log, (k0, k1)


@pytest.mark.parametrize("name", ["lwr4", "panda"])
@pytest.mark.parametrize("controller", ["tidfl", "tpid", "tac"])
def test_the_arm_yields_with_the_observer_as_with_the_ft_sensor(igt, name, controller):
    y_ft, log_ft, _ = _yield(igt, name, controller, "ft")
    y_obs, log, (k0, k1) = _yield(igt, name, controller, "observer")
    assert y_ft == pytest.approx(0.02, rel=0.05)
    assert abs(y_obs - y_ft) <= 0.10 * y_ft, (y_obs, y_ft)
    # the log: the admittance's input is the estimate; the F/T reading and the torques beside it
    assert "wrench_observer" not in log_ft.fields and "wrench_ft" not in log_ft.fields
    np.testing.assert_array_equal(log.wrench_eff, log["wrench_observer"])
    assert np.abs(log["wrench_ft"][k1] - log["push_wrench"][k1]).max() < 0.5  # the sensor saw the push
    assert np.abs(log["wrench_observer"][k1] - log["push_wrench"][k1]).max() < 0.5
    Ts = log.meta["Ts"]
    assert np.all(log["wrench_observer"][: int(round(0.3 / Ts))] == 0.0)  # zero until the bias is taken
    assert log.meta["spec"]["testbed"]["wrench_source"] == "observer"


def test_the_default_is_the_ft_sensor_and_the_keys_are_checked():
    assert testbed.TestbedConfig().wrench_source == "ft"
    for name in ("ideal", "lwr4", "panda", "panda-ideal", "urdf"):
        assert get_preset(name).wrench_source == "ft"
    for bad in (dict(wrench_source="torque"), dict(observer_gain=0.0), dict(observer_gain=-1.0),
                dict(observer_friction="lugre"), dict(observer_bias_time=-0.1), dict(joint_torque_noise=-1.0)):
        with pytest.raises(InvalidInputError):
            testbed.TestbedConfig(**bad)


def test_the_table_replays_a_trials_observer_exactly(igt):
    """benchmarks/wrench_observer_table.py measures the observer on a logged trial's readings and
    applied torques (the F/T in the loop): on an observer trial's own log, that replay gives the
    estimate the trial's admittance got, bit for bit."""
    table = load_benchmark("wrench_observer_table")
    _, log, _ = _yield(igt, "lwr4", "tac", "observer")
    spec = run_trial.__globals__["TrialSpec"].from_dict(log.meta["spec"])
    w = table.replay(spec, log, "none", 0.3)
    np.testing.assert_array_equal(w, log["wrench_observer"])
