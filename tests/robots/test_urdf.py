"""Robots from a URDF: the URDF-loaded LWR4+ against the built-in one, M/C/g of URDF arms against
MuJoCo's own URDF import, Ṁ − 2C skew, the plant on a URDF arm, and the refusals."""

import re
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from dqrobotics import DQ, E_, vec8

import dqadmittance
from dqadmittance.errors import InvalidInputError, URDFError
from dqadmittance.robots import from_urdf
from dqadmittance.robots.urdf import lwr4_urdf, urdf_mjcf
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.testbed import Payload, get_preset, published_rotor_inertia
from dqadmittance.sim.trial import TrialSpec, run_trial

ARM6 = Path(__file__).with_name("arm6.urdf")
ARMATURE = np.array([0.2, 0.2, 0.201, 0.192, 0.0776, 0.0391, 0.0399])


@pytest.fixture(scope="module")
def builtin():
    return dqadmittance.lwr4(armature=ARMATURE)


@pytest.fixture(scope="module")
def urdf_lwr4(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "lwr4.urdf"
    path.write_text(lwr4_urdf())
    return from_urdf(path, "flange", armature=ARMATURE)


@pytest.fixture(scope="module")
def arm6():
    return from_urdf(ARM6, "tcp", armature=0.05)


def _states(robot, count, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.q_min, robot.q_max, size=(count, robot.n)), rng.normal(size=(count, robot.n))


def test_urdf_lwr4_equals_builtin(builtin, urdf_lwr4):
    """from_urdf(lwr4_urdf()) gives the built-in LWR4+'s x, J, J̇, M, C, g to ≤ 1e-12, its limits,
    friction and armature."""
    worst = dict.fromkeys(("x_vec", "J", "J_dot", "M", "C", "g"), 0.0)
    for q, dq in zip(*_states(builtin, 100, seed=1)):
        a, b = builtin.terms(q, dq), urdf_lwr4.terms(q, dq)
        for name in worst:
            worst[name] = max(worst[name], float(np.abs(getattr(a, name) - getattr(b, name)).max()))
    print("URDF LWR4+ vs built-in:", {k: f"{v:.1e}" for k, v in worst.items()})
    assert max(worst.values()) <= 1e-12, worst
    for name in ("q_min", "q_max", "qd_max", "tau_max", "viscous", "coulomb", "armature"):
        assert np.array_equal(getattr(builtin, name), getattr(urdf_lwr4, name)), name
    assert urdf_lwr4.params is None and urdf_lwr4.name == "lwr4" and urdf_lwr4.n == 7
    assert urdf_lwr4.joint_names == tuple(f"joint{i}" for i in range(1, 8)) == builtin.joint_names
    # the URDF text itself works as the source
    again = from_urdf(lwr4_urdf(), "flange", armature=ARMATURE)
    assert np.array_equal(again.terms(np.full(7, 0.2), np.ones(7)).M, urdf_lwr4.terms(np.full(7, 0.2), np.ones(7)).M)


def test_limits_match_pinocchios_reading(arm6):
    """The limits read from the URDF by ElementTree = what Pinocchio's URDF parser reads."""
    model = pin.buildModelFromUrdf(str(ARM6))
    assert np.array_equal(arm6.q_min, model.lowerPositionLimit) and np.array_equal(arm6.q_max, model.upperPositionLimit)
    assert np.array_equal(arm6.qd_max, model.velocityLimit) and np.array_equal(arm6.tau_max, model.effortLimit)
    assert np.array_equal(arm6.viscous, model.damping) and np.array_equal(arm6.coulomb, model.friction)
    assert arm6.joint_names == ("shoulder_pan", "shoulder_lift", "elbow", "wrist1", "wrist2", "wrist3")


def _mj(robot, **kwargs):
    model = mujoco.MjModel.from_xml_string(robot.mjcf(**kwargs))
    return model, mujoco.MjData(model)


def _site_pose(model, data, name):
    sid = model.site(name).id
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[sid])
    r = DQ(quat)
    return r + 0.5 * E_ * DQ([0.0, *data.site_xpos[sid]]) * r


@pytest.mark.parametrize("which", ["urdf_lwr4", "arm6"])
def test_dynamics_and_pose_match_mujoco(which, request):
    """M (mj_fullM), C q̇ + g (qfrc_bias) and the effector site's pose of MuJoCo's import of the
    same URDF = the Pinocchio model's, over random states."""
    robot = request.getfixturevalue(which)
    model, data = _mj(robot)
    assert model.nq == model.nv == model.nu == robot.n
    assert np.array_equal(model.actuator_ctrlrange[:, 1], robot.tau_max)
    worst_m = worst_b = worst_x = 0.0
    for q, dq in zip(*_states(robot, 60, seed=2)):
        t = robot.terms(q, dq)
        data.qpos[:], data.qvel[:] = q, dq
        mujoco.mj_forward(model, data)
        M = np.zeros((robot.n, robot.n))
        mujoco.mj_fullM(model, data, M)
        worst_m = max(worst_m, np.abs(M - t.M).max() / np.abs(M).max())
        worst_b = max(worst_b, np.abs(t.C @ dq + t.g - data.qfrc_bias).max())
        x = vec8(_site_pose(model, data, "effector"))
        worst_x = max(worst_x, min(np.abs(x - t.x_vec).max(), np.abs(x + t.x_vec).max()))
    print(f"{which} vs MuJoCo: M rel {worst_m:.1e}, bias {worst_b:.1e} N m, pose {worst_x:.1e}")
    assert worst_m <= 1e-10 and worst_b <= 1e-9 and worst_x <= 1e-12


def test_mujoco_import_is_independent_of_our_mjcf(arm6):
    """MuJoCo compiling the raw URDF itself (its own fusing of fixed links) gives the same M and
    bias as the MJCF we write from its import (armature 0: the raw URDF has none)."""
    bare = from_urdf(ARM6, "tcp")
    text = re.sub(r"<(visual|collision)>.*?</\1>", "", ARM6.read_text(), flags=re.S)  # its meshes are not there
    raw = mujoco.MjModel.from_xml_string(text)
    ours, d_ours = _mj(bare)
    d_raw = mujoco.MjData(raw)
    raw.opt.gravity[:] = ours.opt.gravity
    for q, dq in zip(*_states(bare, 20, seed=9)):
        for m, d in ((raw, d_raw), (ours, d_ours)):
            d.qpos[:], d.qvel[:] = q, dq
            mujoco.mj_forward(m, d)
        Mr, Mo = np.zeros((6, 6)), np.zeros((6, 6))
        mujoco.mj_fullM(raw, d_raw, Mr)
        mujoco.mj_fullM(ours, d_ours, Mo)
        assert np.abs(Mr - Mo).max() <= 1e-10 * np.abs(Mr).max()
        assert np.abs(d_raw.qfrc_bias - d_ours.qfrc_bias).max() <= 1e-9


def test_mdot_minus_2c_skew(arm6):
    h = 1e-6
    for q, dq in zip(*_states(arm6, 20, seed=7)):
        m_dot = (arm6.mass_matrix(q + h * dq) - arm6.mass_matrix(q - h * dq)) / (2 * h)
        n = m_dot - 2 * arm6.terms(q, dq).C
        assert np.abs(n + n.T).max() < 1e-7


def test_mjcf_keywords(arm6):
    model, _ = _mj(arm6, damping=0.3, frictionloss=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6], timestep=5e-4, integrator="Euler")
    assert np.allclose(model.dof_damping, 0.3) and np.allclose(model.dof_frictionloss, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert np.allclose(model.dof_armature, 0.05) and model.opt.timestep == 5e-4
    assert np.array_equal(model.jnt_range, np.column_stack([arm6.q_min, arm6.q_max]))
    with pytest.raises(InvalidInputError, match="damping"):
        arm6.mjcf(damping=-1.0)


def test_plant_runs_the_urdf_lwr4_like_the_builtin():
    """A short MuJoCo trial (payload, noise, friction: the lwr4 preset) on the plant built from
    the URDF LWR4+ gives the built-in plant's log to round-off."""
    cfg = get_preset("lwr4")
    robot = from_urdf(lwr4_urdf(), "flange", armature=cfg.plant_armature(published_rotor_inertia()))
    payload = Payload(mass=0.44, t_on=0.05)
    spec = TrialSpec(controller="tac", duration=0.15, testbed=cfg, payload=payload, seed=4)
    ref = run_trial(spec)
    plant = MujocoPlant(cfg, Ts=spec.Ts, payload=spec.payload, seed=spec.seed, robot=robot)
    assert plant.n == 7 and np.array_equal(plant.armature, robot.armature)
    log = run_trial(spec, plant=plant)
    assert log.meta["status"] == ref.meta["status"] == "ok"
    for name, value in ref.arrays.items():
        other = log.arrays[name]
        if value.dtype == bool:
            assert np.array_equal(value, other), name
        else:
            assert np.abs(value - other).max() <= 1e-9 * max(1.0, np.abs(value).max()), name


def test_plant_on_a_non_dh_arm(arm6):
    """The testbed conventions hold on a URDF arm: the F/T site is the effector frame, the tool
    weight is removed at rest, the arm held by its gravity torque stays put."""
    cfg = get_preset("lwr4").replace(ft_force_noise=0.0, ft_torque_noise=0.0, ft_bias=(0.0,) * 6, encoder_noise=0.0, encoder_resolution=0.0, tool_compensation="exact")
    plant = MujocoPlant(cfg, robot=arm6)
    q0 = np.array([0.3, -0.4, 0.8, 0.2, -0.5, 0.1])
    plant.reset(q0)
    meas = plant.measure()
    assert np.array_equal(meas.q, q0)
    assert np.abs(meas.wrench).max() <= 1e-9  # static: the tool's weight removed, no payload
    x_ft = vec8(_site_pose(plant.model, plant.data, "ft"))
    x = vec8(arm6.fkm(q0))
    assert min(np.abs(x_ft - x).max(), np.abs(x_ft + x).max()) <= 1e-12
    for _ in range(20):  # hold with MuJoCo's own bias (tool included): the arm does not move
        plant.measure()
        plant.apply(plant.data.qfrc_bias.copy())
    assert np.abs(plant.true_state()[0] - q0).max() < 1e-3


# -- refusals ----------------------------------------------------------------------------------

def _edit(old: str, new: str) -> str:
    text = ARM6.read_text()
    assert old in text
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    "text, match",
    [
        (_edit('name="elbow" type="revolute"', 'name="elbow" type="continuous"'), "joint 'elbow' is 'continuous'"),
        (_edit('name="wrist3" type="revolute"', 'name="wrist3" type="prismatic"'), "joint 'wrist3' is 'prismatic'"),
        (_edit('<parent link="l5"/><child link="l6"/>', '<parent link="l4"/><child link="l6"/>'), r"not a serial arm: link 'l4' carries the moving branches \['wrist2', 'wrist3'\]"),
        (_edit('velocity="2.5" effort="80"', 'effort="80"'), "joint 'elbow' has no <limit velocity"),
        (_edit('lower="-3.0" upper="3.0" velocity="3.0"', 'velocity="3.0"'), "joint 'wrist1' has no <limit lower"),
        (_edit('effort="12"', 'effort="0"'), "joint 'wrist3': the effort limit must be > 0"),
        (_edit('effort="12"', 'effort="twelve"'), "joint 'wrist3': <limit effort='twelve'> is not a number"),
        (_edit("<axis xyz=\"0 1 0\"/>", '<axis xyz="0 1 0"/><mimic joint="shoulder_lift"/>'), "mimic"),
        ("<robot name='x'><link name='a'/>", "not valid XML"),
        ("<model/>", "root element must be <robot>"),
    ],
)
def test_refuses(text, match):
    with pytest.raises(URDFError, match=match):
        from_urdf(text, "tcp")


def test_refuses_bad_effector_and_path(tmp_path):
    with pytest.raises(URDFError, match="effector link 'hand' is not a link"):
        from_urdf(ARM6, "hand")
    with pytest.raises(URDFError, match="rides on joint 'elbow', not on the last joint 'wrist3'"):
        from_urdf(ARM6, "l3")
    with pytest.raises(URDFError, match="cannot read the URDF"):
        from_urdf(tmp_path / "missing.urdf", "tcp")
    with pytest.raises(InvalidInputError, match="effector must be a link name"):
        from_urdf(ARM6, 3)


def test_limits_given_fill_and_override():
    text = _edit('velocity="2.5" effort="80"', 'effort="80"')
    robot = from_urdf(text, "tcp", limits={"qd_max": 1.5, "tau_max": [100, 100, 60, 20, 20, 10]})
    assert np.array_equal(robot.qd_max, np.full(6, 1.5)) and np.array_equal(robot.tau_max, [100, 100, 60, 20, 20, 10])
    assert np.array_equal(robot.q_min, [-2.8, -2.0, -2.5, -3.0, -2.9, -3.1])
    assert np.array_equal(robot.pin_model.velocityLimit, robot.qd_max)
    with pytest.raises(InvalidInputError, match="unknown limit"):
        from_urdf(ARM6, "tcp", limits={"q_dot_max": 1.0})
    with pytest.raises(InvalidInputError, match="6 finite numbers"):
        from_urdf(ARM6, "tcp", limits={"q_max": [1.0, 2.0]})
    with pytest.raises(URDFError, match="lower limit 1 must be below the upper 0.5"):
        from_urdf(ARM6, "tcp", limits={"q_min": 1.0, "q_max": 0.5})


def test_urdf_mjcf_refuses_what_mujoco_cannot_read():
    with pytest.raises(URDFError, match="MuJoCo cannot import"):
        urdf_mjcf("<robot name='x'><joint name='j'/></robot>", effector="a", joints=["j"], q_min=[-1], q_max=[1], tau_max=[1])


def test_control_loop_on_a_urdf_arm_in_mujoco(arm6):
    """The whole loop (admittance + TPID, the URDF model as the controller's) on the MuJoCo
    plant of the URDF arm: the pose error to x_d shrinks and the arm stays within its limits."""
    from dqadmittance.admittance import Admittance
    from dqadmittance.controllers import make_controller
    from dqadmittance.loop import ControlLoop, pose_distance

    plant = MujocoPlant("lwr4", robot=arm6)
    loop = ControlLoop(plant, Admittance(Ts=plant.Ts), make_controller("tpid", Ts=plant.Ts, n=6), model=arm6)
    q0 = np.array([0.3, -0.4, 0.8, 0.2, -0.5, 0.1])
    x_d = arm6.fkm(q0 + np.array([0.1, -0.1, 0.1, 0.1, -0.1, 0.1]))
    loop.reset(q0, x_d)
    dist = [pose_distance(arm6.fkm(q0), x_d)]
    for k in range(300):
        step = loop.step()
        if k % 50 == 49:
            dist.append(pose_distance(step.terms.x, x_d))
    # the outer loop's slow pole (−0.33 1/s at the paper's gains): after 1.5 s about e^−0.5
    assert np.all(np.diff(dist) < 0) and dist[-1] < 0.75 * dist[0], dist
    assert arm6.within_limits(plant.true_state()[0]) and np.all(np.isfinite(step.command.tau))
