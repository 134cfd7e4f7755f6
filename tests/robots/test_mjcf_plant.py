"""``robots.mjcf_plant.with_mjcf_plant``: MuJoCo Menagerie's FR3 MJCF (tests/robots/data/fr3.xml)
as the simulated plant while the controller's model is Franka's FR3 URDF."""

from __future__ import annotations

import warnings
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from dqadmittance.errors import InvalidInputError
from dqadmittance.robots import from_urdf
from dqadmittance.robots.mjcf_plant import with_mjcf_plant
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.testbed import get_preset
from dqadmittance.sim.trial import TrialSpec, run_trial
from dqadmittance.tasks.wrench_profile import WrenchProfile
from tests.robots.menagerie import fr3_arm

DATA = Path(__file__).parent / "data"
QS = ([0.0, 0.0, 0.0, -2.337, 0.0, 2.531, 0.0], [0.3, -0.4, 0.2, -2.0, 0.3, 1.8, 0.5], [-0.5, 0.6, -0.3, -1.2, -0.4, 2.6, -0.8])


@pytest.fixture(scope="module")
def fr3():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the note on the gripper's joints
        return from_urdf(DATA / "fr3.urdf", "fr3_hand_tcp")


def test_the_plant_is_the_mjcfs_arm_with_the_testbeds_conventions(fr3):
    arm = with_mjcf_plant(fr3, DATA / "fr3.xml", body="hand", link="fr3_hand")
    model = mujoco.MjModel.from_xml_string(arm.mjcf())  # armature 0: the model's
    ref = fr3_arm()
    data, rdata = mujoco.MjData(model), mujoco.MjData(ref)
    assert [model.actuator(i).name for i in range(model.nu)] == [f"tau{i}" for i in range(1, 8)]
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], fr3.tau_max)
    np.testing.assert_array_equal(model.jnt_range, np.column_stack([fr3.q_min, fr3.q_max]))  # the URDF's limits
    pdata = fr3.pin_model.createData()
    for q in map(np.array, QS):
        data.qpos[:], rdata.qpos[:] = q, q
        mujoco.mj_forward(model, data)
        mujoco.mj_forward(ref, rdata)
        M, Mr = np.zeros((7, 7)), np.zeros((7, 7))
        mujoco.mj_fullM(model, data, M)
        mujoco.mj_fullM(ref, rdata, Mr)
        assert np.abs(M - Mr).max() <= 1e-12 * np.abs(Mr).max()  # the MJCF's dynamics, not the URDF's
        assert np.abs(data.qfrc_bias - rdata.qfrc_bias).max() <= 1e-12 * np.abs(rdata.qfrc_bias).max()
        assert np.abs(M - fr3.mass_matrix(q)).max() > 1e-3  # (they differ: two descriptions of the arm)
        pin.framesForwardKinematics(fr3.pin_model, pdata, q)
        tcp = pdata.oMf[fr3.effector_frame_id]
        np.testing.assert_allclose(data.site("effector").xpos, tcp.translation, rtol=0, atol=1e-3)
        np.testing.assert_allclose(data.site("effector").xmat.reshape(3, 3), tcp.rotation, rtol=0, atol=1e-3)


def test_a_trial_runs_on_the_mjcf_plant_with_the_urdf_controller_model(fr3):
    cfg = get_preset("urdf")
    push = [WrenchProfile("step", t=0.1, f=(0.0, 0.0, -10.0))]
    arm = with_mjcf_plant(fr3, DATA / "fr3.xml", body="hand", link="fr3_hand", armature=cfg.plant_armature(np.full(7, 0.1)))
    spec = TrialSpec(robot=fr3, duration=0.3)
    log = run_trial(spec, plant=MujocoPlant(cfg, Ts=spec.Ts, robot=arm, pushes=push))
    urdf_plant = run_trial(spec.replace(push=push))
    assert log.meta["status"] == "ok" and len(log) == 300
    assert np.linalg.norm(log.wrench_eff[-1, :3]) == pytest.approx(10, rel=0.05)  # the plant's push, read by its F/T site
    assert not np.array_equal(log.x, urdf_plant.x)  # another plant
    assert np.abs(log.x - urdf_plant.x).max() < 0.05  # of the same arm


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(body="palm"), "body 'palm' is not a body of the MJCF; allowed: "),
        (dict(body="hand", link="fr3_link5"), "link 'fr3_link5' is not a URDF link on the last joint 'fr3_joint7'"),
        (dict(body="fr3_link5", link="fr3_hand"), "body 'fr3_link5' is not on the MJCF's last joint 'fr3_joint7'"),
    ],
)
def test_errors_name_what_is_allowed(fr3, kwargs, needle):
    with pytest.raises(InvalidInputError) as info:
        with_mjcf_plant(fr3, DATA / "fr3.xml", **kwargs)
    assert needle in str(info.value)


def test_an_mjcf_of_another_arm_is_refused(fr3):
    other = ('<mujoco><worldbody><body name="a"><joint name="j1" type="hinge"/><inertial pos="0 0 0" mass="1" '
             'diaginertia="1 1 1"/></body></worldbody></mujoco>')
    with pytest.raises(InvalidInputError, match=r"the MJCF's hinge joints \['j1'\] are not the URDF arm's \['fr3_joint1'"):
        with_mjcf_plant(fr3, other, body="a")
