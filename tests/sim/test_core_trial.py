"""The whole trial in the compiled core (cpp/include/dqadmittance/trial.hpp, run_trial's default)
against the Python fused loop (run_trial(..., core=False)): whole logs bit for bit (every field,
dtype and shape; the largest difference is reported on failure), the same meta (status, reason,
stop step, events, safety and sensor summaries), and the same state left in the Python objects;
for both presets, both plants, a payload, pushes, a trajectory, a divergence, a safety stop, sensor
faults (held readings and a failed sensor). Also: when the core does not apply (and says why),
the progress bar, and Ctrl-C interrupting a core trial within a fraction of a second."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from dqadmittance.controllers import make_controller
from dqadmittance.errors import DivergenceError, InvalidInputError
from dqadmittance.sim import trial
from dqadmittance.sim.safety import SensorFault
from dqadmittance.sim.testbed import Payload, get_preset
from dqadmittance.sim.trial import TrialSpec, run_trial
from dqadmittance.tasks.trajectory import Circle, MinJerk
from dqadmittance.tasks.wrench_profile import WrenchProfile

LWR4 = get_preset("lwr4")
PAYLOAD = Payload(0.44, 0.06, t_on=0.3, t_off=0.8)
Q_D = [0.3, 0.3, 1.2, -1.2, 0.3, 0.6, 0.3]
PUSHES = (
    WrenchProfile("step", t=0.2, f=(0.0, 0.0, -8.0), t_off=0.6),
    WrenchProfile("sine", t=0.1, freq=2.0, f=(3.0, 0.0, 0.0), m=(0.0, 0.2, 0.0), frame="effector"),
)


def _max_diff(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    both = np.isfinite(a) & np.isfinite(b)
    if np.any(np.isfinite(a) != np.isfinite(b)):
        return float("inf")
    return float(np.abs(a[both] - b[both]).max(initial=0.0))


def assert_same_log(core, py):
    assert core.fields == py.fields
    diffs = {k: _max_diff(core[k], py[k]) for k in core.fields if core[k].shape == py[k].shape}
    for k in core.fields:
        assert core[k].dtype == py[k].dtype and core[k].shape == py[k].shape, k
        assert np.array_equal(core[k], py[k], equal_nan=True), (k, diffs)
    assert core.meta == py.meta, {k: (core.meta[k], py.meta.get(k)) for k in core.meta if core.meta[k] != py.meta.get(k)}
    assert core.equals(py)
    return max(diffs.values(), default=0.0)


def both(spec, loops_run=None, **kwargs):
    """(core log, Python fused loop log) of one spec, checking which loops ran."""
    py = run_trial(spec, core=False, on_divergence="return", **kwargs)
    core = run_trial(spec, on_divergence="return", **kwargs)
    if loops_run is not None:
        assert loops_run[-2:] == ["fused", "core"], loops_run
    return core, py


@pytest.mark.parametrize("name", ["tidfl", "tpid", "tac", "tac_nodbar"])
def test_core_equals_python_payload_trial_lwr4(loops_run, name):
    core, py = both(TrialSpec(controller=name, duration=1.0, testbed="lwr4", payload=PAYLOAD), loops_run)
    assert core.meta["status"] == "ok" and len(core) == 200
    assert assert_same_log(core, py) == 0.0
    force = np.linalg.norm(core.wrench_eff[:, :3], axis=1)  # the payload really was on the sensor
    assert force[(core.t > 0.5) & (core.t < 0.75)].mean() > 3.0


def test_core_equals_python_with_tacs_departures_on(loops_run):
    """TAC's options that are not the paper's (rate_limit, clip_to_region) reach the core loop:
    the same log as the Python fused loop, and not the default TAC's."""
    opts = {"rate_limit": 0.5, "clip_to_region": True}
    core, py = both(TrialSpec(controller="tac", duration=1.0, testbed="lwr4", payload=PAYLOAD, controller_options=opts),
                    loops_run)
    assert core.meta["status"] == "ok" and assert_same_log(core, py) == 0.0
    plain = run_trial(TrialSpec(controller="tac", duration=1.0, testbed="lwr4", payload=PAYLOAD))
    assert not np.array_equal(core.diag_a_hat, plain.diag_a_hat)
    beta_min, beta_max = core.diag_beta_min[:-1, None], core.diag_beta_max[:-1, None]
    assert np.all((core.diag_a_hat[1:] >= beta_min - 1e-12) & (core.diag_a_hat[1:] <= beta_max + 1e-12))  # in Ω
    limited = run_trial(TrialSpec(controller="tac", duration=1.0, testbed="lwr4", payload=PAYLOAD,
                                  controller_options={"rate_limit": 0.5}))
    assert np.abs(np.diff(limited.diag_a_hat, axis=0)).max() <= 0.5 * 0.005 * (1 + 1e-9)  # |â̇| ≤ 0.5


def test_core_equals_python_panda_preset(loops_run):
    spec = TrialSpec(controller="tac", duration=0.6, robot="panda", testbed="panda", Ts=0.001,
                     payload=Payload(0.3, 0.05, t_on=0.2))
    core, py = both(spec, loops_run)
    assert core.meta["status"] == "ok" and len(core) == 600
    assert_same_log(core, py)


@pytest.mark.parametrize("name", ["tpid", "tac"])
def test_core_equals_python_ideal_plant(loops_run, name):
    spec = TrialSpec(controller=name, duration=0.8, testbed="ideal", q_d=Q_D)
    core, py = both(spec, loops_run, plant="ideal")
    assert core.meta["status"] == "ok" and core.meta["plant"] == "ideal"
    assert_same_log(core, py)


def test_core_equals_python_with_pushes(loops_run):
    spec = TrialSpec(controller="tac", duration=0.8, testbed="lwr4", push=PUSHES)
    core, py = both(spec, loops_run)
    assert "push_wrench" in core.fields and np.abs(core.push_wrench).max() > 5.0
    assert_same_log(core, py)


def test_pushes_on_the_ideal_plant_stay_in_python(loops_run):
    spec = TrialSpec(controller="tac", duration=0.4, testbed="ideal", push=PUSHES[:1])
    run_trial(spec, plant="ideal")
    assert loops_run[-1] == "fused"
    with pytest.raises(InvalidInputError, match="pushes or an external wrench on the ideal plant"):
        run_trial(spec, plant="ideal", core=True)


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_core_equals_python_trajectory(loops_run, plant):
    move = MinJerk({"q": Q_D}, duration=0.6, t_start=0.1)
    core, py = both(TrialSpec(controller="tac", duration=0.8, testbed="ideal" if plant == "ideal" else "lwr4",
                              trajectory=move), loops_run, plant=plant)
    assert np.ptp(core.x_d, axis=0).max() > 0.01
    assert_same_log(core, py)
    circle = Circle(radius=0.03, period=1.0, ramp=0.2)
    core, py = both(TrialSpec(controller="tidfl", duration=0.6, testbed="lwr4", trajectory=circle), loops_run)
    assert_same_log(core, py)


def test_core_equals_python_diverging_trial(loops_run):
    testbed = get_preset("ideal").replace(rotor_inertia_fraction=0.0)  # link-side model only: TPID diverges
    spec = TrialSpec(controller="tpid", duration=2.0, testbed=testbed, q_d=[0.1, 0.6, 1.5, -1.4, 0.1, 0.1, 0.1])
    for plant in ("mujoco", "ideal"):
        core, py = both(spec, loops_run, plant=plant)
        assert core.meta["status"] == "diverged" and 0 < len(core) < spec.steps
        assert_same_log(core, py)
        with pytest.raises(DivergenceError) as err:
            run_trial(spec, plant=plant)
        assert err.value.step == core.meta["stop_step"] and err.value.reason == core.meta["reason"]
        assert err.value.log.equals(core)


def test_core_equals_python_speed_bound_and_reflex(loops_run):
    big = Payload(20.0, 0.1, t_on=0.1)  # too heavy: TIDFL cannot hold it (tests/faults)
    spec = TrialSpec(controller="tidfl", duration=2.0, testbed=LWR4.replace(ft_range=(2000.0,) * 3 + (100.0,) * 3),
                     payload=big)
    core, py = both(spec, loops_run)
    assert core.meta["status"] == "diverged" and "beyond the bound" in core.meta["reason"]
    assert_same_log(core, py)
    core, py = both(TrialSpec(controller="tpid", duration=0.2, q_d=Q_D, testbed=LWR4.replace(speed_reflex=True)),
                    loops_run)
    assert core.meta["status"] == "safety_stop" and core.meta["stop_step"] == 1
    assert_same_log(core, py)


def test_core_equals_python_sensor_faults(loops_run):
    held = [SensorFault("ft_spike", time=0.2, duration=0.005, channel=2, magnitude=1000.0),
            SensorFault("encoder_glitch", time=0.3, duration=0.01, channel=1, magnitude=0.5)]
    core, py = both(TrialSpec(controller="tac", duration=0.5, testbed="lwr4", sensor_faults=held), loops_run)
    assert core.meta["status"] == "ok" and core.meta["events"]["sensor_events"] >= 3
    assert core.meta["sensor"]["first_events"]
    assert_same_log(core, py)
    failed = [SensorFault("ft_dropout", time=0.3, duration=0.1)]
    core, py = both(TrialSpec(controller="tac", duration=0.6, testbed="lwr4", sensor_faults=failed), loops_run)
    assert core.meta["status"] == "sensor_fault" and core.meta["stop_step"] == len(core)
    assert_same_log(core, py)
    freeze = [SensorFault("encoder_freeze", time=0.1, duration=0.2, channel=5)]
    core, py = both(TrialSpec(controller="tpid", duration=0.6, q_d=Q_D, testbed="lwr4", sensor_faults=freeze),
                    loops_run)
    assert_same_log(core, py)


def test_core_leaves_the_objects_as_the_python_loop(loops_run):
    spec = TrialSpec(controller="tac", duration=0.5, testbed="lwr4", payload=PAYLOAD)
    c_py, c_core = make_controller("tac"), make_controller("tac")
    py = run_trial(spec, controller=c_py, core=False)
    core = run_trial(spec, controller=c_core)
    assert loops_run[-2:] == ["fused", "core"]
    assert_same_log(core, py)
    assert np.array_equal(c_core.a_hat, c_py.a_hat) and np.array_equal(c_core.integral, c_py.integral)


def test_where_the_core_does_not_apply_the_python_loop_runs(loops_run):
    spec = TrialSpec(controller="tac", duration=0.05, testbed="lwr4")
    seen = []
    run_trial(spec, on_step=lambda k, plant: seen.append(k))
    assert loops_run[-1] == "fused" and seen == list(range(10))
    with pytest.raises(InvalidInputError, match="on_step is called from Python"):
        run_trial(spec, on_step=lambda k, plant: None, core=True)
    run_trial(spec, backend="numpy")
    assert loops_run[-1] == "object"
    with pytest.raises(InvalidInputError, match="NumPy backend"):
        run_trial(spec, backend="numpy", core=True)
    with pytest.raises(InvalidInputError, match="core must be"):
        run_trial(spec, core="yes")


def test_core_progress_bar_counts_every_step(monkeypatch):
    updates = []

    class Bar:
        def __init__(self, total, **kwargs):
            self.n, self.total = 0, total

        def update(self, k):
            self.n += k
            updates.append(self.n)

        def close(self):
            pass

    import tqdm

    monkeypatch.setattr(tqdm, "tqdm", Bar)
    monkeypatch.setattr(trial, "_CORE_CHUNK", 150)
    log = run_trial(TrialSpec(controller="tidfl", duration=2.0, testbed="lwr4"), progress=True)
    assert len(log) == 400
    assert updates[:3] == [150, 300, 400] and updates[-1] == 400


def test_ctrl_c_interrupts_a_core_trial_quickly():
    spec = TrialSpec(controller="tac", duration=600.0, testbed="lwr4")  # minutes of work
    run_trial(spec.replace(duration=0.05))  # warm
    fired = []

    def interrupt():
        fired.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    # Ctrl-C must raise KeyboardInterrupt here even where the suite was started with SIGINT
    # ignored (nohup, a background job): this test sets its own handler and restores the old one.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        timer = threading.Timer(0.5, interrupt)
        timer.start()
        t0 = time.perf_counter()
        with pytest.raises(KeyboardInterrupt):
            run_trial(spec)
        timer.join()
    finally:
        signal.signal(signal.SIGINT, previous)
    late = time.perf_counter() - fired[0]
    assert time.perf_counter() - t0 < 30.0
    assert late < 0.5, late  # within a fraction of a second (one chunk of steps)


@pytest.mark.parametrize("name", ["tidfl", "tac"])
def test_core_equals_python_near_singular_with_dls(loops_run, name):
    spec = TrialSpec(controller=name, q0=[0.0, 0.5, 1.4, -0.35, 0.0, 0.3, 0.0], q_d=[0.1, 0.6, 1.4, -0.2, 0.1, 0.4, 0.1],
                     duration=0.6, testbed="lwr4", controller_options={"pinv": "dls"})
    core, py = both(spec, loops_run)
    assert_same_log(core, py)
    core, py = both(spec.replace(controller_options={}), loops_run)  # the paper's pseudoinverse: may diverge
    assert_same_log(core, py)


def test_core_equals_python_urdf_arm(loops_run, tmp_path):
    from dqadmittance.robots.urdf import lwr4_urdf

    path = tmp_path / "lwr4.urdf"
    path.write_text(lwr4_urdf())
    spec = TrialSpec(controller="tac", duration=0.6, robot=str(path), robot_effector="flange", testbed="urdf",
                     q0=trial.Q_PAPER, Ts=0.005)  # (not the URDF arm's defaults: its hold pose, 1 ms)
    for plant in ("mujoco", "ideal"):
        core, py = both(spec, loops_run, plant=plant)
        assert len(core) > 5
        assert_same_log(core, py)
    core, py = both(spec.replace(q_d=Q_D), loops_run)  # too fast for this arm: diverges after 6 steps
    assert core.meta["status"] == "diverged"
    assert_same_log(core, py)
