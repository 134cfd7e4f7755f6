"""The MuJoCo testbed: agreement with the ideal plant, gravity, F/T sign and payload, friction,
saturation, estimator, presets and input validation."""

import numpy as np
import pytest

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL for headless rendering before mujoco loads)
import mujoco

from dqadmittance.errors import DivergenceError, InvalidInputError, UnknownNameError
from dqadmittance.sim.estimator import BackwardDifference
from dqadmittance.sim.ideal import IdealPlant
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.safety import Safety
from dqadmittance.sim.testbed import PRESETS, Payload, get_preset, lwr4_model
from dqadmittance.sim.testbed import TestbedConfig as Config

Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.3, 0.0])
QUIET = dict(encoder_noise=0.0, encoder_resolution=0.0, ft_force_noise=0.0, ft_torque_noise=0.0,
             ft_bias=(0.0,) * 6, ft_filter_hz=0.0, tool_compensation="exact")


def static_torque(plant: MujocoPlant) -> np.ndarray:
    """The torque that holds the plant still where it is (its own gravity, tool and payload in)."""
    mujoco.mj_forward(plant.model, plant.data)
    return plant.data.qfrc_bias[: plant.n].copy()


def test_mujoco_matches_ideal_plant_under_same_torques():
    plant = MujocoPlant("ideal")
    ideal = IdealPlant(lwr4_model(armature=plant.armature), Ts=plant.Ts, substeps=plant.substeps)
    plant.reset(Q0)
    ideal.reset(Q0)
    freq = np.arange(1, 8) / 2.0
    dev_q = dev_dq = 0.0
    for k in range(200):  # 1 s
        q, _ = ideal.true_state()
        tau = plant.robot.gravity(q) + 4.0 * plant.armature * np.sin(2 * np.pi * freq * k * plant.Ts)
        plant.apply(tau)
        ideal.apply(tau)
        (qm, dqm), (qi, dqi) = plant.true_state(), ideal.true_state()
        dev_q, dev_dq = max(dev_q, np.abs(qm - qi).max()), max(dev_dq, np.abs(dqm - dqi).max())
    assert np.abs(plant.true_state()[0] - Q0).max() > 0.1  # it really moved
    assert dev_q < 1e-10 and dev_dq < 1e-9, (dev_q, dev_dq)  # measured ~4e-15 / 2e-14


def test_gravity_torque_holds_still():
    plant = MujocoPlant("ideal")
    plant.reset(Q0)
    for _ in range(200):
        plant.apply(plant.robot.gravity(plant.true_state()[0]))
    q, dq = plant.true_state()
    assert np.abs(q - Q0).max() < 1e-9 and np.abs(dq).max() < 1e-8


def test_ft_sign_and_payload_static_wrench_then_zero_after_detach():
    cfg = get_preset("lwr4").replace(**QUIET)
    pay = Payload(mass=0.44, size=(0.06, 0.05, 0.04), t_on=0.0, t_off=0.05, offset=(0.02, -0.01))
    plant = MujocoPlant(cfg, payload=pay)
    plant.reset(Q0)
    assert plant.payload_attached
    plant.apply(static_torque(plant))
    w = plant.measure().wrench
    R = plant.data.site_xmat[plant.model.site("ft").id].reshape(3, 3)
    g = np.array([0.0, 0.0, -9.81])
    f_exp = R.T @ (pay.mass * g)  # the environment pushes the effector down: −m g along gravity
    m_exp = np.cross(pay.com(cfg.tool_height), f_exp)
    assert np.linalg.norm(w[:3] - f_exp) < 0.01 * np.linalg.norm(f_exp)
    assert np.linalg.norm(w[3:] - m_exp) < 0.01 * np.linalg.norm(m_exp)
    assert (R @ w[:3])[2] == pytest.approx(-0.44 * 9.81, rel=0.01)  # ≈ −4.3 N along the vertical
    for _ in range(12):  # past t_off = 0.05 s
        plant.apply(static_torque(plant))
    assert not plant.payload_attached
    # payload gone; what is left is the tool's own inertial force in the detach transient (~6e-4 N)
    assert np.abs(plant.measure().wrench).max() < 2e-3


def test_tool_weight_is_removed_and_bias_noise_are_added():
    plant = MujocoPlant(get_preset("lwr4").replace(**QUIET))
    plant.reset(Q0)
    plant.apply(static_torque(plant))
    assert np.abs(plant.measure().wrench).max() < 1e-9
    cfg = get_preset("lwr4").replace(ft_filter_hz=0.0)
    noisy = MujocoPlant(cfg, seed=1)
    noisy.reset(Q0)
    noisy.apply(static_torque(noisy))
    samples = np.array([noisy.measure().wrench for _ in range(400)])
    assert np.allclose(samples.mean(0), cfg.residual_ft_bias(), atol=4 * 0.06 / np.sqrt(400))
    assert samples[:, 0].std() == pytest.approx(0.06, rel=0.2)


def test_coulomb_friction_holds_below_its_level_and_slips_above():
    cfg = get_preset("lwr4").replace(**QUIET)
    coulomb = cfg.friction_coulomb_fraction * lwr4_model().params.coulomb
    plant = MujocoPlant(cfg)
    plant.reset(Q0)
    hold = static_torque(plant)
    below = hold.copy()
    below[3] += 0.8 * coulomb[3]
    below[6] += 0.5 * coulomb[6]
    for _ in range(200):  # 1 s
        plant.apply(below)
    moved = np.abs(plant.true_state()[0] - Q0)
    assert moved.max() < 1e-4, moved  # measured ~8e-6 rad
    plant.reset(Q0)
    above = hold.copy()
    above[6] += 2.0 * coulomb[6]
    for _ in range(200):
        plant.apply(above)
    assert abs(plant.true_state()[0][6] - Q0[6]) > 0.1


def test_plant_clips_torque_and_safety_counts_saturation():
    plant = MujocoPlant("ideal")
    plant.reset(Q0)
    big = 1e4 * np.ones(7)
    assert np.array_equal(plant.apply(big), plant.tau_max)
    safety = Safety.for_robot(plant.robot)
    out = safety.filter(np.array([200.0, 0, 0, 0, 0, -50.0, 0]))
    assert out[0] == 176.0 and out[5] == -38.0
    safety.filter(np.zeros(7))
    assert safety.saturated_steps == 1 and list(safety.saturated_per_joint) == [1, 0, 0, 0, 0, 1, 0]
    with pytest.raises(DivergenceError):
        safety.filter(np.full(7, np.nan), step=3)
    with pytest.raises(DivergenceError, match="speed"):
        safety.check(Q0, 6.0 * plant.robot.qd_max, step=4)
    safety.check(Q0, 1.5 * plant.robot.qd_max)
    assert safety.overspeed_steps == 2 and safety.max_speed_ratio == pytest.approx(6.0)


def test_mujoco_silent_reset_is_reported_as_divergence():
    """MuJoCo resets the state itself on a huge/NaN qvel; the plant must not hide that."""
    plant = MujocoPlant("ideal")
    plant.reset(Q0)
    plant.data.qvel[2] = 1e12
    with pytest.raises(DivergenceError, match="BADQVEL|BADQACC"):
        plant.apply(plant.robot.gravity(Q0))
    with pytest.raises(DivergenceError, match="non-finite"):
        plant.apply(np.full(7, np.inf))


def test_encoder_quantisation():
    cfg = get_preset("lwr4").replace(encoder_noise=0.0)
    plant = MujocoPlant(cfg)
    plant.reset(Q0 + 3.3e-6)
    q = plant.measure().q
    assert np.allclose(q / cfg.encoder_resolution, np.round(q / cfg.encoder_resolution), atol=1e-9)
    assert np.abs(q - (Q0 + 3.3e-6)).max() <= cfg.encoder_resolution / 2 + 1e-15


def test_estimator_backward_differences_and_filter():
    est = BackwardDifference(2, Ts=0.01)
    t = 0.01 * np.arange(5)
    outs = [est.update(np.array([ti**2, 3 * ti])) for ti in t]
    q, dq, ddq = outs[-1]
    assert dq == pytest.approx([(t[4] ** 2 - t[3] ** 2) / 0.01, 3.0])
    assert ddq[0] == pytest.approx(2.0)
    assert np.array_equal(outs[0][1], np.zeros(2))
    filt = BackwardDifference(1, Ts=0.01, cutoff_hz=5.0)
    vals = [filt.update(np.array([0.01 * k]))[1][0] for k in range(200)]
    assert vals[1] == pytest.approx(1.0 - filt.alpha) and vals[-1] == pytest.approx(1.0, rel=1e-6)
    with pytest.raises(InvalidInputError):
        BackwardDifference(2, Ts=0.0)
    with pytest.raises(InvalidInputError):
        BackwardDifference(2, cutoff_hz=-1)
    with pytest.raises(InvalidInputError):
        est.update(np.zeros(3))


def test_presets_and_overrides():
    assert set(PRESETS) == {"ideal", "lwr4", "panda", "panda-ideal", "urdf"}
    lwr4 = get_preset("lwr4")
    rotor = lwr4_model().params.rotor_inertia
    assert lwr4.plant_armature(rotor) == pytest.approx([0.201, 0.201, 0.201, 0.192, 0.0776, 0.0391, 0.0399])
    assert lwr4.controller_armature_vector(rotor) == pytest.approx([0.1] * 7)
    ideal = get_preset("ideal")
    assert np.array_equal(ideal.controller_armature_vector(rotor), ideal.plant_armature(rotor))
    over = lwr4.replace(friction_coulomb_fraction=0.2)
    assert over.friction_coulomb_fraction == 0.2 and over.name == "lwr4+custom" and lwr4.friction_coulomb_fraction == 0.1
    assert Config(**over.to_dict()) == over
    with pytest.raises(UnknownNameError, match="ideal, lwr4"):
        get_preset("nope")
    for bad in (dict(bogus=1), dict(friction_coulomb_fraction=-1), dict(timestep=0.002), dict(integrator="leapfrog"),
                dict(controller_armature="model"), dict(controller_armature=[0.1] * 3), dict(ft_bias=(1, 2)),
                dict(link_scale=0), dict(encoder_noise=float("nan"))):
        with pytest.raises(InvalidInputError):
            lwr4.replace(**bad)


def test_bad_plant_and_payload_inputs():
    with pytest.raises(InvalidInputError):
        MujocoPlant("ideal", Ts=0.0055)
    with pytest.raises(UnknownNameError):
        MujocoPlant("nope")
    plant = MujocoPlant("ideal")
    with pytest.raises(InvalidInputError):
        plant.reset(np.zeros(6))
    with pytest.raises(InvalidInputError):
        plant.reset(np.full(7, 3.0))  # outside the joint limits
    with pytest.raises(InvalidInputError):
        plant.apply(np.zeros(3))
    for bad in (dict(mass=0), dict(t_on=2, t_off=1), dict(size=(0.1, -1, 0.1)), dict(offset=(1, 2, 3))):
        with pytest.raises(InvalidInputError):
            Payload(**bad)
