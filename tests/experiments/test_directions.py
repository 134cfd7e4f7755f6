"""The direction-wise experiment (issue 20, item 2): its directions against an independent
computation, its metrics against closed forms, and one short trial per task on MuJoCo."""

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

import dqadmittance as dqa
from dqadmittance.analysis.directions import directions_table
from dqadmittance.experiments import directions as D


def _pose(model, q):
    """Position and rotation matrix of the flange, from fkm via dqrobotics (not the module's)."""
    from dqrobotics import rotation, translation, vec4

    x = model.fkm(q)
    w, a, b, c = vec4(rotation(x))
    return np.asarray(vec4(translation(x))[1:]), Rotation.from_quat([a, b, c, w]).as_matrix()


def _fd_jacobian(model, q, h=1e-6):
    """Geometric Jacobian [v; ω] by central differences of the pose."""
    J = np.zeros((6, 7))
    for i in range(7):
        e = np.zeros(7)
        e[i] = h
        p1, R1 = _pose(model, q + e)
        p0, R0 = _pose(model, q - e)
        J[:3, i] = (p1 - p0) / (2 * h)
        J[3:, i] = Rotation.from_matrix(R1 @ R0.T).as_rotvec() / (2 * h)
    return J


@pytest.mark.parametrize("world", D.WORLDS)
def test_directions_are_the_eigenvectors_of_the_task_inertia(world):
    model = D.plant_model(world)
    q = np.asarray(D.Q0)
    J = _fd_jacobian(model, q)
    np.testing.assert_allclose(D.geometric_jacobian(model, q), J, atol=1e-7)
    M = model.mass_matrix(q)
    lam = np.linalg.inv(J @ np.linalg.inv(M) @ J.T)[:3, :3]
    w, V = np.linalg.eigh(lam)
    d = D.directions(model, q)
    assert d["low_inertia"] == pytest.approx(w[0], rel=1e-6) and d["high_inertia"] == pytest.approx(w[2], rel=1e-6)
    for name, i in (("low", 0), ("high", 2)):
        assert abs(abs(d[name] @ V[:, i]) - 1) < 1e-8
        # the inertia a force along the direction meets: u^T Λ u = eigenvalue
        assert d[name] @ lam @ d[name] == pytest.approx(w[i], rel=1e-6)
    assert d["cond_M"] == pytest.approx(np.linalg.cond(M), rel=1e-9)


def test_link_side_world_is_paper_like():
    """cond(M) ~ 1e4 at q(0) with no rotor inertia (dqadmittance model lwr4: 1.6e4); ~50 with it."""
    assert 1e4 < D.directions(D.plant_model("link-side"))["cond_M"] < 3e4
    assert D.directions(D.plant_model("armature"))["cond_M"] < 100
    cfg = D.world_testbed("link-side")
    assert cfg.rotor_inertia_fraction == 0 and cfg.controller_armature == 0


def test_metrics_of_a_first_order_response():
    """y = 1 - exp(-t/τ): rise τ ln 9, 2 % settling τ ln 50, no overshoot, ∫d = Σ d Ts."""
    Ts, tau, step = 1e-4, 0.2, 0.005
    t = np.arange(0, 3, Ts)
    y = 1 - np.exp(-t / tau)
    u = np.array([0.0, 0.6, 0.8])
    x_c = np.tile(D.step_target(u, step), (len(t), 1))
    p_c = D.positions(x_c)
    p = p_c - (1 - y)[:, None] * step * u
    P = x_c[:, :4]
    x = np.concatenate([P, 0.5 * D._qmul(np.concatenate([np.zeros((len(t), 1)), p], axis=1), P)], axis=1)
    d = np.linalg.norm(x - x_c, axis=1)
    m = D.step_metrics(SimpleNamespace(t=t, x=x, x_c=x_c, d=d), u, step)
    assert m["rise_s"] == pytest.approx(tau * np.log(9), abs=2 * Ts)
    assert m["settle_s"] == pytest.approx(tau * np.log(50), abs=2 * Ts)
    assert m["overshoot_pct"] == 0
    last = t >= t[-1] - D.STEADY_WINDOW
    assert m["steady_err_mm"] == pytest.approx(np.mean(step * 1e3 * np.exp(-t[last] / tau)), rel=1e-6)
    assert m["int_d"] == pytest.approx(d.sum() * Ts)


def test_tidfl_on_the_ideal_plant_gives_the_response_its_gains_predict():
    """Exact model, no friction: TIDFL's vec8 error obeys ë + K_D ė + K_P e + K_I ∫e = 0
    (25, 10, 10), so the step fraction y = 1 − e/e(0) is that ODE's solution, in every direction."""
    kp, kd, ki = 25.0, 10.0, 10.0
    model = D.plant_model("armature")
    dirs = D.directions(model)
    sol = None
    for name in ("low", "high"):
        u = dirs[name]
        spec = dqa.TrialSpec(controller="tidfl", q0=D.Q0, x_d=D.step_target(u), initial_condition="xd",
                             testbed="ideal", duration=2.0)
        log = dqa.run_trial(spec, plant="ideal")
        m = D.step_metrics(log, u)
        t = np.asarray(log.t)
        if sol is None:
            sol = solve_ivp(lambda _, z: [z[1], z[2], -ki * z[0] - kp * z[1] - kd * z[2]], (0, t[-1]), [0, 1, 0],
                            t_eval=t, rtol=1e-10, atol=1e-12)
        y_pred = 1 - sol.y[1]
        assert np.max(np.abs(m["y"] - y_pred)) < 0.03, name
        pred_rise, _ = D._rise_settle(t, y_pred)
        assert m["rise_s"] == pytest.approx(pred_rise, abs=0.03)
        assert m["overshoot_pct"] == pytest.approx(max(0, y_pred.max() - 1) * 100, abs=2.0)


def test_one_short_trial_per_task_on_mujoco_and_the_table():
    rows = [D.run_one("link-side", "tac", "low", "step", duration=0.5),
            D.run_one("armature", "tac_nodbar", "high", "push", duration=1.0)]
    assert rows[0]["status"] == "ok" and rows[0]["steps"] == 100 and np.isfinite(rows[0]["steady_err_mm"])
    assert rows[1]["status"] == "ok" and rows[1]["peak_dev_mm"] > 0
    text = directions_table(pd.DataFrame(rows))
    assert "| link-side | low (" in text and "| armature | high (" in text
    assert f"{rows[1]['peak_dev_mm']:.2f}" in text
