"""``dqadmittance.robot(NAME)``: the built-in names, and a ``.urdf`` path going to ``from_urdf``
with ``effector=`` required (the same model as ``from_urdf`` called directly)."""

from pathlib import Path

import numpy as np
import pytest

import dqadmittance as dqa
from dqadmittance.errors import InvalidInputError, UnknownNameError
from dqadmittance.robots import from_urdf
from dqadmittance.robots.urdf import lwr4_urdf

ARM6 = Path(__file__).with_name("arm6.urdf")
TERMS = ("x_vec", "J", "J_dot", "M", "C", "g")
LIMITS = ("q_min", "q_max", "qd_max", "tau_max", "viscous", "coulomb", "armature")


@pytest.fixture(scope="module")
def lwr4_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "lwr4.urdf"
    path.write_text(lwr4_urdf())
    return path


def _states(robot, count, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(robot.q_min, robot.q_max, size=(count, robot.n)), rng.normal(size=(count, robot.n))


def _assert_same_model(a, b):
    """The same terms (bit for bit: one code path), limits, friction, armature and names."""
    assert a.n == b.n and a.joint_names == b.joint_names and a.effector == b.effector and a.urdf == b.urdf
    for name in LIMITS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for q, dq in zip(*_states(a, 20, seed=4)):
        ta, tb = a.terms(q, dq), b.terms(q, dq)
        for name in TERMS:
            assert np.array_equal(getattr(ta, name), getattr(tb, name)), name


@pytest.mark.parametrize("as_path", [False, True])
def test_urdf_path_is_from_urdf_on_arm6(as_path):
    source = ARM6 if as_path else str(ARM6)
    arm = dqa.robot(source, effector="tcp", armature=0.05)
    _assert_same_model(arm, from_urdf(ARM6, "tcp", armature=0.05))
    assert arm.n == 6 and arm.effector == "tcp" and np.array_equal(arm.armature, np.full(6, 0.05))
    assert arm.joint_names == ("shoulder_pan", "shoulder_lift", "elbow", "wrist1", "wrist2", "wrist3")
    # another effector link on the last joint is another frame: the option reaches from_urdf
    flange = dqa.robot(source, effector="flange")
    _assert_same_model(flange, from_urdf(ARM6, "flange"))
    q = np.full(6, 0.3)
    assert not np.allclose(flange.terms(q, np.zeros(6)).x_vec, arm.terms(q, np.zeros(6)).x_vec)


def test_urdf_path_is_from_urdf_on_the_7_joint_lwr4(lwr4_file):
    armature = np.array([0.2, 0.2, 0.201, 0.192, 0.0776, 0.0391, 0.0399])
    limits = {"tau_max": 100.0}
    arm = dqa.robot(str(lwr4_file), effector="flange", armature=armature, limits=limits)
    _assert_same_model(arm, from_urdf(lwr4_file, "flange", armature=armature, limits=limits))
    assert arm.n == 7 and np.array_equal(arm.tau_max, np.full(7, 100.0))
    # independently: the built-in LWR4+ (DH table, not the URDF) has the same terms to round-off
    builtin = dqa.lwr4(armature=armature)
    for q, dq in zip(*_states(builtin, 20, seed=5)):
        a, b = builtin.terms(q, dq), arm.terms(q, dq)
        for name in TERMS:
            assert np.abs(getattr(a, name) - getattr(b, name)).max() <= 1e-12, name


def test_urdf_suffix_in_any_case_and_a_path_object(tmp_path):
    upper = tmp_path / "ARM6.URDF"
    upper.write_text(ARM6.read_text())
    _assert_same_model(dqa.robot(upper, effector="tcp"), from_urdf(ARM6, "tcp"))
    _assert_same_model(dqa.robot(str(upper), effector="tcp"), from_urdf(ARM6, "tcp"))


def test_urdf_without_effector_says_how_to_give_it():
    with pytest.raises(InvalidInputError) as err:
        dqa.robot(str(ARM6))
    text = str(err.value)
    assert "effector=" in text and "is a URDF" in text
    # and which links it may be (those on the last revolute joint)
    assert "the links on its last joint 'wrist3': 'l6', 'flange', 'tcp'" in text


def test_urdf_refusals():
    with pytest.raises(InvalidInputError, match=r"unknown option\(s\) 'link_scale' for the URDF robot .*allowed: effector, armature, limits"):
        dqa.robot(str(ARM6), effector="tcp", link_scale=1.1)
    with pytest.raises(InvalidInputError, match="URDF file 'no/such/arm.urdf' does not exist"):
        dqa.robot("no/such/arm.urdf", effector="tcp")
    with pytest.raises(InvalidInputError, match="effector link 'nope' is not a link of the URDF"):
        dqa.robot(str(ARM6), effector="nope")  # from_urdf's own refusal


def test_built_in_names_unchanged():
    _assert_builtin_equal(dqa.robot("lwr4", armature=0.1), dqa.lwr4(armature=0.1))
    _assert_builtin_equal(dqa.robot("panda", link_scale=1.1), dqa.robots.panda(link_scale=1.1))
    with pytest.raises(UnknownNameError, match="unknown robot 'kuka'; known: PATH.urdf, lwr4, panda"):
        dqa.robot("kuka")
    with pytest.raises(InvalidInputError, match=r"unknown option\(s\) 'effector' for robot 'lwr4'"):
        dqa.robot("lwr4", effector="flange")


def _assert_builtin_equal(a, b):
    assert a.params.name == b.params.name and a.n == b.n
    for name in LIMITS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    q, dq = np.full(7, 0.2), np.ones(7)
    for name in TERMS:
        assert np.array_equal(getattr(a.terms(q, dq), name), getattr(b.terms(q, dq), name)), name
