"""``TrialSpec`` takes the robot as a model (``robots.from_urdf``, ``dqa.robot``), chooses the
robot's defaults (testbed preset, Ts, start pose) and takes the admittance gains in SI units;
its errors name the fix."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

import dqadmittance as dqa
from dqadmittance.errors import InvalidInputError
from dqadmittance.robots import from_urdf
from dqadmittance.sim import robot_choice
from dqadmittance.sim.trial import Q_PAPER, TrialSpec, run_trial
from dqadmittance.tasks.wrench_profile import WrenchProfile

FR3 = Path(__file__).parents[1] / "robots" / "data" / "fr3.urdf"


@pytest.fixture(scope="module")
def fr3():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the note on the gripper's joints (tests/boundaries)
        return from_urdf(FR3, "fr3_hand_tcp")


def test_a_urdf_robot_model_runs_with_the_robots_defaults(fr3):
    spec = TrialSpec(robot=fr3, duration=0.3, push=[WrenchProfile("step", t=0.1, f=(0.0, 0.0, -10.0))])
    assert spec.robot_effector == "fr3_hand_tcp" and spec.robot == fr3.urdf  # held as its URDF text
    assert spec.testbed == "urdf" and spec.Ts == 0.001
    assert spec.q0 == robot_choice.hold_q0(str(FR3), "fr3_hand_tcp")  # the same arm as its file
    assert np.all(np.array(spec.q0) > fr3.q_min) and np.all(np.array(spec.q0) < fr3.q_max)
    log = run_trial(spec)
    assert log.meta["status"] == "ok" and len(log) == 300
    assert TrialSpec.from_dict(log.meta["spec"]).to_dict() == spec.to_dict()  # the log carries the arm
    # the same arm named by its file: the same trial
    by_path = run_trial(TrialSpec(robot=str(FR3), robot_effector="fr3_hand_tcp", duration=0.3,
                                  push=[WrenchProfile("step", t=0.1, f=(0.0, 0.0, -10.0))]))
    np.testing.assert_array_equal(by_path.x, log.x)


def test_a_built_in_robot_model_is_its_name():
    spec = TrialSpec(robot=dqa.robot("panda"), duration=0.01)
    assert (spec.robot, spec.robot_effector, spec.testbed, spec.Ts) == ("panda", None, "panda", 0.001)
    assert spec.q0 == pytest.approx((0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4))
    lwr = TrialSpec(duration=0.01)  # the paper's defaults, unchanged
    assert (lwr.robot, lwr.testbed, lwr.Ts, lwr.q0) == ("lwr4", "lwr4", 0.005, Q_PAPER)
    assert TrialSpec(robot=dqa.robot("lwr4"), duration=0.01) == lwr


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda fr3: TrialSpec(robot=str(FR3), robot_effector="fr3_hand_tcp", testbed="lwr4", duration=0.01),
         "which a URDF arm does not support; allowed: testbed='urdf' (the default for a URDF arm)"),
        (lambda fr3: TrialSpec(robot=fr3, testbed="panda", duration=0.01),
         "is made for robot 'panda', but the trial's robot is a URDF arm; allowed: robot='panda', or a testbed for a "
         "URDF arm: testbed='urdf'"),
        (lambda fr3: TrialSpec(robot=from_urdf(FR3, "fr3_hand_tcp", armature=0.1), duration=0.01),
         "Build the model with armature=0 (from_urdf(path, effector) or dqa.robot(name))"),
        (lambda fr3: TrialSpec(robot=fr3, robot_effector="fr3_link8", duration=0.01),
         "leave robot_effector out (the model has its own), or build the model with from_urdf(path, 'fr3_link8')"),
        (lambda fr3: TrialSpec(robot=dqa.robot("lwr4", link_scale=1.1), duration=0.01),
         "give robot='lwr4' and set the model error with the testbed (TestbedConfig.link_scale)"),
        (lambda fr3: TrialSpec(robot=fr3, q0=(0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0), duration=0.01),
         "q0[5] = 0.0 is outside the joint limits; allowed: [0.4398, 4.6216] rad"),
    ],
    ids=["lwr4 testbed", "panda testbed", "armature", "effector", "link_scale", "the LWR4+'s q0"],
)
def test_errors_name_the_fix(fr3, make, needle):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InvalidInputError) as info:
            make(fr3)
    assert needle in str(info.value), str(info.value)


def test_robot_model_names_the_urdf_testbed_for_link_scale():
    with pytest.raises(InvalidInputError, match=r"link_scale = 1.1 is not supported for a URDF robot .*the testbed 'urdf' "
                       r"\(TrialSpec\(\.\.\., testbed='urdf'\), --preset urdf"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            robot_choice.robot_model(str(FR3), "fr3_hand_tcp", link_scale=1.1)


# -- SI gains ---------------------------------------------------------------------------------

K = [500.0, 400.0, 300.0, 50.0, 40.0, 30.0]  # N/m x3, N m/rad x3: translation first
MASS = [0.5, 0.6, 0.7, 0.05, 0.06, 0.07]  # kg x3, kg m^2 x3
B = [40.0, 45.0, 50.0, 3.0, 3.5, 4.0]  # N s/m x3, N m s/rad x3


def _dq_log(si) -> list[float]:
    """docs/GAINS.md: the DQ-log gain is 4 × the SI one, rotation first."""
    return [4 * v for v in (*si[3:], *si[:3])]


def test_si_gains_equal_the_dq_log_gains_they_map_to():
    spec = TrialSpec(mass=MASS, stiffness=K, damping=B, duration=0.01)
    assert list(spec.K_d) == _dq_log(K) and list(spec.M_d) == _dq_log(MASS) and list(spec.B_d) == _dq_log(B)
    assert (spec.mass, spec.stiffness, spec.damping, spec.damping_ratio) == (None,) * 4  # resolved
    assert spec.si_gains.stiffness == pytest.approx(tuple(K), rel=1e-15)
    zeta = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5]
    by_ratio = TrialSpec(mass=MASS, stiffness=K, damping_ratio=zeta, duration=0.01)
    b = [2 * z * np.sqrt(k * m) for z, k, m in zip(zeta, K, MASS)]
    np.testing.assert_allclose(by_ratio.B_d, _dq_log(b), rtol=1e-15)
    only_k = TrialSpec(stiffness=K, duration=0.01)  # the omitted ones: the paper's 0.375 kg and 75 N s/m
    assert list(only_k.M_d) == [1.5] * 6 and list(only_k.B_d) == [300.0] * 6
    assert TrialSpec.from_dict(spec.to_dict()).to_dict() == spec.to_dict()
    again = spec.replace(stiffness=[100.0] * 6)  # new SI gains replace the resolved ones (omitted: the paper's)
    assert list(again.K_d) == [400.0] * 6 and list(again.M_d) == [1.5] * 6


def test_a_trial_with_si_gains_is_the_trial_with_their_dq_log_gains():
    a = run_trial(TrialSpec(stiffness=K, damping=B, mass=MASS, duration=0.2), plant="ideal")
    b = run_trial(TrialSpec(K_d=_dq_log(K), B_d=_dq_log(B), M_d=_dq_log(MASS), duration=0.2), plant="ideal")
    np.testing.assert_array_equal(a.x_c, b.x_c)
    np.testing.assert_array_equal(a.tau_cmd, b.tau_cmd)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(stiffness=K, K_d=50.0), "K_d = 50.0 and the SI gains (stiffness) are mutually exclusive"),
        (dict(damping=B, damping_ratio=[1.0] * 6), "give damping or damping_ratio, not both"),
        (dict(stiffness=[500.0, 500.0, 0.0, 50.0, 50.0, 50.0]), "stiffness[2] (z) = 0.0 N/m: must be > 0"),
        (dict(stiffness=[500.0] * 3), "stiffness"),
    ],
)
def test_bad_si_gains_are_refused_naming_them(kwargs, needle):
    with pytest.raises(InvalidInputError) as info:
        TrialSpec(duration=0.01, **kwargs)
    assert needle in str(info.value), str(info.value)
