"""The compiled inner loops (the C++ core's dqa::InnerLoop<N>, dqadmittance._core) and the model's
symmetric fill (dqadmittance.compiled.linalg) against NumPy and against the
NumPy reference path of each controller (``backend="numpy"``), step by step."""

import dataclasses

import numpy as np
import pytest
from dqrobotics import P
from hypothesis import given, settings
from hypothesis import strategies as st

from dqadmittance.admittance import Admittance
from dqadmittance import _core
from dqadmittance.compiled import linalg
from dqadmittance.controllers import make_controller
from dqadmittance.controllers.base import PINV_RCOND
from dqadmittance.errors import InvalidInputError, NonFiniteError
from dqadmittance.sim.testbed import lwr4_model

PROPERTY = settings(max_examples=50, deadline=None)
Q_REG = np.array([0.1, 0.6, 1.4, -1.4, 0.2, 0.3, 0.1])  # away from singularities and limits
# small enough that the saturation of the integral is reached within the 100 steps
SMALL_LIMIT = (0.002,) * 4 + (0.0005,) * 4


@pytest.fixture(scope="module")
def model():
    return lwr4_model(armature=0.1)


def _rel_close(a, b, rel):
    """max |a − b| ≤ rel · max |b| (b not all zero)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = float(np.abs(b).max())
    assert scale > 0
    err = float(np.abs(a - b).max())
    assert err <= rel * scale, (err, scale)


# -- linalg --------------------------------------------------------------------------------


def test_pinv_equals_numpy_on_pose_jacobians(model):
    for q in model.random_configurations(40, seed=3):
        J = model.terms(q, np.zeros(7)).J
        ref = np.linalg.pinv(J, rcond=PINV_RCOND)
        out = _core.pinv(J, PINV_RCOND, 0.0, 0.0)[0]
        assert out.shape == (7, 8)
        _rel_close(out, ref, 1e-11)


def test_pinv_rank_deficient_matrix_and_penrose_conditions():
    """The core's pseudoinverse of 8×n matrices (fixed-size n = 7 is the loops'; any n through
    the Dynamic instantiation), rank-deficient too, in any memory layout."""
    rng = np.random.default_rng(8)
    for shape, rank in (((8, 7), 3), ((8, 9), 2), ((8, 5), 5), ((8, 7), 6)):
        A = rng.normal(size=(shape[0], rank)) @ rng.normal(size=(rank, shape[1]))
        assert np.linalg.matrix_rank(A) == rank
        X = _core.pinv(A, PINV_RCOND, 0.0, 0.0)[0]
        _rel_close(X, np.linalg.pinv(A, rcond=PINV_RCOND), 1e-11)
        assert np.allclose(A @ X @ A, A, atol=1e-12)
        assert np.allclose(X @ A @ X, X, atol=1e-12)
        assert np.allclose((A @ X).T, A @ X, atol=1e-12)
        assert np.allclose((X @ A).T, X @ A, atol=1e-12)
        # a Fortran-ordered copy and a strided view give the same pseudoinverse
        assert np.array_equal(_core.pinv(np.asfortranarray(A), PINV_RCOND, 0.0, 0.0)[0], X)
        wide = np.zeros((8, 2 * shape[1]))
        wide[:, ::2] = A
        assert np.array_equal(_core.pinv(wide[:, ::2], PINV_RCOND, 0.0, 0.0)[0], X)


@PROPERTY
@given(n=st.integers(1, 9), seed=st.integers(0, 2**32 - 1))
def test_symmetrize_upper_copies_upper_triangle(n, seed):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    expected = np.triu(M) + np.triu(M, 1).T
    out = linalg.symmetrize_upper(M)
    assert out is M  # in place
    assert np.array_equal(M, expected)


def test_symmetrized_mass_matrix_is_pinocchios_full_matrix(model):
    """The model's M (upper triangle of crba, symmetrised) is symmetric and equals M q̈ from RNEA."""
    import pinocchio as pin

    q = model.random_configurations(1, seed=12)[0]
    M = model.mass_matrix(q)
    assert np.array_equal(M, M.T)
    ddq = np.arange(1.0, 8.0)
    data = model.pin_model.createData()
    # M q̈ = rnea(q, 0, q̈) − g(q)
    Mq = pin.rnea(model.pin_model, data, q, np.zeros(7), ddq) - pin.computeGeneralizedGravity(model.pin_model, data, q)
    _rel_close(M @ ddq, Mq, 1e-12)


# -- the controllers, side by side -----------------------------------------------------------

CASES = ([("tidfl", {}), ("tpid", {})] + [("tac", {"projection": p}) for p in ("fig3", "eq26")]
         + [("tac", {"rate_limit": 0.05}), ("tac", {"clip_to_region": True}), ("tac_nodbar", {})])
CASE_IDS = [f"{n}-" + "-".join(f"{k}={v}" for k, v in o.items()) if o else n for n, o in CASES]


def _inputs(model, steps, seed=0):
    """(q, dq, ref, terms) per step: q near Q_REG, random dq, the reference of an admittance
    driven by random wrenches towards a nearby x_d (the compiled one: its x_c, ẋ_c, ẍ_c are
    contiguous arrays, as in a trial)."""
    rng = np.random.default_rng(seed)
    adm = Admittance(backend="compiled")
    x_d = model.fkm(Q_REG + 0.1)
    adm.reset(x_d, model.fkm(Q_REG))
    zero8 = np.zeros(8)
    out = []
    for _ in range(steps):
        q = Q_REG + 0.05 * rng.normal(size=7)
        dq = 0.3 * rng.normal(size=7)
        terms = model.terms(q, dq)
        wrench = np.concatenate((5.0 * rng.normal(size=3), 0.5 * rng.normal(size=3)))
        ref = adm.step(x_d, zero8, zero8, wrench, P(terms.x))
        out.append((q, dq, ref, terms))
    return out


def _pair(name, options, **extra):
    return {b: make_controller(name, backend=b, **options, **extra) for b in ("compiled", "numpy")}


@pytest.mark.parametrize("k_null", [0.0, 1.0])
@pytest.mark.parametrize("name, options", CASES, ids=CASE_IDS)
def test_compiled_law_equals_numpy_law_along_a_sequence(model, name, options, k_null):
    ctrls = _pair(name, options, null_space_damping=k_null, integral_limit=SMALL_LIMIT)
    seen_projected, seen_free, seen_clipped, seen_limit = False, False, False, False
    for k, (q, dq, ref, terms) in enumerate(_inputs(model, 100)):
        cmds = {b: c.step(q, dq, ref, terms, k) for b, c in ctrls.items()}
        a, b = cmds["compiled"], cmds["numpy"]
        _rel_close(a.tau, b.tau, 1e-12)
        assert set(a.diagnostics) == set(b.diagnostics)
        da, db = a.diagnostics, b.diagnostics
        assert da["cond_M"] == pytest.approx(db["cond_M"], rel=1e-11)
        _rel_close(ctrls["compiled"].integral, ctrls["numpy"].integral, 1e-12)
        seen_clipped |= bool(np.any(np.abs(ctrls["numpy"].integral) == SMALL_LIMIT))
        if name in ("tac", "tac_nodbar"):
            assert da["bounds_valid"] == db["bounds_valid"] is True
            assert da["md_indefinite"] == db["md_indefinite"] is False
            assert da["cond_MD"] == pytest.approx(db["cond_MD"], rel=1e-11)
            assert da["beta_min"] == pytest.approx(db["beta_min"], rel=1e-11)
            assert da["beta_max"] == pytest.approx(db["beta_max"], rel=1e-11)
            assert np.array_equal(np.asarray(da["projected"]), np.asarray(db["projected"]))
            if name == "tac_nodbar":  # D̄ ≡ 0: â stays 0, M + D̄ = M, nothing projected
                for c, d in ((ctrls["compiled"], da), (ctrls["numpy"], db)):
                    assert not np.any(c.a_hat) and not np.any(d["a_hat"]) and not np.any(d["projected"])
                    assert d["cond_MD"] == d["cond_M"]
                continue
            _rel_close(da["a_hat"], db["a_hat"], 1e-12)  # â before this step's update
            _rel_close(ctrls["compiled"].a_hat, ctrls["numpy"].a_hat, 1e-12)  # after it
            seen_projected |= bool(np.any(db["projected"]))
            seen_free |= not bool(np.all(db["projected"]))
            step = (ctrls["numpy"].a_hat - db["a_hat"]) / ctrls["numpy"].Ts
            if "rate_limit" in options:
                assert np.all(np.abs(step) <= options["rate_limit"] * (1 + 1e-9))
                seen_limit |= bool(np.any(np.abs(step) >= options["rate_limit"] * (1 - 1e-9)))
            if options.get("clip_to_region"):  # â after the update lies in its sub-interval of this step's M
                sigma = np.linalg.eigvalsh(terms.M)[::-1]
                _, _, eta_min, eta_max = ctrls["numpy"].bounds(sigma)
                a_new = ctrls["numpy"].a_hat
                assert np.all(a_new >= eta_min - 1e-12) and np.all(a_new <= eta_max + 1e-12)
    assert seen_clipped  # the saturation of the integral was exercised
    if name == "tac":
        assert seen_projected  # the projection acted
        # and the nominal law (a small rate limit keeps â from reaching Ω in 100 steps)
        assert seen_free or "rate_limit" in options
    if "rate_limit" in options:
        assert seen_limit  # the bound acted


def test_departures_are_off_by_default_and_the_paper_step_is_unchanged(model):
    """rate_limit = None and clip_to_region = False are the paper's law: the same torques and â,
    bit for bit, as a TAC built without naming them (both backends)."""
    for backend in ("compiled", "numpy"):
        plain = make_controller("tac", backend=backend)
        named = make_controller("tac", backend=backend, rate_limit=None, clip_to_region=False)
        assert plain.rate_limit == np.inf and plain.clip_to_region is False
        for k, (q, dq, ref, terms) in enumerate(_inputs(model, 30, seed=9)):
            a, b = plain.step(q, dq, ref, terms, k), named.step(q, dq, ref, terms, k)
            assert np.array_equal(a.tau, b.tau) and np.array_equal(plain.a_hat, named.a_hat)


# -- cond(M + D̄) when M + D̄ is not positive definite ---------------------------------------


def _dbar(M, a_hat):
    """D̄ = U diag(â) Uᵀ from NumPy's eigendecomposition of M (sorted descending)."""
    sigma, U = np.linalg.eigh(M)
    return U[:, ::-1] @ np.diag(a_hat) @ U[:, ::-1].T, sigma[::-1]


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_cond_md_is_the_condition_number_of_m_plus_dbar(model, backend):
    """Independent check: cond_MD equals numpy.linalg.cond(M + D̄) of the matrix built by hand."""
    (q, dq, ref, terms), = _inputs(model, 1, seed=11)
    ctrl = make_controller("tac", backend=backend)
    a_hat = np.array([0.9, 0.7, 0.5, 0.3, 0.2, 0.1, 0.05])
    ctrl.a_hat = a_hat
    d = ctrl.step(q, dq, ref, terms, 0).diagnostics
    D, _ = _dbar(terms.M, a_hat)
    assert d["md_indefinite"] is False
    assert d["cond_MD"] == pytest.approx(np.linalg.cond(terms.M + D), rel=1e-9)


@pytest.mark.parametrize("shift", [0.05, 5.0])
def test_indefinite_m_plus_dbar_gives_inf_and_the_flag_in_both_backends(model, shift):
    """â chosen so that M + D̄ has a negative eigenvalue (â₇ = −σ₇ − shift): both backends log
    cond_MD = +inf and md_indefinite = True (the old ratio max/min was negative, which a ``<``
    test counted as an improvement), and agree on everything else."""
    (q, dq, ref, terms), = _inputs(model, 1, seed=12)
    _, sigma = _dbar(terms.M, np.zeros(7))
    a_hat = np.array([0.9, 0.7, 0.5, 0.3, 0.2, 0.1, -sigma[-1] - shift])
    D, _ = _dbar(terms.M, a_hat)
    assert np.linalg.eigvalsh(terms.M + D).min() < 0  # indeed indefinite (independent of the law)
    assert (sigma + a_hat).max() / (sigma + a_hat).min() < 0  # what the old formula logged
    cmds = {}
    for backend in ("compiled", "numpy"):
        ctrl = make_controller("tac", backend=backend)
        ctrl.a_hat = a_hat
        cmds[backend] = ctrl.step(q, dq, ref, terms, 0)
        d = cmds[backend].diagnostics
        assert d["cond_MD"] == np.inf and d["md_indefinite"] is True, backend
        assert np.isfinite(d["cond_M"]) and d["cond_M"] > 1
    _rel_close(cmds["compiled"].tau, cmds["numpy"].tau, 1e-12)
    # and not counted as an improvement by the analysis
    from dqadmittance.analysis.metrics import cond_improved

    d = cmds["compiled"].diagnostics
    assert not cond_improved(np.array([d["cond_MD"]]), np.array([d["cond_M"]]))[0]


def test_tac_without_dbar_has_exactly_no_conditioning_term(model):
    """tac_nodbar: τ is eq. 24 with Y â = 0 computed from the formulas (NumPy, here), for both
    backends; â stays exactly 0 over a sequence; its options are TAC's shared ones and α."""
    from dqadmittance.controllers import controller_options

    assert "alpha" in controller_options("tac_nodbar")
    assert not {"L", "Lambda", "a_hat0", "projection", "rate_limit", "clip_to_region"} & set(controller_options("tac_nodbar"))
    with pytest.raises(InvalidInputError, match="L"):
        make_controller("tac_nodbar", L=0.2)
    (q, dq, ref, terms), = _inputs(model, 1, seed=5)
    for backend in ("compiled", "numpy"):
        ctrl = make_controller("tac_nodbar", backend=backend, null_space_damping=0.7)
        expected = _closed_form_tac_without_conditioning(ctrl, dq, ref, terms)
        cmd = ctrl.step(q, dq, ref, terms, 0)
        _rel_close(cmd.tau, expected, 1e-12)
        for k, (q2, dq2, ref2, terms2) in enumerate(_inputs(model, 20, seed=6)):
            ctrl.step(q2, dq2, ref2, terms2, k + 1)
        assert np.array_equal(ctrl.a_hat, np.zeros(7))


def _closed_form_tac_without_conditioning(ctrl, dq, ref, terms):
    """τ of eq. 24 with Y â = 0 from a fresh integral, by NumPy from the formulas."""
    J, M = terms.J, terms.M
    Jp = np.linalg.pinv(J, rcond=PINV_RCOND)
    x_err = terms.x_vec - ref.x_c_vec
    x_err_dot = J @ dq - ref.x_c_dot
    integral = np.clip(ctrl.Ts * x_err, -ctrl.integral_limit, ctrl.integral_limit)
    kp, kd, ki = (np.diag(K) for K in (ctrl.K_Pq, ctrl.K_Dq, ctrl.K_Iq))
    a_x = ref.x_c_ddot - Jp.T @ (kp * (Jp @ x_err) + kd * (Jp @ x_err_dot) + ki * (Jp @ integral))
    dq_r = Jp @ (ref.x_c_dot - ctrl.alpha * x_err)
    ddq_r = Jp @ (ref.x_c_ddot - ctrl.alpha * x_err_dot - terms.J_dot @ dq)
    tau = J.T @ a_x + M @ ddq_r + terms.C @ dq_r + terms.g
    return tau - ctrl.null_space_damping * (dq - Jp @ (J @ dq))


@pytest.mark.parametrize("projection", ["fig3", "eq26"])
@pytest.mark.parametrize("k_null", [0.0, 1.0])
def test_tac_bounds_collapse_freezes_and_drops_conditioning(model, projection, k_null):
    """cond(M) ≤ 1.5: both backends report bounds_valid False, keep â, apply no D̄, agree."""
    rng = np.random.default_rng(4)
    (q, dq, ref, terms), = _inputs(model, 1, seed=4)
    E = rng.normal(size=(7, 7))
    M = np.eye(7) + 0.02 * (E + E.T)
    eig = np.linalg.eigvalsh(M)
    assert eig[-1] / eig[0] <= 1.5
    iso = dataclasses.replace(terms, M=M)
    ctrls = _pair("tac", {"projection": projection}, null_space_damping=k_null)
    expected = _closed_form_tac_without_conditioning(ctrls["numpy"], dq, ref, iso)
    cmds = {b: c.step(q, dq, ref, iso, 0) for b, c in ctrls.items()}
    for backend, cmd in cmds.items():
        d = cmd.diagnostics
        assert d["bounds_valid"] is False, backend
        assert not np.any(d["projected"])
        assert d["beta_min"] >= d["beta_max"]
        assert d["cond_MD"] == pytest.approx(eig[-1] / eig[0], rel=1e-11)
        assert d["cond_M"] == pytest.approx(eig[-1] / eig[0], rel=1e-11)
        assert np.array_equal(ctrls[backend].a_hat, ctrls[backend].a_hat0)
        _rel_close(cmd.tau, expected, 1e-12)
    _rel_close(cmds["compiled"].tau, cmds["numpy"].tau, 1e-12)
    # a second step still leaves â where it was
    for c in ctrls.values():
        c.step(q, dq, ref, iso, 1)
        assert np.array_equal(c.a_hat, c.a_hat0)


# -- non-finite inputs ---------------------------------------------------------------------


def _poison(q, dq, ref, field):
    q, dq = q.copy(), dq.copy()
    if field == "q":
        q[3] = np.nan
    elif field == "dq":
        dq[1] = np.nan
    else:
        attr = {"x_c": "x_c_vec", "wrench": "wrench_c"}.get(field, field)
        value = getattr(ref, attr).copy()
        value[2] = np.inf if field == "x_c_ddot" else np.nan
        ref = dataclasses.replace(ref, **{attr: value})
    return q, dq, ref


@pytest.mark.parametrize("backend", ["compiled", "numpy"])
@pytest.mark.parametrize("field", ["q", "dq", "x_c", "x_c_dot", "x_c_ddot", "wrench"])
@pytest.mark.parametrize("name", ["tidfl", "tpid", "tac"])
def test_non_finite_input_names_offender_and_leaves_state(model, name, field, backend):
    ctrl = make_controller(name, backend=backend)
    seq = _inputs(model, 6, seed=2)
    for k, (q, dq, ref, terms) in enumerate(seq[:5]):
        ctrl.step(q, dq, ref, terms, k)
    integral = ctrl.integral.copy()
    a_hat = ctrl.a_hat.copy() if name == "tac" else None
    assert np.abs(integral).max() > 0
    q, dq, ref = _poison(*seq[5][:3], field)
    with pytest.raises(NonFiniteError) as info:
        ctrl.step(q, dq, ref, seq[5][3], 5)
    assert info.value.what == field and info.value.step == 5
    assert np.array_equal(ctrl.integral, integral)
    if name == "tac":
        assert np.array_equal(ctrl.a_hat, a_hat)
    # and the controller goes on as its twin that never saw the bad step
    twin = make_controller(name, backend=backend)
    for k, (q, dq, ref, terms) in enumerate(seq[:5]):
        twin.step(q, dq, ref, terms, k)
    q, dq, ref, terms = seq[5]
    assert np.array_equal(ctrl.step(q, dq, ref, terms, 5).tau, twin.step(q, dq, ref, terms, 5).tau)


@pytest.mark.parametrize("cls", ["InnerLoop7", "InnerLoopX"])
def test_core_reports_non_finite_without_touching_state(model, cls):
    """The core's inner loop itself: None (nothing updated) for a non-finite input; integral and
    â untouched."""
    (q, dq, ref, terms), = _inputs(model, 1)
    bad = dq.copy()
    bad[0] = np.nan
    g = (np.ones(7), np.ones(7), np.ones(7))
    for kind in (0, 1, 2):
        core = getattr(_core, cls)(kind, 0.005, *g, np.ones(8), PINV_RCOND, 0.0, 0.0, 0.0, np.full(7, 0.1))
        core.integral[:] = 1e-3
        args = (terms.x_vec, terms.J, terms.J_dot, terms.M, terms.C, terms.g, ref.x_c_vec, ref.x_c_dot, ref.x_c_ddot,
                ref.wrench_c)
        assert core.step(bad, *args) is None
        assert np.array_equal(core.integral, np.full(8, 1e-3)) and np.array_equal(core.a_hat, np.full(7, 0.1))
        out = core.step(dq, *args)  # and a finite one goes through
        assert out is not None and np.isfinite(out[0]).all()
        assert not np.array_equal(core.integral, np.full(8, 1e-3))


def test_fixed_and_dynamic_size_loops_agree(model):
    """InnerLoop7 (fixed-size Eigen) and InnerLoopX (Dynamic) compute the same law."""
    seq = _inputs(model, 30, seed=6)
    g = (np.full(7, 25.0), np.full(7, 10.0), np.full(7, 10.0))
    for kind in (0, 1, 2):
        cores = [getattr(_core, c)(kind, 0.005, *g, np.array(SMALL_LIMIT), PINV_RCOND, 0.03, 0.03, 1.0, np.full(7, 0.05))
                 for c in ("InnerLoop7", "InnerLoopX")]
        for c in cores:
            c.set_tac(0.5, np.full(7, 0.1), np.full(7, 10.0), True)
        for q, dq, ref, terms in seq:
            outs = [c.step(dq, terms.x_vec, terms.J, terms.J_dot, terms.M, terms.C, terms.g, ref.x_c_vec, ref.x_c_dot,
                           ref.x_c_ddot, ref.wrench_c) for c in cores]
            _rel_close(outs[0][0], outs[1][0], 1e-13)
            _rel_close(cores[0].integral, cores[1].integral, 1e-13)
            _rel_close(cores[0].a_hat, cores[1].a_hat, 1e-13)


def test_dynamic_size_loop_takes_other_joint_counts():
    """InnerLoopX serves any n (sized at construction) and checks the shapes of its inputs."""
    n = 5
    rng = np.random.default_rng(3)
    core = _core.InnerLoopX(2, 0.005, *(np.ones(n),) * 3, np.ones(8), PINV_RCOND, 0.0, 0.0, 0.0, np.full(n, 0.05))
    J = rng.normal(size=(8, n))
    M = np.eye(n) + np.diag(np.arange(n, dtype=float))
    x = np.array([1.0, 0, 0, 0, 0, 0, 0, 0])
    out = core.step(np.zeros(n), x, J, np.zeros((8, n)), M, np.zeros((n, n)), np.zeros(n), x, np.zeros(8),
                    np.zeros(8), np.zeros(6))
    assert out[0].shape == (n,) and core.a_hat.shape == (n,) and out[6].dtype == bool
    with pytest.raises(ValueError, match="J"):
        core.step(np.zeros(n), x, J[:, :4], np.zeros((8, n)), M, np.zeros((n, n)), np.zeros(n), x, np.zeros(8),
                  np.zeros(8), np.zeros(6))
    with pytest.raises(ValueError, match="kp"):
        _core.InnerLoop7(0, 0.005, *(np.ones(n),) * 3, np.ones(8), PINV_RCOND, 0.0, 0.0, 0.0, np.full(n, 0.05))


def test_invalid_controller_backend_raises():
    for name in ("tidfl", "tpid", "tac", "tac_nodbar"):
        with pytest.raises(InvalidInputError, match="backend"):
            make_controller(name, backend="cuda")


@pytest.mark.parametrize("name", ("tidfl", "tpid", "tac", "tac_nodbar"))
def test_compiled_step_takes_references_of_mixed_memory_layouts(name):
    """The NumPy admittance with a moving x_d gives x_c_vec as a column view and x_c_dot,
    x_c_ddot as new arrays: the compiled inner loop must take them (regression), and agree with
    the NumPy inner loop."""
    from dqrobotics import P

    from dqadmittance.admittance import Admittance
    from dqadmittance.controllers import make_controller
    from dqadmittance.sim.testbed import lwr4_model

    model = lwr4_model(armature=0.1)
    q = np.array([0.1, 0.6, 1.4, -1.4, 0.2, 0.3, 0.1])
    dq = np.full(7, 0.05)
    terms = model.terms(q, dq)
    adm = Admittance(backend="numpy")
    adm.reset(terms.x, terms.x)
    ref = adm.step(terms.x, np.full(8, 1e-3), np.full(8, -2e-3), np.array([0.5, -0.2, 1.0, 0.01, 0.0, -0.02]), P(terms.x))
    assert not ref.x_c_vec.flags["C_CONTIGUOUS"] and ref.x_c_dot.flags["C_CONTIGUOUS"]
    a = make_controller(name).step(q, dq, ref, terms, 0)
    b = make_controller(name, backend="numpy").step(q, dq, ref, terms, 0)
    assert np.abs(a.tau - b.tau).max() <= 1e-12 * np.abs(b.tau).max()


def test_state_assignment_is_validated_and_stored_as_float():
    from dqadmittance.controllers import TAC

    c = TAC()
    c.a_hat = np.zeros(7, dtype=int)  # an int array would be truncated in place by the kernel
    c.integral = [0] * 8
    assert c.a_hat.dtype == np.float64 and c.integral.dtype == np.float64
    assert c.a_hat.flags["WRITEABLE"] and c.integral.flags["C_CONTIGUOUS"]
    with pytest.raises(InvalidInputError, match="a_hat"):
        c.a_hat = np.zeros(6)
    with pytest.raises(InvalidInputError, match="integral"):
        c.integral = np.full(8, np.nan)
    with pytest.raises(InvalidInputError, match="projection"):
        c.projection = "eq27"


def test_compiled_step_updates_state_in_place_and_follows_a_changed_projection(model):
    """The projection may be switched after construction (both backends follow it), and the
    compiled step advances ``a_hat`` / ``integral`` in the arrays the controller holds."""
    q, dq = Q_REG, np.full(7, 0.2)
    terms = model.terms(q, dq)
    adm = Admittance()
    adm.reset(model.fkm(Q_REG + 0.05), terms.x)
    ref = adm.step(model.fkm(Q_REG + 0.05), np.zeros(8), np.zeros(8), np.array([1.0, -2.0, 0.5, 0.0, 0.01, 0.0]), P(terms.x))
    outs = {}
    for backend in ("compiled", "numpy"):
        c = make_controller("tac", backend=backend)
        c.projection = "eq26"
        held_a, held_i = c.a_hat, c.integral
        a0 = c.a_hat.copy()
        cmd = c.step(q, dq, ref, terms, 0)
        outs[backend] = (cmd, c.a_hat.copy())
        assert not np.array_equal(c.a_hat, a0)  # it adapted
        if backend == "compiled":
            assert held_a is c.a_hat and held_i is c.integral  # in place
    (ca, aa), (cb, ab) = outs["compiled"], outs["numpy"]
    assert np.array_equal(ca.diagnostics["projected"], cb.diagnostics["projected"])
    _rel_close(aa, ab, 1e-12)
    _rel_close(ca.tau, cb.tau, 1e-12)
    eq26_flags = ca.diagnostics["projected"]
    fig3 = make_controller("tac")
    fig3_flags = fig3.step(q, dq, ref, terms, 0).diagnostics["projected"]
    assert not np.array_equal(eq26_flags, fig3_flags)  # the switch mattered at this state
