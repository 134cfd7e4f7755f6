"""The Python fused trial loop (one compiled call per step) against the object-by-object loop and the
NumPy reference backend; the MuJoCo plant's reuse of measure()'s forward pass, its payload
schedule and its block-drawn noise; the fused loop's error path."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL for headless rendering before mujoco loads)
from dqadmittance.controllers import make_controller
from dqadmittance.errors import DivergenceError, InvalidInputError
from dqadmittance.sim import trial
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.plant import Measurement, Plant
from dqadmittance.sim.safety import SensorFault
from dqadmittance.sim.testbed import Payload, get_preset
from dqadmittance.sim.trial import TrialSpec, run_trial

NAMES = ("tidfl", "tpid", "tac")
Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.3, 0.0])
PAYLOAD = Payload(0.44, 0.06, t_on=0.3, t_off=0.8)


@pytest.fixture(autouse=True)
def python_loops_only(monkeypatch):
    """These are the Python loops' tests: the compiled core's whole-trial loop (run_trial's
    default, compared with the fused loop in tests/sim/test_core_trial.py) is refused here."""
    monkeypatch.setattr(trial._CoreLoop, "refusal", staticmethod(lambda *args: "the Python loops' tests"))


def _object_loop_trial(monkeypatch, spec, **kwargs):
    """The same trial through _ObjectLoop (the fused loop refused for this call)."""
    with monkeypatch.context() as m:
        m.setattr(trial._FusedLoop, "handles", staticmethod(lambda controller, admittance: False))
        return run_trial(spec, **kwargs)


def _assert_bit_identical(a, b):
    assert a.fields == b.fields
    for name in a.fields:
        assert a[name].dtype == b[name].dtype and a[name].shape == b[name].shape, name
        assert np.array_equal(a[name], b[name], equal_nan=True), name
    assert a.meta == b.meta
    assert a.equals(b)


def _rows_rel(a, b, rel):
    """Per row (per step): max |a − b| ≤ rel · max |b|."""
    err = np.abs(a - b).reshape(len(a), -1).max(axis=1)
    scale = np.abs(b).reshape(len(b), -1).max(axis=1)
    assert np.all(scale > 0)
    assert np.all(err <= rel * scale), float((err / scale).max())


@pytest.mark.parametrize("name", NAMES)
def test_fused_loop_equals_object_loop_and_numpy_backend(monkeypatch, loops_run, name):
    spec = TrialSpec(controller=name, duration=1.0, testbed="lwr4", payload=PAYLOAD)
    fused = run_trial(spec)
    assert loops_run == ["fused"]
    assert fused.meta["status"] == "ok" and len(fused) == 200
    # the payload was on the sensor between t_on and t_off (the trial is not a trivial one)
    force = np.linalg.norm(fused.wrench_eff[:, :3], axis=1)
    assert force[(fused.t > 0.5) & (fused.t < 0.75)].mean() > 3.0 > 10 * force[fused.t < 0.25].mean()

    # an explicitly passed built-in controller (compiled backend) also takes the fused loop
    explicit = run_trial(spec, controller=make_controller(name))
    assert loops_run[-1] == "fused"
    _assert_bit_identical(explicit, fused)

    # the object-by-object loop with the same (compiled) objects: bit for bit
    objects = _object_loop_trial(monkeypatch, spec, controller=make_controller(name))
    assert loops_run[-1] == "object"
    _assert_bit_identical(objects, fused)

    # the NumPy reference path: the same log to round-off
    ref = run_trial(spec, backend="numpy")
    assert loops_run[-1] == "object"
    assert ref.fields == fused.fields
    for key in ("tau_cmd", "tau_applied"):
        _rows_rel(fused[key], ref[key], 1e-12)
    for key in [k for k in ref.fields if k.startswith("diag_cond")]:
        assert np.allclose(fused[key], ref[key], rtol=1e-11, atol=0), key
    for key in ref.fields:
        a, b = fused[key], ref[key]
        assert a.dtype == b.dtype and a.shape == b.shape, key
        if b.dtype == bool:
            assert np.array_equal(a, b), key
        else:
            scale = max(float(np.abs(b).max()), 1e-300)
            assert np.abs(a - b).max() <= 1e-11 * scale, key
    assert (fused.meta["backend"], ref.meta["backend"]) == ("compiled", "numpy")
    meta_a = {k: v for k, v in fused.meta.items() if k not in ("safety", "backend")}
    meta_b = {k: v for k, v in ref.meta.items() if k not in ("safety", "backend")}
    assert meta_a == meta_b
    sa, sb = fused.meta["safety"], ref.meta["safety"]
    assert sa["max_speed_ratio"] == pytest.approx(sb["max_speed_ratio"], rel=1e-12)
    assert {k: v for k, v in sa.items() if k != "max_speed_ratio"} == {k: v for k, v in sb.items() if k != "max_speed_ratio"}


def test_saturating_trial_counts_the_same_in_both_loops(monkeypatch, loops_run):
    """Saturation bookkeeping of the fused loop (in the kernel) equals Safety.filter's."""
    spec = TrialSpec(controller="tpid", duration=0.3, testbed="lwr4", controller_options={"K_Pq": 4000.0},
                     q_d=[0.3, 0.3, 1.2, -1.2, 0.3, 0.6, 0.3])
    fused = run_trial(spec, on_divergence="return")
    objects = _object_loop_trial(monkeypatch, spec, on_divergence="return")
    assert loops_run == ["fused", "object"]
    assert fused.meta["saturated_steps"] > 0
    expected = int(np.any(fused.tau_cmd != fused.tau_applied, axis=1).sum())
    assert fused.meta["saturated_steps"] == expected
    _assert_bit_identical(objects, fused)


def test_bad_backend_raises():
    with pytest.raises(InvalidInputError, match="backend"):
        run_trial(TrialSpec(duration=0.01), backend="bad")


# -- the plant reuses measure()'s forward pass -----------------------------------------------


@pytest.mark.parametrize(
    "integrator, Ts", [("implicitfast", 0.005), ("implicit", 0.005), ("RK4", 0.005), ("Euler", 0.005), ("implicitfast", 0.001)]
)
def test_reusing_the_forward_pass_equals_plain_mj_step(integrator, Ts):
    cfg = get_preset("lwr4").replace(integrator=integrator)
    payload = Payload(0.44, 0.06, t_on=0.1, t_off=0.35)  # the schedule changes the model twice
    reuse, plain = (MujocoPlant(cfg, Ts=Ts, payload=payload, seed=3) for _ in range(2))
    for p in (reuse, plain):
        p.reset(Q0)
    freq = np.arange(1, 8) / 2.0
    skipped = 0
    for k in range(100):
        ma, mb = reuse.measure(), plain.measure()
        assert np.array_equal(ma.q, mb.q) and np.array_equal(ma.wrench, mb.wrench) and ma.t == mb.t
        q = reuse.true_state()[0]
        tau = reuse.robot.gravity(q) + 3.0 * np.sin(2 * np.pi * freq * k * reuse.Ts)
        skipped += reuse._forwarded
        plain._forwarded = False  # the plain mj_step path
        ta, tb = reuse.apply(tau), plain.apply(tau)
        assert np.array_equal(ta, tb)
        assert np.array_equal(reuse.data.qpos, plain.data.qpos), k
        assert np.array_equal(reuse.data.qvel, plain.data.qvel), k
        assert np.array_equal(reuse.data.qacc, plain.data.qacc), k
    assert skipped == 100  # every apply() followed a measure() of the same state
    assert np.abs(reuse.true_state()[0] - Q0).max() > 1e-3  # it moved


# -- payload schedule ----------------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(
    Ts=st.sampled_from([0.001, 0.002, 0.004, 0.005, 0.01]) | st.floats(0.001, 0.02),
    on_steps=st.integers(0, 400),
    on_offset=st.sampled_from([0.0, 0.0, 1e-10, -1e-10, 0.3, 0.5, 0.9999]),
    off_steps=st.none() | st.integers(1, 400),
    off_offset=st.sampled_from([0.0, 0.0, 1e-10, -1e-10, 0.25, 0.5]),
)
def test_first_step_matches_attached_at(Ts, on_steps, on_offset, off_steps, off_offset):
    """k_on ≤ k < k_off ⟺ payload.attached_at(k·Ts), with t_on, t_off at and between multiples of Ts."""
    t_on = max((on_steps + on_offset) * Ts, 0.0)
    t_off = None if off_steps is None else t_on + (off_steps + off_offset) * Ts
    payload = Payload(0.44, t_on=t_on, t_off=t_off)
    k_on, k_off = MujocoPlant._first_step(payload.t_on, Ts), MujocoPlant._first_step(payload.t_off, Ts)
    last = int((t_on if t_off is None else t_off) / Ts) + 5
    for k in range(last):
        assert (k_on <= k < k_off) == payload.attached_at(k * Ts), (k, k_on, k_off)
    if t_off is None:
        assert k_off > 2**40


def test_plant_follows_the_payload_schedule():
    plant = MujocoPlant(get_preset("lwr4"), payload=PAYLOAD)
    plant.reset(Q0)
    seen = set()
    for _ in range(200):
        plant.measure()
        attached = PAYLOAD.attached_at(plant.time)
        assert plant.payload_attached is attached
        assert plant.model.body_mass[plant._pid] == (PAYLOAD.mass if attached else 0.0)
        seen.add(attached)
        plant.apply(plant.robot.gravity(plant.true_state()[0]))
    assert seen == {True, False}


# -- block-drawn noise ---------------------------------------------------------------------


def test_block_drawn_noise_same_seed_same_readings():
    n_read = 2100  # crosses two blocks of _NORMAL_BLOCK = 1024 readings
    assert MujocoPlant._NORMAL_BLOCK < n_read // 2
    a, b, c = (MujocoPlant("lwr4", seed=s) for s in (5, 5, 6))
    for p in (a, b, c):
        p.reset(Q0)
    tau = a.robot.gravity(Q0)
    differ = 0
    for _ in range(n_read):
        ma, mb, mc = a.measure(), b.measure(), c.measure()
        assert np.array_equal(ma.q, mb.q) and np.array_equal(ma.wrench, mb.wrench)
        differ += not np.array_equal(ma.wrench, mc.wrench)
        for p in (a, b, c):
            p.apply(tau)
    assert differ == n_read


def test_block_draws_equal_one_reading_at_a_time():
    """The readings' noise is the seeded stream drawn reading by reading (encoders first, then
    the F/T sensor), also across block boundaries and after a reset."""
    cfg = get_preset("lwr4").replace(encoder_resolution=0.0, ft_filter_hz=0.0, ft_bias=(0.0,) * 6, tool_compensation="exact")
    plant = MujocoPlant(cfg, seed=9)
    std = np.array([cfg.ft_force_noise] * 3 + [cfg.ft_torque_noise] * 3)
    for _ in range(2):  # the stream restarts at every reset
        plant.reset(Q0)
        rng = np.random.default_rng(9)
        qpos = plant.true_state()[0]
        for _ in range(2 * MujocoPlant._NORMAL_BLOCK + 10):
            m = plant.measure()  # the state does not change between readings
            draw = rng.standard_normal(13)
            assert np.allclose(m.q, qpos + cfg.encoder_noise * draw[:7], rtol=0, atol=1e-15)
            assert np.allclose(m.wrench, plant.last_true_wrench + std * draw[7:], rtol=0, atol=1e-14)


# -- the fused loop's error path -----------------------------------------------------------


class FaultyPlant(Plant):
    """A MuJoCo plant whose reading at step ``at`` has NaN in ``field`` ("wrench")."""

    def __init__(self, spec, at, field="wrench"):
        self.inner = MujocoPlant(spec.testbed_config, Ts=spec.Ts, payload=spec.payload, seed=spec.seed)
        self.n, self.Ts, self.at, self.field = self.inner.n, self.inner.Ts, at, field

    def reset(self, q0, dq0=None):
        self.inner.reset(q0, dq0)

    def measure(self):
        m = self.inner.measure()
        if self.inner._steps != self.at:
            return m
        if self.field == "q":
            q = m.q.copy()
            q[2] = np.nan
            return Measurement(m.t, q, m.wrench)
        if self.field == "huge wrench":  # finite, but the torque's squared norm overflows
            wrench = m.wrench.copy()
            wrench[0] = 1e200
            return Measurement(m.t, m.q, wrench)
        wrench = m.wrench.copy()
        wrench[1] = np.nan
        return Measurement(m.t, m.q, wrench)

    def apply(self, tau):
        return self.inner.apply(tau)

    def true_state(self):
        return self.inner.true_state()

    @property
    def time(self):
        return self.inner.time


UNCHECKED = get_preset("lwr4").replace(sensor_checks=False)


@pytest.mark.parametrize("name", NAMES)
def test_non_finite_wrench_is_held_in_both_loops(monkeypatch, loops_run, name):
    """One NaN F/T reading (a lost sample): held by the sensor guard, the trial goes on."""
    spec = TrialSpec(controller=name, duration=0.2, testbed="lwr4")
    fused = run_trial(spec, plant=FaultyPlant(spec, 20))
    objects = _object_loop_trial(monkeypatch, spec, plant=FaultyPlant(spec, 20))
    assert loops_run == ["fused", "object"]
    _assert_bit_identical(fused, objects)
    assert fused.meta["status"] == "ok" and len(fused) == 40
    assert fused.meta["events"]["sensor_events"] == 1
    assert fused.meta["sensor"]["first_events"] == [
        {"step": 20, "sensor": "ft", "channel": 1, "value": "nan", "why": "non-finite"}
    ]
    clean = run_trial(spec.replace(duration=0.105))  # the same trial up to and with reading 20
    assert fused.wrench_eff[20, 1] == fused.wrench_eff[19, 1]  # fy: its last good reading
    others = [0, 2, 3, 4, 5]
    assert np.array_equal(fused.wrench_eff[20, others], clean.wrench_eff[20, others])  # passed as read
    for key in fused.fields:
        assert np.array_equal(fused[key][:20], clean[key][:20]), key
    assert np.all(np.isfinite(fused.wrench_eff))


@pytest.mark.parametrize("name", NAMES)
def test_non_finite_wrench_unchecked_stops_both_loops_as_sensor_fault(monkeypatch, loops_run, name):
    """With the plausibility checks off a NaN reading still never reaches the controller: the
    trial stops at once as a sensor fault, not as a divergence."""
    spec = TrialSpec(controller=name, duration=0.2, testbed=UNCHECKED)
    fused = run_trial(spec, plant=FaultyPlant(spec, 20), on_divergence="raise")  # not raised
    objects = _object_loop_trial(monkeypatch, spec, plant=FaultyPlant(spec, 20))
    assert loops_run == ["fused", "object"]
    for log in (fused, objects):
        assert log.meta["status"] == "sensor_fault"
        assert len(log) == 20 and log.meta["steps"] == 20 and log.meta["stop_step"] == 20
        assert log.meta["reason"].startswith("F/T channel fy (w[1]) implausible with no hold allowed (sensor checks off): value nan")
        assert np.all(np.isfinite(log.tau_applied))
    _assert_bit_identical(fused, objects)
    # the same up to the fault as a trial that never saw it
    clean = run_trial(spec.replace(duration=0.1))
    for key in fused.fields:
        assert np.array_equal(fused[key], clean[key][:20]), key


@pytest.mark.filterwarnings("ignore:overflow encountered in matmul:RuntimeWarning")  # the object loop's own test
@pytest.mark.parametrize("name", NAMES)
def test_overflowing_torque_stops_both_loops_the_same_way(monkeypatch, loops_run, name):
    """A finite but absurd wrench (1e200 N) with the checks off: the controller's torque
    overflows — a divergence, worded the same in both loops; with the checks on it is held."""
    spec = TrialSpec(controller=name, duration=0.2, testbed=UNCHECKED)
    fused = run_trial(spec, plant=FaultyPlant(spec, 10, field="huge wrench"), on_divergence="return")
    objects = _object_loop_trial(monkeypatch, spec, plant=FaultyPlant(spec, 10, field="huge wrench"), on_divergence="return")
    assert loops_run == ["fused", "object"]
    for log in (fused, objects):
        assert log.meta["status"] == "diverged" and len(log) == 10 and log.meta["stop_step"] == 10
        assert log.meta["reason"].startswith("non-finite torque")
    assert fused.equals(objects)
    with pytest.raises(DivergenceError, match="torque") as info:
        run_trial(spec, plant=FaultyPlant(spec, 10, field="huge wrench"))
    assert info.value.step == 10 and len(info.value.log) == 10
    checked = spec.replace(testbed="lwr4")
    for field, why in (("huge wrench", "out of range"), ("q", "non-finite")):
        held = run_trial(checked, plant=FaultyPlant(checked, 10, field=field))
        assert held.meta["status"] == "ok" and held.meta["events"]["sensor_events"] == 1
        assert held.meta["sensor"]["first_events"][0]["why"] == why


FAULTS = {
    "ft spike": [SensorFault("ft_spike", 0.1, 0.005, 2, 1000.0)],
    "ft dropout, long": [SensorFault("ft_dropout", 0.1, 0.05)],
    "ft bias step": [SensorFault("ft_bias_step", 0.05, None, 0, 3.0)],
    "encoder glitch + spike": [SensorFault("encoder_glitch", 0.1, 0.01, 3, 1.0), SensorFault("ft_spike", 0.12, 0.005, None, 200.0)],
    "encoder freeze": [SensorFault("encoder_freeze", 0.05, 0.1, 1)],
    "encoder glitch, long": [SensorFault("encoder_glitch", 0.1, None, 6, 1e6)],
}


@pytest.mark.parametrize("faults", list(FAULTS), ids=list(FAULTS))
@pytest.mark.parametrize("name", NAMES)
def test_faulted_trials_bit_identical_in_both_loops(monkeypatch, loops_run, name, faults):
    spec = TrialSpec(controller=name, duration=0.25, testbed="lwr4", q_d=[0.3, 0.3, 1.2, -1.2, 0.3, 0.6, 0.3],
                     sensor_faults=FAULTS[faults])
    fused = run_trial(spec, on_divergence="return")
    objects = _object_loop_trial(monkeypatch, spec, on_divergence="return")
    assert loops_run == ["fused", "object"]
    _assert_bit_identical(fused, objects)
    assert fused.meta["spec"]["sensor_faults"] == [f.to_dict() for f in FAULTS[faults]]
    expected = {"ft spike": ("ok", 1), "ft dropout, long": ("sensor_fault", 4), "ft bias step": ("ok", 0),
                "encoder glitch + spike": ("ok", 3), "encoder freeze": ("ok", 0), "encoder glitch, long": ("sensor_fault", 4)}
    assert (fused.meta["status"], fused.meta["events"]["sensor_events"]) == expected[faults]


def test_controller_options_may_not_set_the_backend():
    with pytest.raises(InvalidInputError, match="backend"):
        TrialSpec(controller="tac", controller_options={"backend": "numpy"})


def test_meta_records_the_backend_that_ran():
    spec = TrialSpec(controller="tac", duration=0.05, testbed="lwr4")
    assert run_trial(spec).meta["backend"] == "compiled"
    assert run_trial(spec, backend="numpy").meta["backend"] == "numpy"
    assert run_trial(spec, controller=make_controller("tac", backend="numpy")).meta["backend"] == "numpy"


# -- a moving target and a push (dqadmittance.tasks) -------------------------------------------


@pytest.mark.parametrize("name", NAMES)
def test_fused_equals_object_loop_with_a_trajectory_and_a_push(monkeypatch, loops_run, name):
    """Per-step x_d, ẋ_d, ẍ_d rows (precomputed) and a push: the fused loop and the object loop
    bit for bit, the NumPy backend to round-off; the push logged as push_wrench."""
    from dqadmittance.tasks import Circle, WrenchProfile

    push = WrenchProfile("step", t=0.2, t_off=0.5, f=[0.0, 3.0, -2.0], m=[0.0, 0.0, 0.1], frame="effector")
    spec = TrialSpec(controller=name, duration=0.6, testbed="lwr4", trajectory=Circle(0.03, 1.0, ramp=0.2), push=[push])
    fused = run_trial(spec)
    assert loops_run == ["fused"] and fused.meta["status"] == "ok"
    assert np.ptp(fused.x_d, axis=0).max() > 0.01  # x_d moves
    assert np.abs(fused.push_wrench[60:100] - push.value(0.3)).max() < 1e-12 and not fused.push_wrench[:40].any()
    objects = _object_loop_trial(monkeypatch, spec, controller=make_controller(name))
    assert loops_run[-1] == "object"
    _assert_bit_identical(objects, fused)
    ref = run_trial(spec, backend="numpy")
    assert ref.fields == fused.fields
    for key in ("tau_cmd", "x_c", "x_d", "push_wrench"):
        assert np.abs(fused[key] - ref[key]).max() <= 1e-10 * max(float(np.abs(ref[key]).max()), 1.0), key


@pytest.mark.parametrize("plant", ["mujoco", "ideal"])
def test_a_trajectory_holding_x0_is_the_constant_target_bit_for_bit(monkeypatch, loops_run, plant):
    """The trajectory path with ẋ_d = ẍ_d = 0 and x_d = x(0) gives the hold trial's arrays bit for
    bit, in both loops (the constant-target path and the per-step one compute the same)."""
    from dqrobotics import vec8

    from dqadmittance.sim.testbed import lwr4_model
    from dqadmittance.tasks import Waypoints

    x0 = np.array(vec8(lwr4_model().fkm(Q0)))
    hold = Waypoints([(0.0, {"x": x0.tolist()})])
    assert np.array_equal(hold.at(0.3)[0], x0) and not hold.at(0.3)[1].any()
    base = TrialSpec(controller="tac", q0=Q0, duration=0.4, testbed="ideal")
    held = base.replace(trajectory=hold)
    for run in (lambda s: run_trial(s, plant=plant), lambda s: _object_loop_trial(monkeypatch, s, plant=plant)):
        a, b = run(base), run(held)
        assert a.fields == b.fields
        for key in a.fields:
            assert np.array_equal(a[key], b[key]), key
    assert loops_run == ["fused", "fused", "object", "object"]
