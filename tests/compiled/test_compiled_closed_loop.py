"""The C++ control core along closed-loop trajectories against the NumPy reference: torques and
â to ≤ 1e-12 relative (ideal plant, every controller, the paper's pinv and DLS), whole trial
logs to ≤ 1e-9 (MuJoCo plant), the fixed- and dynamic-size instantiations, and the status
semantics of the fused step (which state a rejected step leaves untouched)."""

import numpy as np
import pytest
from dqrobotics import vec8

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from dqadmittance import _core
from dqadmittance.admittance import Admittance
from dqadmittance.compiled import BAD_INPUT, BAD_TORQUE, BAD_WRENCH, KINDS, OK, row_layout
from dqadmittance.controllers import make_controller
from dqadmittance.controllers.base import DEFAULT_DLS_EPSILON
from dqadmittance.sim.ideal import IdealPlant
from dqadmittance.sim.testbed import lwr4_model
from dqadmittance.sim.trial import TrialSpec, run_trial

NAMES = ("tidfl", "tpid", "tac", "tac_nodbar")  # the last: TAC without D̄ (the ablation)
PINVS = ("paper", "dls")
# a path whose σ₆(J) crosses DEFAULT_DLS_EPSILON (the damping acts on part of it)
Q0_NEAR = np.array([0.0, 0.5, 1.4, -0.35, 0.0, 0.3, 0.0])
Q_D_NEAR = np.array([0.1, 0.6, 1.4, -0.2, 0.1, 0.4, 0.1])
Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])
Q_D = Q0 + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4])


@pytest.fixture(scope="module")
def robot():
    return lwr4_model(armature=0.1)


def _rel(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max() / np.abs(b).max())


def _sigma6(J):
    return float(np.linalg.svd(J, compute_uv=False)[5])


@pytest.mark.parametrize("pinv", PINVS)
@pytest.mark.parametrize("name", NAMES)
def test_torques_and_a_hat_equal_numpy_along_an_ideal_closed_loop(robot, name, pinv):
    """The NumPy reference drives an ideal plant; the compiled admittance and controller get the
    same measurements each step (their own state): τ and â agree to 1e-12 relative every step."""
    q0, q_d = (Q0_NEAR, Q_D_NEAR) if pinv == "dls" else (Q0, Q_D)
    plant = IdealPlant(robot, Ts=0.005)
    plant.reset(q0)
    x_d = robot.fkm(q_d)
    adms = {b: Admittance(backend=b) for b in ("compiled", "numpy")}
    ctrls = {b: make_controller(name, backend=b, pinv=pinv, null_space_damping=0.5) for b in ("compiled", "numpy")}
    for b in adms:
        adms[b].reset(x_d, robot.fkm(q0))
    q_prev, worst, damped, projected = q0.copy(), 0.0, 0, 0
    for k in range(300):
        m = plant.measure()
        dq = (m.q - q_prev) / plant.Ts
        q_prev = m.q.copy()
        terms = robot.terms(m.q, dq)
        wrench = np.array([0.0, 2.0 * np.sin(0.05 * k), -4.3, 0.05, 0.0, 0.0])  # a time-varying push
        cmds = {}
        for b in ("compiled", "numpy"):
            ref = adms[b].step(x_d, wrench, terms.x)
            cmds[b] = ctrls[b].step(m.q, dq, ref, terms, k)
        worst = max(worst, _rel(cmds["compiled"].tau, cmds["numpy"].tau))
        assert _rel(cmds["compiled"].tau, cmds["numpy"].tau) <= 1e-12, k
        # the integral starts at round-off (x_c(0) = x(0)): relative to its saturation range 0.06
        assert np.abs(ctrls["compiled"].integral - ctrls["numpy"].integral).max() <= 1e-12 * max(
            0.06, float(np.abs(ctrls["numpy"].integral).max())), k
        if name == "tac":
            assert _rel(ctrls["compiled"].a_hat, ctrls["numpy"].a_hat) <= 1e-12, k
            assert np.array_equal(cmds["compiled"].diagnostics["projected"], cmds["numpy"].diagnostics["projected"])
            projected += bool(np.any(cmds["numpy"].diagnostics["projected"]))
        damped += _sigma6(terms.J) < DEFAULT_DLS_EPSILON
        plant.apply(cmds["numpy"].tau)
    assert np.abs(plant.true_state()[0] - q0).max() > 0.02  # it moved
    if pinv == "dls":
        assert 10 <= damped < 300  # both sides of ε
    if name == "tac":
        assert projected > 0


@pytest.mark.parametrize("pinv", PINVS)
@pytest.mark.parametrize("name", NAMES)
def test_fused_trial_on_the_ideal_plant_equals_numpy(name, pinv):
    """run_trial on the ideal plant: the fused C++ step vs the NumPy objects, τ and â per step
    to 1e-12 relative, the rest of the log to 1e-9."""
    kw = dict(q0=Q0_NEAR, q_d=Q_D_NEAR) if pinv == "dls" else dict(q_d=Q_D)
    spec = TrialSpec(controller=name, duration=1.5, testbed="ideal", controller_options={"pinv": pinv}, **kw)
    a, b = (run_trial(spec, plant="ideal", backend=backend) for backend in ("compiled", "numpy"))
    assert a.meta["status"] == b.meta["status"] == "ok" and len(a) == len(b) == 300
    for key in ("tau_cmd", "tau_applied") + (("diag_a_hat",) if name == "tac" else ()):
        err = np.abs(a[key] - b[key]).max(axis=1)
        assert np.all(err <= 1e-12 * np.abs(b[key]).max(axis=1)), key
    for key in b.fields:
        assert a[key].dtype == b[key].dtype and a[key].shape == b[key].shape, key
        if b[key].dtype == bool:
            assert np.array_equal(a[key], b[key]), key
        else:
            assert np.abs(a[key] - b[key]).max() <= 1e-9 * max(float(np.abs(b[key]).max()), 1e-300), key


@pytest.mark.parametrize("pinv", PINVS)
@pytest.mark.parametrize("name", NAMES)
def test_whole_mujoco_trial_log_equals_numpy(name, pinv):
    """A short MuJoCo trial with a payload on and off: every logged field of the compiled
    backend within 1e-9 (relative to the field's largest value) of the NumPy reference."""
    kw = dict(q0=Q0_NEAR, q_d=Q_D_NEAR) if pinv == "dls" else {}
    spec = TrialSpec(controller=name, duration=0.8, testbed="lwr4", payload=dict(mass=0.44, t_on=0.2, t_off=0.6),
                     controller_options={"pinv": pinv}, **kw)
    a, b = (run_trial(spec, backend=backend) for backend in ("compiled", "numpy"))
    assert a.fields == b.fields and len(a) == len(b) == 160
    for key in b.fields:
        if b[key].dtype == bool:
            assert np.array_equal(a[key], b[key]), key
        else:
            assert np.abs(a[key] - b[key]).max() <= 1e-9 * max(float(np.abs(b[key]).max()), 1e-300), key
    assert a.meta["saturated_steps"] == b.meta["saturated_steps"]


# -- the fused step itself -------------------------------------------------------------------


def _parts(robot, name, n_class="7"):
    adm = Admittance()
    ctrl = make_controller(name, null_space_damping=0.3)
    x_d = robot.fkm(Q_D)
    adm.reset(x_d, robot.fkm(Q0))
    counts = np.zeros(7, dtype=np.int64)
    inner = ctrl._core
    if n_class == "X":  # the Dynamic-size instantiation with the controller's parameters
        a0 = ctrl.a_hat0 if name in ("tac", "tac_nodbar") else np.zeros(7)
        inner = _core.InnerLoopX(KINDS[name], ctrl.Ts, ctrl._kp, ctrl._kd, ctrl._ki, ctrl.integral_limit,
                                 *ctrl._pinv_args, ctrl.null_space_damping, a0)
        if name in ("tac", "tac_nodbar"):
            inner.set_tac(ctrl.alpha, ctrl.L, ctrl.Lambda, ctrl._fig3, ctrl.conditioning, ctrl.rate_limit, ctrl.clip_to_region)
    loop = getattr(_core, "ClosedLoop" + n_class)(adm._core, inner, robot.tau_max, counts)
    log = np.zeros((5, loop.width))
    loop.bind_log(log)
    loop.set_target(np.array(vec8(x_d)), np.zeros(8), np.zeros(8))
    return adm, ctrl, loop, log, counts


def _state(adm, ctrl):
    return adm._state.copy(), adm._x_c_vec.copy(), ctrl.integral.copy(), (ctrl.a_hat.copy() if ctrl.name in ("tac", "tac_nodbar") else None)


def _same(s1, s2):
    return all((a is None and b is None) or np.array_equal(a, b) for a, b in zip(s1, s2))


@pytest.mark.parametrize("name", NAMES)
def test_fused_step_statuses_and_untouched_state(robot, name):
    adm, ctrl, loop, log, counts = _parts(robot, name)
    q, dq = Q0 + 0.01, np.full(7, 0.1)
    x, J, J_dot, M, C, g, _ = robot._raw_terms(q, dq)
    terms = (x.copy(), J.copy(), J_dot.copy(), M.copy(), C.copy(), g.copy())
    wrench = np.array([0.0, 0.0, -4.3, 0.0, 0.0, 0.0])
    assert loop.step(0, q, dq, q, wrench, *terms) == OK
    assert np.isfinite(loop.tau).all() and loop.clipped is False
    layout = row_layout(7, KINDS[name])
    assert np.array_equal(log[0, slice(*layout["tau_applied"][:2])], loop.tau)
    assert np.array_equal(log[0, slice(*layout["q"][:2])], q)
    before = _state(adm, ctrl)
    nan_q = q.copy()
    nan_q[2] = np.nan
    assert loop.step(1, nan_q, dq, q, wrench, *terms) == BAD_INPUT  # q: nothing updated
    assert _same(before, _state(adm, ctrl)) and not loop.tau.any()
    bad_w = wrench.copy()
    bad_w[4] = np.inf
    assert loop.step(1, q, dq, q, bad_w, *terms) == BAD_WRENCH  # nothing updated
    assert _same(before, _state(adm, ctrl))
    bad_x = terms[0].copy()
    bad_x[5] = np.nan
    assert loop.step(1, q, dq, q, wrench, bad_x, *terms[1:]) == BAD_INPUT  # x: nothing updated
    assert _same(before, _state(adm, ctrl))
    nan_dq = dq.copy()
    nan_dq[0] = np.nan
    assert loop.step(1, q, nan_dq, q, wrench, *terms) == BAD_INPUT  # dq: the admittance advanced, the inner loop not
    after = _state(adm, ctrl)
    assert not np.array_equal(after[0], before[0])
    assert _same(before[2:], after[2:]) and np.isnan(loop.tau).all()
    huge = wrench.copy()
    huge[0] = 1e200  # the torque's squared norm overflows
    assert loop.step(2, q, dq, q, huge, *terms) == BAD_TORQUE
    assert not np.isfinite(sum(v * v for v in loop.tau.tolist()))
    assert not counts.any()


def test_fused_step_saturates_and_counts(robot):
    adm, ctrl, loop, log, counts = _parts(robot, "tpid")
    q, dq = Q0 + 0.01, np.full(7, 0.1)
    tau_max = robot.tau_max
    x, J, J_dot, M, C, g, _ = robot._raw_terms(q, dq)
    big_g = g + 10.0 * tau_max * np.array([1, -1, 0, 0, 0, 0, 1])  # joints 0, 1, 6 beyond ±τ_max
    assert loop.step(0, q, dq, q, np.zeros(6), x, J, J_dot, M, C, big_g) == OK
    assert loop.clipped is True and counts.tolist() == [1, 1, 0, 0, 0, 0, 1]
    layout = row_layout(7, KINDS["tpid"])
    tau_cmd = log[0, slice(*layout["tau_cmd"][:2])]
    assert np.array_equal(loop.tau, np.clip(tau_cmd, -tau_max, tau_max)) and not np.array_equal(loop.tau, tau_cmd)


@pytest.mark.parametrize("name", NAMES)
def test_fixed_and_dynamic_size_fused_steps_agree(robot, name):
    """ClosedLoop7 and ClosedLoopX on the same inputs: the same rows to round-off."""
    runs = [_parts(robot, name, c) for c in ("7", "X")]
    rng = np.random.default_rng(2)
    for k in range(5):
        q, dq = Q0 + 0.05 * rng.normal(size=7), 0.2 * rng.normal(size=7)
        terms = robot._raw_terms(q, dq)[:6]
        terms = [t.copy() for t in terms]
        wrench = rng.normal(size=6)
        for adm, ctrl, loop, log, counts in runs:
            assert loop.step(k, q, dq, q, wrench, *terms) == OK
    (_, _, _, log7, _), (_, _, _, logx, _) = runs
    assert np.abs(log7 - logx).max() <= 1e-13 * np.abs(logx).max()


def test_fused_step_refuses_bad_shapes(robot):
    adm, ctrl, loop, log, counts = _parts(robot, "tac")
    q = Q0.copy()
    x, J, J_dot, M, C, g, _ = robot._raw_terms(q, np.zeros(7))
    with pytest.raises(ValueError, match="wrench"):
        loop.step(0, q, q, q, np.zeros(5), x, J, J_dot, M, C, g)
    with pytest.raises(IndexError):
        loop.step(5, q, q, q, np.zeros(6), x, J, J_dot, M, C, g)  # the log has 5 rows
    with pytest.raises(ValueError, match="log"):
        loop.bind_log(np.zeros((3, loop.width + 1)))
    with pytest.raises(TypeError):
        loop.step(0, q.astype(np.float32), q, q, np.zeros(6), x, J, J_dot, M, C, g)  # no silent conversion
