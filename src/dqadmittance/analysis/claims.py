"""The paper's claims of Section 5.3, judged on paired data, and the failure statistics.

The three controllers run on the same initial/desired pose pairs with the same plant-noise
seeds, so every comparison here is *paired* (a pair is the unit), beside the paper's unpaired
Welch tests (which :mod:`dqadmittance.analysis.tables` keeps, unchanged).

Failures are outcomes
---------------------
A trial's ``status`` is ``"ok"``, ``"diverged"``, ``"safety_stop"`` (controller failures),
``"sensor_fault"`` (a sensor problem, *not* a controller failure; listed separately) or
``"error"`` / absent (not finished).  :func:`failure_table` counts them per controller with
their reasons; :func:`failure_tests` compares the controllers' failure indicators on the same
pairs: Cochran's Q over all controllers and the exact McNemar test per pair of controllers
(a two-sided binomial test on the discordant pairs), with Holm and Bonferroni adjustment.  These
use the pairs where every controller has a *decided* outcome (ok / diverged / safety_stop);
a pair with a sensor fault or an unfinished trial is left out of the tests and named.

Injected faults are not outcomes
--------------------------------
A trial whose spec scheduled a sensor fault (``campaign.sensor_faults``; the record's
``fault_injected: true``, a ``fault_injected`` column here: :func:`label_fault_injected`) was
corrupted by the bench, not by its controller, whatever its ``status`` says.  Its *pair* is left
out of the whole controller comparison, with every controller's trial on it: the failure counts
(:func:`failure_table`: ``trials`` counts the pairs compared; a ``fault_injected`` column, only
when there are such trials, counts each controller's), the failure tests, the complete pairs,
the paired statistics and the claims.  :func:`fault_injected_table` lists those trials with
their faults and outcome (status and reason).  A frame without the column, or with no trial
labelled, is analysed exactly as before.

Complete pairs
--------------
Every metric statistic (the paper's tables and the paired analysis) uses the *complete pairs*:
the pairs where every controller finished ``"ok"`` with finite metrics
(:func:`complete_pairs`, which also lists what it excluded and why).

Paired statistics (:func:`paired_long`)
---------------------------------------
For each metric and comparison ``(a, b)`` on the complete pairs, with per-pair differences
``a − b`` and ratios ``a / b``:

* paired t-test (:func:`scipy.stats.ttest_rel`) and Wilcoxon signed-rank test
  (:func:`scipy.stats.wilcoxon`, two-sided, zeros dropped ("wilcox"), exact for small n
  without ties);
* the median of the per-pair ratios with a seeded 95 % bootstrap percentile interval
  (:func:`scipy.stats.bootstrap`, resampling pairs);
* Hedges' ``g_z``: the standardised mean of the *differences*, ``d_z = mean(diff) / sd(diff)``
  (``ddof = 1``) times the exact small-sample correction ``J(ν) = Γ(ν/2) / (√(ν/2) Γ((ν−1)/2))``,
  ``ν = n − 1``; with its bootstrap percentile interval (same resamples of pairs);
* Holm and Bonferroni adjustment over the three comparisons of each metric (the paper's
  family, K = 3), for both tests.

Verdict rule of :func:`evaluate_claims`
---------------------------------------
Each claim has a direction.  ``p`` is the adjusted p-value of the claim's test (``test``
column: Wilcoxon signed-rank by default for metric claims, exact McNemar for failure claims),
``[lo, hi]`` the 95 % bootstrap interval of the median per-pair ratio ``a / b`` and ``m`` the
equivalence margin (``equivalence_margin``, default 0.10, i.e. the ratio interval
``[1/(1+m), 1+m]``):

* ``"a > b"``: holds if ``p < alpha`` and ``lo > 1``; reverses if ``p < alpha`` and ``hi < 1``;
  otherwise undecided.  ``"a < b"`` mirrors it.
* ``"a ≠ b"``: holds if ``p < alpha`` and the interval excludes 1; reverses if the interval lies
  inside the equivalence margin (the difference is shown to be negligible); otherwise
  undecided.
* ``"a ≈ b"`` (the paper's "statistically equivalent"): a non-significant test is *absence of
  evidence*, so it is not enough.  Holds if the interval lies inside the equivalence margin;
  reverses if ``p < alpha`` and the interval lies entirely outside the margin (a difference
  larger than the margin is shown); otherwise undecided.
* one-sample ``"< 1"`` (TAC's conditioning ratio ``cond(M + D̄) / cond(M)``, per trial the median
  over steps): tests on ``log(ratio)`` against 0; holds if ``p < alpha`` and the interval of the
  median ratio lies below 1, reverses if significant and above 1, otherwise undecided.
* ``"= 1"`` (the fraction of steps with ``cond(M + D̄) < cond(M)``, the paper's "always
  smaller"): a deterministic claim about every step; holds if the fraction is 1 in every
  complete-pair TAC trial (and there are at least ``min_pairs``), reverses if any trial has a
  fraction below 1 (a counter-example counts however few the trials).
* failure claims ``"a ≤ b"`` (``a`` fails no more often than ``b``; effect = failure rate of
  ``a`` − failure rate of ``b`` on the decided pairs, interval: Agresti–Min (2005) Wald interval
  for matched proportions, 0.5 added to each cell): reverses if ``p < alpha`` and ``a`` fails
  more often; holds if the interval's upper end is ≤ ``failure_margin`` (default 0.10, a
  non-inferiority margin on the rate difference); otherwise undecided.
* failure claims ``"a < b"`` (``a`` fails *less* often than ``b``): holds if ``p < alpha`` and
  ``a`` fails less often; reverses if ``p < alpha`` and ``a`` fails more often; otherwise
  undecided (a non-significant difference is no evidence either way).

The ablation of D̄ (:data:`ABLATION_CLAIMS`, not the paper's)
-------------------------------------------------------------
Where the frame has both ``"tac"`` and ``"tac_nodbar"`` (TAC without D̄), the claims "D̄
improves the error / the control signal / failures" are judged by the same rules, as their
own family: on the pairs where *those two* finished ``"ok"`` (their complete pairs, whatever
the paper's other controllers did), one comparison per metric (so no multiplicity adjustment
within a metric: Holm over one test is the raw p), the exact McNemar test on their decided
pairs.  The paper's claims are judged without the ablation's trials, exactly as without them.

The conditioning claim "= 1" also reverses where a TAC trial of its basis had M + D̄ not
positive definite at some step (``md_indefinite_steps > 0``, an indefinite step is never an
improvement: :func:`dqadmittance.analysis.metrics.cond_improved`); its note counts such TAC
trials over *every* TAC trial of the frame, any status, with their ids (they are listed in the
report), so a diverged trial that left the positive-definite set is named even where the
complete-pairs rule leaves it out of the verdict.

With fewer than ``min_pairs`` (default 5) complete pairs a claim's interval is NaN, its verdict
``"undecided"`` and its ``note`` says why; the p-values are still reported where they exist.

Failures included (:func:`evaluate_claims_failures_included`)
-------------------------------------------------------------
The complete-pairs rule leaves out every pair where some controller failed, so a controller
that fails where the others do not is judged only on the pairs it survives.  Beside it, every
claim is also judged with the failures in: a metric claim on every pair where both of its
controllers have a decided outcome, a failed trial ranked worst (Wilcoxon signed-rank on the
differences with each failure above every finished trial; effect the median per-pair ratio
with a failure as ratio ∞ or 0, bounds possibly infinite), the conditioning claims on every
TAC trial with a decided outcome (a failed one on its logged steps up to the stop), the failure
claims as they are.  Same verdict rule.
Nothing here raises for small or degenerate data, and no warning leaks out: warnings of the
underlying routines are caught and written into ``note``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import special
from scipy import stats as _st

from ..errors import InvalidInputError

__all__ = [
    "CONTROLLERS",
    "COMPARISONS",
    "FAILURE_STATUSES",
    "OK_STATUS",
    "SEPARATE_STATUSES",
    "Claim",
    "CLAIMS",
    "ABLATION",
    "ABLATION_CLAIMS",
    "adjust_p",
    "agresti_min_interval",
    "cochrans_q",
    "complete_pairs",
    "evaluate_claims",
    "evaluate_claims_failures_included",
    "BASIS_COMPLETE",
    "BASIS_FAILURES",
    "FAULT_INJECTED",
    "describe_faults",
    "failure_table",
    "failure_tests",
    "fault_injected_pairs",
    "fault_injected_table",
    "label_fault_injected",
    "md_indefinite_steps",
    "md_indefinite_table",
    "hedges_gz",
    "mcnemar_exact",
    "paired_comparison",
    "paired_long",
]

CONTROLLERS: tuple[str, ...] = ("tidfl", "tpid", "tac")
COMPARISONS: tuple[tuple[str, str], ...] = (("tidfl", "tpid"), ("tidfl", "tac"), ("tpid", "tac"))
OK_STATUS = "ok"
#: Controller failures (counted against the controller).
FAILURE_STATUSES: tuple[str, ...] = ("diverged", "safety_stop")
#: Listed separately, never a controller failure.
SEPARATE_STATUSES: tuple[str, ...] = ("sensor_fault",)
_DECIDED = (OK_STATUS, *FAILURE_STATUSES)
_LABEL = {"tidfl": "TIDFL", "tpid": "TPID", "tac": "TAC", "tac_nodbar": "TAC w/o D̄"}
#: the ablation of D̄: TAC against TAC without D̄ (:data:`ABLATION_CLAIMS`)
ABLATION: tuple[str, str] = ("tac", "tac_nodbar")
#: The column (and record key) that marks a trial with faults injected by the bench.
FAULT_INJECTED = "fault_injected"
_FT = ("fx", "fy", "fz", "mx", "my", "mz")


def _lab(c: str) -> str:
    return _LABEL.get(c, str(c).upper())


# ------------------------------------------------------------------------------------------
# input


def _frame(df: pd.DataFrame) -> pd.DataFrame:
    if not isinstance(df, pd.DataFrame):
        raise InvalidInputError(f"df must be a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in ("controller", "pair") if c not in df.columns]
    if missing:
        raise InvalidInputError(f"metrics frame lacks columns {missing}; has {list(df.columns)}")
    out = df.copy()
    out["controller"] = out["controller"].astype(str).str.lower()
    if "status" not in out.columns:
        out["status"] = OK_STATUS
    out["status"] = out["status"].fillna("error").astype(str)
    if "reason" not in out.columns:
        out["reason"] = ""
    out["reason"] = out["reason"].fillna("").astype(str)
    if out["pair"].isna().any():
        raise InvalidInputError("metrics frame has rows without a pair index")
    if FAULT_INJECTED in out.columns:
        out[FAULT_INJECTED] = [_flag(v) for v in out[FAULT_INJECTED]]
    dup = out.duplicated(["controller", "pair"], keep=False)
    if dup.any():
        d = out.loc[dup, ["controller", "pair"]].drop_duplicates().values.tolist()
        raise InvalidInputError(f"more than one trial per (controller, pair): {d[:5]}")
    return out


def _flag(v: Any) -> bool:
    """A ``fault_injected`` cell as a bool (NaN / missing: False; ``"true"`` from a CSV: True)."""
    if isinstance(v, str):
        return v.strip().lower() == "true"
    try:
        return bool(v) and v == v
    except (TypeError, ValueError):
        return False


def _controllers(df: pd.DataFrame, controllers: Sequence[str] | None) -> tuple[str, ...]:
    if controllers is not None:
        return tuple(str(c).lower() for c in controllers)
    present = list(dict.fromkeys(df["controller"]))
    known = [c for c in CONTROLLERS if c in present]
    return tuple(known + sorted(c for c in present if c not in CONTROLLERS))


# ------------------------------------------------------------------------------------------
# injected faults: out of the comparison


def describe_faults(faults: Any) -> str:
    """Sensor faults (``SensorFault`` dicts) as text, e.g. ``"ft_bias_step fz +20 N from 0.5 s
    to the end"``; a string is returned as it is."""
    if isinstance(faults, str):
        return faults
    if not isinstance(faults, (list, tuple)):
        return ""
    out = []
    for f in faults:
        if not isinstance(f, dict):
            out.append(str(f))
            continue
        kind, ch, mag = str(f.get("kind", "?")), f.get("channel"), float(f.get("magnitude") or 0.0)
        if kind.startswith("ft_"):
            where = "all F/T channels" if ch is None else _FT[int(ch)]
            unit = "N or N m" if ch is None else ("N" if int(ch) < 3 else "N m")
        else:
            where = "all joints" if ch is None else f"joint {int(ch) + 1}"
            unit = "rad"
        d = f.get("duration")
        out.append(f"{kind} {where}" + (f" {mag:+g} {unit}" if mag else "") + f" from {float(f.get('time', 0.0)):g} s "
                   + ("to the end" if d is None else f"for {float(d):g} s"))
    return "; ".join(out)


def label_fault_injected(df: pd.DataFrame, records: Sequence[dict]) -> pd.DataFrame:
    """The metrics frame with the label of the records (by ``id``): columns ``fault_injected``
    (bool) and ``sensor_faults`` (:func:`describe_faults`), added only when some record has
    ``fault_injected: true`` (otherwise ``df`` itself: a campaign without faults is unchanged)."""
    labelled = {r.get("id"): r for r in records if isinstance(r, dict) and r.get(FAULT_INJECTED) is True}
    if not labelled or "id" not in df.columns:
        return df
    out = df.copy()
    out[FAULT_INJECTED] = [i in labelled for i in out["id"]]
    out["sensor_faults"] = [describe_faults(labelled[i].get("sensor_faults")) if i in labelled else "" for i in out["id"]]
    return out


def fault_injected_pairs(df: pd.DataFrame) -> list[int]:
    """The pairs with at least one trial labelled ``fault_injected`` (left out of the comparison)."""
    d = _frame(df)
    if FAULT_INJECTED not in d.columns:
        return []
    return sorted(set(int(p) for p in d.loc[d[FAULT_INJECTED], "pair"]))


def _comparison(d: pd.DataFrame) -> pd.DataFrame:
    """``d`` (a :func:`_frame`) without the pairs that have an injected fault."""
    if FAULT_INJECTED not in d.columns or not d[FAULT_INJECTED].any():
        return d
    bad = set(d.loc[d[FAULT_INJECTED], "pair"])
    return d[~d["pair"].isin(bad)]


def fault_injected_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per trial with injected faults: ``trial, controller, pair, faults, outcome``
    (its status: what happened, not a controller outcome) and ``reason``; empty without such
    trials."""
    cols = ["trial", "controller", "pair", "faults", "outcome", "reason"]
    d = _frame(df)
    if FAULT_INJECTED not in d.columns:
        return pd.DataFrame(columns=cols)
    rows = [{"trial": str(r["id"]) if pd.notna(r.get("id")) else "", "controller": r["controller"], "pair": int(r["pair"]),
             "faults": str(r["sensor_faults"]) if pd.notna(r.get("sensor_faults")) else "",
             "outcome": r["status"], "reason": r["reason"]} for _, r in d[d[FAULT_INJECTED]].iterrows()]
    rows.sort(key=lambda r: (r["pair"], _order_key(r["controller"])))
    return pd.DataFrame(rows, columns=cols)


def _order_key(c: str) -> int:
    return CONTROLLERS.index(c) if c in CONTROLLERS else len(CONTROLLERS)


# ------------------------------------------------------------------------------------------
# failures


def failure_table(df: pd.DataFrame, *, controllers: Sequence[str] | None = None, pairs: Sequence[int] | None = None) -> pd.DataFrame:
    """Per controller: trials, ok, diverged, safety_stop, failures (diverged + safety_stop),
    failure rate (of the decided trials), sensor_fault, not finished (``"error"`` or missing
    for a pair that another controller has) and the reasons with their counts.

    Args:
        df: the campaign's metrics frame (``controller``, ``pair``, ``status``, ``reason``).
        controllers: the controllers, in order (default: tidfl, tpid, tac as present).
        pairs: the expected pairs (default: every pair in ``df``); a missing trial counts as
            not finished.

    The pairs with an injected fault are left out (module docstring); where there are any, a
    last column ``fault_injected`` counts each controller's trials with injected faults.
    Where the frame has an ``outcome`` column (:mod:`dqadmittance.sim.outcome`), ``limits_violated``
    counts the controller's ``ok`` trials that exceeded a stated limit (torque-saturation share,
    joint-limit or overspeed periods) and ``limits`` names the limits with their counts: a label
    beside the failures, which it does not change (an ``ok`` trial beyond a limit is no failure
    in the paper's counting; a real arm's reflex would have stopped it).
    """
    full = _frame(df)
    ctrls = _controllers(full, controllers)
    injected = set(fault_injected_pairs(full))
    d = _comparison(full)
    all_pairs = sorted(set(int(p) for p in (full["pair"] if pairs is None else pairs)) - injected)
    rows = []
    for c in ctrls:
        g = d[d["controller"] == c]
        st = g["status"]
        n_fail = int(st.isin(FAILURE_STATUSES).sum())
        decided = int(st.isin(_DECIDED).sum())
        present = set(int(p) for p in g["pair"])
        missing = len([p for p in all_pairs if p not in present])
        unfinished = int((~st.isin((*_DECIDED, *SEPARATE_STATUSES))).sum()) + missing
        reasons = []
        for status in (*FAILURE_STATUSES, *SEPARATE_STATUSES):
            sub = g[g["status"] == status]
            for reason, cnt in sub["reason"].replace("", "(no reason given)").value_counts().sort_index().items():
                reasons.append(f"{status}: {reason} ×{int(cnt)}")
        rows.append(
            {
                "controller": c,
                "trials": len(all_pairs),
                "ok": int((st == OK_STATUS).sum()),
                "diverged": int((st == "diverged").sum()),
                "safety_stop": int((st == "safety_stop").sum()),
                "failures": n_fail,
                "failure_rate": n_fail / decided if decided else math.nan,
                "sensor_fault": int((st == "sensor_fault").sum()),
                "not_finished": unfinished,
                "reasons": "; ".join(reasons),
            }
        )
        if injected:
            rows[-1]["fault_injected"] = int(((full["controller"] == c) & full[FAULT_INJECTED]).sum())
        if "outcome" in g.columns and g["outcome"].notna().any():  # sim.outcome: ok trials beyond a stated limit
            over = g[(st == OK_STATUS) & (g["outcome"] == "limits_violated")]
            rows[-1]["limits_violated"] = len(over)
            names = [part.split(":")[0] for v in over.get("limits", pd.Series(dtype=str)).fillna("") for part in str(v).split("; ") if part]
            rows[-1]["limits"] = "; ".join(f"{n} ×{names.count(n)}" for n in sorted(set(names)))
    return pd.DataFrame(rows)


def _failure_matrix(df: pd.DataFrame, ctrls: tuple[str, ...]) -> tuple[pd.DataFrame, list[str]]:
    """pair × controller 0/1 failure matrix on the decided pairs, and notes on the pairs left out."""
    wide = df.pivot(index="pair", columns="controller", values="status").reindex(columns=list(ctrls))
    notes = []
    keep = []
    for pair, row in wide.iterrows():
        bad = [f"{_lab(c)} {'not finished' if pd.isna(s) else s}" for c, s in row.items() if pd.isna(s) or s not in _DECIDED]
        if bad:
            notes.append(f"pair {pair}: {', '.join(bad)}")
        else:
            keep.append(pair)
    x = wide.loc[keep].isin(FAILURE_STATUSES).astype(int)
    return x, notes


def cochrans_q(x: np.ndarray) -> tuple[float, float, float, str]:
    """Cochran's Q test of ``k`` matched binary outcomes (rows = blocks, columns = treatments).

    ``Q = (k−1) (k Σ_j C_j² − N²) / (k N − Σ_i R_i²)`` (C_j column sums, R_i row sums,
    N = total), referred to χ²(k − 1) (:func:`scipy.stats.chi2.sf`).  Where no row is
    discordant (the denominator is 0) the permutation distribution is a point mass: returns
    ``Q = 0, p = 1`` and says so in the note (statsmodels returns NaN there).

    Returns:
        ``(Q, df, p, note)``.
    """
    a = np.asarray(x, dtype=float)
    if a.ndim != 2 or a.shape[1] < 2:
        raise InvalidInputError(f"cochrans_q needs a (blocks, k >= 2) array, got shape {a.shape}")
    if not np.all((a == 0) | (a == 1)):
        raise InvalidInputError("cochrans_q needs 0/1 outcomes")
    k = a.shape[1]
    col, row = a.sum(axis=0), a.sum(axis=1)
    n_tot = a.sum()
    denom = k * n_tot - np.sum(row**2)
    if denom == 0:
        return 0.0, float(k - 1), 1.0, "no pair has discordant outcomes (Q is 0/0); p = 1"
    q = (k - 1) * (k * np.sum(col**2) - n_tot**2) / denom
    return float(q), float(k - 1), float(_st.chi2.sf(q, k - 1)), ""


def mcnemar_exact(a_fail: np.ndarray, b_fail: np.ndarray) -> tuple[int, int, float]:
    """Exact McNemar test: a two-sided binomial test of the discordant pairs.

    Returns ``(n10, n01, p)`` with ``n10`` pairs where only ``a`` failed, ``n01`` where only
    ``b`` failed and ``p`` from :func:`scipy.stats.binomtest(n10, n10 + n01, 0.5)`` (``p = 1``
    with no discordant pair, as statsmodels' ``mcnemar(exact=True)``).
    """
    a = np.asarray(a_fail, dtype=bool)
    b = np.asarray(b_fail, dtype=bool)
    if a.shape != b.shape or a.ndim != 1:
        raise InvalidInputError(f"mcnemar_exact needs two 1-D outcome vectors of equal length, got {a.shape} and {b.shape}")
    n10, n01 = int(np.sum(a & ~b)), int(np.sum(~a & b))
    if n10 + n01 == 0:
        return n10, n01, 1.0
    return n10, n01, float(_st.binomtest(n10, n10 + n01, 0.5).pvalue)


def agresti_min_interval(n11: int, n10: int, n01: int, n00: int, *, confidence: float = 0.95) -> tuple[float, float, float]:
    """Difference of matched proportions ``p(a) − p(b) = (n10 − n01) / n`` and the
    Agresti–Min (2005) interval: the Wald interval after adding 0.5 to each of the four cells.

    Returns ``(difference, low, high)`` (the bounds clipped to [−1, 1]); NaNs for ``n = 0``.
    """
    n = n11 + n10 + n01 + n00
    if n == 0:
        return math.nan, math.nan, math.nan
    diff = (n10 - n01) / n
    b, c, m = n10 + 0.5, n01 + 0.5, n + 2.0
    est = (b - c) / m
    se = math.sqrt(((b + c) - (b - c) ** 2 / m)) / m
    z = float(_st.norm.isf((1 - confidence) / 2))
    return diff, max(-1.0, est - z * se), min(1.0, est + z * se)


def adjust_p(p: Sequence[float], method: str) -> list[float]:
    """R's ``p.adjust`` (``"holm"``, ``"bonferroni"``, ``"none"``); NaNs are left out of the
    family and stay NaN."""
    from .stats import _p_adjust

    if method not in ("holm", "bonferroni", "none"):
        raise InvalidInputError(f"adjust must be 'holm', 'bonferroni' or 'none', got {method!r}")
    arr = np.asarray(p, dtype=float)
    out = np.full(arr.shape, math.nan)
    ok = np.isfinite(arr)
    if ok.any():
        out[ok] = _p_adjust(arr[ok].tolist(), method)
    return out.tolist()


def failure_tests(df: pd.DataFrame, *, controllers: Sequence[str] | None = None) -> pd.DataFrame:
    """Cochran's Q over all controllers and exact McNemar per pair of controllers on the
    failure indicators of the decided pairs, with Holm and Bonferroni adjustment of the
    pairwise p-values.

    Columns: ``test, a, b, n_pairs, n_a_only, n_b_only, rate_a, rate_b, difference, ci_low,
    ci_high, statistic, df, p_value, p_holm, p_bonferroni, note`` (Cochran's row has
    ``a = "all"``).  The pairs left out (a sensor fault or an unfinished trial) are named in
    the Cochran row's note; the pairs with an injected fault are left out before (module
    docstring) and named there too.
    """
    d = _frame(df)
    ctrls = _controllers(d, controllers)
    injected = fault_injected_pairs(d)
    d = _comparison(d)
    x, left_out = _failure_matrix(d, ctrls)
    n = len(x)
    rows = []
    q, qdf, qp, qnote = (math.nan, float(len(ctrls) - 1), math.nan, "")
    if n == 0:
        qnote = "no pair with a decided outcome for every controller"
    else:
        q, qdf, qp, qnote = cochrans_q(x.to_numpy())
    notes = [s for s in (qnote, ("pairs left out: " + "; ".join(left_out)) if left_out else "",
                         ("pairs with injected faults left out (not controller failures): " + ", ".join(map(str, injected)))
                         if injected else "") if s]
    rows.append(
        {"test": "Cochran's Q", "a": "all", "b": "", "n_pairs": n, "n_a_only": math.nan, "n_b_only": math.nan,
         "rate_a": math.nan, "rate_b": math.nan, "difference": math.nan, "ci_low": math.nan, "ci_high": math.nan,
         "statistic": q, "df": qdf, "p_value": qp, "p_holm": qp, "p_bonferroni": qp, "note": "; ".join(notes)}
    )
    pw = []
    for i in range(len(ctrls)):
        for j in range(i + 1, len(ctrls)):
            a, b = ctrls[i], ctrls[j]
            if n == 0:
                pw.append({"test": "McNemar (exact)", "a": a, "b": b, "n_pairs": 0, "n_a_only": 0, "n_b_only": 0,
                           "rate_a": math.nan, "rate_b": math.nan, "difference": math.nan, "ci_low": math.nan,
                           "ci_high": math.nan, "statistic": math.nan, "df": math.nan, "p_value": math.nan,
                           "note": "no decided pairs"})
                continue
            fa, fb = x[a].to_numpy(bool), x[b].to_numpy(bool)
            n10, n01, p = mcnemar_exact(fa, fb)
            n11, n00 = int(np.sum(fa & fb)), int(np.sum(~fa & ~fb))
            diff, lo, hi = agresti_min_interval(n11, n10, n01, n00)
            pw.append({"test": "McNemar (exact)", "a": a, "b": b, "n_pairs": n, "n_a_only": n10, "n_b_only": n01,
                       "rate_a": float(fa.mean()), "rate_b": float(fb.mean()), "difference": diff, "ci_low": lo,
                       "ci_high": hi, "statistic": float(min(n10, n01)), "df": math.nan, "p_value": p,
                       "note": "" if n10 + n01 else "no discordant pair; p = 1"})
    ps = [r["p_value"] for r in pw]
    for r, ph, pb in zip(pw, adjust_p(ps, "holm"), adjust_p(ps, "bonferroni"), strict=True):
        r["p_holm"], r["p_bonferroni"] = ph, pb
    rows += pw
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------
# complete pairs


def complete_pairs(
    df: pd.DataFrame, metrics: Sequence[str] = (), *, controllers: Sequence[str] | None = None
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The rows of the pairs where every controller finished ``"ok"`` with finite ``metrics``,
    and a table of what was excluded: one row per (pair, controller) that made its pair
    incomplete, with its trial ``id`` (if ``df`` has one), ``status`` and ``reason`` (``"not finished"`` for a missing trial,
    ``"metrics missing"`` for an ok trial with a non-finite metric).  The pairs with an injected
    fault are in neither (module docstring: :func:`fault_injected_table` lists them)."""
    d = _frame(df)
    ctrls = _controllers(d, controllers)
    d = _comparison(d)
    d = d[d["controller"].isin(ctrls)]
    metrics = [m for m in metrics if m in d.columns]
    excluded = []
    keep = []
    for pair in sorted(set(int(p) for p in d["pair"])):
        g = d[d["pair"] == pair].set_index("controller")
        bad = []
        for c in ctrls:
            if c not in g.index:
                bad.append({"pair": pair, "controller": c, "id": "", "status": "not finished", "reason": "no record"})
                continue
            r = g.loc[c]
            tid = str(r["id"]) if "id" in g.columns and pd.notna(r["id"]) else ""
            if r["status"] != OK_STATUS:
                bad.append({"pair": pair, "controller": c, "id": tid, "status": r["status"], "reason": r["reason"]})
            elif metrics and not np.all(np.isfinite(pd.to_numeric(r[metrics], errors="coerce").to_numpy(float))):
                nf = [m for m in metrics if not np.isfinite(float(pd.to_numeric(r[m], errors="coerce")))]
                bad.append({"pair": pair, "controller": c, "id": tid, "status": "ok", "reason": f"metrics missing: {', '.join(nf)}"})
        if bad:
            excluded += bad
        else:
            keep.append(pair)
    ex = pd.DataFrame(excluded, columns=["pair", "controller", "id", "status", "reason"])
    return d[d["pair"].isin(keep)].reset_index(drop=True), ex


# ------------------------------------------------------------------------------------------
# paired statistics


def hedges_gz(diff: np.ndarray) -> float:
    """Hedges' ``g_z`` of paired differences: ``mean / sd (ddof = 1)`` times
    ``J(n − 1) = Γ((n−1)/2) / (√((n−1)/2) Γ((n−2)/2))``.  NaN if ``n < 3`` or ``sd = 0``."""
    x = np.asarray(diff, dtype=float)
    n = x.size
    if n < 3:
        return math.nan
    sd = float(np.std(x, ddof=1))
    if not sd > 0:
        return math.nan
    nu = n - 1.0
    j = math.exp(special.gammaln(nu / 2) - special.gammaln((nu - 1) / 2)) / math.sqrt(nu / 2)
    return float(np.mean(x) / sd * j)


def _gz_vec(diff: np.ndarray, axis: int = -1) -> np.ndarray:
    """g_z of each bootstrap resample.  A resample that repeats one pair has sd = 0: its g_z is
    the limit ±inf (0 for a zero difference), so the percentiles stay defined (a NaN would
    void the whole interval); such resamples are rare (n · n⁻ⁿ of them)."""
    n = diff.shape[axis]
    nu = n - 1.0
    j = math.exp(special.gammaln(nu / 2) - special.gammaln((nu - 1) / 2)) / math.sqrt(nu / 2)
    sd = np.std(diff, ddof=1, axis=axis)
    mean = np.mean(diff, axis=axis)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = mean / np.where(sd > 0, sd, 1.0) * j
    return np.where(sd > 0, g, np.where(mean == 0, 0.0, np.copysign(np.inf, mean)))


@dataclass
class _Caught:
    notes: list[str]

    def run(self, fn, *args, **kwargs):
        with warnings.catch_warnings(record=True) as ws:
            warnings.simplefilter("always")
            try:
                out = fn(*args, **kwargs)
            except (ValueError, ZeroDivisionError, FloatingPointError) as exc:
                self.notes.append(f"{getattr(fn, '__name__', 'test')}: {exc}")
                out = None
        for w in ws:
            msg = str(w.message).split("\n")[0]
            if msg not in self.notes:
                self.notes.append(msg)
        return out


def _boot_ci(
    data: tuple[np.ndarray, ...], statistic, *, n_boot: int, seed: int, caught: _Caught, infinite_ok: bool = False
) -> tuple[float, float]:
    # infinite_ok: the statistic may be ±inf on a few resamples (g_z); only the bootstrap's
    # standard error (unused) is then undefined, so its "invalid value" warning is not news.
    with np.errstate(invalid="ignore" if infinite_ok else "warn"):
        res = caught.run(
            _st.bootstrap, data, statistic, n_resamples=n_boot, paired=len(data) > 1, vectorized=True,
            method="percentile", confidence_level=0.95, rng=np.random.default_rng(seed),
        )
    if res is None:
        return math.nan, math.nan
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return math.nan, math.nan
    return lo, hi


def paired_comparison(
    a: np.ndarray, b: np.ndarray, *, seed: int = 0, n_boot: int = 2000, min_pairs: int = 5
) -> dict:
    """Paired statistics of two matched samples (see the module docstring).

    Returns a dict: ``n_pairs, mean_a, mean_b, mean_diff, t, p_paired_t, w, p_wilcoxon,
    median_ratio, ratio_ci_low, ratio_ci_high, hedges_g, g_ci_low, g_ci_high, note``.
    Never raises for small or degenerate data; NaN where a quantity is undefined, with a note.
    """
    x = np.asarray(a, dtype=float)
    y = np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise InvalidInputError(f"paired samples must be 1-D of equal length, got {x.shape} and {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise InvalidInputError("paired samples must be finite")
    n = x.size
    notes: list[str] = []
    caught = _Caught(notes)
    diff = x - y
    out = {"n_pairs": n, "mean_a": float(np.mean(x)) if n else math.nan, "mean_b": float(np.mean(y)) if n else math.nan,
           "mean_diff": float(np.mean(diff)) if n else math.nan, "t": math.nan, "p_paired_t": math.nan,
           "w": math.nan, "p_wilcoxon": math.nan, "median_ratio": math.nan, "ratio_ci_low": math.nan,
           "ratio_ci_high": math.nan, "hedges_g": math.nan, "g_ci_low": math.nan, "g_ci_high": math.nan}
    if n < 2:
        out["note"] = f"{n} complete pairs: no paired statistics"
        return out
    sd = float(np.std(diff, ddof=1))
    if sd > 0:
        r = caught.run(_st.ttest_rel, x, y)
        if r is not None:
            out["t"], out["p_paired_t"] = float(r.statistic), float(r.pvalue)
    else:
        notes.append("paired t undefined: the differences are constant")
    if np.any(diff != 0):
        r = caught.run(_st.wilcoxon, diff)
        if r is not None:
            out["w"], out["p_wilcoxon"] = float(r.statistic), float(r.pvalue)
    else:
        notes.append("Wilcoxon undefined: all differences are 0")
    pos = np.all(y > 0) and np.all(x > 0)
    if pos:
        ratio = x / y
        out["median_ratio"] = float(np.median(ratio))
    else:
        notes.append("ratio a/b undefined: a value is not positive")
    out["hedges_g"] = hedges_gz(diff)
    if n < min_pairs:
        notes.append(f"{n} complete pairs < min_pairs = {min_pairs}: no confidence interval")
    else:
        if pos:
            out["ratio_ci_low"], out["ratio_ci_high"] = _boot_ci(
                (ratio,), lambda r, axis=-1: np.median(r, axis=axis), n_boot=n_boot, seed=seed, caught=caught)
        if math.isfinite(out["hedges_g"]):
            out["g_ci_low"], out["g_ci_high"] = _boot_ci(
                (diff,), lambda d, axis=-1: _gz_vec(d, axis), n_boot=n_boot, seed=seed, caught=caught, infinite_ok=True)
    out["note"] = "; ".join(notes)
    return out


def _wide(df: pd.DataFrame, metric: str, ctrls: Sequence[str]) -> pd.DataFrame:
    return df.pivot(index="pair", columns="controller", values=metric).reindex(columns=list(ctrls)).astype(float)


def paired_long(
    df: pd.DataFrame,
    metrics: Sequence[str],
    *,
    comparisons: Sequence[tuple[str, str]] = COMPARISONS,
    seed: int = 0,
    n_boot: int = 2000,
    min_pairs: int = 5,
    complete: bool = False,
) -> pd.DataFrame:
    """Paired statistics per metric and comparison on the complete pairs, the p-values adjusted
    by Holm and by Bonferroni over the comparisons of each metric, and the paper's Welch p
    on the same pairs beside them.  ``complete=True``: ``df`` is already restricted to the
    complete pairs."""
    from .stats import welch_t_test

    ctrls = tuple(dict.fromkeys(c for ab in comparisons for c in ab))
    d = df if complete else complete_pairs(df, metrics, controllers=ctrls)[0]
    rows = []
    for m in metrics:
        block = []
        if m not in d.columns:
            for a, b in comparisons:
                block.append({"metric": m, "a": a, "b": b, "n_pairs": 0, "note": f"column {m!r} absent"})
        else:
            w = _wide(d, m, ctrls) if len(d) else pd.DataFrame(columns=list(ctrls), dtype=float)
            lacking = int((~np.isfinite(w.to_numpy(dtype=float))).any(axis=1).sum())
            w = w[np.isfinite(w.to_numpy(dtype=float)).all(axis=1)]
            for a, b in comparisons:
                r = paired_comparison(w[a].to_numpy(), w[b].to_numpy(), seed=seed, n_boot=n_boot, min_pairs=min_pairs)
                if lacking:
                    r["note"] = "; ".join(s for s in (f"{lacking} pairs without a finite {m} left out", r["note"]) if s)
                try:
                    welch_p = welch_t_test(w[a].to_numpy(), w[b].to_numpy()).p_value
                except InvalidInputError:
                    welch_p = math.nan
                block.append({"metric": m, "a": a, "b": b, **r, "p_welch": welch_p})
        for key in ("p_paired_t", "p_wilcoxon"):
            ps = [r.get(key, math.nan) for r in block]
            for r, ph, pb in zip(block, adjust_p(ps, "holm"), adjust_p(ps, "bonferroni"), strict=True):
                r[f"{key}_holm"], r[f"{key}_bonferroni"] = ph, pb
        rows += block
    cols = ["metric", "a", "b", "n_pairs", "mean_a", "mean_b", "mean_diff", "t", "p_paired_t", "p_paired_t_holm",
            "p_paired_t_bonferroni", "w", "p_wilcoxon", "p_wilcoxon_holm", "p_wilcoxon_bonferroni", "p_welch",
            "median_ratio", "ratio_ci_low", "ratio_ci_high", "hedges_g", "g_ci_low", "g_ci_high", "note"]
    out = pd.DataFrame(rows).reindex(columns=cols)
    out["note"] = out["note"].fillna("")
    return out


# ------------------------------------------------------------------------------------------
# claims


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: ``direction`` in {"a > b", "a < b", "a ≠ b", "a ≈ b", "< 1",
    "= 1", "a ≤ b"} (the last: failure counts)."""

    claim: str
    description: str
    metric: str
    a: str
    b: str
    direction: str
    source: str = ""


def _error_claims() -> list[Claim]:
    out = []
    names = {"total_d": "total error ∫d", "mean_d": "mean error μ(d)", "max_d": "maximum error max d"}
    for m, words in names.items():
        for b in ("tpid", "tac"):
            out.append(Claim(f"err_{m}_tidfl>{b}", f"TIDFL has a larger {words} than {_lab(b)}", m, "tidfl", b, "a > b",
                             "Sec. 5.3.2, Table 3"))
        out.append(Claim(f"err_{m}_tpid≈tac", f"TPID and TAC are equivalent in {words}", m, "tpid", "tac", "a ≈ b",
                         "Sec. 5.3.2: 'statistically equivalent'"))
    return out


def _control_claims() -> list[Claim]:
    return [
        Claim("u_max_u_tidfl≠tpid", "max‖u‖ differs between TIDFL and TPID", "max_u", "tidfl", "tpid", "a ≠ b", "Table 4"),
        Claim("u_max_u_tidfl≠tac", "max‖u‖ differs between TIDFL and TAC", "max_u", "tidfl", "tac", "a ≠ b", "Table 4"),
        Claim("u_max_u_tpid≠tac", "max‖u‖ differs between TPID and TAC", "max_u", "tpid", "tac", "a ≠ b", "Table 4"),
        Claim("u_mean_u_tpid≈tac", "μ‖u‖ of TPID and TAC do not differ", "mean_u", "tpid", "tac", "a ≈ b", "Table 4"),
        Claim("u_total_u_tidfl≠tac", "∫‖u‖ differs between TIDFL and TAC", "total_u", "tidfl", "tac", "a ≠ b", "Table 4"),
        Claim("u_total_u_tidfl≈tpid", "∫‖u‖ does not differ between TIDFL and TPID", "total_u", "tidfl", "tpid", "a ≈ b",
              "Table 4: 'only between the TIDFL and the TAC'"),
        Claim("u_total_u_tpid≈tac", "∫‖u‖ does not differ between TPID and TAC", "total_u", "tpid", "tac", "a ≈ b",
              "Table 4: 'only between the TIDFL and the TAC'"),
        Claim("u_total_u_tidfl<tpid", "TIDFL has a smaller control effort ∫‖u‖ than TPID", "total_u", "tidfl", "tpid",
              "a < b", "Sec. 5.3.3, Fig. 10a"),
        Claim("u_total_u_tidfl<tac", "TIDFL has a smaller control effort ∫‖u‖ than TAC", "total_u", "tidfl", "tac",
              "a < b", "Sec. 5.3.3, Fig. 10a"),
        Claim("u_mean_u_tidfl<tpid", "TIDFL has a smaller mean control signal μ‖u‖ than TPID", "mean_u", "tidfl", "tpid",
              "a < b", "Sec. 5.3.3, Fig. 10b"),
        Claim("u_mean_u_tidfl<tac", "TIDFL has a smaller mean control signal μ‖u‖ than TAC", "mean_u", "tidfl", "tac",
              "a < b", "Sec. 5.3.3, Fig. 10b"),
    ]


#: The claims of Section 5.3 judged by :func:`evaluate_claims`, in report order.
CLAIMS: tuple[Claim, ...] = tuple(
    _error_claims()
    + _control_claims()
    + [
        Claim("cond_always_smaller", "cond(M + D̄) < cond(M) at every step of every TAC trial (fraction of steps = 1)",
              "cond_frac_improved", "tac", "", "= 1", "Sec. 5.3.2: 'in all experiments, was always smaller'"),
        Claim("cond_ratio<1", "TAC: per-trial median of cond(M + D̄)/cond(M) is below 1", "cond_ratio_median", "tac", "",
              "< 1", "Sec. 5.3.2, Fig. 8"),
        Claim("fail_tac≤tidfl", "TAC fails (diverges / safety stop) no more often than TIDFL", "failure", "tac", "tidfl",
              "a ≤ b", "robustness (not tested in the paper)"),
        Claim("fail_tac≤tpid", "TAC fails (diverges / safety stop) no more often than TPID", "failure", "tac", "tpid",
              "a ≤ b", "robustness (not tested in the paper)"),
    ]
)



def _ablation_claims() -> list[Claim]:
    src = "ablation (not in the paper): TAC vs TAC without D̄, paired"
    out = []
    words = {"total_d": "total error ∫d", "mean_d": "mean error μ(d)", "max_d": "maximum error max d",
             "total_u": "control effort ∫‖u‖", "mean_u": "mean control signal μ‖u‖", "max_u": "maximum control signal max‖u‖"}
    for m, w in words.items():
        kind = "error" if m.endswith("_d") else "control signal"
        out.append(Claim(f"dbar_{m}_tac<nodbar", f"D̄ improves the {kind}: TAC has a smaller {w} than TAC without D̄", m,
                         "tac", "tac_nodbar", "a < b", src))
    out.append(Claim("dbar_fail_tac<nodbar", "D̄ improves failures: TAC fails (diverges / safety stop) less often than "
                     "TAC without D̄", "failure", "tac", "tac_nodbar", "a < b", src))
    return out


#: "D̄ improves the error / the control signal / failures": TAC against TAC without D̄
#: (``"tac_nodbar"``), judged by :func:`evaluate_claims` whenever both are in the frame (module
#: docstring: the ablation is its own family)
ABLATION_CLAIMS: tuple[Claim, ...] = tuple(_ablation_claims())


def _is_ablation(c: Claim) -> bool:
    return ABLATION[1] in (c.a, c.b)


_TESTS = {"wilcoxon": "p_wilcoxon", "paired_t": "p_paired_t"}


def _inside(lo: float, hi: float, margin: float) -> bool:
    return math.isfinite(lo) and math.isfinite(hi) and lo >= 1 / (1 + margin) and hi <= 1 + margin


def _outside(lo: float, hi: float, margin: float) -> bool:
    return math.isfinite(lo) and math.isfinite(hi) and (lo > 1 + margin or hi < 1 / (1 + margin))


def _verdict_two(direction: str, p: float, lo: float, hi: float, alpha: float, margin: float) -> str:
    sig = math.isfinite(p) and p < alpha
    have_ci = math.isfinite(lo) and math.isfinite(hi)
    if not have_ci:
        return "undecided"
    if direction == "a > b":
        return "holds" if sig and lo > 1 else ("reverses" if sig and hi < 1 else "undecided")
    if direction == "a < b":
        return "holds" if sig and hi < 1 else ("reverses" if sig and lo > 1 else "undecided")
    if direction == "a ≠ b":
        if sig and (lo > 1 or hi < 1):
            return "holds"
        return "reverses" if _inside(lo, hi, margin) else "undecided"
    if direction == "a ≈ b":
        if _inside(lo, hi, margin):
            return "holds"
        return "reverses" if sig and _outside(lo, hi, margin) else "undecided"
    raise InvalidInputError(f"unknown claim direction {direction!r}")  # pragma: no cover


def _one_sample(values: np.ndarray, *, seed: int, n_boot: int, min_pairs: int) -> dict:
    """Tests of log(values) against 0 and the median of values with a bootstrap interval."""
    notes: list[str] = []
    caught = _Caught(notes)
    v = np.asarray(values, dtype=float)
    n = v.size
    out = {"effect": float(np.median(v)) if n else math.nan, "ci_low": math.nan, "ci_high": math.nan,
           "hedges_g": math.nan, "p_paired_t": math.nan, "p_wilcoxon": math.nan}
    if n and np.all(v > 0):
        lv = np.log(v)
        if n >= 2 and np.std(lv, ddof=1) > 0:
            r = caught.run(_st.ttest_1samp, lv, 0.0)
            if r is not None:
                out["p_paired_t"] = float(r.pvalue)
        if n >= 2 and np.any(lv != 0):
            r = caught.run(_st.wilcoxon, lv)
            if r is not None:
                out["p_wilcoxon"] = float(r.pvalue)
        out["hedges_g"] = hedges_gz(lv)
        if n >= min_pairs:
            out["ci_low"], out["ci_high"] = _boot_ci((v,), lambda r, axis=-1: np.median(r, axis=axis), n_boot=n_boot,
                                                     seed=seed, caught=caught)
    elif n:
        notes.append("a ratio is not positive")
    if n < min_pairs:
        notes.append(f"{n} trials < min_pairs = {min_pairs}: no confidence interval")
    out["note"] = "; ".join(notes)
    return out


def evaluate_claims(
    df: pd.DataFrame,
    *,
    seed: int = 0,
    n_boot: int = 2000,
    alpha: float = 0.05,
    adjust: str = "holm",
    test: str = "wilcoxon",
    equivalence_margin: float = 0.10,
    failure_margin: float = 0.10,
    min_pairs: int = 5,
    claims: Sequence[Claim] | None = None,
) -> pd.DataFrame:
    """Judge each claim of Section 5.3 on the campaign's metrics frame (rule: module docstring).

    Args:
        df: one row per trial: ``id`` (optional), ``controller``, ``pair``, ``status``,
            ``reason`` and metric columns (:mod:`dqadmittance.analysis.metrics`; the added
            ``cond_frac_improved`` / ``cond_ratio_median`` for the conditioning claims).
        seed: seed of the bootstrap (a fixed seed gives the same intervals every run).
        n_boot: bootstrap resamples.
        alpha: level of the adjusted p-values.
        adjust: ``"holm"`` (default), ``"bonferroni"`` or ``"none"``; the family is the three
            comparisons of a metric (the paper's K = 3), for the failure claims the three
            McNemar tests, for each one-sample claim itself.
        test: the test behind ``p_adjusted`` for metric claims: ``"wilcoxon"`` (default) or
            ``"paired_t"``.
        equivalence_margin: ``m`` of the equivalence interval ``[1/(1+m), 1+m]`` of the ratio.
        failure_margin: non-inferiority margin on the difference in failure rates.
        min_pairs: fewer complete pairs than this: no interval, verdict "undecided".
        claims: the claims to judge; default :data:`CLAIMS` and, where the frame has both
            ``tac`` and ``tac_nodbar``, :data:`ABLATION_CLAIMS` (the ablation of D̄: its own
            family, module docstring).

    Returns:
        One row per claim: ``claim, description, metric, a, b, direction, source, test,
        n_pairs, effect, ci_low, ci_high, hedges_g, p_paired_t, p_wilcoxon, p_adjusted,
        verdict, note``.
    """
    if adjust not in ("holm", "bonferroni", "none"):
        raise InvalidInputError(f"adjust must be 'holm', 'bonferroni' or 'none', got {adjust!r}")
    if test not in _TESTS:
        raise InvalidInputError(f"test must be one of {sorted(_TESTS)}, got {test!r}")
    for name, v in (("alpha", alpha), ("equivalence_margin", equivalence_margin), ("failure_margin", failure_margin)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v < 1):
            raise InvalidInputError(f"{name} must be in (0, 1), got {v!r}")
    if not (isinstance(n_boot, (int, np.integer)) and n_boot >= 100):
        raise InvalidInputError(f"n_boot must be an integer >= 100, got {n_boot!r}")
    if not (isinstance(min_pairs, (int, np.integer)) and min_pairs >= 2):
        raise InvalidInputError(f"min_pairs must be an integer >= 2, got {min_pairs!r}")
    d = _frame(df)
    ctrls = _controllers(d, None)
    if claims is None:
        claims = CLAIMS + (ABLATION_CLAIMS if all(c in ctrls for c in ABLATION) else ())
    ablation = [c for c in claims if _is_ablation(c)]
    if ablation and len(ablation) < len(claims):  # two families, each judged on its own
        kw = dict(seed=seed, n_boot=n_boot, alpha=alpha, adjust=adjust, test=test, equivalence_margin=equivalence_margin,
                  failure_margin=failure_margin, min_pairs=min_pairs)
        both = pd.concat([evaluate_claims(df, claims=[c for c in claims if not _is_ablation(c)], **kw),
                          evaluate_claims(df, claims=ablation, **kw)], ignore_index=True)
        order = {c.claim: i for i, c in enumerate(claims)}
        return both.sort_values("claim", key=lambda s: s.map(order)).reset_index(drop=True)
    # the family's controllers: the ablation's two, or every controller but the ablation's
    ctrls = ABLATION if ablation else tuple(c for c in ctrls if c != ABLATION[1])
    everything = _comparison(d)  # every trial (for the conditioning claim's count of indefinite M + D̄)
    d = everything[everything["controller"].isin(ctrls)]  # no pair with an injected fault (module docstring)
    metric_claims = [c for c in claims if c.metric != "failure" and c.direction in ("a > b", "a < b", "a ≠ b", "a ≈ b")]
    metrics = list(dict.fromkeys(c.metric for c in metric_claims))
    comps = [ABLATION] if ablation else [ab for ab in COMPARISONS if ab[0] in ctrls and ab[1] in ctrls]
    rows = []
    pl = pd.DataFrame()
    if metrics and comps:
        # complete pairs over the metrics present (an absent column does not exclude pairs)
        cp, _ = complete_pairs(d, [m for m in metrics if m in d.columns], controllers=ctrls)
        pl = paired_long(cp, metrics, comparisons=comps, seed=seed, n_boot=n_boot, min_pairs=min_pairs, complete=True)
    pcol = _TESTS[test]
    for c in metric_claims:
        base = {"claim": c.claim, "description": c.description, "metric": c.metric, "a": c.a, "b": c.b,
                "direction": c.direction, "source": c.source, "test": test}
        sel = pl[(pl["metric"] == c.metric) & (((pl["a"] == c.a) & (pl["b"] == c.b)) | ((pl["a"] == c.b) & (pl["b"] == c.a)))] if len(pl) else pl
        if not len(sel):
            rows.append({**base, "n_pairs": 0, "verdict": "undecided", "note": f"no data for {c.a}/{c.b} on {c.metric}"})
            continue
        r = sel.iloc[0]
        flip = r["a"] != c.a
        ratio, lo, hi, g = r["median_ratio"], r["ratio_ci_low"], r["ratio_ci_high"], r["hedges_g"]
        if flip:
            ratio, lo, hi, g = 1 / ratio, 1 / hi, 1 / lo, -g
        p_adj = r[f"{pcol}_{adjust}"] if adjust != "none" else r[pcol]
        note = str(r["note"])
        if int(r["n_pairs"]) < min_pairs and "min_pairs" not in note:
            note = "; ".join(s for s in (note, f"{int(r['n_pairs'])} complete pairs < min_pairs = {min_pairs}") if s)
        verdict = "undecided" if int(r["n_pairs"]) < min_pairs else _verdict_two(c.direction, p_adj, lo, hi, alpha, equivalence_margin)
        rows.append({**base, "n_pairs": int(r["n_pairs"]), "effect": ratio, "ci_low": lo, "ci_high": hi, "hedges_g": g,
                     "p_paired_t": r["p_paired_t"], "p_wilcoxon": r["p_wilcoxon"], "p_adjusted": p_adj,
                     "verdict": verdict, "note": note})
    for c in claims:
        if c.direction not in ("< 1", "= 1"):
            continue
        base = {"claim": c.claim, "description": c.description, "metric": c.metric, "a": c.a, "b": c.b,
                "direction": c.direction, "source": c.source, "test": test if c.direction == "< 1" else "all trials"}
        if c.metric not in d.columns:
            rows.append({**base, "n_pairs": 0, "verdict": "undecided", "note": f"column {c.metric!r} absent"})
            continue
        cp, _ = complete_pairs(d, controllers=ctrls)
        v = pd.to_numeric(cp.loc[cp["controller"] == c.a, c.metric], errors="coerce").to_numpy(float)
        n_nan = int(np.sum(~np.isfinite(v)))
        v = v[np.isfinite(v)]
        n = v.size
        if c.direction == "= 1":
            note = "" if n else "no complete pairs"
            n_indef = int(np.sum(md_indefinite_steps(cp[cp["controller"] == c.a]).to_numpy(float) > 0))
            if (n and np.any(v < 1.0)) or n_indef:
                verdict = "reverses"  # a counter-example is one, however few the trials
            elif n < min_pairs:
                verdict = "undecided"
                note = f"{n} trials < min_pairs = {min_pairs}"
            else:
                verdict = "holds"
            if verdict == "reverses":
                note = f"{int(np.sum(v < 1))} of {n} trials have a fraction below 1 (lowest {float(np.min(v)):.4g})" if n else ""
            rows.append({**base, "n_pairs": n, "effect": float(np.min(v)) if n else math.nan, "verdict": verdict,
                         "note": "; ".join(s for s in (note, f"{n_nan} trials without the value" if n_nan else "",
                                                       _indefinite_note(everything, c.a, n_indef),
                                                       "effect = smallest per-trial fraction") if s)})
            continue
        o = _one_sample(v, seed=seed, n_boot=n_boot, min_pairs=min_pairs)
        p_adj = o[pcol]
        sig = math.isfinite(p_adj) and p_adj < alpha
        lo, hi = o["ci_low"], o["ci_high"]
        if n < min_pairs or not (math.isfinite(lo) and math.isfinite(hi)):
            verdict = "undecided"
        else:
            verdict = "holds" if sig and hi < 1 else ("reverses" if sig and lo > 1 else "undecided")
        rows.append({**base, "n_pairs": n, "effect": o["effect"], "ci_low": lo, "ci_high": hi, "hedges_g": o["hedges_g"],
                     "p_paired_t": o["p_paired_t"], "p_wilcoxon": o["p_wilcoxon"], "p_adjusted": p_adj,
                     "verdict": verdict, "note": "; ".join(s for s in (o["note"], f"{n_nan} trials without the value" if n_nan else "",
                                                                       "tests on log(ratio) vs 0; g_z of log(ratio)") if s)})
    fail_claims = [c for c in claims if c.metric == "failure"]
    if fail_claims:
        ft = failure_tests(d, controllers=ctrls)
        for c in fail_claims:
            base = {"claim": c.claim, "description": c.description, "metric": c.metric, "a": c.a, "b": c.b,
                    "direction": c.direction, "source": c.source, "test": "McNemar (exact)"}
            sel = ft[(ft["test"] != "Cochran's Q") & (((ft["a"] == c.a) & (ft["b"] == c.b)) | ((ft["a"] == c.b) & (ft["b"] == c.a)))]
            if not len(sel) or int(sel.iloc[0]["n_pairs"]) == 0:
                rows.append({**base, "n_pairs": 0, "verdict": "undecided", "note": "no decided pairs"})
                continue
            r = sel.iloc[0]
            diff, lo, hi = r["difference"], r["ci_low"], r["ci_high"]
            if r["a"] != c.a:
                diff, lo, hi = -diff, -hi, -lo
            p_adj = r[f"p_{adjust}"] if adjust != "none" else r["p_value"]
            n = int(r["n_pairs"])
            sig = math.isfinite(p_adj) and p_adj < alpha
            if sig and diff > 0:
                verdict = "reverses"
            elif c.direction == "a < b":  # fails less often: shown only by a significant difference
                verdict = "holds" if sig and diff < 0 and n >= min_pairs else "undecided"
            elif n >= min_pairs and hi <= failure_margin:
                verdict = "holds"
            else:
                verdict = "undecided"
            note = "; ".join(s for s in (str(r["note"]), f"{n} decided pairs < min_pairs = {min_pairs}" if n < min_pairs else "",
                                         "effect = failure rate a − b; CI Agresti–Min") if s)
            rows.append({**base, "n_pairs": n, "effect": diff, "ci_low": lo, "ci_high": hi, "hedges_g": math.nan,
                         "p_paired_t": math.nan, "p_wilcoxon": math.nan, "p_adjusted": p_adj, "verdict": verdict,
                         "note": note})
    cols = ["claim", "description", "metric", "a", "b", "direction", "source", "test", "n_pairs", "effect", "ci_low",
            "ci_high", "hedges_g", "p_paired_t", "p_wilcoxon", "p_adjusted", "verdict", "note"]
    out = pd.DataFrame(rows).reindex(columns=cols)
    out["note"] = out["note"].fillna("")
    order = {c.claim: i for i, c in enumerate(claims)}
    return out.sort_values("claim", key=lambda s: s.map(order)).reset_index(drop=True)


def md_indefinite_steps(d: pd.DataFrame) -> pd.Series:
    """Per trial (row) of a metrics frame: the logged steps with M + D̄ not positive definite —
    the metric ``md_indefinite_steps``, else the record's event count
    (``events_md_indefinite_steps``: a trial whose metrics could not be computed, e.g. a
    diverged one); NaN where neither is known (not TAC, or a frame without them)."""
    out = pd.Series(math.nan, index=d.index, dtype=float)
    for col in ("events_md_indefinite_steps", "md_indefinite_steps"):  # the metric wins where it exists
        if col in d.columns:
            v = pd.to_numeric(d[col], errors="coerce")
            out = v.where(v.notna(), out)
    return out


def md_indefinite_table(df: pd.DataFrame, controller: str = "tac") -> pd.DataFrame:
    """The trials of ``controller`` (any status) in which M + D̄ left the positive-definite set
    (:func:`md_indefinite_steps` > 0): ``trial, pair, status, reason, md_indefinite_steps``,
    ``fault_injected`` where the frame has it; empty where none did."""
    d = _frame(df)
    g = d[d["controller"] == controller]
    steps = md_indefinite_steps(g)
    bad = g[steps > 0]
    cols = ["trial", "pair", "status", "reason", "md_indefinite_steps"] + ([FAULT_INJECTED] if FAULT_INJECTED in d.columns else [])
    rows = [{"trial": str(r["id"]) if "id" in g.columns and pd.notna(r.get("id")) else "", "pair": int(r["pair"]),
             "status": r["status"], "reason": r["reason"], "md_indefinite_steps": int(steps[i]),
             **({FAULT_INJECTED: bool(r[FAULT_INJECTED])} if FAULT_INJECTED in d.columns else {})}
            for i, r in bad.iterrows()]
    return pd.DataFrame(rows, columns=cols).sort_values("pair").reset_index(drop=True) if rows else pd.DataFrame(columns=cols)


def _indefinite_note(d: pd.DataFrame, controller: str, in_basis: int) -> str:
    """The TAC trials of ``d`` (any status) with M + D̄ not positive definite at some step
    (:func:`md_indefinite_steps` > 0), as a note; ``""`` where no trial has the count."""
    g = d[d["controller"] == controller]
    steps = md_indefinite_steps(g)
    if not steps.notna().any():
        return ""
    bad = g[steps > 0]
    if not len(bad):
        return f"M + D̄ positive definite at every step of all {int(steps.notna().sum())} {_lab(controller)} trials (any status)"
    ids = ", ".join(f"{r['id'] if 'id' in g.columns and pd.notna(r.get('id')) else 'pair ' + str(int(r['pair']))} ({r['status']}, "
                    f"{int(steps[i])} steps)" for i, r in bad.iterrows())
    return (f"M + D̄ not positive definite at some step in {len(bad)} of {int(steps.notna().sum())} {_lab(controller)} trials "
            f"(any status; {in_basis} of them in this claim's trials): {ids}")


# ------------------------------------------------------------------------------------------
# the claims with failures included

#: the ``basis`` of :func:`evaluate_claims` rows (complete pairs) and of
#: :func:`evaluate_claims_failures_included` rows
BASIS_COMPLETE = "complete pairs"
BASIS_FAILURES = "failures included"
#: a failed trial's log-ratio in the failures-included effect (module docstring): beyond any
#: finite log-ratio, and exp of it (or of half of it) overflows to inf (underflows to 0)
_FAILED_LOG_RATIO = 1e6


def _failed_ranked_worst(x: np.ndarray, y: np.ndarray, fx: np.ndarray, fy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``x``, ``y`` with each failed trial's value replaced by ``W = 2 max|finite values| + 1``:
    every difference with one failure is then larger in size than every difference without
    (|x − y| ≤ max for non-negative values), ordered by the other trial's value, and two
    failures tie (difference 0).  Wilcoxon's statistic does not depend on ``W`` beyond that."""
    finite = np.concatenate([x[~fx], y[~fy]])
    w = 2.0 * float(np.max(np.abs(finite))) + 1.0 if finite.size else 1.0
    return np.where(fx, w, x), np.where(fy, w, y)


def evaluate_claims_failures_included(
    df: pd.DataFrame,
    *,
    seed: int = 0,
    n_boot: int = 2000,
    alpha: float = 0.05,
    adjust: str = "holm",
    equivalence_margin: float = 0.10,
    failure_margin: float = 0.10,
    min_pairs: int = 5,
    claims: Sequence[Claim] = CLAIMS,
) -> pd.DataFrame:
    """Every claim judged with the failures in, beside :func:`evaluate_claims` (complete pairs),
    so that leaving the failed pairs out can never hide the controller that fails.

    * Metric claims (``a > b``, ``a < b``, ``a ≠ b``, ``a ≈ b``): on every pair where ``a`` and
      ``b`` both have a decided outcome (ok with a finite metric, diverged, safety stop), a
      failed trial ranked worst (a larger error, a larger control signal than any finished
      trial; two failures tie).  Test: the Wilcoxon signed-rank test on the differences with
      each failure set to a value above every finished one (:func:`_failed_ranked_worst`; the
      test depends on the ranks only), Holm / Bonferroni over the comparisons of the metric's
      claims (the paper's K = 3).  Effect: the median per-pair ratio a/b with a failure of
      ``a`` as ratio ∞, of ``b`` as 0, of both as 1, with its seeded bootstrap interval (pairs
      resampled; bounds may be 0 or ∞: a failure-driven median).  Verdict: the rule of
      :func:`evaluate_claims` on that effect and interval (an infinite bound is outside every
      margin, so a controller that fails on many pairs is never "equivalent").
    * Conditioning claims (``= 1``, ``< 1``, TAC only): on every TAC trial with a decided
      outcome, whatever the other controllers did; a failed TAC trial is judged on its logged
      steps up to the stop (its metrics are those steps'; one without them is counted in the
      note), so a violation before a divergence is not hidden.
    * Failure claims (``a ≤ b``): as in :func:`evaluate_claims` (they already count every
      decided pair).

    Pairs with an injected fault are left out (module docstring).  Returns the columns of
    :func:`evaluate_claims` plus ``basis`` (:data:`BASIS_FAILURES`); ``n_pairs`` is the
    number of pairs (trials, for the conditioning claims) the verdict rests on.
    """
    if adjust not in ("holm", "bonferroni", "none"):
        raise InvalidInputError(f"adjust must be 'holm', 'bonferroni' or 'none', got {adjust!r}")
    kw = dict(seed=seed, n_boot=n_boot, alpha=alpha, adjust=adjust, equivalence_margin=equivalence_margin,
              failure_margin=failure_margin, min_pairs=min_pairs)
    ablation = [c for c in claims if _is_ablation(c)]
    if ablation and len(ablation) < len(claims):  # the ablation of D̄ is its own family (module docstring)
        both = pd.concat([evaluate_claims_failures_included(df, claims=[c for c in claims if not _is_ablation(c)], **kw),
                          evaluate_claims_failures_included(df, claims=ablation, **kw)], ignore_index=True)
        order = {c.claim: i for i, c in enumerate(claims)}
        return both.sort_values("claim", key=lambda s: s.map(order)).reset_index(drop=True)
    d = _comparison(_frame(df))
    rows = []
    metric_claims = [c for c in claims if c.metric != "failure" and c.direction in ("a > b", "a < b", "a ≠ b", "a ≈ b")]
    # one test per (metric, unordered pair of controllers); the family: the metric's comparisons
    tests: dict[tuple[str, frozenset], dict] = {}
    for c in metric_claims:
        key = (c.metric, frozenset((c.a, c.b)))
        if key in tests:
            continue
        a, b = sorted((c.a, c.b), key=lambda s: (_order_key(s), s))
        tests[key] = _failures_included_pair(d, c.metric, a, b, seed=seed, n_boot=n_boot, min_pairs=min_pairs)
    for metric in dict.fromkeys(k[0] for k in tests):
        fam = [k for k in tests if k[0] == metric]
        ps = [tests[k]["p"] for k in fam]
        adj = adjust_p(ps, adjust) if adjust != "none" else ps
        for k, p in zip(fam, adj, strict=True):
            tests[k]["p_adjusted"] = p
    test_name = "Wilcoxon, failure ranked worst"
    for c in metric_claims:
        r = tests[(c.metric, frozenset((c.a, c.b)))]
        base = {"claim": c.claim, "description": c.description, "metric": c.metric, "a": c.a, "b": c.b,
                "direction": c.direction, "source": c.source, "test": test_name, "n_pairs": r["n"]}
        ratio, lo, hi = r["ratio"], r["lo"], r["hi"]
        if r["a"] != c.a:  # the test ran as (b, a): invert the ratio and its interval
            with np.errstate(divide="ignore"):
                ratio, lo, hi = (float(np.divide(1.0, v)) if v == v else math.nan for v in (ratio, hi, lo))
        p_adj = r["p_adjusted"]
        if r["n"] < min_pairs or not (lo == lo and hi == hi):
            verdict = "undecided"
        else:  # an infinite bound (a failure-driven median) lies outside every margin
            verdict = _verdict_two(c.direction, p_adj, min(max(lo, 1e-300), 1e300), min(max(hi, 1e-300), 1e300),
                                   alpha, equivalence_margin)
        note = r["note"]
        if r["n"] < min_pairs:
            note = "; ".join(s for s in (note, f"{r['n']} decided pairs < min_pairs = {min_pairs}: no confidence interval") if s)
        rows.append({**base, "effect": ratio, "ci_low": lo, "ci_high": hi, "hedges_g": math.nan, "p_paired_t": math.nan,
                     "p_wilcoxon": r["p"], "p_adjusted": p_adj, "verdict": verdict, "note": note})
    cond = [c for c in claims if c.direction in ("< 1", "= 1")]
    for c in cond:
        sub = d[d["controller"] == c.a]
        n_failed = int(sub["status"].isin(FAILURE_STATUSES).sum())
        if not len(sub):
            rows.append({"claim": c.claim, "description": c.description, "metric": c.metric, "a": c.a, "b": c.b,
                         "direction": c.direction, "source": c.source, "test": "", "n_pairs": 0, "verdict": "undecided",
                         "note": f"no {_lab(c.a)} trials"})
            continue
        # a failed trial's log up to its stop has the conditioning values (the metrics of its
        # logged steps): judged with the others, so a divergence cannot hide a violation
        failed = sub["status"].isin(FAILURE_STATUSES)
        judged = sub.assign(status=np.where(failed, OK_STATUS, sub["status"]))
        ev = evaluate_claims(judged, claims=[c], **kw).iloc[0].to_dict()
        if c.direction == "= 1":  # name the trials with their own status, not the relabelled one
            decided = judged[judged["status"] == OK_STATUS]
            n_in = int(np.sum(md_indefinite_steps(decided).to_numpy(float) > 0))
            ev["note"] = str(ev.get("note") or "").replace(_indefinite_note(judged, c.a, n_in), _indefinite_note(sub, c.a, n_in))
        with_value = int(np.isfinite(pd.to_numeric(sub.loc[failed, c.metric], errors="coerce")).sum()) if c.metric in sub else 0
        ev["note"] = "; ".join(s for s in (f"every {_lab(c.a)} trial with a decided outcome, whatever the others did",
                                           f"{n_failed} failed {_lab(c.a)} trials, judged on their logged steps up to the "
                                           f"stop ({n_failed - with_value} without the value)" if n_failed else "",
                                           str(ev.get("note") or "")) if s)
        rows.append(ev)
    fails = [c for c in claims if c.metric == "failure"]
    if fails:
        rows += evaluate_claims(d, claims=fails, **kw).to_dict("records")
    cols = ["claim", "description", "metric", "a", "b", "direction", "source", "test", "n_pairs", "effect", "ci_low",
            "ci_high", "hedges_g", "p_paired_t", "p_wilcoxon", "p_adjusted", "verdict", "note"]
    out = pd.DataFrame(rows).reindex(columns=cols)
    out["note"] = out["note"].fillna("")
    out["basis"] = BASIS_FAILURES
    order = {c.claim: i for i, c in enumerate(claims)}
    return out.sort_values("claim", key=lambda s: s.map(order)).reset_index(drop=True)


def _failures_included_pair(d: pd.DataFrame, metric: str, a: str, b: str, *, seed: int, n_boot: int,
                            min_pairs: int) -> dict:
    """The failures-included test and effect of ``a`` vs ``b`` on ``metric`` (see
    :func:`evaluate_claims_failures_included`)."""
    out = {"a": a, "b": b, "n": 0, "p": math.nan, "ratio": math.nan, "lo": math.nan, "hi": math.nan, "note": ""}
    if metric not in d.columns:
        out["note"] = f"column {metric!r} absent"
        return out
    wide_s = d.pivot(index="pair", columns="controller", values="status").reindex(columns=[a, b])
    wide_v = d.pivot(index="pair", columns="controller", values=metric).reindex(columns=[a, b])
    wide_v = wide_v.apply(pd.to_numeric, errors="coerce").astype(float)
    st_a, st_b = wide_s[a], wide_s[b]
    fa, fb = st_a.isin(FAILURE_STATUSES), st_b.isin(FAILURE_STATUSES)
    ok_a = (st_a == OK_STATUS) & np.isfinite(wide_v[a])
    ok_b = (st_b == OK_STATUS) & np.isfinite(wide_v[b])
    keep = (fa | ok_a) & (fb | ok_b)
    left = int((~keep).sum())
    fa, fb = fa[keep].to_numpy(bool), fb[keep].to_numpy(bool)
    x, y = wide_v.loc[keep, a].to_numpy(float), wide_v.loc[keep, b].to_numpy(float)
    n = int(keep.sum())
    out["n"] = n
    notes = [f"{n} decided pairs: {_lab(a)} failed on {int(fa.sum())}, {_lab(b)} on {int(fb.sum())} (both on {int((fa & fb).sum())})"]
    if left:
        notes.append(f"{left} pairs without a decided outcome or a finite {metric} for both left out")
    caught = _Caught(notes)
    if n >= 2:
        xw, yw = _failed_ranked_worst(x, y, fa, fb)
        diff = xw - yw
        if np.any(diff != 0):
            r = caught.run(_st.wilcoxon, diff)
            if r is not None:
                out["p"] = float(r.pvalue)
        else:
            notes.append("Wilcoxon undefined: all differences are 0")
        fin = ~fa & ~fb
        if np.all(x[fin] > 0) and np.all(y[fin] > 0) and np.all(x[~fa] > 0) and np.all(y[~fb] > 0):
            with np.errstate(divide="ignore", invalid="ignore"):
                lr = np.where(fa & fb, 0.0, np.where(fa, _FAILED_LOG_RATIO, np.where(fb, -_FAILED_LOG_RATIO,
                                                                                      np.log(x) - np.log(y))))
            with np.errstate(over="ignore"):
                out["ratio"] = float(np.exp(np.median(lr)))
                if n >= min_pairs:
                    lo, hi = _boot_ci((lr,), lambda r, axis=-1: np.median(r, axis=axis), n_boot=n_boot, seed=seed,
                                      caught=caught)
                    out["lo"], out["hi"] = float(np.exp(lo)), float(np.exp(hi))
        else:
            notes.append("ratio a/b undefined: a value is not positive")
        if fa.any() or fb.any():
            notes.append("effect: median ratio with a failure of a as ∞, of b as 0")
    out["note"] = "; ".join(notes)
    return out
