"""Cross-checks of the robot model: dqrobotics vs Pinocchio vs MuJoCo, and finite differences."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from dqrobotics import DQ, E_, k_, vec8
from dqrobotics.robots import KukaLw4Robot

import dqadmittance
from dqadmittance.errors import InvalidInputError, UnknownNameError
from tests.conftest import Q_PAPER, dq_close

N_CONFIGS = 60


def _configs(robot, n=N_CONFIGS, seed=1):
    return robot.random_configurations(n, seed=seed)


def _pose_dq_from_rt(rot, pos):
    q = pin.Quaternion(rot)
    r = DQ([q.w, q.x, q.y, q.z])
    return r + 0.5 * E_ * DQ([0.0, *pos]) * r


@pytest.fixture(scope="module")
def mj(robot_armature):
    model = mujoco.MjModel.from_xml_string(robot_armature.mjcf())
    return model, mujoco.MjData(model)


def test_kinematics_equal_dqrobotics_factory(robot):
    ref = KukaLw4Robot.kinematics()
    ref.set_effector(1 + 0.5 * E_ * k_ * 0.078)
    worst = max(dq_close(ref.fkm(q), robot.fkm(q)) for q in _configs(robot))
    assert worst <= 1e-12


def test_fk_dqrobotics_pinocchio_mujoco_agree(robot_armature, mj):
    robot = robot_armature
    model, data = mj
    sid = model.site("effector").id
    worst_pin = worst_mj = 0.0
    for q in _configs(robot):
        x = robot.fkm(q)
        pin.framesForwardKinematics(robot.pin_model, robot.pin_data, q)
        o = robot.pin_data.oMf[robot.effector_frame_id]
        worst_pin = max(worst_pin, dq_close(x, _pose_dq_from_rt(o.rotation, o.translation)))
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        x_mj = _pose_dq_from_rt(data.site_xmat[sid].reshape(3, 3), data.site_xpos[sid])
        worst_mj = max(worst_mj, dq_close(x, x_mj))
    assert worst_pin <= 1e-9
    assert worst_mj <= 1e-9


def test_pose_jacobian_matches_finite_differences(robot):
    h = 1e-6
    for q in _configs(robot, 20):
        J = robot.terms(q, np.zeros(7)).J
        fd = np.empty_like(J)
        for i in range(7):
            e = np.zeros(7)
            e[i] = h
            fd[:, i] = (vec8(robot.fkm(q + e)) - vec8(robot.fkm(q - e))) / (2 * h)
        assert np.abs(J - fd).max() < 1e-8


def test_pose_jacobian_derivative_matches_finite_differences(robot):
    rng = np.random.default_rng(3)
    h = 1e-6
    for q in _configs(robot, 20):
        dq = rng.normal(size=7)
        Jd = robot.terms(q, dq).J_dot
        fd = (robot.terms(q + h * dq, dq).J - robot.terms(q - h * dq, dq).J) / (2 * h)
        assert np.abs(Jd - fd).max() < 1e-7


def test_jacobian_has_rank_six(robot):
    s = np.linalg.svd(robot.terms(Q_PAPER, np.zeros(7)).J, compute_uv=False)
    assert s[5] > 1e-3 and s[6] < 1e-12


def test_mass_matrix_matches_mujoco(robot_armature, mj):
    model, data = mj
    worst = 0.0
    for q in _configs(robot_armature):
        M = robot_armature.mass_matrix(q)
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        M_mj = np.zeros((7, 7))
        mujoco.mj_fullM(model, data, M_mj)
        worst = max(worst, np.abs(M - M_mj).max() / np.abs(M_mj).max())
    assert worst <= 1e-8


def test_gravity_and_coriolis_match_mujoco_bias(robot_armature, mj):
    model, data = mj
    rng = np.random.default_rng(5)
    worst_g = worst_c = 0.0
    for q in _configs(robot_armature):
        dq = rng.normal(size=7)
        t = robot_armature.terms(q, dq)
        data.qpos[:] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        worst_g = max(worst_g, np.abs(t.g - data.qfrc_bias).max())
        data.qvel[:] = dq
        mujoco.mj_forward(model, data)
        worst_c = max(worst_c, np.abs(t.C @ dq + t.g - data.qfrc_bias).max())
    assert worst_g <= 1e-9
    assert worst_c <= 1e-9


def test_mdot_minus_2c_is_skew_symmetric(robot):
    rng = np.random.default_rng(7)
    h = 1e-6
    for q in _configs(robot, 20):
        dq = rng.normal(size=7)
        m_dot = (robot.mass_matrix(q + h * dq) - robot.mass_matrix(q - h * dq)) / (2 * h)
        n = m_dot - 2 * robot.terms(q, dq).C
        assert np.abs(n + n.T).max() < 1e-7


def test_mass_matrix_symmetric_positive_definite(robot):
    for q in _configs(robot, 200, seed=11):
        M = robot.mass_matrix(q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0


def test_armature_adds_to_diagonal_only():
    bare, with_arm = dqadmittance.lwr4(), dqadmittance.lwr4(armature=[0.0, 0.0, 2.01, 1.92, 0.776, 0.391, 0.399])
    diff = with_arm.mass_matrix(Q_PAPER) - bare.mass_matrix(Q_PAPER)
    assert np.allclose(diff, np.diag([0.0, 0.0, 2.01, 1.92, 0.776, 0.391, 0.399]), atol=1e-14)


def test_link_scale_scales_mass_matrix_without_armature():
    bare, scaled = dqadmittance.lwr4(), dqadmittance.lwr4(link_scale=1.1)
    assert np.allclose(scaled.mass_matrix(Q_PAPER), 1.1 * bare.mass_matrix(Q_PAPER), rtol=1e-12)
    assert np.allclose(scaled.gravity(Q_PAPER), 1.1 * bare.gravity(Q_PAPER), rtol=1e-12)


def test_paper_condition_number(robot):
    # shared/models/lwr4/README.md: cond(M) ≈ 1.6e4 at the paper's q(0) with the link-side model
    assert 1.5e4 < np.linalg.cond(robot.mass_matrix(Q_PAPER)) < 1.7e4


@pytest.mark.parametrize(
    "q, dq, what",
    [
        (np.zeros(6), np.zeros(7), "q must have shape"),
        (np.zeros(7), np.zeros((7, 1)), "dq must have shape"),
        (np.array([0, 0, np.nan, 0, 0, 0, 0.0]), np.zeros(7), "q must be finite"),
        (np.zeros(7), np.array([0, 0, 0, np.inf, 0, 0, 0.0]), "dq must be finite"),
    ],
)
def test_terms_rejects_bad_input(robot, q, dq, what):
    with pytest.raises(InvalidInputError, match=what):
        robot.terms(q, dq)


def test_unknown_robot_lists_known():
    with pytest.raises(UnknownNameError, match=r"unknown robot 'lwr5'; known: PATH\.urdf, lwr4, panda"):
        dqadmittance.robot("lwr5")


def test_bad_armature_rejected():
    with pytest.raises(InvalidInputError, match="armature"):
        dqadmittance.lwr4(armature=-1.0)
    with pytest.raises(InvalidInputError, match="link_scale"):
        dqadmittance.lwr4(link_scale=[1.0, 2.0])


def test_terms_never_nan(robot):
    t = robot.terms(Q_PAPER, np.full(7, 3.0))
    for arr in (t.x_vec, t.J, t.J_dot, t.M, t.C, t.g):
        assert np.all(np.isfinite(arr))


def test_public_api_resolves():
    for name in dqadmittance.__all__:
        assert getattr(dqadmittance, name) is not None
