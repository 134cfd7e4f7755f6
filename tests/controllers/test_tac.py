"""TAC's adaptive conditioning (Section 4.3.1)."""

import numpy as np
import pytest

from dqadmittance.controllers import TAC

from .loop import run_loop

TRANSIENT_S = 5.0


def _diag_array(log, key):
    return np.array([d[key] for d in log.diagnostics])


def test_estimates_inside_their_subintervals_and_ordered(converged_runs, arm):
    log = converged_runs["tac"]
    a_hat = _diag_array(log, "a_hat")
    valid = _diag_array(log, "bounds_valid")
    after = (log.t > TRANSIENT_S) & valid
    assert after.sum() > 1000
    tac = TAC()
    # recompute the sub-intervals of Ω from M along the run
    worst = 0.0
    for k in np.flatnonzero(after)[::50]:
        sigma = np.linalg.eigvalsh(arm.mass_matrix(log.q[k]))[::-1]
        _, _, eta_min, eta_max = tac.bounds(sigma)
        # â is logged before this step's update: allow one update of at most L·Λ·Ts
        worst = max(worst, np.max(eta_min - a_hat[k]), np.max(a_hat[k] - eta_max))
        assert np.all(np.diff(a_hat[k]) < 0), "estimates must stay decreasingly ordered"
    assert worst < 0.1 * 10 * 0.005 + 1e-9


def test_conditioning_improves_at_every_step_with_valid_bounds(converged_runs):
    log = converged_runs["tac"]
    valid = _diag_array(log, "bounds_valid")
    cond_m, cond_md = _diag_array(log, "cond_M"), _diag_array(log, "cond_MD")
    assert valid.all()
    assert np.all(cond_md[valid] < cond_m[valid])


def test_literal_eq26_projection_leaves_an_estimate_outside(arm):
    """Measured: with p_i exactly as eq. 26 is printed, â₇ starts below Ω, its nominal update
    points inwards but is tiny, so the projection never acts and â₇ stays below Ω; then
    cond(M + D̄) > cond(M). This is why the default reads Fig. 3 instead (see tac.py)."""
    log = run_loop(arm, "tac", duration=8.0, projection="eq26")
    cond_m, cond_md = _diag_array(log, "cond_M"), _diag_array(log, "cond_MD")
    assert cond_md[-1] > cond_m[-1]


@pytest.mark.parametrize("side", ["below", "above"])
def test_projection_moves_estimate_back_toward_omega(side):
    tac = TAC()
    eta_min = np.linspace(0.6, 0.0, 7) + 0.1
    eta_max = eta_min + 0.1
    a_hat = (eta_min - 0.05) if side == "below" else (eta_max + 0.05)
    nu = np.full(7, -1.0 if side == "below" else 1.0)  # nominal law pushes further out
    rate, projected = tac.adaptation_rate(a_hat, nu, eta_min, eta_max)
    assert projected.all()
    expected_sign = 1.0 if side == "below" else -1.0
    assert np.allclose(rate, expected_sign * 0.1 * 10.0)  # L Λ ρ


def test_inside_omega_uses_nominal_law():
    tac = TAC()
    eta_min = np.linspace(0.6, 0.0, 7)
    eta_max = eta_min + 0.1
    a_hat = eta_min + 0.05
    nu = np.linspace(-1, 1, 7)
    rate, projected = tac.adaptation_rate(a_hat, nu, eta_min, eta_max)
    assert not projected.any() and np.array_equal(rate, nu)


def test_bounds_collapse_when_m_is_well_conditioned(arm):
    """cond(M) ≤ 1.5 ⇒ β_min ≥ β_max: â is frozen and no D̄ is applied (defined behaviour)."""
    from tests.controllers.test_contract import _reference_at

    from .loop import Q0

    terms = arm.terms(Q0, np.zeros(7))
    iso = type(terms)(**{**terms.__dict__, "M": np.diag([1.2, 1.1, 1.1, 1.0, 1.0, 1.0, 0.9])})
    tac = TAC()
    beta_min, beta_max, _, _ = tac.bounds(np.array([1.2, 1.1, 1.1, 1.0, 1.0, 1.0, 0.9]))
    assert beta_min >= beta_max
    cmd = tac.step(Q0 + 0.1, np.full(7, 0.2), _reference_at(arm, Q0), iso, 0)
    assert cmd.diagnostics["bounds_valid"] is False
    assert np.array_equal(tac.a_hat, tac.a_hat0)
    assert cmd.diagnostics["cond_MD"] == pytest.approx(1.2 / 0.9)
    assert np.all(np.isfinite(cmd.tau))


def test_bounds_follow_the_paper():
    tac = TAC()
    sigma = np.array([2.0, 1.0, 0.5, 0.3, 0.2, 0.1, 0.01])
    beta_min, beta_max, eta_min, eta_max = tac.bounds(sigma)
    d_sigma = (2.0 + 0.01) / 10
    assert beta_min == pytest.approx(0.01 + d_sigma) and beta_max == pytest.approx(2.0 - d_sigma)
    delta = (beta_max - beta_min) / 7
    assert np.allclose(eta_max, beta_max - np.arange(7) * delta)
    assert np.allclose(eta_min, beta_max - np.arange(1, 8) * delta)
    assert eta_min[-1] == pytest.approx(beta_min)


def test_tac_null_space_drift_without_damping(arm):
    """Documents why the contract runs add null-space damping: without it (the paper's law) the
    frictionless arm's self-motion is not damped and slowly grows."""
    log = run_loop(arm, "tac", duration=30.0)
    speed = np.linalg.norm(np.diff(log.q, axis=0), axis=1) / 0.005
    assert speed[-200:].mean() > 2 * speed[1800:2000].mean()
    assert log.d[-1] > 1e-4


def test_tac_without_dbar_converges_with_exactly_no_conditioning(converged_runs):
    """The ablation (TAC with D̄ ≡ 0) on the ideal plant: it converges (test_contract), â stays
    exactly 0, M + D̄ is M at every step, and it is not the TAC run (D̄ changes the trajectory)."""
    log, tac = converged_runs["tac_nodbar"], converged_runs["tac"]
    assert not np.any(_diag_array(log, "a_hat")) and not np.any(_diag_array(log, "projected"))
    assert np.array_equal(_diag_array(log, "cond_MD"), _diag_array(log, "cond_M"))
    assert not _diag_array(log, "md_indefinite").any() and not _diag_array(tac, "md_indefinite").any()
    assert np.abs(log.q - tac.q).max() > 1e-6


def test_tac_without_dbar_is_not_tidfl_or_tpid(arm):
    """The ablation's law is not one of the paper's other two (docs/CONTROLLERS.md): away from
    equilibrium the three give different torques for the same state and reference."""
    from dqadmittance.controllers import make_controller

    from .loop import Q0, Q_D
    from .test_contract import _reference_at

    q, dq = Q0 + 0.05, np.full(7, 0.1)
    terms = arm.terms(q, dq)
    ref = _reference_at(arm, Q_D)
    tau = {n: make_controller(n).step(q, dq, ref, terms, 0).tau for n in ("tac_nodbar", "tidfl", "tpid")}
    assert np.abs(tau["tac_nodbar"] - tau["tidfl"]).max() > 1e-3 and np.abs(tau["tac_nodbar"] - tau["tpid"]).max() > 1e-3
