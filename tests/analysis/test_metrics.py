"""Metrics against closed-form integrals (independent of the trapezoid implementation)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from dqadmittance.analysis.metrics import (
    METRIC_NAMES,
    TrialMetrics,
    metrics_frame,
    trial_metrics,
)
from dqadmittance.errors import InvalidInputError


def _log(t, d, u):
    return {"t": t, "d": d, "tau_cmd": u}


def test_exponential_error_and_constant_control_match_closed_form():
    T = 5.0
    t = np.linspace(0.0, T, 20001)
    d = np.exp(-t)
    u = np.tile([3.0, 0.0, -4.0], (t.size, 1))  # ‖u‖ = 5
    m = trial_metrics(_log(t, d, u))
    # ∫ e^{-2t} dt = (1 - e^{-2T})/2 ;  ∫ e^{-t} dt = 1 - e^{-T}
    assert m.total_d == pytest.approx(math.sqrt((1 - math.exp(-2 * T)) / 2), rel=1e-7)
    assert m.mean_d == pytest.approx((1 - math.exp(-T)) / T, rel=1e-7)
    assert m.max_d == 1.0
    assert m.total_u == pytest.approx(5.0 * math.sqrt(T), rel=1e-12)
    assert m.mean_u == pytest.approx(5.0, rel=1e-12)
    assert m.max_u == pytest.approx(5.0, rel=1e-12)


def test_linear_integrand_is_exact_for_trapezoid_on_nonuniform_grid():
    # d(t) = t, d² is quadratic: trapezoid error is h²-order; ‖u‖ = a t (linear): mean exact.
    t = np.sort(np.concatenate([[0.0, 2.0], np.random.default_rng(1).uniform(0, 2, 4000)]))
    d = t.copy()
    u = np.stack([0.6 * t, 0.8 * t], axis=1)  # ‖u‖ = t
    m = trial_metrics(_log(t, d, u))
    assert m.mean_d == pytest.approx(1.0, rel=1e-12)  # (1/2)∫₀² t dt = 1
    assert m.mean_u == pytest.approx(1.0, rel=1e-12)
    assert m.total_d == pytest.approx(math.sqrt(8.0 / 3.0), rel=1e-5)  # ∫₀² t² = 8/3
    assert m.max_d == 2.0 and m.max_u == pytest.approx(2.0)


def test_sine_against_closed_form():
    t = np.linspace(0.0, math.pi, 50001)
    d = np.abs(np.sin(t))
    u = np.sin(t)[:, None] * np.array([[1.0, 2.0, 2.0]])  # ‖u‖ = 3|sin t|
    m = trial_metrics(_log(t, d, u))
    assert m.total_d == pytest.approx(math.sqrt(math.pi / 2), rel=1e-8)
    assert m.mean_d == pytest.approx(2 / math.pi, rel=1e-8)
    assert m.total_u == pytest.approx(3 * math.sqrt(math.pi / 2), rel=1e-8)
    assert m.max_u == pytest.approx(3.0, rel=1e-8)


def test_object_with_attributes_and_as_dict():
    t = np.linspace(0, 1, 11)
    log = SimpleNamespace(t=t, d=np.zeros(11), tau_cmd=np.ones((11, 7)))
    m = trial_metrics(log)
    assert isinstance(m, TrialMetrics)
    d = m.as_dict()
    assert list(d) == list(METRIC_NAMES)
    assert d["total_d"] == 0.0 and d["mean_u"] == pytest.approx(math.sqrt(7))
    with pytest.raises(Exception):
        m.total_d = 1.0  # frozen


def test_object_with_arrays_mapping():
    class Log:
        def __init__(self):
            t = np.linspace(0, 1, 5)
            self.arrays = {"t": t, "d": t, "tau_cmd": np.zeros((5, 7))}

    assert trial_metrics(Log()).max_d == 1.0


@pytest.mark.parametrize(
    "mutate",
    [
        lambda L: L.update(d=np.array([0.0, np.nan, 0.0])),
        lambda L: L.update(tau_cmd=np.array([[0.0], [np.inf], [0.0]])),
        lambda L: L.update(t=np.array([0.0, 0.0, 1.0])),
        lambda L: L.update(t=np.array([]), d=np.array([]), tau_cmd=np.zeros((0, 7))),
        lambda L: L.update(t=np.array([0.0]), d=np.array([0.0]), tau_cmd=np.zeros((1, 7))),
        lambda L: L.update(d=np.zeros(4)),
        lambda L: L.update(tau_cmd=np.zeros((2, 7))),
        lambda L: L.pop("d"),
    ],
)
def test_invalid_inputs_raise(mutate):
    L = _log(np.array([0.0, 0.5, 1.0]), np.zeros(3), np.zeros((3, 7)))
    mutate(L)
    with pytest.raises(InvalidInputError):
        trial_metrics(L)


def test_metrics_frame_columns():
    t = np.linspace(0, 1, 11)
    log = {"t": t, "d": t, "tau_cmd": np.ones((11, 7)), "meta": {"status": "ok"}}
    df = metrics_frame([("TIDFL", 0, log), ("tac", 0, log)])
    assert list(df["controller"]) == ["tidfl", "tac"]
    assert set(METRIC_NAMES) <= set(df.columns)
    assert (df["status"] == "ok").all() and df["duration"].iloc[0] == pytest.approx(1.0)


# --------------------------------------------------------------------------------------
# added metrics (not in the paper's tables)


def test_added_metrics_leave_out_the_transient_and_read_events_and_conditioning():
    from dqadmittance.analysis.metrics import ADDED_METRICS, added_metrics, campaign_metrics

    t = np.linspace(0.0, 3.0, 3001)
    unorm = np.where(t <= 1.0, 100.0, 2.0 + t)  # a start-up kick, then ‖u‖ = 2 + t
    u = np.column_stack([unorm * 0.6, -unorm * 0.8])
    cm = np.full(t.size, 50.0)
    cmd = np.where(t < 0.5, 60.0, 10.0)  # worse for the first half second
    log = {"t": t, "d": np.zeros_like(t), "tau_cmd": u, "diag_cond_M": cm, "diag_cond_MD": cmd,
           "meta": {"events": {"saturated_steps": 7, "overspeed_steps": 3, "joint_limit_steps": 1, "sensor_events": 0},
                    "saturated_steps": 99}}
    m = added_metrics(log)
    assert set(m) == set(ADDED_METRICS)
    assert m["max_u_late"] == pytest.approx(5.0)
    # over the samples with t > 1 s (the first is t1 = 1.001): ∫_t1^3 (2 + t)² dt = (125 − (2 + t1)³) / 3
    t1 = t[t > 1.0][0]
    assert m["total_u_late"] == pytest.approx(math.sqrt((125.0 - (2.0 + t1) ** 3) / 3.0), rel=1e-6)
    assert (m["saturated_steps"], m["overspeed_steps"], m["joint_limit_steps"]) == (7, 3, 1)  # events win
    assert m["cond_frac_improved"] == pytest.approx(np.mean(t >= 0.5))
    assert m["cond_ratio_median"] == pytest.approx(0.2)
    assert campaign_metrics(log)["max_u"] == pytest.approx(100.0)
    assert added_metrics(log, transient=0.0)["max_u_late"] == pytest.approx(100.0)


def test_added_metrics_fall_back_to_the_safety_summary_and_nan_without_conditioning():
    from dqadmittance.analysis.metrics import added_metrics

    t = np.linspace(0.0, 2.0, 401)
    log = {"t": t, "d": np.zeros_like(t), "tau_cmd": np.ones((t.size, 3)),
           "meta": {"saturated_steps": 4, "safety": {"saturated_steps": 4, "overspeed_steps": 2, "limit_steps": 5}}}
    m = added_metrics(log)
    assert (m["saturated_steps"], m["overspeed_steps"], m["joint_limit_steps"]) == (4, 2, 5)
    assert math.isnan(m["cond_frac_improved"]) and math.isnan(m["cond_ratio_median"])
    assert math.isnan(added_metrics({"t": t, "tau_cmd": np.ones((t.size, 3))})["saturated_steps"])
    short = added_metrics(log, transient=5.0)  # nothing after the transient: NaN, the rest computed
    assert math.isnan(short["max_u_late"]) and math.isnan(short["total_u_late"]) and short["overspeed_steps"] == 2
    with pytest.raises(InvalidInputError):
        added_metrics(log, transient=float("nan"))


def test_long_horizon_error_after_20_s_and_in_the_last_10_s():
    from dqadmittance.analysis.metrics import (
        ADDED_METRICS, LONG_HORIZON_METRICS, added_metrics, campaign_metrics, long_horizon_metrics)

    assert set(LONG_HORIZON_METRICS) <= set(ADDED_METRICS)
    t = np.linspace(0.0, 30.0, 6001)  # Ts = 5 ms
    d = np.where(t <= 20.0, 1.0, 0.1) + 0.01 * t  # a transient level, then a small one rising with t
    log = {"t": t, "d": d, "tau_cmd": np.ones((t.size, 2))}
    m = long_horizon_metrics(log)
    assert set(m) == set(LONG_HORIZON_METRICS)
    late = t > 20.0  # samples 20.005 ... 30: d = 0.1 + 0.01 t
    ta, tb = t[late][0], t[-1]
    f = lambda x: ((0.1 + 0.01 * x) ** 3) / (3 * 0.01)  # noqa: E731 - antiderivative of d²
    assert m["total_d_after_20s"] == pytest.approx(math.sqrt(f(tb) - f(ta)), rel=1e-6)
    assert m["mean_d_after_20s"] == pytest.approx(0.1 + 0.01 * (ta + tb) / 2, rel=1e-9)  # linear: exact
    # the last 10 s are 20 ... 30 s, the sample at 20 s (d = 1.2) included: max d is that sample
    assert m["max_d_last_10s"] == pytest.approx(1.2)
    assert m["mean_d_last_10s"] > m["mean_d_after_20s"]  # the one-step jump at 20 s weighs in
    assert m["mean_d_last_10s"] == pytest.approx(0.1 + 0.01 * 25.0, abs=1.0 * 0.005 / 10 + 1e-9)
    # the whole-trial metrics are the transient's; the added ones say what remains
    whole = campaign_metrics(log)
    # mean over 0 ... 30 s: (∫₀²⁰ (1 + 0.01 t) dt + ∫₂₀³⁰ (0.1 + 0.01 t) dt) / 30 = (22 + 3.5) / 30
    assert whole["mean_d"] == pytest.approx(25.5 / 30, abs=1e-3) and whole["mean_d_after_20s"] == pytest.approx(0.35, abs=1e-4)
    assert whole["total_d_last_10s"] == m["total_d_last_10s"]
    # too short for a window: NaN, the rest computed
    short = {"t": t[t <= 8.0], "d": d[t <= 8.0], "tau_cmd": np.ones((int(np.sum(t <= 8.0)), 2))}
    ms = added_metrics(short)
    assert all(math.isnan(ms[k]) for k in LONG_HORIZON_METRICS) and ms["max_u_late"] == pytest.approx(math.sqrt(2))
    mid = {k: v[t <= 15.0] for k, v in log.items()}  # 15 s: no "after 20 s", a last 10 s (5 ... 15 s)
    mm = long_horizon_metrics(mid)
    assert math.isnan(mm["total_d_after_20s"]) and mm["max_d_last_10s"] == pytest.approx(1.0 + 0.01 * 15.0)
    with pytest.raises(InvalidInputError, match="non-finite"):
        long_horizon_metrics({"t": t, "d": np.where(t > 25, np.nan, d)})


def test_an_indefinite_m_plus_dbar_is_never_an_improvement():
    """A step where M + D̄ is not positive definite counts against cond(M + D̄) < cond(M):
    the core's +inf (with the flag), and the negative ratio logs written before the flag had
    (max/min of σᵢ + âᵢ with one of them negative), which a plain ``<`` counted as improved."""
    from dqadmittance.analysis.metrics import added_metrics, cond_improved, md_indefinite

    cm = np.array([34.0, 34.0, 34.0, 34.0, 34.0, 34.0])
    cmd = np.array([9.0, np.inf, -75.6, np.nan, 0.5, 316.0])  # ok, new indefinite, old indefinite x3, worse
    assert md_indefinite(cmd).tolist() == [False, True, True, True, True, False]
    assert cond_improved(cmd, cm).tolist() == [True, False, False, False, False, False]
    assert int(np.sum(cmd < cm)) == 3  # the plain ``<`` of before counted −75.6 and 0.5 as improvements
    t = np.arange(6) * 0.005
    base = {"t": t, "d": np.zeros(6), "tau_cmd": np.ones((6, 7)), "diag_cond_M": cm}
    flags = np.array([False, True, False, False, False, False])
    new = added_metrics({**base, "diag_cond_MD": np.where(flags, np.inf, 9.0), "diag_md_indefinite": flags})
    assert new["md_indefinite_steps"] == 1 and new["cond_frac_improved"] == pytest.approx(5 / 6)
    old = added_metrics({**base, "diag_cond_MD": cmd})  # a log without the flag: read from the value
    assert old["md_indefinite_steps"] == 4 and old["cond_frac_improved"] == pytest.approx(1 / 6)
    assert old["cond_ratio_median"] == np.inf  # 4 of 6 steps are +inf
    counted = added_metrics({**base, "diag_cond_MD": cmd, "meta": {"events": {"md_indefinite_steps": 4}}})
    assert counted["md_indefinite_steps"] == 4  # the trial's own count wins
    assert math.isnan(added_metrics({**base})["md_indefinite_steps"])  # not TAC
