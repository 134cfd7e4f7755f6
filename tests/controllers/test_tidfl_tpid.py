"""Baselines: TIDFL's designed error dynamics; TPID's instability on the link-side model."""

import numpy as np
import pytest

import dqadmittance

from .loop import Q0, run_loop


def test_tidfl_matches_designed_critically_damped_dynamics(arm):
    """With the exact model and K_Iq = 0, TIDFL imposes ẍ̃ + 10 ẋ̃ + 25 x̃ = 0 on the task error
    (K = J K_q J⁺, x̃ ≈ in the range of J): from rest, d(t) = d(0) (1 + 5t) e^{−5t}.
    x_c is held fixed (x_c(0) = x_d) so the outer loop does not move."""
    q_d = Q0 + 0.01 * np.array([1.0, -1.0, 0.5, 1.0, -0.5, 1.0, 1.0])
    log = run_loop(arm, "tidfl", q0=Q0, q_d=q_d, duration=2.0, x_c0="xd", K_Iq=0.0)
    expected = log.d[0] * (1 + 5 * log.t) * np.exp(-5 * log.t)
    # one control period of delay (backward-difference q̇, ZOH) and the DQ nonlinearity
    assert np.abs(log.d - expected).max() < 0.03 * log.d[0]
    # critically damped: no overshoot through zero, monotone decay
    assert np.all(np.diff(log.d[10:]) <= 1e-12)


def test_tpid_with_paper_gains_is_unstable_without_armature():
    """shared/models/lwr4/README.md: on the link-side model alone (M₇₇ ≈ 1.2e-4 kg m²) the
    paper's K_Dq = 10 at Ts = 5 ms gives K_Dq·Ts/M₇₇ ≈ 400 ≫ 2: the loop blows up in < 1 s."""
    bare = dqadmittance.lwr4()
    m77 = bare.mass_matrix(Q0)[6, 6]
    assert 10 * 0.005 / m77 > 100
    log = run_loop(bare, "tpid", duration=1.0, stop_dq=50.0)
    assert log.t[-1] < 1.0  # stopped early: |q̇| exceeded 50 rad/s


def test_tpid_same_gains_stable_with_armature(converged_runs):
    assert converged_runs["tpid"].d[-1] < 1e-4
