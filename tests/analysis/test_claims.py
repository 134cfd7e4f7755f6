"""analysis.claims: failure tests against statsmodels, paired statistics against SciPy and hand
formulas, the verdict rule on constructed data, and small / degenerate inputs."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
import pytest
from scipy import stats as st
from statsmodels.stats.contingency_tables import cochrans_q as sm_cochrans_q
from statsmodels.stats.contingency_tables import mcnemar as sm_mcnemar

from dqadmittance.analysis.claims import (
    CLAIMS,
    adjust_p,
    agresti_min_interval,
    cochrans_q,
    complete_pairs,
    evaluate_claims,
    failure_table,
    failure_tests,
    hedges_gz,
    mcnemar_exact,
    paired_comparison,
    paired_long,
)
from dqadmittance.analysis.metrics import METRIC_NAMES
from dqadmittance.errors import InvalidInputError

SCALE = {"tidfl": 2.0, "tpid": 1.0, "tac": 1.0}


def frame(n, *, statuses=None, scale=SCALE, noise=0.05, seed=1, cond=True):
    """Synthetic metrics frame: per pair a common base value times a controller scale times noise."""
    rng = np.random.default_rng(seed)
    statuses = statuses or {}
    rows = []
    for p in range(n):
        base = rng.lognormal(0.0, 0.3)
        for c in ("tidfl", "tpid", "tac"):
            status, reason = statuses.get((c, p), ("ok", ""))
            r = {"id": f"campaign-{c}-{p:03d}", "controller": c, "pair": p, "status": status, "reason": reason}
            for m in METRIC_NAMES:
                r[m] = base * scale[c] * rng.lognormal(0.0, noise) if status == "ok" else math.nan
            if cond:
                r["cond_frac_improved"] = 1.0 if c == "tac" else math.nan
                r["cond_ratio_median"] = 0.5 * rng.lognormal(0, 0.1) if c == "tac" else math.nan
            rows.append(r)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------
# failures


@pytest.mark.parametrize("seed", range(6))
def test_cochrans_q_matches_statsmodels(seed):
    rng = np.random.default_rng(seed)
    x = (rng.random((30, 3)) < [0.1, 0.2, 0.35]).astype(int)
    q, df, p, note = cochrans_q(x)
    ref = sm_cochrans_q(x)
    assert q == pytest.approx(ref.statistic, rel=1e-12)
    assert df == ref.df and note == ""
    assert p == pytest.approx(ref.pvalue, rel=1e-12)


def test_cochrans_q_without_discordant_pairs_is_p_one_with_a_note():
    x = np.zeros((10, 3), dtype=int)
    x[:3] = 1  # concordant failures only
    q, df, p, note = cochrans_q(x)
    assert (q, df, p) == (0.0, 2.0, 1.0) and "discordant" in note
    with pytest.raises(InvalidInputError):
        cochrans_q(np.full((4, 3), 2))


@pytest.mark.parametrize("n10,n01", [(0, 0), (1, 0), (3, 1), (7, 2), (0, 9), (12, 11)])
def test_mcnemar_exact_matches_statsmodels(n10, n01):
    n11, n00 = 2, 20
    a = np.array([1] * n11 + [1] * n10 + [0] * n01 + [0] * n00, bool)
    b = np.array([1] * n11 + [0] * n10 + [1] * n01 + [0] * n00, bool)
    got10, got01, p = mcnemar_exact(a, b)
    ref = sm_mcnemar([[n11, n10], [n01, n00]], exact=True)
    assert (got10, got01) == (n10, n01)
    assert p == pytest.approx(ref.pvalue, rel=1e-12)


def test_agresti_min_interval_by_hand():
    # 0.5 added to each cell: b = 3.5, c = 1.5, n = 34
    diff, lo, hi = agresti_min_interval(2, 3, 1, 26)
    b, c, n = 3.5, 1.5, 34.0
    est = (b - c) / n
    se = math.sqrt((b + c) - (b - c) ** 2 / n) / n
    assert diff == pytest.approx(2 / 32)
    assert lo == pytest.approx(est - 1.959963984540054 * se, rel=1e-12)
    assert hi == pytest.approx(est + 1.959963984540054 * se, rel=1e-12)


def test_failure_table_and_tests_count_outcomes_by_status():
    statuses = {
        ("tac", 1): ("diverged", "state not finite"),
        ("tac", 2): ("safety_stop", "joint 4 speed"),
        ("tac", 3): ("diverged", "state not finite"),
        ("tidfl", 3): ("diverged", "state not finite"),
        ("tpid", 4): ("sensor_fault", "F/T reading implausible"),
        ("tidfl", 5): ("error", "RuntimeError"),
    }
    df = frame(10, statuses=statuses)
    df = df[~((df.controller == "tpid") & (df.pair == 6))]  # a trial never finished
    ft = failure_table(df).set_index("controller")
    assert ft.loc["tac", ["ok", "diverged", "safety_stop", "failures", "sensor_fault"]].tolist() == [7, 2, 1, 3, 0]
    assert ft.loc["tac", "failure_rate"] == pytest.approx(0.3)
    assert "diverged: state not finite ×2" in ft.loc["tac", "reasons"]
    assert "safety_stop: joint 4 speed ×1" in ft.loc["tac", "reasons"]
    assert ft.loc["tpid", "sensor_fault"] == 1 and ft.loc["tpid", "failures"] == 0
    assert ft.loc["tpid", "not_finished"] == 1 and ft.loc["tidfl", "not_finished"] == 1
    tests = failure_tests(df)
    q = tests.iloc[0]
    # pairs 4 (sensor fault), 5 (error), 6 (missing) are left out of the tests and named
    assert q["n_pairs"] == 7
    for p in ("pair 4", "pair 5", "pair 6"):
        assert p in q["note"]
    x = np.zeros((7, 3), int)
    kept = [0, 1, 2, 3, 7, 8, 9]
    for (c, p), (s, _) in statuses.items():
        if s in ("diverged", "safety_stop"):
            x[kept.index(p), ("tidfl", "tpid", "tac").index(c)] = 1
    ref = sm_cochrans_q(x)
    assert q["statistic"] == pytest.approx(ref.statistic) and q["p_value"] == pytest.approx(ref.pvalue)
    pw = tests.iloc[1:].set_index(["a", "b"])
    ref_tt = sm_mcnemar([[1, 0], [2, 4]], exact=True)  # tidfl (rows) vs tac (cols) on the 7 pairs
    assert pw.loc[("tidfl", "tac"), "p_value"] == pytest.approx(ref_tt.pvalue)
    raw = pw["p_value"].tolist()
    assert pw["p_holm"].tolist() == pytest.approx(adjust_p(raw, "holm"))
    assert pw["p_bonferroni"].tolist() == pytest.approx([min(1.0, 3 * p) for p in raw])


def test_complete_pairs_names_what_it_excluded():
    df = frame(6, statuses={("tac", 2): ("diverged", "blew up"), ("tidfl", 4): ("sensor_fault", "F/T")})
    df.loc[(df.controller == "tpid") & (df.pair == 5), "max_u"] = math.nan
    cp, ex = complete_pairs(df, METRIC_NAMES)
    assert sorted(cp["pair"].unique()) == [0, 1, 3]
    assert ex.values.tolist() == [
        [2, "tac", "campaign-tac-002", "diverged", "blew up"],
        [4, "tidfl", "campaign-tidfl-004", "sensor_fault", "F/T"],
        [5, "tpid", "campaign-tpid-005", "ok", "metrics missing: max_u"],
    ]
    _, ex2 = complete_pairs(df[df.pair != 2].drop(columns=["id"]).query("not (controller == 'tac' and pair == 3)"))
    assert ex2.values.tolist()[0] == [3, "tac", "", "not finished", "no record"]


# ------------------------------------------------------------------------------------------
# paired statistics


def test_hedges_gz_against_hand_formula():
    diff = np.array([0.3, -0.1, 0.8, 0.5, 0.2, 0.9, -0.4, 0.6])
    n = diff.size
    dz = diff.mean() / diff.std(ddof=1)
    j = math.gamma((n - 1) / 2) / (math.sqrt((n - 1) / 2) * math.gamma((n - 2) / 2))
    assert hedges_gz(diff) == pytest.approx(dz * j, rel=1e-12)
    # the usual approximation J ≈ 1 − 3 / (4 ν − 1) agrees to O(ν⁻²)
    assert hedges_gz(diff) == pytest.approx(dz * (1 - 3 / (4 * (n - 1) - 1)), rel=2e-3)
    assert math.isnan(hedges_gz(diff[:2])) and math.isnan(hedges_gz(np.ones(5)))


def test_paired_comparison_matches_scipy_and_a_plain_bootstrap():
    rng = np.random.default_rng(3)
    b = rng.lognormal(0, 0.4, 30)
    a = b * rng.lognormal(0.2, 0.1, 30)
    r = paired_comparison(a, b, seed=7, n_boot=4000)
    assert r["p_paired_t"] == pytest.approx(st.ttest_rel(a, b).pvalue, rel=1e-12)
    assert r["p_wilcoxon"] == pytest.approx(st.wilcoxon(a - b).pvalue, rel=1e-12)
    assert r["median_ratio"] == pytest.approx(np.median(a / b))
    # an independent percentile bootstrap of pairs (numpy only); Monte-Carlo error ~ 0.01
    idx = np.random.default_rng(11).integers(0, 30, (20000, 30))
    med = np.median((a / b)[idx], axis=1)
    lo, hi = np.percentile(med, [2.5, 97.5])
    assert r["ratio_ci_low"] == pytest.approx(lo, abs=0.02)
    assert r["ratio_ci_high"] == pytest.approx(hi, abs=0.02)
    g = np.array([hedges_gz((a - b)[i]) for i in idx[:4000]])
    glo, ghi = np.percentile(g, [2.5, 97.5])
    assert r["g_ci_low"] == pytest.approx(glo, abs=0.15) and r["g_ci_high"] == pytest.approx(ghi, abs=0.15)
    assert r["g_ci_low"] < r["hedges_g"] < r["g_ci_high"]
    # the same seed gives the same interval
    assert paired_comparison(a, b, seed=7, n_boot=4000)["ratio_ci_low"] == r["ratio_ci_low"]


def test_paired_long_adjusts_within_each_metric_and_keeps_welch_beside():
    df = frame(12)
    pl = paired_long(df, ["total_d", "max_u"], n_boot=500)
    assert len(pl) == 6
    for m, block in pl.groupby("metric"):
        raw = block["p_paired_t"].tolist()
        assert block["p_paired_t_bonferroni"].tolist() == pytest.approx([min(1.0, 3 * p) for p in raw])
        assert block["p_paired_t_holm"].tolist() == pytest.approx(adjust_p(raw, "holm"))
        w = df.pivot(index="pair", columns="controller", values=m)
        welch = st.ttest_ind(w["tidfl"], w["tpid"], equal_var=False).pvalue
        assert block.iloc[0]["p_welch"] == pytest.approx(welch, rel=1e-10)


# ------------------------------------------------------------------------------------------
# claims and verdicts


def _verdicts(cl):
    return dict(zip(cl["claim"], cl["verdict"], strict=True))


def test_claims_on_data_built_like_the_paper_says():
    # TIDFL 2x the error and control of the others, TPID = TAC: the error claims hold,
    # "TIDFL smaller control signals" reverses, "max‖u‖ TPID ≠ TAC" reverses (equivalent).
    cl = evaluate_claims(frame(30, noise=0.03), n_boot=1000)
    v = _verdicts(cl)
    assert len(cl) == len(CLAIMS)
    for m in ("total_d", "mean_d", "max_d"):
        assert v[f"err_{m}_tidfl>tpid"] == "holds" and v[f"err_{m}_tidfl>tac"] == "holds"
        assert v[f"err_{m}_tpid≈tac"] == "holds"
    assert v["u_total_u_tidfl<tpid"] == "reverses" and v["u_mean_u_tidfl<tac"] == "reverses"
    assert v["u_max_u_tpid≠tac"] == "reverses" and v["u_max_u_tidfl≠tac"] == "holds"
    assert v["u_total_u_tidfl≈tpid"] == "reverses"
    assert v["cond_always_smaller"] == "holds" and v["cond_ratio<1"] == "holds"
    assert v["fail_tac≤tidfl"] == "holds" and v["fail_tac≤tpid"] == "holds"
    row = cl.set_index("claim").loc["err_total_d_tidfl>tpid"]
    assert row["n_pairs"] == 30 and 1.8 < row["effect"] < 2.2 and row["ci_low"] > 1
    assert row["hedges_g"] > 0


def test_equivalence_needs_evidence_not_just_a_large_p():
    # noisy data, no difference: p is large, but the interval is wide -> undecided, not "holds"
    cl = evaluate_claims(frame(10, noise=0.5, scale={"tidfl": 1.0, "tpid": 1.0, "tac": 1.0}), n_boot=1000)
    row = cl.set_index("claim").loc["err_total_d_tpid≈tac"]
    assert row["p_adjusted"] > 0.05
    assert row["ci_high"] > 1.1 or row["ci_low"] < 1 / 1.1
    assert row["verdict"] == "undecided"
    # with a wide margin the same interval counts as equivalent
    wide = evaluate_claims(frame(10, noise=0.5, scale={"tidfl": 1.0, "tpid": 1.0, "tac": 1.0}), n_boot=1000,
                           equivalence_margin=0.99)
    assert wide.set_index("claim").loc["err_total_d_tpid≈tac", "verdict"] == "holds"


def test_failure_claim_reverses_when_tac_fails_much_more_often():
    statuses = {("tac", p): ("diverged", "blew up") for p in range(12)}
    cl = evaluate_claims(frame(30, statuses=statuses), n_boot=500).set_index("claim")
    assert cl.loc["fail_tac≤tidfl", "verdict"] == "reverses"
    assert cl.loc["fail_tac≤tidfl", "effect"] == pytest.approx(12 / 30)
    assert cl.loc["err_total_d_tidfl>tac", "n_pairs"] == 18


def test_a_single_counter_example_reverses_always_smaller():
    df = frame(8)
    df.loc[(df.controller == "tac") & (df.pair == 3), "cond_frac_improved"] = 0.999
    v = _verdicts(evaluate_claims(df, n_boot=500))
    assert v["cond_always_smaller"] == "reverses"


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4, 6])
def test_small_n_is_undecided_without_exceptions_or_warnings(n):
    statuses = {("tac", 1): ("diverged", "x")} if n > 1 else {}
    df = frame(n, statuses=statuses)
    if n == 0:
        df = pd.DataFrame(columns=["id", "controller", "pair", "status", "reason", *METRIC_NAMES])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cl = evaluate_claims(df, n_boot=200)
    assert len(cl) == len(CLAIMS)
    assert set(cl["verdict"]) <= {"holds", "reverses", "undecided"}
    if n - (1 if n > 1 else 0) < 5:
        metric = cl[cl["direction"].isin(["a > b", "a < b", "a ≈ b", "a ≠ b"])]
        assert (metric["verdict"] == "undecided").all()
        assert metric["ci_low"].isna().all()
        assert (metric["note"] != "").all()


def test_degenerate_data_do_not_crash():
    df = frame(8, noise=0.0, scale={"tidfl": 1.0, "tpid": 1.0, "tac": 1.0})  # identical controllers
    for m in METRIC_NAMES:
        df[m] = df.groupby("pair")[m].transform("first")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cl = evaluate_claims(df, n_boot=200)
    eq = cl.set_index("claim").loc["err_total_d_tpid≈tac"]
    assert eq["effect"] == 1.0 and eq["verdict"] == "holds"  # interval [1, 1]: inside the margin
    assert "all differences are 0" in eq["note"]


def test_bad_arguments_are_refused():
    df = frame(6)
    with pytest.raises(InvalidInputError):
        evaluate_claims(df, adjust="sidak")
    with pytest.raises(InvalidInputError):
        evaluate_claims(df, equivalence_margin=0)
    with pytest.raises(InvalidInputError):
        evaluate_claims(df.drop(columns=["pair"]))
    with pytest.raises(InvalidInputError):
        evaluate_claims(pd.concat([df, df.iloc[:1]]))


def test_five_pairs_give_finite_intervals_for_ratio_and_g():
    # a resample repeating one pair has sd = 0; it must not void the g_z interval
    rng = np.random.default_rng(0)
    b = rng.lognormal(0, 0.3, 5)
    a = b * rng.lognormal(0.5, 0.3, 5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = paired_comparison(a, b, n_boot=2000)
    assert r["note"] == ""
    assert r["ratio_ci_low"] < r["median_ratio"] < r["ratio_ci_high"]
    assert math.isfinite(r["g_ci_low"]) and math.isfinite(r["g_ci_high"])


# ------------------------------------------------------------------------------------------
# failures included: the complete-pairs rule cannot hide the controller that fails


def _fi(df, **kw):
    from dqadmittance.analysis.claims import evaluate_claims_failures_included

    return evaluate_claims_failures_included(df, n_boot=500, **kw).set_index("claim")


def test_failures_included_do_not_let_a_failing_controller_look_equivalent():
    # TAC diverges on 5 of 15 pairs where TPID finishes; on the other 10 they are equal
    fails = {("tac", p): ("diverged", "joint speed") for p in (1, 4, 7, 10, 13)}
    df = frame(15, statuses=fails, scale={"tidfl": 2.0, "tpid": 1.0, "tac": 1.0}, noise=0.01)
    cp = evaluate_claims(df, n_boot=500).set_index("claim")
    fi = _fi(df)
    assert set(fi["basis"]) == {"failures included"} and list(fi.index) == [c.claim for c in CLAIMS]
    row = fi.loc["err_total_d_tpid≈tac"]
    assert cp.loc["err_total_d_tpid≈tac", "verdict"] == "holds" and cp.loc["err_total_d_tpid≈tac", "n_pairs"] == 10
    assert row["n_pairs"] == 15 and row["verdict"] != "holds"
    assert row["ci_low"] == 0.0  # resamples with 8+ of TAC's failures: median ratio TPID/TAC = 0
    assert "TAC on 5" in row["note"] and "TPID failed on 0" in row["note"]
    # TIDFL vs TAC: TAC's failures count as TAC's larger error, against the claim's direction
    assert fi.loc["err_total_d_tidfl>tac", "n_pairs"] == 15
    assert fi.loc["err_total_d_tidfl>tac", "effect"] < cp.loc["err_total_d_tidfl>tac", "effect"]
    # the failure claims are the same rows as on the complete-pairs basis (every decided pair)
    for claim in ("fail_tac≤tidfl", "fail_tac≤tpid"):
        for col in ("n_pairs", "effect", "ci_low", "ci_high", "p_adjusted", "verdict"):
            assert fi.loc[claim, col] == cp.loc[claim, col], (claim, col)
    assert fi.loc["fail_tac≤tpid", "n_pairs"] == 15


def test_failures_included_test_is_wilcoxon_with_each_failure_ranked_worst():
    fails = {("tidfl", 2): ("diverged", ""), ("tidfl", 5): ("safety_stop", ""), ("tpid", 5): ("diverged", ""),
             ("tpid", 8): ("diverged", "")}
    df = frame(12, statuses=fails, noise=0.2)
    fi = _fi(df, adjust="none")
    w = df.pivot(index="pair", columns="controller", values="total_d")
    x, y = w["tidfl"].to_numpy(), w["tpid"].to_numpy()
    for big in (1e3, 1e9):  # any value above every finished trial: the same ranks, the same p
        xs, ys = np.where(np.isnan(x), big, x), np.where(np.isnan(y), big, y)
        ref = st.wilcoxon(xs - ys).pvalue  # pair 5 (both failed) is a zero difference: dropped
        assert fi.loc["err_total_d_tidfl>tpid", "p_wilcoxon"] == pytest.approx(ref, rel=1e-12)
    row = fi.loc["err_total_d_tidfl>tpid"]
    assert row["n_pairs"] == 12 and "TIDFL failed on 2, TPID on 2 (both on 1)" in row["note"]
    # the effect: per-pair ratios with TIDFL's failure ∞, TPID's 0, both 1
    r = np.where(np.isnan(x) & np.isnan(y), 1.0, np.where(np.isnan(x), np.inf, np.where(np.isnan(y), 0.0, x / y)))
    with np.errstate(divide="ignore"):  # log 0 = -inf: the median of the extended reals
        assert row["effect"] == pytest.approx(float(np.exp(np.median(np.log(r)))), rel=1e-12)
    # Holm over the metric's three comparisons, as on the complete pairs
    holm = _fi(df).loc[["err_total_d_tidfl>tpid", "err_total_d_tidfl>tac", "err_total_d_tpid≈tac"]]
    raw = fi.loc[holm.index, "p_wilcoxon"].tolist()
    assert holm["p_adjusted"].tolist() == pytest.approx(adjust_p(raw, "holm"))


def test_failures_included_keep_a_pair_a_third_controller_lost_and_judge_every_tac_trial():
    df = frame(10, statuses={("tpid", 3): ("sensor_fault", "ft stuck"), ("tidfl", 6): ("diverged", "")})
    df.loc[(df["controller"] == "tac") & (df["pair"] == 6), "cond_frac_improved"] = 0.97  # a counter-example
    cp = evaluate_claims(df, n_boot=500).set_index("claim")
    fi = _fi(df)
    # TIDFL vs TAC keeps pair 3 (TPID's sensor fault is not theirs); TIDFL vs TPID does not
    assert fi.loc["err_mean_d_tidfl>tac", "n_pairs"] == 10 and fi.loc["err_mean_d_tidfl>tpid", "n_pairs"] == 9
    assert "1 pairs without a decided outcome" in fi.loc["err_mean_d_tidfl>tpid", "note"]
    # the counter-example sits on a pair TIDFL failed: the complete pairs hide it, every TAC trial shows it
    assert cp.loc["cond_always_smaller", "verdict"] == "holds" and cp.loc["cond_always_smaller", "n_pairs"] == 8
    assert fi.loc["cond_always_smaller", "verdict"] == "reverses" and fi.loc["cond_always_smaller", "n_pairs"] == 10
    assert fi.loc["cond_ratio<1", "n_pairs"] == 10 and fi.loc["cond_ratio<1", "verdict"] == "holds"


def test_failures_included_small_and_degenerate_inputs():
    # every TIDFL trial fails: the ratio is ∞ for every pair, the test still ranks them
    df = frame(6, statuses={("tidfl", p): ("diverged", "") for p in range(6)})
    fi = _fi(df)
    row = fi.loc["err_max_d_tidfl>tpid"]
    assert row["effect"] == math.inf and row["ci_low"] == math.inf and row["n_pairs"] == 6
    assert row["verdict"] == ("holds" if row["p_adjusted"] < 0.05 else "undecided")
    assert fi.loc["err_max_d_tidfl>tpid", "p_wilcoxon"] == pytest.approx(st.wilcoxon(np.ones(6)).pvalue)
    # fewer decided pairs than min_pairs: no interval, undecided, said in the note
    few = _fi(frame(3))
    assert (few.loc[[c.claim for c in CLAIMS if c.claim.startswith("err_")], "verdict"] == "undecided").all()
    assert "min_pairs" in few.loc["err_total_d_tidfl>tpid", "note"]
    # a controller that is absent: no data, undecided
    two = _fi(frame(8)[lambda d: d["controller"] != "tidfl"])
    assert two.loc["err_total_d_tidfl>tpid", "verdict"] == "undecided" and two.loc["err_total_d_tidfl>tpid", "n_pairs"] == 0
    assert two.loc["err_total_d_tpid≈tac", "n_pairs"] == 8


# ------------------------------------------------------------------------------------------
# the ablation of D̄ (TAC against TAC without D̄) and an indefinite M + D̄


def _with_ablation(n, *, nodbar_scale=1.3, nodbar_fails=(), tac_fails=(), seed=3):
    """frame(n) with a "tac_nodbar" row per pair: TAC's metrics times ``nodbar_scale`` (a little
    noise), failing on ``nodbar_fails``; TAC failing on ``tac_fails``."""
    df = frame(n, statuses={("tac", p): ("diverged", "speed") for p in tac_fails})
    rng = np.random.default_rng(seed)
    tac = df[df["controller"] == "tac"]
    extra = []
    for _, r in tac.iterrows():
        p = int(r["pair"])
        row = {"id": f"campaign-tac_nodbar-{p:03d}", "controller": "tac_nodbar", "pair": p, "status": "ok", "reason": "",
               "cond_frac_improved": 0.0, "cond_ratio_median": 1.0}
        base = {m: (r[m] if r["status"] == "ok" else 1.0) for m in METRIC_NAMES}
        for m in METRIC_NAMES:
            row[m] = base[m] * nodbar_scale * rng.lognormal(0.0, 0.02)
        if p in nodbar_fails:
            row.update({"status": "diverged", "reason": "speed", **{m: math.nan for m in METRIC_NAMES}})
        extra.append(row)
    return pd.concat([df, pd.DataFrame(extra)], ignore_index=True)


def test_ablation_claims_are_judged_when_both_tacs_are_there_and_leave_the_papers_claims_as_they_were():
    from dqadmittance.analysis.claims import ABLATION_CLAIMS

    paper_only = frame(20)
    four = _with_ablation(20, nodbar_fails=(1, 4, 7, 9, 12, 15, 17, 19))
    assert not any(c.startswith("dbar_") for c in evaluate_claims(paper_only, n_boot=300)["claim"])
    cl = evaluate_claims(four, n_boot=300).set_index("claim")
    assert list(cl.index[-len(ABLATION_CLAIMS):]) == [c.claim for c in ABLATION_CLAIMS]
    # the paper's claims: the same rows, as if the ablation's trials (and its failures) were not there
    ref = evaluate_claims(paper_only, n_boot=300).set_index("claim")
    pd.testing.assert_frame_equal(cl.loc[ref.index], ref)
    # TAC's metrics are 1/1.3 of the ablation's on the 12 pairs both finished: every "D̄ improves" holds
    for c in ABLATION_CLAIMS:
        if c.metric == "failure":
            continue
        assert cl.loc[c.claim, "verdict"] == "holds", c.claim
        assert cl.loc[c.claim, "n_pairs"] == 12 and cl.loc[c.claim, "effect"] == pytest.approx(1 / 1.3, rel=0.05)
        # one comparison per metric: Holm over one test is the raw p
        assert cl.loc[c.claim, "p_adjusted"] == cl.loc[c.claim, "p_wilcoxon"]
    # the ablation fails on 8 of 20 pairs, TAC on none: exact McNemar p = 2 · 0.5^8
    f = cl.loc["dbar_fail_tac<nodbar"]
    assert f["verdict"] == "holds" and f["n_pairs"] == 20 and f["effect"] == pytest.approx(-8 / 20)
    assert f["p_adjusted"] == pytest.approx(2 * 0.5**8) == st.binomtest(0, 8, 0.5).pvalue
    # and with failures included (the ablation its own family there too)
    from dqadmittance.analysis.claims import evaluate_claims_failures_included

    fi = evaluate_claims_failures_included(four, n_boot=300, claims=CLAIMS + ABLATION_CLAIMS).set_index("claim")
    ref_fi = evaluate_claims_failures_included(paper_only, n_boot=300).set_index("claim")
    pd.testing.assert_frame_equal(fi.loc[ref_fi.index], ref_fi)
    assert fi.loc["dbar_total_d_tac<nodbar", "n_pairs"] == 20 and fi.loc["dbar_fail_tac<nodbar", "verdict"] == "holds"


def test_ablation_failure_claim_reverses_when_dbar_fails_more_and_is_undecided_on_a_tie():
    cl = evaluate_claims(_with_ablation(20, tac_fails=(0, 2, 3, 5, 8, 11, 13, 16)), n_boot=300).set_index("claim")
    assert cl.loc["dbar_fail_tac<nodbar", "verdict"] == "reverses"
    even = evaluate_claims(_with_ablation(20, tac_fails=(0, 2), nodbar_fails=(5, 8)), n_boot=300).set_index("claim")
    assert even.loc["dbar_fail_tac<nodbar", "verdict"] == "undecided"  # 2 against 2: no evidence either way
    worse = evaluate_claims(_with_ablation(20, nodbar_scale=0.7), n_boot=300).set_index("claim")
    assert worse.loc["dbar_total_d_tac<nodbar", "verdict"] == "reverses"


def test_an_indefinite_m_plus_dbar_reverses_always_smaller_and_is_named_in_the_note():
    df = frame(10, statuses={("tac", 4): ("diverged", "joint 5 speed")})
    df["md_indefinite_steps"] = np.where(df["controller"] == "tac", 0.0, math.nan)
    # a diverged TAC trial (out of the complete pairs) left the positive-definite set
    df.loc[(df["controller"] == "tac") & (df["pair"] == 4), "md_indefinite_steps"] = 3.0
    row = evaluate_claims(df, n_boot=300).set_index("claim").loc["cond_always_smaller"]
    assert row["verdict"] == "holds" and row["n_pairs"] == 9  # the complete pairs do not have it ...
    assert "not positive definite at some step in 1 of 10 TAC trials" in row["note"]  # ... the note names it
    assert "campaign-tac-004 (diverged, 3 steps)" in row["note"]
    # on a complete pair it reverses the claim, even where the fraction was (wrongly) 1
    df.loc[(df["controller"] == "tac") & (df["pair"] == 6), "md_indefinite_steps"] = 1.0
    row = evaluate_claims(df, n_boot=300).set_index("claim").loc["cond_always_smaller"]
    assert row["verdict"] == "reverses" and "2 of 10 TAC trials (any status; 1 of them in this claim's trials)" in row["note"]


def test_failures_included_judges_a_diverged_tac_trial_on_its_steps_up_to_the_stop():
    """The issue's case: a TAC trial that left the positive-definite set and then diverged. The
    complete pairs leave it out (holds); with the failures included it is judged on its logged
    steps and reverses the claim, and the note gives its real status."""
    from dqadmittance.analysis.claims import evaluate_claims_failures_included

    df = frame(10, statuses={("tac", 4): ("diverged", "joint 5 speed")})
    df["md_indefinite_steps"] = np.where(df["controller"] == "tac", 0.0, math.nan)
    sel = (df["controller"] == "tac") & (df["pair"] == 4)
    df.loc[sel, ["cond_frac_improved", "cond_ratio_median", "md_indefinite_steps"]] = [0.70, 0.27, 3.0]
    cp = evaluate_claims(df, n_boot=300).set_index("claim").loc["cond_always_smaller"]
    fi = evaluate_claims_failures_included(df, n_boot=300).set_index("claim").loc["cond_always_smaller"]
    assert cp["verdict"] == "holds" and cp["n_pairs"] == 9
    assert fi["verdict"] == "reverses" and fi["n_pairs"] == 10 and fi["effect"] == pytest.approx(0.70)
    assert "campaign-tac-004 (diverged, 3 steps)" in fi["note"] and "1 failed TAC trials, judged on their logged steps" in fi["note"]
