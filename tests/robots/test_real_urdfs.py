"""Real arms' URDFs as their makers publish them (tests/robots/data, NOTICE there): the FR3 and
the Panda with their grippers (the finger joints, off the chain to the effector, are dropped with
a note), the xArm7, and the UR5 (6 joints). Each loads, and its Pinocchio model (the controller's)
and its MuJoCo model (the plant) agree on M and g at a few configurations inside the limits."""

from __future__ import annotations

import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from dqadmittance.errors import URDFWarning
from dqadmittance.robots import from_urdf
from tests.robots.menagerie import fr3_arm

DATA = Path(__file__).parent / "data"

#: (file, effector link, the joints dropped, n)
ARMS = [
    ("fr3.urdf", "fr3_hand_tcp", ("fr3_finger_joint1", "fr3_finger_joint2"), 7),
    ("panda_erd.urdf", "panda_hand_tcp", ("panda_finger_joint1", "panda_finger_joint2"), 7),
    ("xarm7.urdf", "link_eef", (), 7),
    ("ur5_robot.urdf", "ee_link", (), 6),
]


def load(name: str, effector: str):
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        robot = from_urdf(DATA / name, effector)
    return robot, [str(w.message) for w in record if issubclass(w.category, URDFWarning)]


@pytest.mark.parametrize("name, effector, dropped, n", ARMS, ids=[a[0] for a in ARMS])
def test_real_arm_loads_and_both_models_agree(name, effector, dropped, n):
    robot, notes = load(name, effector)
    assert robot.n == n and robot.dropped_joints == dropped
    drop_notes = [m for m in notes if m.startswith("joints off the chain")]
    if dropped:
        (note,) = drop_notes
        assert f"to the effector link {effector!r} are dropped: " in note
        assert f"{dropped[0]!r} (prismatic, held at 0 m), {dropped[1]!r} (prismatic, mimic, held at 0 m)" in note, note
    else:
        assert not drop_notes
    model = mujoco.MjModel.from_xml_string(robot.mjcf())
    data = mujoco.MjData(model)
    for q in robot.random_configurations(3, seed=1):
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)
        M = np.zeros((n, n))
        mujoco.mj_fullM(model, data, M)
        M_pin, g_pin = robot.mass_matrix(q), robot.gravity(q)
        assert np.abs(M - M_pin).max() <= 1e-10 * np.abs(M_pin).max()
        assert np.abs(data.qfrc_bias - g_pin).max() <= 1e-10 * np.abs(g_pin).max()


def test_the_gripper_mass_stays_on_the_arm():
    """The FR3 hand's fingers, held fixed, weigh on joint 2 as part of the hand: g(q) of the FR3
    with its gripper exceeds g of the same file with the finger links removed by ~ m_f g r."""
    robot, _ = load("fr3.urdf", "fr3_hand_tcp")
    text = (DATA / "fr3.urdf").read_text()
    import xml.etree.ElementTree as ET

    root = ET.fromstring(text)
    for tag in list(root):
        if tag.get("name") in ("fr3_leftfinger", "fr3_rightfinger", "fr3_finger_joint1", "fr3_finger_joint2"):
            root.remove(tag)
    bare = from_urdf(ET.tostring(root, encoding="unicode"), "fr3_hand_tcp")
    q = np.array([0.0, 0.3, 0.0, -1.8, 0.0, 2.1, 0.8])
    assert robot.gravity(q)[1] != pytest.approx(bare.gravity(q)[1], rel=1e-3)
    fingers = sum(float(link.find("inertial/mass").get("value")) for link in ET.fromstring(text).findall("link")
                  if link.get("name") in ("fr3_leftfinger", "fr3_rightfinger"))
    assert fingers > 0
    # each model's total mass: the bare one plus the fingers
    total = lambda r: mujoco.MjModel.from_xml_string(r.mjcf()).body_subtreemass[0]  # noqa: E731
    assert total(robot) == pytest.approx(total(bare) + fingers, rel=1e-12)


def test_menagerie_fr3_mjcf_against_the_fr3_urdf():
    """The same arm described twice (docs/URDF.md, "A MuJoCo MJCF of the same arm"): the MJCF's M
    and g (MuJoCo) within 1.5 % of the URDF's (Pinocchio), the hand's pose within 1 mm and 1e-3."""
    import pinocchio as pin

    robot, _ = load("fr3.urdf", "fr3_hand_tcp")
    model = fr3_arm()
    assert [model.joint(i).name for i in range(model.njnt)] == [f"fr3_joint{i}" for i in range(1, 8)]
    data = mujoco.MjData(model)
    pdata = robot.pin_model.createData()
    hand = robot.pin_model.getFrameId("fr3_hand")
    worst = [0.0, 0.0]
    for q in ([0.0, 0.0, 0.0, -2.337, 0.0, 2.531, 0.0], [0.3, -0.4, 0.2, -2.0, 0.3, 1.8, 0.5], [-0.5, 0.6, -0.3, -1.2, -0.4, 2.6, -0.8]):
        q = np.array(q)
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)
        M = np.zeros((7, 7))
        mujoco.mj_fullM(model, data, M)
        M_u, g_u = robot.mass_matrix(q), robot.gravity(q)
        worst[0] = max(worst[0], np.abs(M - M_u).max() / np.abs(M_u).max())
        worst[1] = max(worst[1], np.linalg.norm(data.qfrc_bias - g_u) / np.linalg.norm(g_u))
        pin.framesForwardKinematics(robot.pin_model, pdata, q)
        place = pdata.oMf[hand]
        np.testing.assert_allclose(data.body("hand").xpos, place.translation, rtol=0, atol=1e-3)
        np.testing.assert_allclose(data.body("hand").xmat.reshape(3, 3), place.rotation, rtol=0, atol=1e-3)
    assert worst[0] <= 0.015 and worst[1] <= 0.015, worst
    print(f"fr3.xml vs fr3.urdf: M within {worst[0]:.2%} of max|M|, g within {worst[1]:.2%} of |g|")
