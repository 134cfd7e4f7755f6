"""The momentum observer against independent computations on the MuJoCo testbed (issue 21):

* the effector-frame Jacobian (Pinocchio LOCAL) equals MuJoCo's ``mj_jacSite`` at the F/T site,
  rotated into the site frame;
* under a step push (``xfrc_applied`` on the tool), the estimate converges to the true external
  torque — MuJoCo's own ``mj_applyFT`` of the applied wrench, not our Jacobian — with the
  first-order lag e^{−K_O t} (the lag fitted), and the wrench to the applied one in the sensor
  frame (``MujocoPlant.push_wrench``); both backends.
"""

import mujoco
import numpy as np
import pytest
from scipy.optimize import curve_fit

from dqadmittance.sim.momentum_observer import MomentumObserver, effector_jacobian
from dqadmittance.sim.mujoco_plant import SENSOR_SITE, TOOL_BODY, MujocoPlant
from dqadmittance.tasks.wrench_profile import WrenchProfile

Q0 = {"lwr4": np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0]),
      "panda": np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8])}
PRESET = {"lwr4": "ideal", "panda": "panda-ideal"}


def _true_tau_ext(plant):
    """τ_ext of the tool's xfrc_applied by MuJoCo's mj_applyFT (the independent truth)."""
    m, d = plant.model, plant.data
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, TOOL_BODY)
    out = np.zeros(m.nv)
    f = d.xfrc_applied[tool, :3].copy()
    t = d.xfrc_applied[tool, 3:].copy()
    mujoco.mj_applyFT(m, d, f, t, d.xipos[tool].copy(), tool, out)
    return out[: plant.n]


@pytest.mark.parametrize("name", ["lwr4", "panda"])
def test_effector_jacobian_is_mujocos_site_jacobian(name):
    plant = MujocoPlant(PRESET[name], Ts=0.001, robot=name)
    m, d = plant.model, plant.data
    site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, SENSOR_SITE)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform(plant.robot.q_min, plant.robot.q_max)
        plant.reset(q)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, site)
        R = d.site_xmat[site].reshape(3, 3)
        J_mj = np.vstack((R.T @ jp, R.T @ jr))[:, : plant.n]
        np.testing.assert_allclose(effector_jacobian(plant.robot, q), J_mj, atol=1e-12)


def _pushed_hold(name, backend, gain, Ts=0.001, T=0.6, t_push=0.2):
    """The arm held by a joint PD + gravity on the ideal testbed, a 1 ms loop, a step push at
    t_push; the observer fed the true q̇, the applied torque and the plant's own model."""
    W = WrenchProfile("step", t=t_push, f=(6.0, -4.0, 9.0), m=(0.4, 0.3, -0.2), frame="effector")
    plant = MujocoPlant(PRESET[name], Ts=Ts, robot=name, pushes=[W])
    robot = plant.robot  # link side + the plant's armature: the plant's dynamics
    q0 = Q0[name]
    plant.reset(q0)
    obs = MomentumObserver(plant.n, Ts, gain, backend=backend)
    kp, kd = 400.0, 40.0
    tau_prev = np.zeros(plant.n)
    rows = []
    truth_prev, push_prev = np.zeros(plant.n), np.zeros(6)
    for k in range(int(round(T / Ts))):
        plant.measure()
        q, dq = plant.true_state()
        terms = robot.terms(q, dq)
        r = obs.update(dq, tau_prev, terms.M, terms.C, terms.g)
        w, _ = obs.wrench(effector_jacobian(robot, q))
        # the sample closes the period in which the previous sample's push acted
        rows.append((k * Ts, r, w, truth_prev, push_prev))
        truth_prev = _true_tau_ext(plant)
        push_prev = plant.push_wrench.copy() if hasattr(plant, "push_wrench") else np.zeros(6)
        tau = terms.g + kp * (q0 - q) - kd * dq
        tau_prev = plant.apply(tau)
    return rows, W


@pytest.mark.parametrize("name", ["lwr4", "panda"])
@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_estimate_converges_to_the_applied_push_with_the_first_order_lag(name, backend):
    gain, Ts, t_push = 40.0, 0.001, 0.2
    rows, W = _pushed_hold(name, backend, gain, Ts=Ts, t_push=t_push)
    t = np.array([row[0] for row in rows])
    r = np.array([row[1] for row in rows])
    w = np.array([row[2] for row in rows])
    truth = np.array([row[3] for row in rows])
    push = np.array([row[4] for row in rows])
    before = t <= t_push
    assert np.abs(r[before]).max() < 1e-4  # at rest, no push: nothing (the integration error, 1.4e-5 N m on the Panda)
    end = t > t_push + 8.0 / gain
    # converged: to MuJoCo's τ_ext and to the applied wrench (effector frame)
    err_tau = np.abs(r[end] - truth[end]).max() / np.abs(truth[end]).max()
    err_w = np.abs(w[end] - push[end]).max(axis=0)
    assert err_tau < 2e-3, err_tau
    assert np.all(err_w[:3] < 0.02) and np.all(err_w[3:] < 2e-3), err_w
    np.testing.assert_allclose(push[end][-1], [6.0, -4.0, 9.0, 0.4, 0.3, -0.2], atol=1e-12)
    # the lag: the estimate's projection on the truth, s(t) = 1 − e^{−K (t − t₀)}, K fitted
    on = (t > t_push) & (t < t_push + 6.0 / gain)
    s = np.einsum("ij,ij->i", r[on], truth[on]) / np.einsum("ij,ij->i", truth[on], truth[on])
    (K, t0), _ = curve_fit(lambda tt, K, t0: 1.0 - np.exp(-K * (tt - t0)), t[on], s, p0=(30.0, t_push))
    assert K == pytest.approx(gain, rel=0.03), K
    assert abs(t0 - t_push) <= 1.5 * Ts, t0
