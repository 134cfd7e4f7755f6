"""The damped least-squares pseudoinverse (``pinv="dls"``) in the C++ core: against the
NumPy reference (dls_pinv and each controller's NumPy law), the paper's inverse to the bit
where undamped, and the fused trial loop with the option on against the object loop."""

import numpy as np
import pytest
from dqrobotics import P

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from dqadmittance.admittance import Admittance
from dqadmittance import _core
from dqadmittance.controllers import make_controller
from dqadmittance.controllers.base import DEFAULT_DLS_EPSILON, DEFAULT_DLS_LAMBDA_MAX, PINV_RCOND, dls_pinv
from dqadmittance.sim import trial
from dqadmittance.sim.testbed import lwr4_model
from dqadmittance.sim.trial import TrialSpec, run_trial

EPS, LAM = DEFAULT_DLS_EPSILON, DEFAULT_DLS_LAMBDA_MAX
Q_NEAR = np.array([0.1, 0.6, 1.4, -0.45, 0.2, 0.3, 0.1])  # σ₆ ≈ 0.026


@pytest.fixture(scope="module")
def model():
    return lwr4_model(armature=0.1)


def _sigma6(J):
    return float(np.linalg.svd(J, compute_uv=False)[5])


def _rel(a, b):
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


def test_compiled_dls_pinv_equals_numpy_reference(model):
    damped = undamped = 0
    for q in model.random_configurations(200, seed=21):
        J = model.terms(q, np.zeros(7)).J
        out, lam2_core = _core.pinv(J, PINV_RCOND, EPS, LAM)
        ref, lam2 = dls_pinv(J, EPS, LAM)
        assert _rel(out, ref) < 1e-11
        assert lam2_core == pytest.approx(lam2, rel=1e-12, abs=0)
        if lam2 > 0:
            damped += 1
            # the same damped inverse from the direct formula Jᵀ (J Jᵀ + λ² I)⁻¹
            assert _rel(out, J.T @ np.linalg.inv(J @ J.T + lam2 * np.eye(8))) < 1e-9
        else:
            undamped += 1
            # undamped: the compiled paper inverse, bit for bit (ε only selects the branch)
            assert np.array_equal(out, _core.pinv(J, PINV_RCOND, 0.0, 0.0)[0])
            assert _rel(out, np.linalg.pinv(J, rcond=PINV_RCOND)) < 1e-11
    assert damped >= 10 and undamped >= 100


def _inputs(model, steps, seed=0):
    """(q, dq, ref, terms) around Q_NEAR: σ₆ on both sides of ε."""
    rng = np.random.default_rng(seed)
    adm = Admittance(backend="compiled")
    x_d = model.fkm(Q_NEAR + 0.1)
    adm.reset(x_d, model.fkm(Q_NEAR))
    zero8 = np.zeros(8)
    out = []
    for _ in range(steps):
        q = Q_NEAR + 0.08 * rng.normal(size=7)
        dq = 0.3 * rng.normal(size=7)
        terms = model.terms(q, dq)
        wrench = np.concatenate((5.0 * rng.normal(size=3), 0.5 * rng.normal(size=3)))
        out.append((q, dq, adm.step(x_d, zero8, zero8, wrench, P(terms.x)), terms))
    return out


CASES = [("tidfl", {}), ("tpid", {})] + [("tac", {"projection": p}) for p in ("fig3", "eq26")]


@pytest.mark.parametrize("k_null", [0.0, 1.0])
@pytest.mark.parametrize("name, options", CASES, ids=[f"{n}-{o.get('projection', '')}".rstrip("-") for n, o in CASES])
def test_compiled_dls_law_equals_numpy_law_along_a_sequence(model, name, options, k_null):
    ctrls = {b: make_controller(name, backend=b, pinv="dls", null_space_damping=k_null, **options)
             for b in ("compiled", "numpy")}
    paper = make_controller(name, backend="numpy", null_space_damping=k_null, **options)
    sigmas = []
    for k, (q, dq, ref, terms) in enumerate(_inputs(model, 80)):
        paper.integral = ctrls["numpy"].integral
        if name == "tac":
            paper.a_hat = ctrls["numpy"].a_hat
        a, b = (c.step(q, dq, ref, terms, k) for c in ctrls.values())
        assert _rel(a.tau, b.tau) <= 1e-12, k
        assert _rel(ctrls["compiled"].integral, ctrls["numpy"].integral) <= 1e-12
        if name == "tac":
            assert _rel(ctrls["compiled"].a_hat, ctrls["numpy"].a_hat) <= 1e-12
            assert np.array_equal(a.diagnostics["projected"], b.diagnostics["projected"])
        s6 = _sigma6(terms.J)
        sigmas.append(s6)
        same = np.array_equal(paper.step(q, dq, ref, terms, k).tau, b.tau)
        assert same == (s6 >= EPS), k  # the damping acts exactly where σ₆ < ε
    sigmas = np.array(sigmas)
    assert (sigmas < EPS).sum() >= 10 and (sigmas >= EPS).sum() >= 10  # both branches


def _near_singular_spec(name, **kw):
    q0 = [0.0, 0.5, 1.4, -0.35, 0.0, 0.3, 0.0]
    q_d = [0.1, 0.6, 1.4, -0.2, 0.1, 0.4, 0.1]
    return TrialSpec(controller=name, q0=q0, q_d=q_d, duration=0.6, testbed="lwr4", **kw)


@pytest.mark.parametrize("name", ["tidfl", "tpid", "tac"])
def test_fused_loop_with_dls_equals_object_loop_and_numpy_backend(monkeypatch, name, model):
    spec = _near_singular_spec(name, controller_options={"pinv": "dls"})
    ran = []
    original = trial._FusedLoop.run

    def run(self, *args, **kwargs):
        ran.append("fused")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(trial._FusedLoop, "run", run)
    fused = run_trial(spec, on_divergence="return", core=False)  # the Python fused loop (the core: tests/sim)
    assert ran == ["fused"] and len(fused) > 10
    s6 = np.array([_sigma6(model.terms(q, np.zeros(7)).J) for q in fused.q])
    assert s6.max() < EPS  # the whole trial in the damped band
    with monkeypatch.context() as m:
        m.setattr(trial._FusedLoop, "handles", staticmethod(lambda controller, admittance: False))
        objects = run_trial(spec, on_divergence="return", controller=make_controller(name, **spec.controller_options))
    assert ran == ["fused"]
    assert fused.fields == objects.fields
    for key in fused.fields:
        assert np.array_equal(fused[key], objects[key], equal_nan=True), key
    assert fused.equals(objects)
    ref = run_trial(spec, on_divergence="return", backend="numpy")
    assert len(ref) == len(fused)
    for key in ("tau_cmd", "tau_applied"):
        err = np.abs(fused[key] - ref[key]).max(axis=1)
        assert np.all(err <= 1e-12 * np.abs(ref[key]).max(axis=1)), key
    # and the option mattered: the paper's inverse gives other torques on the same trial
    paper = run_trial(_near_singular_spec(name), on_divergence="return")
    k = min(len(paper), len(fused))
    assert _rel(fused.tau_cmd[:k], paper.tau_cmd[:k]) > 1e-3
