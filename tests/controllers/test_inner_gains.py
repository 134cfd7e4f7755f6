"""design_gains (dqadmittance.inner_gains) against computations that do not use its code.

* the closed loop is linearised here by central differences of the *real* control law (the NumPy
  path of make_controller(...).step) and of the model's forward dynamics, not by the module's
  LinearLoop matrices: its poles must be the rule's (TIDFL: −p, −ζω ± jω√(1−ζ²) in all six task
  directions; TPID/TAC: the slowest mode's three, the others as the report lists them);
* the sampled loop is discretised with scipy.signal.cont2discrete (zero-order hold) and its
  stability limit found with scipy.optimize.brentq on the closed-loop characteristic roots
  (TIDFL, per direction) or the closed-loop matrix (TPID, all joints);
* the worst-case torque is searched over sampled error directions with a geometric Jacobian
  from finite differences of the forward kinematics;
* the admittance bandwidth is read off scipy.signal.freqs.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import scipy.signal as ss
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

import dqadmittance as dqa
from dqadmittance.admittance import CompliantReference
from dqadmittance.controllers import make_controller
from dqadmittance.errors import InvalidInputError, UnknownNameError
from dqadmittance.gains import AdmittanceGains
from dqadmittance.inner_gains import (
    AUTO,
    admittance_bandwidth,
    design_gains,
    geometric_jacobian,
    mode_poles,
    resolve_auto,
    rule_coefficients,
)
from dqadmittance.tasks.trajectory import position_of

DATA = Path(__file__).resolve().parents[1] / "robots" / "data"
READY = np.array([0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4])
Q_PAPER = np.array([0.0, 0.5, math.pi / 2, -math.pi / 2, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def arms():
    """(model, q, Ts) per arm, the models with the armature the testbed presets give the controller."""
    return {
        "panda": (dqa.robot("panda", armature=0.01), READY, 0.001),
        "lwr4": (dqa.robot("lwr4", armature=0.1), Q_PAPER, 0.005),
        "xarm7": (dqa.robot(DATA / "xarm7.urdf", effector="link_eef", armature=0.01),
                  np.array([0.0, -0.3, 0.0, 1.2, 0.0, 1.5, 0.0]), 0.001),
    }


# -- independent linearisation of the real law ------------------------------------------------

def _linearised_law(model, q, controller, options, h=1e-6):
    """The continuous closed loop of the real law (NumPy path) on the plant = the model, about q
    at rest with x_c = x(q) held: the state [δq, δq̇, I] (I = ∫ vec8 x̃ dt, the law's own 8
    integral coefficients), ``q̈ = M⁻¹ (τ − C q̇ − g)``, ``İ = x̃``; by central differences.

    Returns (A, T_q, T_v, T_I, X_q): the 22×22 matrix, the derivatives of the net torque
    ``τ − g(q)`` (what accelerates the plant) and of ``vec8 x`` by q."""
    n = model.n
    ctrl = make_controller(controller, n=n, Ts=0.001, backend="numpy", **options)
    x_c = model.terms(q, np.zeros(n)).x_vec
    zero8 = np.zeros(8)

    def torque(dq_pos, dq_vel, integral):
        qq, vv = q + dq_pos, dq_vel
        terms = model.terms(qq, vv)
        ref = CompliantReference(x_c=None, x_c_vec=x_c, x_c_dot=zero8, x_c_ddot=zero8, y=np.zeros(6),
                                 y_dot=np.zeros(6), wrench_c=np.zeros(6))
        ctrl.reset()
        if controller in ("tac", "tac_nodbar"):
            ctrl.a_hat = np.zeros(n)  # the design's â = 0
        # the law adds Ts x̃ to its integral before it uses it: start from I − Ts x̃
        ctrl.integral = integral - ctrl.Ts * (terms.x_vec - x_c)
        tau = ctrl.step(qq, vv, ref, terms).tau
        return tau, terms

    def accel(dq_pos, dq_vel, integral):
        tau, terms = torque(dq_pos, dq_vel, integral)
        return np.linalg.solve(terms.M, tau - terms.C @ dq_vel - terms.g)

    def jac(f, size, which):
        cols = []
        for i in range(size):
            e = np.zeros(size)
            e[i] = h
            args_p = [np.zeros(n), np.zeros(n), np.zeros(8)]
            args_m = [np.zeros(n), np.zeros(n), np.zeros(8)]
            args_p[which] = e
            args_m[which] = -e
            cols.append((f(*args_p) - f(*args_m)) / (2 * h))
        return np.array(cols).T

    A_q, A_v, A_I = jac(accel, n, 0), jac(accel, n, 1), jac(accel, 8, 2)
    tq = lambda a, b, c: (lambda tau, terms: tau - terms.g)(*torque(a, b, c))  # noqa: E731
    T_q, T_v, T_I = jac(tq, n, 0), jac(tq, n, 1), jac(tq, 8, 2)
    xv = lambda a, b, c: model.terms(q + a, np.zeros(n)).x_vec  # noqa: E731
    X_q = jac(xv, n, 0)
    Z = np.zeros
    A = np.block([[Z((n, n)), np.eye(n), Z((n, 8))], [A_q, A_v, A_I], [X_q, Z((8, n)), Z((8, 8))]])
    return A, T_q, T_v, T_I, X_q


def _task_eigenvalues(A, scale):
    """The eigenvalues of A without its structural zeros (self-motion, unused integral coefficients)."""
    ev = np.linalg.eigvals(A)
    return ev[np.abs(ev) > 1e-3 * scale]


# -- the rule itself ----------------------------------------------------------------------------

@pytest.mark.parametrize("w, zeta, ratio", [(10.0, 1.0, 1.0), (20.0, 0.7, 3.0), (5.0, 0.5, 2.0)])
def test_rule_coefficients_are_those_of_the_stated_poles(w, zeta, ratio):
    p = w / ratio
    pair = np.roots([1.0, 2 * zeta * w, w * w])
    expected = np.poly([-p, *pair]).real
    kP, kD, kI = rule_coefficients(w, zeta, ratio)
    np.testing.assert_allclose([1.0, kD, kP, kI], expected, rtol=1e-12)
    slowest, least = mode_poles(kD, kP, kI)
    assert slowest == pytest.approx(min(p, w), rel=1e-4)  # 1e-4: the default is a triple root
    assert least == pytest.approx(min(zeta, 1.0), rel=1e-4)


def test_geometric_jacobian_is_the_finite_difference_of_the_kinematics(arms):
    for name, (model, q, _) in arms.items():
        t = model.terms(q, np.zeros(7))
        Jg = geometric_jacobian(t.x_vec, t.J)
        h = 1e-6
        num = np.zeros((6, 7))
        for i in range(7):
            e = np.zeros(7)
            e[i] = h
            xp, xm = model.terms(q + e, np.zeros(7)).x_vec, model.terms(q - e, np.zeros(7)).x_vec
            num[:3, i] = (position_of(xp) - position_of(xm)) / (2 * h)
            Rp = Rotation.from_quat(np.r_[xp[1:4], xp[0]])
            Rm = Rotation.from_quat(np.r_[xm[1:4], xm[0]])
            num[3:, i] = (Rp * Rm.inv()).as_rotvec() / (2 * h)  # ω in the base frame
        np.testing.assert_allclose(Jg, num, atol=1e-8, err_msg=name)


# -- continuous poles: where the rule puts them ------------------------------------------------

def test_tidfl_poles_are_the_rules_in_every_task_direction(arms):
    model, q, Ts = arms["panda"]
    w, zeta, ratio = 30.0, 0.7, 3.0  # distinct poles (the default (s + ω)³ is a triple root)
    g = design_gains(model, Ts, "tidfl", q=q, bandwidth=w, damping=zeta, integral_ratio=ratio)
    A, *_ = _linearised_law(model, q, "tidfl", g.options())
    ev = _task_eigenvalues(A, w)
    assert ev.size == 18
    rule = np.array([-w / ratio, -zeta * w + 1j * w * math.sqrt(1 - zeta**2), -zeta * w - 1j * w * math.sqrt(1 - zeta**2)])
    for s in ev:  # every task pole is one of the rule's three
        assert np.min(np.abs(rule - s)) < 1e-4 * w, s
    for s in rule:  # each six times
        assert np.sum(np.abs(ev - s) < 1e-4 * w) == 6


@pytest.mark.parametrize("controller", ["tidfl", "tpid", "tac"])
@pytest.mark.parametrize("arm", ["panda", "lwr4", "xarm7"])
def test_reported_poles_are_the_real_laws(arms, arm, controller):
    """The report's poles (its own linear model) are those of the law linearised numerically:
    compared as characteristic polynomials (well conditioned at the default triple root), and the
    slowest mode's three poles are the rule's (s + ω)³."""
    model, q, Ts = arms[arm]
    g = design_gains(model, Ts, controller, q=q)
    w = g.report.bandwidth
    A, *_ = _linearised_law(model, q, controller, g.options())
    ev = _task_eigenvalues(A, w)
    assert ev.size == 18
    reported = np.array(g.report.poles)
    assert reported.size == 18
    scale = np.abs(reported).max()
    # monic polynomials in s/scale: coefficients O(1)
    np.testing.assert_allclose(np.poly(ev / scale).real, np.poly(reported / scale).real, atol=1e-6)
    assert np.all(ev.real < 0)
    if controller == "tpid":  # exactly the rule's slowest mode: its cubic divides the characteristic polynomial
        char = np.poly(ev / w).real
        _, rem = np.polydiv(char, np.poly([-1.0, -1.0, -1.0]))
        assert np.max(np.abs(rem)) < 1e-6 * np.max(np.abs(char))
    if controller == "tidfl":
        np.testing.assert_allclose(np.poly(ev / w).real, np.poly(-np.ones(18)), atol=1e-6)


def test_spread_of_the_modal_gains_is_reported_and_the_slowest_is_one(arms):
    model, q, Ts = arms["panda"]
    g = design_gains(model, Ts, "tpid", q=q)
    lam = np.array(g.report.modal_gains)
    assert lam[0] == pytest.approx(1.0, rel=1e-12) and np.all(np.diff(lam) >= 0)
    assert design_gains(model, Ts, "tidfl", q=q).report.modal_gains == (1.0,) * 6


# -- the sampled loop: the stability limit, computed independently ------------------------------

def _siso_radius(w, zeta, ratio, Ts):
    """Max |root| of the sampled TIDFL direction: ZOH double integrator (cont2discrete) with the
    law's discrete PID: τ_k = −k_D (e_k − e_{k−1})/Ts − k_P e_k − k_I Ts Σ_{j≤k} e_j."""
    kP, kD, kI = rule_coefficients(w, zeta, ratio)
    Ad, Bd, Cd, Dd, _ = ss.cont2discrete((np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]),
                                          np.array([[1.0, 0.0]]), np.array([[0.0]])), Ts, method="zoh")
    num_g, den_g = ss.ss2tf(Ad, Bd, Cd, Dd)  # e(z) / τ(z), in powers of z
    num_g = np.trim_zeros(num_g[0], "f")
    # C(z) = kD (1 − z⁻¹)/Ts + kP + kI Ts / (1 − z⁻¹) = [kD (z − 1)²/Ts + kP z (z − 1) + kI Ts z²] / [z (z − 1)]
    num_c = kD / Ts * np.array([1.0, -2.0, 1.0]) + kP * np.array([1.0, -1.0, 0.0]) + kI * Ts * np.array([1.0, 0.0, 0.0])
    den_c = np.array([1.0, -1.0, 0.0])
    char = np.polyadd(np.polymul(den_g, den_c), np.polymul(num_g, num_c))
    return float(np.max(np.abs(np.roots(char))))


@pytest.mark.parametrize("arm", ["panda", "lwr4"])
def test_tidfl_sampling_limit_is_the_discrete_stability_limit(arms, arm):
    model, q, Ts = arms[arm]
    g = design_gains(model, Ts, "tidfl", q=q)
    r = g.report
    zeta, ratio = r.damping, r.bandwidth / r.integral_pole
    f = lambda wts: _siso_radius(wts / Ts, zeta, ratio, Ts) - 1.0  # noqa: E731
    limit = brentq(f, 0.5 * r.omega_Ts_limit, 1.5 * r.omega_Ts_limit, xtol=1e-10)
    assert r.omega_Ts_limit == pytest.approx(limit, rel=1e-5)
    assert all(f(x) < 0 for x in np.linspace(0.01, 0.99, 50) * limit)  # no earlier instability
    assert r.omega_margin == pytest.approx(limit / r.omega_Ts, rel=1e-5)
    assert r.spectral_radius == pytest.approx(_siso_radius(r.bandwidth, zeta, ratio, Ts), rel=1e-9)


def _mimo_radius(model, q, Ts, controller, options, scale):
    """The sampled loop of the numerically linearised law on the ZOH plant ``q̈ = M⁻¹ τ``
    (cont2discrete), q̇ by the backward difference, the law's integral by the rectangle rule;
    the largest |z| among the non-structural eigenvalues (those within 1e-3 of z = 1 are the
    self-motion and the two vec8 coefficients no error reaches)."""
    n = model.n
    _, T_q, T_v, T_I, X_q = _linearised_law(model, q, controller, options)
    M = model.terms(q, np.zeros(n)).M
    A = np.block([[np.zeros((n, n)), np.eye(n)], [np.zeros((n, n)), np.zeros((n, n))]])
    B = np.vstack([np.zeros((n, n)), np.linalg.inv(M)])
    Ad, Bd, *_ = ss.cont2discrete((A, B, np.eye(2 * n), np.zeros((2 * n, n))), Ts, method="zoh")
    # state [q_k, v_k, q_{k-1}, I_{k-1}];  τ_k = T_q q_k + T_v (q_k − q_{k−1})/Ts + T_I (I_{k−1} + Ts X q_k)
    Z = np.zeros
    tau = np.hstack([T_q + T_v / Ts + Ts * T_I @ X_q, Z((n, n)), -T_v / Ts, T_I])
    qv_next = np.hstack([Ad, Z((2 * n, n)), Z((2 * n, 8))]) + Bd @ tau
    q_prev = np.hstack([np.eye(n), Z((n, n)), Z((n, n)), Z((n, 8))])
    I_next = np.hstack([Ts * X_q, Z((8, n)), Z((8, n)), np.eye(8)])
    F = np.vstack([qv_next, q_prev, I_next])
    ev = np.linalg.eigvals(F)
    rest = ev[np.abs(ev - 1.0) > 1e-3]
    assert ev.size - rest.size == 4  # the structural ones, and only they
    return float(np.max(np.abs(rest)))


def test_tpid_sampling_limit_is_the_discrete_stability_limit(arms):
    """LWR4+ at 5 ms: TPID's ω is set by the sampling limit; at the limit the real law's
    sampled loop (all joints, coupled) loses stability, and not before."""
    model, q, Ts = arms["lwr4"]
    g = design_gains(model, Ts, "tpid", q=q)
    r = g.report
    assert r.limits == "sampling" and r.omega_margin == pytest.approx(r.requirements["sample_margin"], rel=1e-5)
    w_lim = r.omega_Ts_limit / Ts

    def radius(w):
        return _mimo_radius(model, q, Ts, "tpid", design_gains(model, Ts, "tpid", q=q, bandwidth=w).options(), w)

    assert radius(0.995 * w_lim) < 1.0 < radius(1.005 * w_lim)
    assert all(radius(f * w_lim) < 1.0 for f in (0.1, 0.3, 0.5, 0.7, 0.9))
    assert radius(r.bandwidth) == pytest.approx(r.spectral_radius, abs=1e-5)


# -- torque, admittance, the choice of ω ----------------------------------------------------------

def test_worst_case_torque_is_the_largest_over_error_directions(arms):
    model, q, Ts = arms["panda"]
    err = (0.01, 0.05)
    g = design_gains(model, Ts, "tpid", q=q, torque_error=err)
    _, T_q, *_ = _linearised_law(model, q, "tpid", g.options())
    t = model.terms(q, np.zeros(7))
    h = 1e-6
    G_P = -T_q  # τ − g(q) = −G_P δq
    # J_g by finite differences (as in the test above)
    num = np.zeros((6, 7))
    for i in range(7):
        e = np.zeros(7)
        e[i] = h
        xp, xm = model.terms(q + e, np.zeros(7)).x_vec, model.terms(q - e, np.zeros(7)).x_vec
        num[:3, i] = (position_of(xp) - position_of(xm)) / (2 * h)
        num[3:, i] = (Rotation.from_quat(np.r_[xp[1:4], xp[0]]) * Rotation.from_quat(np.r_[xm[1:4], xm[0]]).inv()).as_rotvec() / (2 * h)
    T = G_P @ np.linalg.pinv(num)
    rng = np.random.default_rng(3)
    dp = rng.normal(size=(20000, 3))
    dp *= err[0] / np.linalg.norm(dp, axis=1, keepdims=True)
    dr = rng.normal(size=(20000, 3))
    dr *= err[1] / np.linalg.norm(dr, axis=1, keepdims=True)
    sampled = np.abs(np.hstack([dp, dr]) @ T.T).max(axis=0)
    worst = np.array(g.report.torque_worst)
    assert np.all(sampled <= worst * (1 + 1e-5))
    for i in range(7):  # and it is attained: the maximiser of row i, from this test's own T
        a, b = T[i, :3], T[i, 3:]
        best = np.r_[err[0] * a / np.linalg.norm(a), err[1] * b / np.linalg.norm(b)]
        assert abs(T[i] @ best) == pytest.approx(worst[i], rel=1e-5)
    np.testing.assert_allclose(g.report.gravity, np.abs(t.g), rtol=1e-12)
    np.testing.assert_allclose(g.report.torque_use, (np.abs(t.g) + worst) / model.tau_max, rtol=1e-12)


@pytest.mark.parametrize("gains", [AdmittanceGains.paper(), AdmittanceGains.from_si(stiffness=dict(translation=500, rotation=50)),
                                   AdmittanceGains.from_si(stiffness=dict(translation=800, rotation=30), damping_ratio=dict(translation=0.7, rotation=1.0), mass=dict(translation=2.0, rotation=0.1))])
def test_admittance_bandwidth_is_the_minus_3db_frequency(gains):
    M_d, B_d, K_d = gains
    wb = admittance_bandwidth(M_d, B_d, K_d)
    best = 0.0
    for m, b, k in zip(np.diag(M_d), np.diag(B_d), np.diag(K_d)):
        mag = lambda w: abs(ss.freqs([k], [m, b, k], worN=[w])[1][0]) - 1 / math.sqrt(2)  # noqa: E731
        best = max(best, brentq(mag, 1e-6, 1e6))
    assert wb == pytest.approx(best, rel=1e-9)


def test_auto_bandwidth_is_the_tightest_limit(arms):
    adm = AdmittanceGains.from_si(stiffness=dict(translation=500, rotation=50))
    for name, (model, q, Ts) in arms.items():
        for controller in ("tidfl", "tpid", "tac"):
            r = design_gains(model, Ts, controller, q=q, admittance=tuple(adm)).report
            req = r.requirements
            assert r.passed["stable"] and r.passed["sampling"] and r.passed["torque"], (name, controller)
            if r.limits == "torque":
                assert max(r.torque_use) == pytest.approx(req["torque_fraction"], rel=1e-9)
            elif r.limits == "sampling":
                assert r.omega_margin == pytest.approx(req["sample_margin"], rel=1e-5)
            else:
                assert r.limits == "max_bandwidth" and r.bandwidth == 100.0
            # the ratio check is reported, not forced
            assert r.bandwidth_ratio == pytest.approx(r.slowest_bandwidth / admittance_bandwidth(*adm), rel=1e-12)
            assert r.passed["admittance"] == (r.bandwidth_ratio >= req["bandwidth_ratio"])


def test_explicit_bandwidth_is_only_checked(arms):
    model, q, Ts = arms["panda"]
    r = design_gains(model, Ts, "tpid", q=q, bandwidth=200.0).report  # beyond both limits
    assert r.limits == "given" and r.bandwidth == 200.0
    assert not r.passed["sampling"] and not r.passed["torque"]


def test_gains_scale_with_the_rule(arms):
    model, q, Ts = arms["panda"]
    g = design_gains(model, Ts, "tpid", q=q, bandwidth=10.0)
    kP, kD, kI = rule_coefficients(10.0, 1.0, 1.0)
    d = np.array(g.K_Pq) / kP
    np.testing.assert_allclose(np.array(g.K_Dq) / kD, d, rtol=1e-12)
    np.testing.assert_allclose(np.array(g.K_Iq) / kI, d, rtol=1e-12)
    M = model.terms(q, np.zeros(7)).M
    np.testing.assert_allclose(d / np.diag(M), d[0] / M[0, 0], rtol=1e-12)  # in proportion to diag(M)
    t = design_gains(model, Ts, "tidfl", q=q, bandwidth=10.0)
    assert t.K_Pq == (kP,) * 7 and t.K_Dq == (kD,) * 7 and t.K_Iq == (kI,) * 7


def test_bad_arguments_are_refused(arms):
    model, q, Ts = arms["panda"]
    with pytest.raises(UnknownNameError):
        design_gains(model, Ts, "pid", q=q)
    with pytest.raises(InvalidInputError, match="RobotModel"):
        design_gains("panda", Ts, "tac", q=q)
    with pytest.raises(InvalidInputError, match="q "):
        design_gains(model, Ts, "tac")
    for kw in ({"damping": 0.0}, {"integral_ratio": -1.0}, {"sample_margin": float("nan")}, {"torque_error": (0.0, 0.0)},
               {"torque_error": (0.01,)}, {"torque_fraction": 0.0}, {"bandwidth": -3.0}, {"null_space_damping": -1.0}):
        with pytest.raises(InvalidInputError):
            design_gains(model, Ts, "tac", q=q, **kw)
    with pytest.raises(InvalidInputError, match="gravity"):
        design_gains(model, Ts, "tac", q=q, torque_fraction=0.1)  # joint 4 needs 0.21 of its limit at rest


def test_resolve_auto_replaces_only_the_auto_keys(arms):
    opts = {"K_Pq": AUTO, "K_Dq": 7.0, "K_Iq": AUTO, "null_space_damping": 0.5}
    out = resolve_auto(opts, controller="tpid", robot="panda", Ts=0.001, q0=READY, testbed="panda")
    from dqadmittance.sim.testbed import get_preset

    cfg = get_preset("panda")
    model = dqa.robot("panda", armature=0.01, link_scale=cfg.link_scale)
    g = design_gains(model, 0.001, "tpid", q=READY)
    assert out["K_Pq"] == list(g.K_Pq) and out["K_Iq"] == list(g.K_Iq)
    assert out["K_Dq"] == 7.0 and out["null_space_damping"] == 0.5
    assert resolve_auto({"K_Pq": 3.0}, controller="tac", robot="panda", Ts=0.001, q0=READY, testbed="panda") == {"K_Pq": 3.0}
