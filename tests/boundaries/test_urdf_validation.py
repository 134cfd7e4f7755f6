"""Every malformed URDF is refused by the package itself, before Pinocchio or MuJoCo read it
(:mod:`dqadmittance.robots.urdf_check`), with a message naming the link or joint, the element
and attribute; odd but valid values load with a :class:`~dqadmittance.errors.URDFWarning`.

``CASES`` holds the malformed files: ``(id, one edit of a valid base URDF, effector, text the
message must contain)``; the base is tests/robots/arm6.urdf (6 joints, effector ``tcp``).  The
CLI cases run the real ``dqadmittance`` command on a file like these.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

from dqadmittance.errors import InvalidInputError, URDFError, URDFWarning
from dqadmittance.robots import from_urdf
from dqadmittance.robots.params import load_panda_params
from dqadmittance.robots.urdf import lwr4_urdf, urdf_from_params

ARM6 = Path(__file__).parents[1] / "robots" / "arm6.urdf"
BASE = ARM6.read_text()


def edit(old: str, new: str, text: str = BASE) -> str:
    """``text`` with its one occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, old
    return text.replace(old, new)


L3_MASS = '<mass value="1.9"/>'
L1_INERTIAL = (
    '<inertial><origin xyz="0.01 -0.02 0.12" rpy="0.1 -0.2 0.3"/><mass value="3.2"/>'
    '<inertia ixx="0.031" iyy="0.028" izz="0.012" ixy="0.001" ixz="-0.002" iyz="0.0015"/></inertial>'
)
L4_INERTIA = 'ixx="0.003" iyy="0.002" izz="0.0025"'
ELBOW_ORIGIN = '<origin xyz="0.35 0 0" rpy="0 -0.3 0"/>'
ELBOW_AXIS = '<axis xyz="0 1 0"/>'
ELBOW_LIMIT = 'lower="-2.5" upper="2.5"'
L6_JOINT = '<parent link="l5"/><child link="l6"/>'

CASES = [
    # masses
    ("mass nan", edit(L3_MASS, '<mass value="nan"/>'), "tcp", "link 'l3': <inertial><mass value='nan'> is not finite"),
    ("mass word", edit(L3_MASS, '<mass value="heavy"/>'), "tcp", "link 'l3': <inertial><mass value='heavy'> is not a number"),
    ("mass 0 on a moving link", edit(L3_MASS, '<mass value="0"/>'), "tcp",
     "link 'l3', moved by joint 'elbow', has <inertial><mass value='0'>, and no link with mass is fixed to it"),
    ("mass negative", edit(L3_MASS, '<mass value="-1.9"/>'), "tcp", "link 'l3': <inertial><mass value='-1.9'> is negative"),
    ("mass inf", edit(L3_MASS, '<mass value="1e999"/>'), "tcp", "link 'l3': <inertial><mass value='1e999'> is not finite"),
    ("moving link without inertial", edit(L1_INERTIAL, ""), "tcp", "link 'l1', moved by joint 'shoulder_pan', has no <inertial>"),
    ("mass without value", edit(L3_MASS, "<mass/>"), "tcp", "link 'l3': its <inertial> has no <mass value=...>"),
    # inertia tensors
    ("inertia not positive definite", edit('ixy="0.001" ixz="-0.002"', 'ixy="0.05" ixz="-0.002"'), "tcp",
     "link 'l1': <inertial><inertia ixx='0.031' ixy='0.05'"),
    ("inertia point mass on a fixed link", edit('ixx="0.001" iyy="0.001" izz="0.001"', 'ixx="0" iyy="0" izz="0"'), "tcp",
     "link 'l2_cover': <inertial><inertia ixx='0' ixy='0' ixz='0' iyy='0' iyz='0' izz='0'> is not positive definite"),
    ("inertia triangle violated", edit(L4_INERTIA, 'ixx="0.004" iyy="0.002" izz="0.001"'), "tcp",
     "link 'l4': <inertial><inertia ixx='0.004' ixy='0' ixz='0' iyy='0.002' iyz='0' izz='0.001'> violates the triangle inequality"),
    ("inertia nan", edit('izz="0.039"', 'izz="nan"'), "tcp", "link 'l2': <inertial><inertia izz='nan'> is not finite"),
    ("inertia entry missing", edit('ixz="0.001" iyz="0"/>', 'ixz="0.001"/>'), "tcp", "link 'l2': <inertial><inertia> has no iyz"),
    # origins and axes
    ("joint origin nan", edit(ELBOW_ORIGIN, '<origin xyz="0.35 nan 0" rpy="0 -0.3 0"/>'), "tcp",
     "joint 'elbow': <origin xyz='0.35 nan 0'> is not finite"),
    ("joint origin 2 numbers", edit(ELBOW_ORIGIN, '<origin xyz="0.35 0" rpy="0 -0.3 0"/>'), "tcp",
     "joint 'elbow': <origin xyz='0.35 0'> has 2 number(s); allowed: 3 finite numbers [m]"),
    ("joint rpy word", edit(ELBOW_ORIGIN, '<origin xyz="0.35 0 0" rpy="0 -0.3 up"/>'), "tcp",
     "joint 'elbow': <origin rpy='0 -0.3 up'> is not a number"),
    ("inertial origin inf", edit('<origin xyz="0.0 0.0 0.05" rpy="0.5 0 0"/>', '<origin xyz="0.0 inf 0.05" rpy="0.5 0 0"/>'), "tcp",
     "link 'l5': <inertial><origin xyz='0.0 inf 0.05'> is not finite"),
    ("fixed joint origin 4 numbers", edit('<origin xyz="0 0 0.04" rpy="0 0 -0.5"/>', '<origin xyz="0 0 0.04 1" rpy="0 0 -0.5"/>'),
     "tcp", "joint 'flange_joint': <origin xyz='0 0 0.04 1'> has 4 number(s)"),
    ("axis zero", edit(ELBOW_AXIS, '<axis xyz="0 0 0"/>'), "tcp", "joint 'elbow': <axis xyz='0 0 0'> is zero"),
    ("axis nan", edit('<axis xyz="0.6 0.8 0"/>', '<axis xyz="0.6 nan 0"/>'), "tcp", "joint 'wrist1': <axis xyz='0.6 nan 0'> is not finite"),
    # limits and friction
    ("limits lower > upper", edit(ELBOW_LIMIT, 'lower="2.5" upper="-2.5"'), "tcp",
     "joint 'elbow': the lower limit 2.5 must be below the upper -2.5 (<limit lower='2.5' upper='-2.5'>)"),
    ("limits lower = upper", edit(ELBOW_LIMIT, 'lower="0.5" upper="0.5"'), "tcp",
     "joint 'elbow': the lower limit 0.5 must be below the upper 0.5 (<limit lower='0.5' upper='0.5'>)"),
    ("limit inf", edit('lower="-2.9" upper="2.9"', 'lower="-2.9" upper="inf"'), "tcp", "joint 'wrist2': <limit upper='inf'> is not finite"),
    ("velocity negative", edit('velocity="3.0" effort="30"/>\n  </joint>\n  <joint name="wrist2"',
                               'velocity="-3.0" effort="30"/>\n  </joint>\n  <joint name="wrist2"'), "tcp",
     "joint 'wrist1': the velocity limit must be > 0, got -3 (<limit velocity='-3.0'>)"),
    ("effort negative", edit('effort="12"', 'effort="-12"'), "tcp", "joint 'wrist3': the effort limit must be > 0, got -12 (<limit effort='-12'>)"),
    ("damping negative", edit('damping="3.0"', 'damping="-3.0"'), "tcp", "joint 'shoulder_pan': <dynamics damping='-3.0'> is negative"),
    # structure
    ("missing link", edit('<child link="l3"/>', '<child link="l3x"/>'), "tcp",
     "joint 'elbow': <child link='l3x'> names a missing link (no <link name='l3x'>)"),
    ("missing parent link", edit('<parent link="l3"/>', '<parent link="arm3"/>'), "tcp",
     "joint 'wrist1': <parent link='arm3'> names a missing link"),
    ("loop: a link with two parents", edit("</robot>", '<joint name="back" type="fixed"><parent link="l6"/><child link="l1"/></joint></robot>'),
     "tcp", "link 'l1' has two parents: it is the <child link> of joints 'shoulder_pan' and 'back'"),
    ("loop back to the base", edit("</robot>", '<joint name="back" type="fixed"><parent link="tcp"/><child link="base"/></joint></robot>'),
     "tcp", "the URDF has no root link: every link is the <child link> of a joint, so the joints form a loop"),
    ("joint onto itself", edit('<parent link="l2"/><child link="l2_cover"/>', '<parent link="l2_cover"/><child link="l2_cover"/>'),
     "tcp", "joint 'l2_cover_joint': <parent link='l2_cover'> and <child link='l2_cover'> are the same link: a loop"),
    ("no path from the base to the effector", edit("</robot>", '<link name="tool"/></robot>'), "tool",
     "the URDF must have one root link, got ['base', 'tool']: its links form 2 separate trees, with no path between them"),
    ("link defined twice", edit('<link name="tcp"/>', '<link name="tcp"/><link name="tcp"/>'), "tcp",
     "link 'tcp' is defined twice (<link name='tcp'>)"),
    ("non-serial tree on the chain", edit(L6_JOINT, '<parent link="l4"/><child link="l6"/>'), "tcp",
     "not a serial arm: link 'l4' carries the moving branches ['wrist2', 'wrist3'] (a tree: the <joint>s with <parent link='l4'>"),
    ("prismatic on the chain", edit('name="wrist3" type="revolute"', 'name="wrist3" type="prismatic"'), "tcp",
     "joint 'wrist3' is 'prismatic' (<joint type='prismatic'>)"),
    ("effector before the last joint", BASE, "l3",
     ("effector link 'l3' rides on joint 'elbow', not on the last joint 'wrist3': choose a link after the last joint "
      "(<link name='l3'> is below <joint name='elbow'>); allowed: a link on joint 'wrist3': 'l6', 'flange', 'tcp'")),
    ("effector fixed to the base", BASE, "base", "effector link 'base' rides on no joint (it is fixed to the base link 'base')"),
    ("effector off the chain", BASE, "l2_cover",
     ("effector link 'l2_cover' rides on joint 'shoulder_lift', not on the last joint 'wrist3': choose a link after the last joint "
      "(<link name='l2_cover'> is below <joint name='shoulder_lift'>)")),
    ("unknown effector", BASE, "hand",
     "effector link 'hand' is not a link of the URDF (no <link name='hand'>); allowed: a link on the last joint 'wrist3': 'l6', 'flange', 'tcp'"),
]

_IDS = [c[0] for c in CASES]
assert len(set(_IDS)) == len(_IDS), "duplicate case ids"


def test_case_count():
    assert len(CASES) >= 15


@pytest.mark.parametrize("name, text, effector, needle", CASES, ids=_IDS)
def test_malformed_urdf_is_refused(name, text, effector, needle, capfd):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused with our error, no warning on the way
        with pytest.raises(URDFError) as info:
            from_urdf(text, effector)
    message = str(info.value)
    assert needle in message, message
    assert "\n" not in message
    assert capfd.readouterr().err == ""  # refused before urdfdom (Pinocchio) printed anything


def test_refused_through_trial_spec(tmp_path):
    """A TrialSpec naming a malformed URDF arm is refused with the same message (7-joint LWR4+)."""
    from dqadmittance.sim.trial import TrialSpec

    bad = tmp_path / "bad.urdf"
    bad.write_text(_bad_lwr4())
    with pytest.raises(InvalidInputError, match=r"link 'link3': <inertial><mass value='nan'> is not finite"):
        TrialSpec(controller="tac", duration=0.01, robot=str(bad), robot_effector="flange", testbed="urdf")


def _bad_lwr4() -> str:
    """The LWR4+ URDF (7 joints, effector ``flange``) with link3's mass ``nan``."""
    text = lwr4_urdf()
    start = text.index('<link name="link3">')
    head, tail = text[:start], text[start:]
    i = tail.index('<mass value="')
    j = tail.index('"/>', i)
    return head + tail[:i] + '<mass value="nan' + tail[j:]


@pytest.mark.parametrize(
    "argv",
    [["model", "{urdf}", "--effector", "flange", "--samples", "3"], ["config", "--robot", "{urdf}", "--effector", "flange"]],
    ids=["model", "config"],
)
def test_cli_refuses_a_malformed_urdf(tmp_path, argv):
    """The real command line: exit status 2, one line naming the link, no traceback."""
    bad = tmp_path / "bad.urdf"
    bad.write_text(_bad_lwr4())
    argv = [a.format(urdf=bad) for a in argv]
    proc = subprocess.run([sys.executable, "-m", "dqadmittance", *argv], capture_output=True, text=True, timeout=300, check=False)
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("dqadmittance: error:") and "Traceback" not in proc.stderr
    assert "link 'link3': <inertial><mass value='nan'> is not finite" in lines[0]
    assert "model card" not in proc.stdout.lower() and "m = 0.000" not in proc.stdout


# -- odd but valid: warned, loaded as written -----------------------------------------------------

#: a UR5 with the public ur_description (ur5.urdf.xacro) masses, offsets and inertias: its wrist
#: links carry the inertia of a cylinder of radius 0.6 m (for 0.06 m) on a 0.09 m link
UR5 = """<?xml version="1.0"?>
<robot name="ur5">
  <link name="base_link"><inertial><mass value="4.0"/><inertia ixx="0.00443333156" ixy="0" ixz="0" iyy="0.00443333156" iyz="0" izz="0.0072"/></inertial></link>
  <link name="shoulder_link"><inertial><mass value="3.7"/><inertia ixx="0.010267495893" ixy="0" ixz="0" iyy="0.010267495893" iyz="0" izz="0.00666"/></inertial></link>
  <link name="upper_arm_link"><inertial><origin xyz="0 0 0.28"/><mass value="8.393"/><inertia ixx="0.22689067591" ixy="0" ixz="0" iyy="0.22689067591" iyz="0" izz="0.0151074"/></inertial></link>
  <link name="forearm_link"><inertial><origin xyz="0 0 0.25"/><mass value="2.275"/><inertia ixx="0.049443313556" ixy="0" ixz="0" iyy="0.049443313556" iyz="0" izz="0.004095"/></inertial></link>
  <link name="wrist_1_link"><inertial><mass value="1.219"/><inertia ixx="0.111172755531" ixy="0" ixz="0" iyy="0.111172755531" iyz="0" izz="0.21942"/></inertial></link>
  <link name="wrist_2_link"><inertial><mass value="1.219"/><inertia ixx="0.111172755531" ixy="0" ixz="0" iyy="0.111172755531" iyz="0" izz="0.21942"/></inertial></link>
  <link name="wrist_3_link"><inertial><mass value="0.1879"/><inertia ixx="0.0171364731454" ixy="0" ixz="0" iyy="0.0171364731454" iyz="0" izz="0.033822"/></inertial></link>
  <link name="ee_link"/>
  <joint name="shoulder_pan_joint" type="revolute"><parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.089159"/><axis xyz="0 0 1"/><limit lower="-6.2831853" upper="6.2831853" effort="150" velocity="3.15"/></joint>
  <joint name="shoulder_lift_joint" type="revolute"><parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0.13585 0" rpy="0 1.570796325 0"/><axis xyz="0 1 0"/><limit lower="-6.2831853" upper="6.2831853" effort="150" velocity="3.15"/></joint>
  <joint name="elbow_joint" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 -0.1197 0.425"/><axis xyz="0 1 0"/><limit lower="-3.14159265" upper="3.14159265" effort="150" velocity="3.15"/></joint>
  <joint name="wrist_1_joint" type="revolute"><parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.39225" rpy="0 1.570796325 0"/><axis xyz="0 1 0"/><limit lower="-6.2831853" upper="6.2831853" effort="28" velocity="3.2"/></joint>
  <joint name="wrist_2_joint" type="revolute"><parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0.093 0"/><axis xyz="0 0 1"/><limit lower="-6.2831853" upper="6.2831853" effort="28" velocity="3.2"/></joint>
  <joint name="wrist_3_joint" type="revolute"><parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465"/><axis xyz="0 1 0"/><limit lower="-6.2831853" upper="6.2831853" effort="28" velocity="3.2"/></joint>
  <joint name="ee_fixed_joint" type="fixed"><parent link="wrist_3_link"/><child link="ee_link"/>
    <origin xyz="0 0.0823 0" rpy="0 0 1.570796325"/></joint>
</robot>
"""


def test_ur5_wrist_inertia_loads_with_a_warning():
    with pytest.warns(URDFWarning) as record:
        robot = from_urdf(UR5, "ee_link")
    messages = [str(w.message) for w in record if issubclass(w.category, URDFWarning)]
    assert len(messages) == 3, messages
    for link, joint in (("wrist_1_link", "wrist_1_joint"), ("wrist_2_link", "wrist_2_joint"), ("wrist_3_link", "wrist_3_joint")):
        (msg,) = [m for m in messages if m.startswith(f"link {link!r}:")]
        assert f"about the axis of joint {joint!r}" in msg and "solid cylinder" in msg, msg
    assert robot.n == 6
    mujoco.MjModel.from_xml_string(robot.mjcf())  # used as written, by both readers


def test_massless_link_with_inertia_warns():
    """Mass 0 with a non-zero tensor: Pinocchio would count the inertia, MuJoCo does not."""
    text = edit('<mass value="0.4"/>', '<mass value="0"/>')  # l2_cover, fixed to l2
    with pytest.warns(URDFWarning, match=r"link 'l2_cover': <inertial><mass value='0'> with a non-zero <inertia"):
        from_urdf(text, "tcp")


@pytest.mark.parametrize(
    "name, text, effector",
    [
        ("arm6", BASE, "tcp"),
        ("lwr4_urdf", lwr4_urdf(), "flange"),
        ("panda table as a URDF", urdf_from_params(load_panda_params()), "flange"),
        # legitimate massless frames: a link without <inertial>, and one with mass 0 and no inertia
        ("massless fixed links", edit('<link name="flange"/>', '<link name="flange"><inertial><mass value="0"/>'
                                      '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'), "tcp"),
        # a moving link of mass 0 whose fixed cover carries the mass: one rigid body with mass
        ("mass on a fixed child", edit('<mass value="2.7"/><inertia ixx="0.009" iyy="0.041" izz="0.039" ixy="0" ixz="0.001" iyz="0"/>',
                                       '<mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>'), "tcp"),
    ],
)
def test_valid_urdfs_load_without_a_warning(name, text, effector):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = from_urdf(text, effector)
    mujoco.MjModel.from_xml_string(robot.mjcf())


def _rotated_plate(seed: int) -> str:
    """arm6 with link l4's tensor a thin plate (principal moments 1, 1.5, 2.5 g m^2: at the
    triangle inequality's bound) in random axes."""
    rng = np.random.default_rng(seed)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    tensor = q @ np.diag([0.001, 0.0015, 0.0025]) @ q.T
    six = {"ixx": tensor[0, 0], "iyy": tensor[1, 1], "izz": tensor[2, 2], "ixy": tensor[0, 1], "ixz": tensor[0, 2], "iyz": tensor[1, 2]}
    new = " ".join(f'{k}="{v:.17g}"' for k, v in six.items())
    return edit('ixx="0.003" iyy="0.002" izz="0.0025" ixy="0" ixz="0" iyz="0"', new)


@pytest.mark.parametrize("seed", range(8))
def test_tensor_at_the_triangle_bound_loads_in_both_models(seed):
    """A plate's tensor (at the triangle inequality's bound) in rotated axes: accepted within
    the round-off tolerance, and MuJoCo compiles the plant (no raw 'A + B >= C' error later);
    M of both models still agree."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robot = from_urdf(_rotated_plate(seed), "tcp")
    model = mujoco.MjModel.from_xml_string(robot.mjcf())
    data = mujoco.MjData(model)
    q = np.array([0.3, -0.4, 0.8, 0.2, -0.5, 0.1])
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    M = np.zeros((6, 6))
    mujoco.mj_fullM(model, data, M)
    assert np.abs(M - robot.mass_matrix(q)).max() <= 1e-10 * np.abs(M).max()


def test_cli_prints_an_odd_inertia_as_one_warning_line(tmp_path, capsys):
    from dqadmittance import cli

    path = tmp_path / "ur5_cli.urdf"  # a fresh path: warnings are given once per file and process
    path.write_text(UR5)
    rc = cli.main(["model", str(path), "--effector", "ee_link", "--samples", "3"])
    err = capsys.readouterr().err
    assert rc == 0, err
    lines = [line for line in err.splitlines() if "wrist" in line]
    assert len(lines) == 3, err
    for line in lines:
        assert line.startswith("dqadmittance: warning: link 'wrist_"), line
    assert "URDFWarning" not in err and ".py:" not in err, err


# -- joints off the chain from the base to the effector: dropped with a note ----------------------

#: two prismatic fingers (the second a mimic of the first) on the flange, as a Franka hand's
FINGERS = """
  <link name="finger_l"><inertial><origin xyz="0 0.01 0.02"/><mass value="0.015"/><inertia ixx="2e-6" iyy="2e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="finger_r"><inertial><origin xyz="0 -0.01 0.02"/><mass value="0.015"/><inertia ixx="2e-6" iyy="2e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="finger_joint1" type="{kind}"><parent link="flange"/><child link="finger_l"/><origin xyz="0 0 0.05" rpy="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="{lower}" upper="{upper}" velocity="0.2" effort="100"/></joint>
  <joint name="finger_joint2" type="{kind}"><parent link="flange"/><child link="finger_r"/><origin xyz="0 0 0.05" rpy="0 0 0.3"/>
    <axis xyz="0 -1 0"/><limit lower="{lower}" upper="{upper}" velocity="0.2" effort="100"/><mimic joint="finger_joint1"/></joint>
</robot>"""
ARM6_Q = np.array([0.3, -0.4, 0.8, 0.2, -0.5, 0.1])


def _with_fingers(kind: str = "prismatic", lower: str = "0.0", upper: str = "0.04") -> str:
    return edit("</robot>", FINGERS.format(kind=kind, lower=lower, upper=upper))


def _arm_block_of_the_tree(text: str, q_arm: np.ndarray, q_off: dict[str, float]):
    """M and g of the arm's joints from Pinocchio's model of the whole tree (every joint moving,
    the off-chain ones at ``q_off``): an independent computation of the locked arm's dynamics."""
    import pinocchio as pin

    model = pin.buildModelFromXML(text)
    data = model.createData()
    q = np.zeros(model.nq)
    arm = ["shoulder_pan", "shoulder_lift", "elbow", "wrist1", "wrist2", "wrist3"]
    for name, value in [*zip(arm, q_arm), *q_off.items()]:
        q[model.joints[model.getJointId(name)].idx_q] = value
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    g = pin.computeGeneralizedGravity(model, data, q)
    idx = [model.joints[model.getJointId(name)].idx_v for name in arm]
    return M[np.ix_(idx, idx)], g[idx]


@pytest.mark.parametrize(
    "kind, lower, upper, held",
    [("prismatic", "0.0", "0.04", 0.0), ("revolute", "-0.5", "0.5", 0.0), ("revolute", "0.2", "0.6", 0.2)],
    ids=["prismatic fingers", "revolute fingers", "revolute fingers, 0 outside the limits"],
)
def test_gripper_joints_off_the_chain_are_dropped_with_a_note(kind, lower, upper, held):
    """A gripper's two fingers on the effector's body (a mimic one among them) are dropped, not
    refused: one URDFWarning names them and where they are held; the arm keeps its 6 joints and
    carries the fingers as a rigid load (M and g equal Pinocchio's model of the whole tree with
    the fingers held there, in both the Pinocchio and the MuJoCo model)."""
    text = _with_fingers(kind, lower, upper)
    with pytest.warns(URDFWarning) as record:
        robot = from_urdf(text, "tcp")
    (msg,) = [str(w.message) for w in record if issubclass(w.category, URDFWarning)]
    unit = "m" if kind == "prismatic" else "rad"
    assert msg.startswith("joints off the chain from the base to the effector link 'tcp' are dropped: "), msg
    assert f"'finger_joint1' ({kind}, held at {held:g} {unit})" in msg, msg
    assert f"'finger_joint2' ({kind}, mimic, held at {held:g} {unit})" in msg, msg
    assert robot.n == 6 and robot.dropped_joints == ("finger_joint1", "finger_joint2")
    M_tree, g_tree = _arm_block_of_the_tree(text, ARM6_Q, {"finger_joint1": held, "finger_joint2": held})
    assert np.abs(robot.mass_matrix(ARM6_Q) - M_tree).max() <= 1e-12 * np.abs(M_tree).max()
    assert np.abs(robot.gravity(ARM6_Q) - g_tree).max() <= 1e-12 * np.abs(g_tree).max()
    bare = from_urdf(BASE, "tcp")
    assert np.abs(robot.mass_matrix(ARM6_Q) - bare.mass_matrix(ARM6_Q)).max() > 1e-5  # the fingers' mass counts
    model = mujoco.MjModel.from_xml_string(robot.mjcf())
    data = mujoco.MjData(model)
    data.qpos[:] = ARM6_Q
    mujoco.mj_forward(model, data)
    M = np.zeros((6, 6))
    mujoco.mj_fullM(model, data, M)
    assert np.abs(M - M_tree).max() <= 1e-10 * np.abs(M_tree).max()
    assert np.abs(data.qfrc_bias - g_tree).max() <= 1e-10 * np.abs(g_tree).max()


def test_a_prismatic_joint_off_an_earlier_link_is_dropped():
    """Off the chain but not a tool: a sliding cover on link l3 is held at 0, with the note."""
    text = edit("</robot>", '<link name="slider"><inertial><mass value="0.2"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                '<joint name="cover_slide" type="prismatic"><parent link="l3"/><child link="slider"/><axis xyz="0 0 1"/>'
                '<limit lower="-0.1" upper="0.1" velocity="0.1" effort="10"/></joint></robot>')
    with pytest.warns(URDFWarning, match=r"dropped: 'cover_slide' \(prismatic, held at 0 m\)"):
        robot = from_urdf(text, "tcp")
    assert robot.n == 6 and robot.dropped_joints == ("cover_slide",)


@pytest.mark.parametrize(
    "name, text, needle",
    [
        ("a prismatic joint on the chain", edit('name="wrist3" type="revolute"', 'name="wrist3" type="prismatic"'),
         "joint 'wrist3' is 'prismatic' (<joint type='prismatic'>) on the chain from the base to the effector link 'tcp'"),
        ("a mimic joint on the chain", edit(ELBOW_AXIS, ELBOW_AXIS + '<mimic joint="shoulder_lift"/>'),
         "joint 'elbow' is a mimic joint on the chain from the base to the effector link 'tcp'"),
        ("a revolute branch off an earlier link", edit(L6_JOINT, '<parent link="l4"/><child link="l6"/>'),
         "not a serial arm: link 'l4' carries the moving branches ['wrist2', 'wrist3']"),
    ],
)
def test_what_the_chain_cannot_hold_is_still_refused(name, text, needle):
    with pytest.raises(URDFError) as info:
        from_urdf(text, "tcp")
    assert needle in str(info.value)
