"""``dqadmittance simulate`` on real arms' URDFs (tests/robots/data): the FR3 with its gripper
(the finger joints dropped with a note), the Panda of example-robot-data and the xArm7, with a
push, with ``--q0`` and without (the robot's hold pose, chosen inside its limits); the printed
mm and degrees against the log's poses, computed here with SciPy's rotations."""

from __future__ import annotations

import itertools
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dqadmittance.cli import main
from dqadmittance.robots import from_urdf
from dqadmittance.sim.trial import TrialLog

DATA = Path(__file__).parents[1] / "robots" / "data"
PUSH = ["--push", "step:t=0.2,f=0,0,-10"]
#: (file, effector, a start pose inside its limits, the finger joints the note names)
ARMS = {
    "fr3": ("fr3.urdf", "fr3_hand_tcp", [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], ("fr3_finger_joint1", "fr3_finger_joint2")),
    "panda": ("panda_erd.urdf", "panda_hand_tcp", [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], ("panda_finger_joint1", "panda_finger_joint2")),
    "xarm7": ("xarm7.urdf", "link_eef", [0.0, 0.3, 0.0, 1.2, 0.0, 0.9, 0.0], ()),
}


def _simulate(tmp_path, capsys, arm: str, *extra: str):
    name, effector, _, _ = ARMS[arm]
    out = tmp_path / arm
    rc = main(["simulate", "--robot", str(DATA / name), "--effector", effector, "--duration", "0.4", *PUSH, *extra,
               "--no-snapshot", "--no-progress", "--out", str(out)])
    printed = capsys.readouterr()
    assert rc == 0, printed.err
    return TrialLog.load(out / "trial-tac-seed0.npz"), printed


def _sigma6(robot, q) -> float:
    return float(np.linalg.svd(robot.terms(np.asarray(q), np.zeros(robot.n)).J, compute_uv=False)[5])


def _hold_pose_by_the_rule(robot) -> np.ndarray:
    """docs/ROBOTS.md's rule, written out: the middle of the ranges if σ₆ >= 0.08 there; else of
    the grid middle + {0, +s, -s} (s = min(1, range/4)) the points within 90 % of the best σ₆,
    the one moving the fewest joints, then the largest σ₆."""
    middle, width = (robot.q_min + robot.q_max) / 2, robot.q_max - robot.q_min
    if _sigma6(robot, middle) >= 0.08:
        return middle
    step = np.minimum(1.0, width / 4)
    grid = [middle + step * np.array(d) for d in itertools.product((0, 1, -1), repeat=robot.n)]
    sig = np.array([_sigma6(robot, q) for q in grid])
    moved = np.array([np.count_nonzero(q != middle) for q in grid])
    ok = np.flatnonzero(sig >= 0.9 * sig.max())
    best = min(ok, key=lambda i: (moved[i], -sig[i]))
    return grid[best]


@pytest.mark.parametrize("arm", list(ARMS))
def test_simulate_a_urdf_arm_with_q0_and_a_push(tmp_path, capsys, arm):
    _, _, q0, fingers = ARMS[arm]
    log, printed = _simulate(tmp_path, capsys, arm, "--q0", *map(str, q0))
    assert log.meta["status"] == "ok" and len(log) == 400
    assert log.meta["preset"] == "urdf" and log.meta["Ts"] == 0.001
    np.testing.assert_array_equal(log.q_true[0], q0)  # --q0 honoured
    assert not np.any(log.push_wrench[0]) and np.linalg.norm(log.push_wrench[-1, :3]) == pytest.approx(10, rel=1e-12)
    notes = [line for line in printed.err.splitlines() if "are dropped" in line]
    if fingers:  # the gripper's joints: dropped with one note, not refused
        (note,) = notes
        assert note.startswith("dqadmittance: warning: joints off the chain") and all(f"'{j}'" in note for j in fingers)
    else:
        assert not notes


@pytest.mark.parametrize("arm", list(ARMS))
def test_simulate_a_urdf_arm_without_q0_starts_at_its_hold_pose(tmp_path, capsys, arm):
    """No --q0 and no configuration: the robot's hold pose, chosen by the documented rule inside
    its limits (the LWR4+'s q0 is outside the FR3's and the xArm7's ranges)."""
    name, effector, _, _ = ARMS[arm]
    log, _ = _simulate(tmp_path, capsys, arm)
    assert log.meta["status"] == "ok"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the note on the gripper's joints (tested above)
        robot = from_urdf(DATA / name, effector)
    expected = _hold_pose_by_the_rule(robot)
    np.testing.assert_allclose(log.q_true[0], expected, rtol=0, atol=1e-6)  # the rule (rounded to 1 µrad)
    width = robot.q_max - robot.q_min
    assert np.all(log.q_true[0] - robot.q_min >= width / 4 - 1e-6) and np.all(robot.q_max - log.q_true[0] >= width / 4 - 1e-6)
    assert _sigma6(robot, log.q_true[0]) >= 0.08


def _position(x: np.ndarray) -> np.ndarray:
    """The translation of the unit dual quaternion x = r + ε ½ p r: p = 2 d r* (Hamilton product)."""
    r, d = x[:4], x[4:]
    w1, v1 = d[0], d[1:]
    w2, v2 = r[0], -r[1:]
    return 2 * (w1 * v2 + w2 * v1 + np.cross(v1, v2))


def _rotation(x: np.ndarray) -> Rotation:
    return Rotation.from_quat([x[1], x[2], x[3], x[0]])  # SciPy: scalar last


def test_printed_mm_and_degrees_are_the_logs_pose_differences(tmp_path, capsys):
    log, printed = _simulate(tmp_path, capsys, "fr3", "--q0", *map(str, ARMS["fr3"][2]))
    out = printed.out
    num = r"([-+0-9.e]+)"
    final_mm, final_deg, max_mm, max_deg = map(float, re.search(
        rf"x - x_c: final {num} mm, {num} deg; max {num} mm, {num} deg", out).groups())
    xd_mm, xd_deg = map(float, re.search(rf"x - x_d: final {num} mm, {num} deg", out).groups())
    dist = np.array([np.linalg.norm(_position(a) - _position(b)) * 1e3 for a, b in zip(log.x, log.x_c)])
    angle = np.array([np.degrees((_rotation(a).inv() * _rotation(b)).magnitude()) for a, b in zip(log.x, log.x_c)])
    for printed_value, value in ((final_mm, dist[-1]), (final_deg, angle[-1]), (max_mm, dist.max()), (max_deg, angle.max()),
                                 (xd_mm, np.linalg.norm(_position(log.x[-1]) - _position(log.x_d[-1])) * 1e3),
                                 (xd_deg, np.degrees((_rotation(log.x[-1]).inv() * _rotation(log.x_d[-1])).magnitude()))):
        assert printed_value == pytest.approx(value, rel=1e-3, abs=1e-9), (printed_value, value)  # 4 significant digits
    assert dist[-1] > 1.0  # the push moved the arm: the numbers are not all zero
    assert f"final d {log.d[-1]:.4g}," in out  # beside the DQ norm d


def test_simulate_reads_wrench_q0_and_names_q0_for_the_other_sections(tmp_path, capsys):
    q0 = [0.1, -0.5, 0.1, -2.0, 0.1, 2.0, 0.3]
    name, effector, _, _ = ARMS["fr3"]
    out = tmp_path / "s"
    rc = main(["simulate", "--robot", str(DATA / name), "--effector", effector, "--duration", "0.02",
               "--set", f"wrench.q0={q0}", "--no-snapshot", "--no-progress", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    np.testing.assert_array_equal(TrialLog.load(out / "trial-tac-seed0.npz").q_true[0], q0)
    capsys.readouterr()
    rc = main(["simulate", "--set", "campaign.q0=[[0,0,0,0,0,0,0]]", "--duration", "0.02", "--out", str(tmp_path / "t")])
    err = capsys.readouterr().err
    assert rc == 2 and "wrench.q0 (its default start pose; or give --q0)" in err, err


def test_a_six_joint_arm_is_refused_by_the_trial_commands_saying_which_take_it(tmp_path, capsys):
    """The UR5 (6 joints): `model` takes it; simulate, every experiment and TrialSpec refuse it
    with one message that says so and names what does take it."""
    from dqadmittance.errors import InvalidInputError
    from dqadmittance.sim.trial import TrialSpec

    ur5 = ["--robot", str(DATA / "ur5_robot.urdf"), "--effector", "ee_link"]
    needle = ("has 6 joints; every trial — simulate, wrench, campaign, contact, reproduce, sweep and TrialSpec — takes "
              "7-joint arms only")
    assert main(["model", *ur5[1:], "--samples", "3"]) == 0
    capsys.readouterr()
    for argv in (["simulate", *ur5, "--duration", "0.01", "--out", str(tmp_path / "s")],
                 ["wrench", *ur5, "--quick", "--out", str(tmp_path / "w")], ["config", *ur5]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert needle in err and "`dqadmittance model` and robots.from_urdf take any n" in err, err
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its wrist inertias (tests/boundaries)
        arm = from_urdf(DATA / "ur5_robot.urdf", "ee_link")
        with pytest.raises(InvalidInputError, match=needle):
            TrialSpec(robot=arm, duration=0.01)
    assert not (tmp_path / "s").exists() or not any((tmp_path / "s").iterdir())
