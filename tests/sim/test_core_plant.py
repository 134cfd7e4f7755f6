"""The compiled core's MuJoCo plant (cpp/include/dqadmittance/plant.hpp) against the Python
MujocoPlant: the same torque sequence from the same state gives bit-identical qpos, qvel,
sensordata, xfrc_applied and push wrench, with the payload schedule and pushes of every kind;
the same refusals (non-finite torque) and the same divergence report (MuJoCo's warnings)."""

from pathlib import Path

import numpy as np
import pytest

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
import mujoco

from dqadmittance import _core
from dqadmittance.errors import DivergenceError
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.testbed import Payload
from dqadmittance.tasks.wrench_profile import WrenchProfile

Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.3, 0.0])
PUSHES = (
    WrenchProfile("step", t=0.05, f=(3.0, -2.0, 5.0), m=(0.1, 0.0, -0.2), t_off=0.6),
    WrenchProfile("ramp", t=0.1, rise=0.3, f=(0.0, 4.0, -1.0), m=(0.0, 0.3, 0.1), frame="effector"),
    WrenchProfile("sine", t=0.2, freq=3.0, f=(-2.0, 1.0, 0.5), m=(0.2, -0.1, 0.0), t_off=1.2),
    WrenchProfile("impulse", t=0.4, width=0.15, f=(6.0, 0.0, -3.0), m=(0.0, 0.0, 0.4), frame="effector"),
)


def test_same_libmujoco_and_version():
    assert _core.mujoco_runtime_version() == mujoco.mj_version() == int(_core.mujoco_header_version())
    maps = Path("/proc/self/maps").read_text().splitlines()
    libs = {line.split()[-1] for line in maps if "libmujoco.so" in line}
    assert len(libs) == 1, libs  # one libmujoco in the process: the wheel's, shared by both


def _pair(preset, robot=None, payload=None, pushes=()):
    a = MujocoPlant(preset, payload=payload, robot=robot, pushes=pushes)
    b = MujocoPlant(preset, payload=payload, robot=robot, pushes=pushes)
    q0 = np.clip(Q0, a.robot.q_min, a.robot.q_max)
    a.reset(q0)
    b.reset(q0)
    return a, b


def _same(a, b, what):
    for name in ("qpos", "qvel", "qacc", "sensordata", "xfrc_applied", "ctrl", "act"):
        x, y = getattr(a.data, name), getattr(b.data, name)
        assert np.array_equal(x, y), (what, name, np.abs(x - y).max())
    assert a.data.time == b.data.time, what


@pytest.mark.parametrize(
    "preset, robot, payload, pushes, skip",
    [
        ("lwr4", None, Payload(0.44, 0.06, t_on=0.1, t_off=0.9), PUSHES, ()),
        ("ideal", None, None, PUSHES[1:3], (7, 8, 50)),  # RK4; some periods apply() without measure()
        ("panda", "panda", Payload(0.7, 0.05, t_on=0.0), PUSHES[::3], (3,)),
        ("lwr4", None, None, (), ()),
    ],
)
def test_core_plant_bit_identical_to_python_plant(preset, robot, payload, pushes, skip):
    a, b = _pair(preset, robot, payload, pushes)
    core = b.core_plant()
    rng = np.random.default_rng(3)
    freq = np.arange(1, 8) / 2.0
    for k in range(260):
        if k not in skip:
            a.measure()
            core.measure()
            _same(a, b, f"measure {k}")
            if pushes:
                assert np.array_equal(a.push_wrench, core.push_wrench), k
        tau = a.data.qfrc_bias[:7] + 6.0 * np.sin(2 * np.pi * freq * k * a.Ts) + rng.normal(0, 1.0, 7)
        if k % 37 == 5:
            tau = tau * 1e3  # clipped to ±τ_max by both
        applied = a.apply(tau)
        status, applied_core = core.apply(tau)
        assert status == 0
        assert np.array_equal(applied, applied_core), k
        _same(a, b, f"apply {k}")
    assert np.abs(a.true_state()[0] - b.true_state()[0]).max() == 0.0
    assert np.abs(a.true_state()[0] - np.clip(Q0, a.robot.q_min, a.robot.q_max)).max() > 0.05  # it moved
    b.adopt_core_state(core)
    assert (b._steps, b._attached, b._forwarded, b._push_step) == (a._steps, a._attached, a._forwarded, a._push_step)
    if payload is not None:
        assert np.array_equal(a.model.body_mass, b.model.body_mass)
        assert np.array_equal(a.model.geom_rgba, b.model.geom_rgba)
    # the Python plant continues from the core's state: still identical
    a.measure(), b.measure()
    a.apply(a.data.qfrc_bias[:7]), b.apply(b.data.qfrc_bias[:7])
    _same(a, b, "after adopt")


def test_core_plant_refuses_nonfinite_torque_and_reports_instability_as_python():
    a, b = _pair("lwr4")
    core = b.core_plant()
    a.measure(), core.measure()
    tau = np.full(7, np.nan)
    with pytest.raises(DivergenceError):
        a.apply(tau)
    status, _ = core.apply(tau)
    assert status == 1 and core.state[0] == 0  # nothing applied
    _same(a, b, "refused")
    # an absurd velocity: MuJoCo's BADQVEL warning, a divergence at the step after
    for p in (a, b):
        p.data.qvel[:] = 1e12
    with pytest.raises(DivergenceError) as err:
        a.apply(np.zeros(7))
    status, _ = core.apply(np.zeros(7))
    assert status == 2 and core.state[0] == 1 == err.value.step
    assert MujocoPlant.unstable_reason(core.unstable_warnings) == err.value.reason
    _same(a, b, "unstable")


def test_core_plant_keeps_mujoco_objects_alive():
    a = MujocoPlant("lwr4")
    a.reset(Q0)
    core = a.core_plant()
    q = a.data.qpos.copy()
    del a
    import gc

    gc.collect()
    core.measure()
    status, _ = core.apply(np.zeros(7))
    assert status == 0 and core.state[0] == 1
    assert np.isfinite(q).all()


@pytest.mark.parametrize("readings", [5, 1022, 1023, 1024, 3000])
def test_core_normals_are_the_plants_own_draws(readings):
    a = MujocoPlant("lwr4", seed=11)
    b = MujocoPlant("lwr4", seed=11)
    for p in (a, b):
        p.reset(Q0)
        for _ in range(7):
            p.measure()
    table = b.core_normals(readings)
    assert table.shape == (readings + 1, 13)
    assert np.array_equal(table[0], b._normals[b._normal_row - 1])
    for r in range(1, readings + 1):
        assert np.array_equal(a._next_normals(), table[r]), r
    b.adopt_core_normals(readings)
    assert b._normal_row == a._normal_row and np.array_equal(b._normals, a._normals)
    assert b._rng.bit_generator.state == a._rng.bit_generator.state
    assert np.array_equal(a._next_normals(), b._next_normals())


def test_core_ideal_plant_bit_identical_to_python_ideal_plant():
    from dqadmittance.robots.core_model import model_spec
    from dqadmittance.sim.ideal import IdealPlant
    from dqadmittance.sim.testbed import lwr4_model

    robot = lwr4_model(armature=0.1)
    py = IdealPlant(robot, Ts=0.005, substeps=5)
    py.reset(Q0)
    core = _core.IdealPlant(model_spec(robot.pin_model, robot.effector_frame_id), 0.005, 5)
    core.set_state(0, Q0, np.zeros(7))
    rng = np.random.default_rng(4)
    for k in range(200):
        tau = robot.gravity(py.true_state()[0]) + rng.normal(0, 3.0, 7)
        py.apply(tau)
        core.apply(tau)
        q, dq = py.true_state()
        assert np.array_equal(q, core.q) and np.array_equal(dq, core.dq), k
    assert core.steps == 200 and np.abs(q - Q0).max() > 0.01
