"""Wrench profiles (a person pushing the arm): their values, the --push syntax, the refusals, and
how the plants apply them — the ideal plant's Jᵀ mapping against virtual work by finite
differences of dqrobotics' kinematics, the MuJoCo F/T sensor reading the push (exactly with a
mass-less tool, through the 5 Hz low-pass, bias and noise on the lwr4 testbed, and about the
effector origin: the moment arm to the tool's centre of mass)."""

import json
import math

import numpy as np
import pytest
import scipy.integrate
from dqrobotics import vec8

import dqadmittance
import dqadmittance.sim  # noqa: F401  (headless MuJoCo)
from dqadmittance.dq import quat_to_matrix
from dqadmittance.errors import InvalidInputError
from dqadmittance.sim.ideal import IdealPlant
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.testbed import get_preset
from dqadmittance.sim.trial import TrialSpec, run_trial
from dqadmittance.tasks.trajectory import position_of
from dqadmittance.tasks.wrench_profile import WrenchProfile, as_pushes, parse_push, total_wrench

Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.3, 0.0])


def test_profile_values():
    f, m = [1.0, -2.0, 3.0], [0.1, 0.0, -0.2]
    w = np.array(f + m)
    step = WrenchProfile("step", t=1.0, f=f, m=m, t_off=2.0)
    assert not step.value(0.999).any() and np.array_equal(step.value(1.0), w) and not step.value(2.0).any()
    ramp = WrenchProfile("ramp", t=1.0, f=f, rise=0.5)
    assert ramp.scale(1.25) == pytest.approx(0.5) and ramp.scale(1.5) == 1.0 and ramp.scale(100.0) == 1.0
    sine = WrenchProfile("sine", t=1.0, f=f, freq=2.0, t_off=3.0)
    assert sine.scale(1.125) == pytest.approx(1.0) and sine.scale(1.375) == pytest.approx(-1.0) and sine.scale(3.0) == 0.0
    imp = WrenchProfile("impulse", t=1.0, f=f, width=0.2)
    assert imp.scale(1.1) == pytest.approx(1.0) and imp.scale(1.2) == 0.0 and imp.end == pytest.approx(1.2)
    # the impulse of the pulse: 2 width f / π (SciPy's quadrature)
    J, _ = scipy.integrate.quad(imp.scale, 0.5, 1.5, points=[1.0, 1.2])
    assert J == pytest.approx(2 * 0.2 / math.pi, rel=1e-10)
    assert WrenchProfile("impulse", t=0.0, f=f).width == 0.1
    wb, we = total_wrench([step, WrenchProfile("step", t=0.0, m=[0, 0, 1], frame="effector")], 1.5)
    assert np.array_equal(wb, w) and np.array_equal(we, [0, 0, 0, 0, 0, 1])


def test_parse_push_and_json():
    p = parse_push("step:t=2,f=0,0,-10,frame=base")
    assert p == WrenchProfile("step", t=2.0, f=(0, 0, -10), frame="base")
    q = parse_push("sine: t=1, freq=0.5, m=0,0,1, frame=effector, t_off=4")
    assert q.kind == "sine" and q.m == (0, 0, 1) and q.frame == "effector" and q.t_off == 4.0
    assert parse_push("impulse:t=3,f=20,0,0,width=0.05").width == 0.05
    assert parse_push("ramp:t=1,rise=0.5,f=0,5,0").rise == 0.5
    for prof in (p, q):
        assert WrenchProfile.from_dict(json.loads(json.dumps(prof.to_dict()))) == prof
    assert as_pushes([p.to_dict(), q]) == (p, q) and as_pushes(None) == ()


@pytest.mark.parametrize("text, match", [
    ("push:t=1,f=1,0,0", "kind must be one of"),
    ("step:t=1,f=1,0", "3 numbers"),
    ("step:t=1,f=1,0,0,speed=3", "unknown key"),
    ("step:t=1,t=2,f=1,0,0", "given twice"),
    ("step:t=one,f=1,0,0", "must be numbers"),
    ("step:1,f=1,0,0", "key=value"),
    ("step:t=1", "does nothing"),
    ("step:t=1,f=1,0,0,frame=tool", "'base' or 'effector'"),
    ("step:t=1,f=1,0,0,rise=1", "rise applies only to ramp"),
    ("ramp:t=1,f=1,0,0", "needs rise"),
    ("sine:t=1,f=1,0,0", "needs freq"),
    ("impulse:t=1,f=1,0,0,t_off=2", "t_off applies only"),
    ("step:t=2,t_off=1,f=1,0,0", "after its start"),
    ("step:t=-1,f=1,0,0", "push t"),
    ("step:t=1,f=1e6,0,0", "beyond"),
])
def test_push_refusals(text, match):
    with pytest.raises(InvalidInputError, match=match):
        parse_push(text)


def test_trial_spec_push_refusals():
    with pytest.raises(InvalidInputError, match="not before the end"):
        TrialSpec(duration=1.0, push=[WrenchProfile("step", t=1.0, f=[1, 0, 0])])
    with pytest.raises(InvalidInputError, match="a plant instance"):
        spec = TrialSpec(duration=0.1, push=[WrenchProfile("step", t=0.0, f=[1, 0, 0])])
        run_trial(spec, plant=IdealPlant(dqadmittance.lwr4()))


@pytest.mark.parametrize("frame", ["base", "effector"])
def test_ideal_plant_jt_is_virtual_work(frame):
    """τ = Jᵀ[f; m] against τ_i = f·∂p/∂q_i + m·ω_i, with ∂p/∂q_i and ω_i by central differences
    of dqrobotics' forward kinematics (not Pinocchio's Jacobian)."""
    robot = dqadmittance.lwr4()
    f, m = np.array([3.0, -2.0, 5.0]), np.array([0.2, 0.1, -0.3])
    plant = IdealPlant(robot, pushes=[WrenchProfile("step", t=0.0, f=f, m=m, frame=frame)])
    plant.reset(Q0)
    meas = plant.measure()
    tau = plant._external_torque(Q0)
    x = vec8(robot.fkm(Q0))
    R = quat_to_matrix(x[:4])
    fb, mb = (f, m) if frame == "base" else (R @ f, R @ m)
    assert np.allclose(meas.wrench, np.concatenate((R.T @ fb, R.T @ mb)), atol=1e-12)  # measured in the effector frame
    h = 1e-6
    ref = np.empty(7)
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = h
        xp, xm = vec8(robot.fkm(Q0 + dq)), vec8(robot.fkm(Q0 - dq))
        v = (position_of(xp) - position_of(xm)) / (2 * h)
        Rd = (quat_to_matrix(xp[:4]) - quat_to_matrix(xm[:4])) / (2 * h)
        W = Rd @ R.T  # [ω]×
        w = np.array([W[2, 1], W[0, 2], W[1, 0]])
        ref[i] = fb @ v + mb @ w
    assert np.allclose(tau, ref, rtol=1e-7, atol=1e-7), (tau, ref)


def _filtered(w, fc, Ts):
    """The F/T sensor's first-order low-pass (y_k = α y_{k−1} + (1 − α) w_k, y_0 = w_0)."""
    if fc == 0:
        return w.copy()
    a = math.exp(-2 * math.pi * fc * Ts)
    out = np.empty_like(w)
    out[0] = w[0]
    for k in range(1, len(w)):
        out[k] = a * out[k - 1] + (1 - a) * w[k]
    return out


@pytest.mark.parametrize("frame", ["base", "effector"])
def test_mujoco_push_is_the_wrench_at_the_effector(frame):
    """The generalised force of the tool's xfrc_applied (at its centre of mass, 0.1 m from the
    sensor site) equals the ideal plant's Jᵀ[f; m] at the effector origin (Pinocchio): the moment
    arm is right (without it the torque would be off by c × f = 0.4 N m)."""
    import mujoco

    push = WrenchProfile("step", t=0.0, f=[4.0, -1.0, -3.0], m=[0.0, 0.2, 0.1], frame=frame)
    tb = get_preset("ideal").replace(tool_mass=0.5, tool_height=0.2)
    plant = MujocoPlant(tb, pushes=[push])
    plant.reset(Q0)
    plant.measure()
    m, d = plant.model, plant.data
    tool = m.body("tool").id
    assert np.linalg.norm(d.site_xpos[plant._site] - d.xipos[tool]) == pytest.approx(0.1, rel=1e-9)
    qfrc = np.zeros(m.nv)
    mujoco.mj_applyFT(m, d, d.xfrc_applied[tool, :3].copy(), d.xfrc_applied[tool, 3:].copy(), d.xipos[tool].copy(), tool, qfrc)
    ideal = IdealPlant(dqadmittance.lwr4(armature=plant.armature), pushes=[push])
    ideal.reset(Q0)
    ideal.measure()
    assert np.allclose(qfrc[:7], ideal._external_torque(Q0), rtol=1e-9, atol=1e-9)
    assert np.allclose(plant.push_wrench, ideal.push_wrench, atol=1e-9)  # the same wrench in the sensor frame


def _filtered(w, fc, Ts):
    """The F/T sensor's first-order low-pass (y_k = α y_{k−1} + (1 − α) w_k, y_0 = w_0)."""
    if fc == 0:
        return w.copy()
    a = math.exp(-2 * math.pi * fc * Ts)
    out = np.empty_like(w)
    out[0] = w[0]
    for k in range(1, len(w)):
        out[k] = a * out[k - 1] + (1 - a) * w[k]
    return out


@pytest.mark.parametrize("frame", ["base", "effector"])
def test_mujoco_sensor_reads_the_push(frame):
    push = WrenchProfile("step", t=0.3, f=[4.0, 0.0, -3.0], m=[0.0, 0.2, 0.0], frame=frame)
    k_on = int(round(0.3 / 0.005))
    # the ideal testbed (no tool, no filter, no noise): the reading is the push, every step
    log = run_trial(TrialSpec(controller="tac", duration=1.0, testbed="ideal", push=[push]), plant="mujoco")
    assert log.meta["status"] == "ok"
    assert not log.push_wrench[:k_on].any() and np.abs(log.push_wrench[k_on:, :3]).max() > 3.9
    if frame == "effector":
        assert np.allclose(log.push_wrench[k_on:], push.value(1.0), atol=1e-12)
    assert np.allclose(log.wrench_eff, log.push_wrench, rtol=0, atol=1e-9)
    # the realistic testbed (5 Hz low-pass, bias, noise, a 0.1 kg tool): the filtered push + bias
    cfg = get_preset("lwr4")
    log = run_trial(TrialSpec(controller="tac", duration=2.0, push=[push]), plant="mujoco")
    assert log.meta["status"] == "ok"
    d = log.wrench_eff - _filtered(log.push_wrench, cfg.ft_filter_hz, 0.005) - cfg.residual_ft_bias()
    # mean over the push from 0.34 s after its start (the filter settled; noise std/sqrt(n) ≈ 0.004 N)
    assert np.abs(d[k_on + 68:, :3].mean(axis=0)).max() < 0.02, d[k_on + 68:].mean(axis=0)
    assert np.abs(d[k_on + 68:, 3:].mean(axis=0)).max() < 1e-3
    # every reading within the filtered noise (std 0.06 N, 0.0015 N m) and the tool's inertial force
    assert np.abs(d[:, :3]).max() < 0.2 and np.abs(d[:, 3:]).max() < 0.01
