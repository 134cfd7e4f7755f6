"""Tables 1-4 of Section 5.3 and the sample-size check, from a per-trial metrics DataFrame.

The paper's procedure (Section 5.3.1), reproduced here:

1. Table 1: the minimally interesting effect per metric (:data:`MIN_INTERESTING_EFFECTS`).
2. Table 2: Fligner-Killeen (median-centred, R's ``fligner.test``) homogeneity of variances
   of the three controllers, per metric.
3. Tables 3 (error discrepancy) and 4 (control signal): Welch two-sample t-tests all against
   all (R's ``t.test(a, b)``), each raw p-value compared with the Bonferroni-adjusted level
   ``α_adj = α / K``, ``K = a (a − 1) / 2 = 3`` (eq. 30).  The p-values are *not* multiplied
   by K: the paper reports raw p-values against α_adj = 0.0167.
4. Required sample size per metric: R's ``power.t.test(delta = δ, sd = mean of the three
   groups' sample standard deviations, sig.level = α_adj, power = 0.85)``, rounded up, and
   whether the number of pairs (trials per controller) suffices.

Input: a DataFrame with columns ``controller`` (``tidfl``/``tpid``/``tac``), ``pair`` (int)
and the six metric columns of :mod:`dqadmittance.analysis.metrics`
(``total_d mean_d max_d total_u mean_u max_u``), e.g. from
:func:`dqadmittance.analysis.metrics.metrics_frame`.

Paper layout of Tables 3/4: rows TIDFL and TAC, columns TIDFL and TPID within each metric
group; cell (TIDFL, TPID) = TIDFL vs TPID, (TAC, TIDFL) = TIDFL vs TAC, (TAC, TPID) = TPID vs
TAC, (TIDFL, TIDFL) = "-".  The paper's values are in :data:`PAPER_TABLE2`,
:data:`PAPER_TABLE3`, :data:`PAPER_TABLE4` (read from the text tables; the extraction stacks
the two rows of each cell, e.g. ``"- 2.05×10⁻⁹"`` is (TIDFL, TIDFL) over (TAC, TIDFL)).

Writers: :func:`write_csv`, :func:`to_markdown` (self-contained, no ``tabulate``),
:func:`write_markdown`, :func:`write_tables`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InvalidInputError
from .metrics import CONTROL_METRICS, ERROR_METRICS, METRIC_LABELS, METRIC_NAMES, METRIC_UNITS

__all__ = [
    "CONTROLLERS",
    "CONTROLLER_LABELS",
    "COMPARISONS",
    "ALPHA",
    "POWER",
    "MIN_INTERESTING_EFFECTS",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "PAPER_TABLE4",
    "PAPER_MEDIAN_ORDER",
    "Table",
    "TablesResult",
    "compute_tables",
    "table1",
    "fligner_long",
    "welch_long",
    "sample_size_table",
    "paper_layout_table2",
    "paper_layout_pairwise",
    "paper_tables",
    "compare_with_paper",
    "median_order_check",
    "MEDIAN_TIE_RTOL",
    "table1_ours",
    "with_units",
    "format_p",
    "to_markdown",
    "write_csv",
    "write_markdown",
    "write_tables",
    "CampaignAnalysis",
    "campaign_analysis",
]

CONTROLLERS: tuple[str, ...] = ("tidfl", "tpid", "tac")
CONTROLLER_LABELS: dict[str, str] = {"tidfl": "TIDFL", "tpid": "TPID", "tac": "TAC", "tac_nodbar": "TAC w/o D̄"}
#: The three Welch comparisons, (a, b) as in ``t.test(a, b)``; mean difference = a − b.
COMPARISONS: tuple[tuple[str, str], ...] = (("tidfl", "tpid"), ("tidfl", "tac"), ("tpid", "tac"))

ALPHA: float = 0.05  #: α_analysis of Section 5.3.1
POWER: float = 0.85  #: desired power of Section 5.3.1

#: Table 1: minimally interesting effect per metric (paper units: see the note in
#: :func:`table1`; override with ``compute_tables(..., effects={...})``).
MIN_INTERESTING_EFFECTS: dict[str, float] = {
    "total_d": 15.0,
    "mean_d": 0.03,
    "max_d": 0.04,
    "total_u": 50.0,
    "mean_u": 1.0,
    "max_u": 20.0,
}

#: Table 2 of the paper: Fligner-Killeen p-values.
PAPER_TABLE2: dict[str, float] = {
    "total_d": 5.15e-13,
    "mean_d": 1.32e-13,
    "max_d": 5.73e-11,
    "total_u": 0.88,
    "mean_u": 0.58,
    "max_u": 2.67e-12,
}

#: Table 3 of the paper (error discrepancy): Welch p-values per metric and comparison.
PAPER_TABLE3: dict[str, dict[tuple[str, str], float]] = {
    "total_d": {("tidfl", "tpid"): 1.80e-9, ("tidfl", "tac"): 2.05e-9, ("tpid", "tac"): 0.15},
    "mean_d": {("tidfl", "tpid"): 1.41e-9, ("tidfl", "tac"): 1.50e-9, ("tpid", "tac"): 0.28},
    "max_d": {("tidfl", "tpid"): 9.60e-10, ("tidfl", "tac"): 2.13e-9, ("tpid", "tac"): 0.07},
}

#: Table 4 of the paper (control signal): Welch p-values per metric and comparison.
PAPER_TABLE4: dict[str, dict[tuple[str, str], float]] = {
    "total_u": {("tidfl", "tpid"): 0.06, ("tidfl", "tac"): 6.20e-4, ("tpid", "tac"): 0.05},
    "mean_u": {("tidfl", "tpid"): 7.19e-4, ("tidfl", "tac"): 5.56e-5, ("tpid", "tac"): 0.30},
    "max_u": {("tidfl", "tpid"): 2.53e-8, ("tidfl", "tac"): 5.19e-5, ("tpid", "tac"): 4.65e-5},
}

#: Orderings of the box-plot medians stated in the text of Sections 5.3.2-5.3.3
#: (metric, larger, smaller, quote).
PAPER_MEDIAN_ORDER: tuple[tuple[str, str, str, str], ...] = (
    ("total_d", "tidfl", "tpid", "TIDFL presents the largest value (Fig. 9a)"),
    ("total_d", "tidfl", "tac", "TIDFL presents the largest value (Fig. 9a)"),
    ("total_d", "tac", "tpid", "the error for the TAC is slightly larger (Fig. 9a)"),
    ("mean_d", "tidfl", "tpid", "the same is observed for the mean (Fig. 9b)"),
    ("mean_d", "tidfl", "tac", "the same is observed for the mean (Fig. 9b)"),
    ("max_d", "tidfl", "tpid", "the same is observed for the maximum (Fig. 9c)"),
    ("max_d", "tidfl", "tac", "the same is observed for the maximum (Fig. 9c)"),
    ("total_u", "tac", "tpid", "TAC the largest, followed by TPID and then TIDFL (Fig. 10a)"),
    ("total_u", "tpid", "tidfl", "TAC the largest, followed by TPID and then TIDFL (Fig. 10a)"),
    ("mean_u", "tpid", "tidfl", "smaller values for the TIDFL (Fig. 10b)"),
    ("mean_u", "tac", "tidfl", "smaller values for the TIDFL (Fig. 10b)"),
    ("max_u", "tidfl", "tpid", "the TPID presented the smallest median (Fig. 10c)"),
    ("max_u", "tac", "tpid", "the TPID presented the smallest median (Fig. 10c)"),
)

_GROUP_TITLES = {"total": "Total discrepancy", "mean": "Mean value", "max": "Max. value"}  # the paper's headers (Table 4 too)
_KIND = {m: m.split("_")[0] for m in METRIC_NAMES}  # total / mean / max


# ------------------------------------------------------------------------------------------
# table container


@dataclass(frozen=True)
class Table:
    """A table to write: numeric ``data``, optional boolean ``bold`` mask of the same shape
    (significant cells, rendered bold as in the paper), a caption."""

    name: str
    caption: str
    data: pd.DataFrame
    bold: pd.DataFrame | None = None


@dataclass(frozen=True)
class TablesResult:
    """Everything :func:`compute_tables` derives; see :meth:`tables` for the paper layout."""

    alpha: float
    alpha_adj: float
    power: float
    effects: dict[str, float]
    n_per_controller: dict[str, int]
    table1: pd.DataFrame
    fligner: pd.DataFrame  # long form: metric, statistic, df, p_value, level, rejected
    welch: pd.DataFrame  # long form: metric, a, b, means, t, df, p_value, significant
    sample_size: pd.DataFrame
    table2: pd.DataFrame  # paper layout
    table3: pd.DataFrame  # paper layout (p-values, NaN = "-")
    table4: pd.DataFrame
    comparison: pd.DataFrame
    median_order: pd.DataFrame
    notes: tuple[str, ...] = field(default_factory=tuple)
    table1_ours: pd.DataFrame | None = None  # our side of Table 1 (:func:`table1_ours`)

    def tables(self) -> dict[str, Table]:
        """name -> :class:`Table`, in report order."""
        sig = lambda df: df.apply(lambda col: col.map(lambda v: _is_sig(v, self.alpha_adj)))  # noqa: E731
        return {
            "table1": (
                Table("table1", "Table 1 — the δ used (the paper's) beside our scale: medians, largest difference of means", self.table1_ours)
                if self.table1_ours is not None
                else Table("table1", "Table 1 — minimally interesting effect per metric", self.table1)
            ),
            "table2": Table(
                "table2",
                "Table 2 — Fligner-Killeen test of homogeneity of variances (p-values)",
                self.table2,
            ),
            "table3": Table(
                "table3",
                f"Table 3 — Welch t-test p-values, error discrepancy (bold: p < α_adj = {self.alpha_adj:.4g})",
                self.table3,
                sig(self.table3),
            ),
            "table4": Table(
                "table4",
                f"Table 4 — Welch t-test p-values, control signal; columns as in the paper: 'Total discrepancy' = ∫‖u‖, 'Mean value' = μ(‖u‖), 'Max. value' = max(‖u‖) (bold: p < α_adj = {self.alpha_adj:.4g})",
                self.table4,
                sig(self.table4),
            ),
            "sample_size": Table(
                "sample_size",
                f"Required sample size per group (power.t.test, α_adj = {self.alpha_adj:.4g}, power {self.power:g})",
                self.sample_size,
            ),
            "fligner": Table("fligner", "Fligner-Killeen tests (long form)", self.fligner),
            "welch": Table("welch", "Welch t-tests (long form)", self.welch),
            "median_order": Table(
                "median_order", "Median orderings stated in the paper's text vs ours", self.median_order
            ),
        }


def _is_sig(v: Any, level: float) -> bool:
    try:
        f = float(v)
    except (TypeError, ValueError):
        return False
    return bool(math.isfinite(f) and f < level)


# ------------------------------------------------------------------------------------------
# input checks


def _groups(df: pd.DataFrame, metric: str, controllers: tuple[str, ...]) -> dict[str, np.ndarray]:
    return {c: df.loc[df["controller"] == c, metric].to_numpy(dtype=float) for c in controllers}


def _validate(df: pd.DataFrame, controllers: tuple[str, ...]) -> pd.DataFrame:
    if not isinstance(df, pd.DataFrame):
        raise InvalidInputError(f"metrics must be a pandas DataFrame, got {type(df).__name__}")
    missing = [c for c in ("controller", "pair", *METRIC_NAMES) if c not in df.columns]
    if missing:
        raise InvalidInputError(f"metrics DataFrame lacks columns {missing}; has {list(df.columns)}")
    df = df.copy()
    df["controller"] = df["controller"].astype(str).str.lower()
    unknown = sorted(set(df["controller"]) - set(controllers))
    if unknown:
        raise InvalidInputError(f"unknown controllers {unknown}; expected {list(controllers)}")
    for c in controllers:
        n = int((df["controller"] == c).sum())
        if n < 2:
            raise InvalidInputError(f"controller {c!r} has {n} trials; at least 2 are needed")
    values = df[list(METRIC_NAMES)].to_numpy(dtype=float)
    if not np.all(np.isfinite(values)):
        raise InvalidInputError("metric columns contain non-finite values")
    return df


# ------------------------------------------------------------------------------------------
# the tables


def table1(effects: Mapping[str, float] | None = None) -> pd.DataFrame:
    """Table 1 in the paper's layout: rows total/mean/max, error and control columns.

    The paper does not state the units of δ_∫; they depend on how ∫ was evaluated (compare
    with the scale of ``total_*`` of :mod:`metrics`, which integrates over time in seconds).
    """
    eff = dict(MIN_INTERESTING_EFFECTS if effects is None else effects)
    return _error_control_layout(eff, "δ")


def fligner_long(
    df: pd.DataFrame, *, level: float, controllers: tuple[str, ...] = CONTROLLERS
) -> pd.DataFrame:
    """One Fligner-Killeen test per metric across the controllers (long form)."""
    from .stats import fligner_killeen

    rows = []
    for m in METRIC_NAMES:
        g = _groups(df, m, controllers)
        note = ""
        try:
            r = fligner_killeen(*[g[c] for c in controllers])
            stat, dof, p = r.statistic, r.df, r.p_value
        except InvalidInputError as exc:
            stat, dof, p, note = math.nan, float(len(controllers) - 1), math.nan, str(exc)
        rows.append(
            {
                "metric": m,
                "label": METRIC_LABELS[m],
                "statistic": stat,
                "df": dof,
                "p_value": p,
                "level": level,
                "rejected": _is_sig(p, level),
                "note": note,
            }
        )
    return pd.DataFrame(rows)


def welch_long(
    df: pd.DataFrame,
    *,
    alpha_adj: float,
    comparisons: tuple[tuple[str, str], ...] = COMPARISONS,
    controllers: tuple[str, ...] = CONTROLLERS,
) -> pd.DataFrame:
    """Welch t-test of every comparison for every metric (long form, raw p-values)."""
    from .stats import welch_t_test

    rows = []
    for m in METRIC_NAMES:
        g = _groups(df, m, controllers)
        for a, b in comparisons:
            note = ""
            try:
                r = welch_t_test(g[a], g[b])
                stat, dof, p = r.statistic, r.df, r.p_value
            except InvalidInputError as exc:
                stat, dof, p, note = math.nan, math.nan, math.nan, str(exc)
            rows.append(
                {
                    "metric": m,
                    "label": METRIC_LABELS[m],
                    "a": a,
                    "b": b,
                    "comparison": f"{CONTROLLER_LABELS.get(a, a)}-{CONTROLLER_LABELS.get(b, b)}",
                    "mean_a": float(np.mean(g[a])),
                    "mean_b": float(np.mean(g[b])),
                    "median_a": float(np.median(g[a])),
                    "median_b": float(np.median(g[b])),
                    "t": stat,
                    "df": dof,
                    "p_value": p,
                    "alpha_adj": alpha_adj,
                    "significant": _is_sig(p, alpha_adj),
                    "note": note,
                }
            )
    return pd.DataFrame(rows)


def sample_size_table(
    df: pd.DataFrame,
    *,
    effects: Mapping[str, float],
    alpha_adj: float,
    power: float,
    controllers: tuple[str, ...] = CONTROLLERS,
) -> pd.DataFrame:
    """Per metric: the groups' sample sds (ddof = 1, as R's ``sd``), their mean, the required
    n per group (``power.t.test``), ``ceil(n)``, the trials available and whether they suffice.
    """
    from .stats import sample_size

    n_avail = min(int((df["controller"] == c).sum()) for c in controllers)
    rows = []
    for m in METRIC_NAMES:
        g = _groups(df, m, controllers)
        sds = {c: float(np.std(g[c], ddof=1)) for c in controllers}
        sd_mean = float(np.mean(list(sds.values())))
        note = ""
        try:
            n_req = float(sample_size(float(effects[m]), sd_mean, alpha_adj, power))
            n_ceil = int(math.ceil(n_req))
        except InvalidInputError as exc:
            n_req, n_ceil, note = math.nan, None, str(exc)
        rows.append(
            {
                "metric": m,
                "label": METRIC_LABELS[m],
                "delta": float(effects[m]),
                **{f"sd_{c}": sds[c] for c in controllers},
                "sd_mean": sd_mean,
                "alpha_adj": alpha_adj,
                "power": power,
                "n_required": n_req,
                "n_required_ceil": n_ceil,
                "n_available": n_avail,
                "sufficient": bool(n_ceil is not None and n_ceil <= n_avail),
                "note": note,
            }
        )
    return pd.DataFrame(rows)


def _error_control_layout(values: Mapping[str, float], what: str) -> pd.DataFrame:
    """Rows total/mean/max; columns: error metric, ``what`` (error), control metric, ``what`` (control)."""
    rows = [
        {
            "error metric": METRIC_LABELS[e],
            f"{what} (error)": float(values[e]),
            "control metric": METRIC_LABELS[c],
            f"{what} (control)": float(values[c]),
        }
        for e, c in zip(ERROR_METRICS, CONTROL_METRICS, strict=True)
    ]
    return pd.DataFrame(rows, index=pd.Index(["total", "mean", "max"], name="metric"))


def paper_layout_table2(p_values: Mapping[str, float]) -> pd.DataFrame:
    """Table 2 layout: rows total/mean/max; error metric, p, control metric, p."""
    return _error_control_layout(p_values, "p")


def paper_layout_pairwise(
    p_values: Mapping[str, Mapping[tuple[str, str], float]], metrics: tuple[str, ...]
) -> pd.DataFrame:
    """Tables 3/4 layout: rows TIDFL, TAC; columns ``"<group> / TIDFL"``, ``"<group> / TPID"``
    per metric group (Total discrepancy, Mean value, Max. value); NaN is the paper's "-"."""
    cells = {
        ("TIDFL", "TIDFL"): None,
        ("TIDFL", "TPID"): ("tidfl", "tpid"),
        ("TAC", "TIDFL"): ("tidfl", "tac"),
        ("TAC", "TPID"): ("tpid", "tac"),
    }
    data: dict[str, list[float]] = {}
    for m in metrics:
        title = _GROUP_TITLES[_KIND[m]]
        for col in ("TIDFL", "TPID"):
            vals = []
            for row in ("TIDFL", "TAC"):
                key = cells[(row, col)]
                vals.append(math.nan if key is None else float(p_values[m][key]))
            data[f"{title} / {col}"] = vals
    return pd.DataFrame(data, index=pd.Index(["TIDFL", "TAC"], name="controller"))


def compare_with_paper(
    fligner: pd.DataFrame, welch: pd.DataFrame, *, alpha_adj: float, fligner_level: float | None = None
) -> pd.DataFrame:
    """Side by side, one row per cell of Tables 2-4: paper p, our p, each decision at the level
    (α_adj for Welch; ``fligner_level``, default α_adj, for Fligner-Killeen) and a verdict:
    ``"agree"`` (same decision), ``"disagree"`` or ``"not computed"`` (our p is NaN)."""
    level_f = alpha_adj if fligner_level is None else fligner_level
    rows = []

    def add(table, metric, comparison, paper_p, our_p, level, extra=""):
        ours_ok = our_p is not None and math.isfinite(float(our_p))
        paper_dec = "reject H0" if paper_p < level else "keep H0"
        our_dec = ("reject H0" if our_p < level else "keep H0") if ours_ok else "n/a"
        verdict = "not computed" if not ours_ok else ("agree" if paper_dec == our_dec else "disagree")
        rows.append(
            {
                "table": table,
                "metric": metric,
                "label": METRIC_LABELS[metric],
                "comparison": comparison,
                "paper_p": float(paper_p),
                "our_p": float(our_p) if ours_ok else math.nan,
                "level": float(level),
                "paper_decision": paper_dec,
                "our_decision": our_dec,
                "verdict": verdict,
                "our_direction": extra,
            }
        )

    fl = fligner.set_index("metric")
    for m in METRIC_NAMES:
        add("Table 2", m, "all (variances)", PAPER_TABLE2[m], fl.loc[m, "p_value"], level_f)
    w = welch.set_index(["metric", "a", "b"])
    for table, paper in (("Table 3", PAPER_TABLE3), ("Table 4", PAPER_TABLE4)):
        for m, cells in paper.items():
            for (a, b), p in cells.items():
                r = w.loc[(m, a, b)]
                la, lb = CONTROLLER_LABELS[a], CONTROLLER_LABELS[b]
                rel = ">" if r["mean_a"] > r["mean_b"] else ("<" if r["mean_a"] < r["mean_b"] else "=")
                direction = f"mean {la} {rel} mean {lb}"
                add(table, m, f"{la}-{lb}", p, r["p_value"], alpha_adj, direction)
    return pd.DataFrame(rows)


#: Tie rule of :func:`median_order_check`: two medians within this fraction of the larger
#: magnitude are a tie (neither the paper's ordering nor its reverse), e.g. 0.1051 vs 0.1049.
MEDIAN_TIE_RTOL: float = 0.01


def median_order_check(df: pd.DataFrame, *, tie_rtol: float = MEDIAN_TIE_RTOL) -> pd.DataFrame:
    """Each median ordering stated in the paper's text (:data:`PAPER_MEDIAN_ORDER`) vs ours.

    Verdict: ``"tie"`` if ``|m_a − m_b| ≤ tie_rtol · max(|m_a|, |m_b|)`` (the stated rule, also
    in the column ``tie_rule``), else ``"agree"`` if ours is ordered as the paper says, else
    ``"disagree"``."""
    if not (math.isfinite(tie_rtol) and 0 <= tie_rtol < 1):
        raise InvalidInputError(f"tie_rtol must be in [0, 1), got {tie_rtol!r}")
    rows = []
    for m, hi, lo, quote in PAPER_MEDIAN_ORDER:
        med_hi = float(df.loc[df["controller"] == hi, m].median())
        med_lo = float(df.loc[df["controller"] == lo, m].median())
        rel = abs(med_hi - med_lo) / max(abs(med_hi), abs(med_lo)) if max(abs(med_hi), abs(med_lo)) > 0 else 0.0
        verdict = "tie" if rel <= tie_rtol else ("agree" if med_hi > med_lo else "disagree")
        rows.append(
            {
                "metric": m,
                "label": METRIC_LABELS[m],
                "paper_claim": f"median {CONTROLLER_LABELS[hi]} > median {CONTROLLER_LABELS[lo]}",
                "paper_text": quote,
                "our_median_larger": med_hi,
                "our_median_smaller": med_lo,
                "relative_difference": rel,
                "tie_rule": f"tie if within {tie_rtol:.0%} of the larger",
                "verdict": verdict,
            }
        )
    return pd.DataFrame(rows)


def table1_ours(df: pd.DataFrame, effects: Mapping[str, float], controllers: tuple[str, ...] = CONTROLLERS) -> pd.DataFrame:
    """Our side of Table 1: per metric the δ used (the paper's, or an override), our range of
    the controllers' medians, our largest |difference of means| between two controllers, and
    δ divided by it (≫ 1: the paper's δ is far beyond any difference on our scale)."""
    rows = []
    for m in METRIC_NAMES:
        g = _groups(df, m, controllers)
        med = [float(np.median(g[c])) for c in controllers]
        means = {c: float(np.mean(g[c])) for c in controllers}
        dmax = max(abs(means[a] - means[b]) for a, b in COMPARISONS)
        rows.append({
            "metric": METRIC_LABELS[m],
            "unit": METRIC_UNITS[m],
            "δ used": float(effects[m]),
            "our medians, min": min(med),
            "our medians, max": max(med),
            "our largest |Δ mean|": dmax,
            "δ / largest |Δ mean|": float(effects[m]) / dmax if dmax > 0 else math.nan,
        })
    return pd.DataFrame(rows, index=pd.Index(list(METRIC_NAMES), name="key"))


def compute_tables(
    metrics: pd.DataFrame,
    *,
    effects: Mapping[str, float] | None = None,
    alpha: float = ALPHA,
    power: float = POWER,
    fligner_level: float | None = None,
    controllers: tuple[str, ...] = CONTROLLERS,
) -> TablesResult:
    """Run the paper's procedure on per-trial metrics.

    Args:
        metrics: DataFrame with ``controller``, ``pair`` and the six metric columns.
        effects: overrides of :data:`MIN_INTERESTING_EFFECTS` (partial dicts allowed).
        alpha: α_analysis (0.05); α_adj = alpha / K with K = a (a − 1) / 2.
        power: target power of the sample-size calculation (0.85).
        fligner_level: level at which a Fligner-Killeen p-value counts as "variances differ"
            in the comparison with the paper (default α_adj).
        controllers: group order (default tidfl, tpid, tac; the paper's three).

    Raises:
        InvalidInputError: missing columns, unknown controllers, < 2 trials per controller,
            non-finite metric values.
    """
    if tuple(controllers) != CONTROLLERS:
        raise InvalidInputError(f"controllers must be {CONTROLLERS} (the paper's tables)")
    df = _validate(metrics, controllers)
    eff = dict(MIN_INTERESTING_EFFECTS)
    if effects:
        bad = sorted(set(effects) - set(METRIC_NAMES))
        if bad:
            raise InvalidInputError(f"unknown metrics in effects: {bad}; known {list(METRIC_NAMES)}")
        eff.update({k: float(v) for k, v in effects.items()})
    for k, v in eff.items():
        if not (math.isfinite(v) and v > 0):
            raise InvalidInputError(f"effect {k} must be finite and > 0, got {v}")
    k_cmp = len(controllers) * (len(controllers) - 1) // 2
    alpha_adj = alpha / k_cmp
    fl = fligner_long(df, level=alpha_adj if fligner_level is None else fligner_level)
    we = welch_long(df, alpha_adj=alpha_adj)
    ss = sample_size_table(df, effects=eff, alpha_adj=alpha_adj, power=power)
    ours = {
        m: {(r.a, r.b): float(r.p_value) for r in we[we.metric == m].itertuples()}
        for m in METRIC_NAMES
    }
    notes = []
    n_per = {c: int((df["controller"] == c).sum()) for c in controllers}
    if len(set(n_per.values())) > 1:
        notes.append(f"unequal numbers of trials per controller: {n_per}")
    for frame in (fl, we, ss):
        for r in frame[frame["note"] != ""].itertuples():
            notes.append(f"{r.metric}: {r.note}")
    return TablesResult(
        alpha=alpha,
        alpha_adj=alpha_adj,
        power=power,
        effects=eff,
        n_per_controller=n_per,
        table1=table1(eff),
        fligner=fl,
        welch=we,
        sample_size=ss,
        table2=paper_layout_table2(dict(zip(fl["metric"], fl["p_value"], strict=True))),
        table3=paper_layout_pairwise(ours, ERROR_METRICS),
        table4=paper_layout_pairwise(ours, CONTROL_METRICS),
        comparison=compare_with_paper(fl, we, alpha_adj=alpha_adj, fligner_level=fligner_level),
        median_order=median_order_check(df),
        notes=tuple(notes),
        table1_ours=table1_ours(df, eff, controllers),
    )


def paper_tables() -> dict[str, pd.DataFrame]:
    """The paper's Tables 1-4 in the same layout as ours (for side-by-side display)."""
    return {
        "table1": table1(),
        "table2": paper_layout_table2(PAPER_TABLE2),
        "table3": paper_layout_pairwise(PAPER_TABLE3, ERROR_METRICS),
        "table4": paper_layout_pairwise(PAPER_TABLE4, CONTROL_METRICS),
    }


def with_units(df: pd.DataFrame, units: Mapping[str, str] | None = None) -> pd.DataFrame:
    """A copy of ``df`` whose metric columns read ``"name (label) [unit]"`` (for display and
    the appendix: a per-trial table is unreadable without its units)."""
    units = dict(METRIC_UNITS if units is None else units)
    ren = {c: f"{c} ({METRIC_LABELS[c]}) [{units[c]}]" if c in METRIC_LABELS and METRIC_LABELS[c] != c else f"{c} [{units[c]}]"
           for c in df.columns if c in units}
    return df.rename(columns=ren)


# ------------------------------------------------------------------------------------------
# writers


def format_p(v: Any) -> str:
    """Format a cell: NaN/None -> "-", bool -> yes/no, floats with 3 significant digits
    (scientific below 1e-3 or at/above 1e5), ints as is, anything else ``str``."""
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "-"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        if f == 0.0:
            return "0"
        if abs(f) < 1e-3 or abs(f) >= 1e5:
            return f"{f:.2e}"
        return f"{f:.3g}"
    return str(v)


def _as_table(obj: Table | pd.DataFrame, name: str = "table") -> Table:
    if isinstance(obj, Table):
        return obj
    if isinstance(obj, pd.DataFrame):
        return Table(name, name, obj)
    raise InvalidInputError(f"expected a Table or DataFrame, got {type(obj).__name__}")


def _md_escape(s: str) -> str:
    return s.replace("\\", "\\\\").replace("|", "\\|").replace("\n", " ")


def _auto_index(df: pd.DataFrame, index: bool | None) -> bool:
    if index is not None:
        return bool(index)
    return not (isinstance(df.index, pd.RangeIndex) and df.index.name is None)


def to_markdown(
    table: Table | pd.DataFrame, *, index: bool | None = None, bold: pd.DataFrame | None = None
) -> str:
    """A GitHub-flavoured Markdown pipe table (no ``tabulate`` needed).

    Cells are formatted by :func:`format_p`; ``|`` is escaped; cells where ``bold`` (or the
    :class:`Table`'s mask) is true are wrapped in ``**``.  Numeric columns are right-aligned.
    ``index=None`` writes the index unless it is an unnamed RangeIndex.
    """
    t = _as_table(table)
    df = t.data
    index = _auto_index(df, index)
    mask = bold if bold is not None else t.bold
    cols = [str(c) for c in df.columns]
    header = ([str(df.index.name or "")] if index else []) + cols
    numeric = [pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c]) for c in df.columns]
    align = (["---"] if index else []) + ["---:" if n else "---" for n in numeric]
    lines = [
        "| " + " | ".join(_md_escape(h) for h in header) + " |",
        "| " + " | ".join(align) + " |",
    ]
    for i, (idx, row) in enumerate(df.iterrows()):
        cells = []
        if index:
            cells.append(_md_escape(format_p(idx)))
        for j, v in enumerate(row.tolist()):
            s = _md_escape(format_p(v))
            if mask is not None and bool(mask.iloc[i, j]) and s != "-":
                s = f"**{s}**"
            cells.append(s)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_csv(table: Table | pd.DataFrame, path: str | Path, *, index: bool | None = None) -> Path:
    """Write the numeric data as CSV (full precision; ``index`` as in :func:`to_markdown`)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    df = _as_table(table).data
    df.to_csv(p, index=_auto_index(df, index))
    return p


def write_markdown(table: Table | pd.DataFrame, path: str | Path, *, index: bool | None = None) -> Path:
    """Write :func:`to_markdown` (with the caption as a heading line if it is a Table)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    t = _as_table(table, p.stem)
    text = (f"**{_md_escape(t.caption)}**\n\n" if isinstance(table, Table) else "") + to_markdown(t, index=index)
    p.write_text(text, encoding="utf-8")
    return p


def write_tables(tables: Mapping[str, Table | pd.DataFrame], out_dir: str | Path) -> list[Path]:
    """Write every table as ``<name>.csv`` and ``<name>.md`` in ``out_dir``; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list[Path] = []
    for name, table in tables.items():
        paths.append(write_csv(table, out / f"{name}.csv"))
        paths.append(write_markdown(table, out / f"{name}.md"))
    return paths


# ------------------------------------------------------------------------------------------
# the campaign as a whole: failures, complete pairs, the paper's tables, paired additions


@dataclass(frozen=True)
class CampaignAnalysis:
    """What :func:`campaign_analysis` derives from a campaign's metrics frame.

    ``result`` holds the paper's Tables 1-4 on the complete pairs (``None`` with a note when
    they cannot be computed); the other frames are the additions (see
    :mod:`dqadmittance.analysis.claims`).  ``fault_injected`` lists the trials with sensor
    faults injected by the bench (:func:`~dqadmittance.analysis.claims.fault_injected_table`);
    their ``n_fault_injected_pairs`` pairs are in none of the other frames and not in
    ``n_pairs`` (the pairs of the controller comparison).
    """

    result: TablesResult | None
    complete: pd.DataFrame
    excluded: pd.DataFrame
    failures: pd.DataFrame
    failure_tests: pd.DataFrame
    paired: pd.DataFrame
    claims: pd.DataFrame
    added: pd.DataFrame
    n_pairs: int
    n_complete: int
    notes: tuple[str, ...] = field(default_factory=tuple)
    fault_injected: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=["trial", "controller", "pair", "faults", "outcome", "reason"]))
    n_fault_injected_pairs: int = 0
    #: TAC trials (any status) in which M + D̄ left the positive-definite set (claims.md_indefinite_table)
    md_indefinite: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=["trial", "pair", "status", "reason", "md_indefinite_steps"]))
    #: TAC trials with the count (md_indefinite_steps known), any status
    n_tac_counted: int = 0
    #: the ablation of D̄ (only where the frame has "tac_nodbar"): paired statistics of TAC vs TAC
    #: without D̄ on their own complete pairs, and their failure tests
    ablation_paired: pd.DataFrame = field(default_factory=pd.DataFrame)
    ablation_failure_tests: pd.DataFrame = field(default_factory=pd.DataFrame)
    n_ablation_complete: int = 0

    def failure_tables(self) -> dict[str, Table]:
        """The failures, their tests, the excluded pairs and — only where there are any — the
        trials with injected faults (``fault_injected``)."""
        injected = {}
        if len(self.fault_injected):
            injected["fault_injected"] = Table(
                "fault_injected",
                f"Fault injected: {len(self.fault_injected)} trials with sensor faults injected by the bench, on "
                f"{self.n_fault_injected_pairs} pairs left out of the controller comparison (not controller failures; "
                "outcome = the trial's status)",
                self.fault_injected,
            )
        return {
            "failures": Table("failures", "Failures per controller (diverged / safety_stop; sensor_fault and not finished listed separately)", self.failures),
            "failure_tests": Table(
                "failure_tests",
                "Paired tests of the failure indicators: Cochran's Q (all controllers) and exact McNemar (pairwise), Holm and Bonferroni adjusted",
                self.failure_tests,
            ),
            "excluded_pairs": Table(
                "excluded_pairs",
                f"Pairs excluded from the paper's tables ({self.n_pairs - self.n_complete} of {self.n_pairs}): who made each pair incomplete",
                self.excluded,
            ),
            **injected,
        }

    def paired_tables(self) -> dict[str, Table]:
        return {
            "paired": Table(
                "paired",
                "Paired analysis (addition) on the complete pairs: paired t and Wilcoxon signed-rank (raw, Holm, Bonferroni over the 3 comparisons "
                "of a metric), median of per-pair ratios a/b with a 95 % bootstrap CI, Hedges' g_z of the differences with its CI, and the paper's "
                "Welch p (raw; the paper compares it with α/3)",
                self.paired,
            )
        }

    def claims_tables(self) -> dict[str, Table]:
        return {"claims": Table("claims", "The paper's claims judged on the paired data (rule: see the text above the table)", self.claims)}

    def added_tables(self) -> dict[str, Table]:
        out = {"added_metrics": Table("added_metrics", "Added metrics (not in the paper's tables), per controller on the complete pairs", self.added)}
        if self.n_tac_counted:
            out["md_indefinite"] = Table(
                "md_indefinite",
                f"TAC trials (any status) in which M + D̄ was not positive definite at some step: {len(self.md_indefinite)} of "
                f"{self.n_tac_counted} (an indefinite step counts against cond(M + D̄) < cond(M))",
                self.md_indefinite,
            )
        return out

    def ablation_tables(self) -> dict[str, Table]:
        """The ablation of D̄ (empty without "tac_nodbar" trials)."""
        if not len(self.ablation_paired) and not len(self.ablation_failure_tests):
            return {}
        return {
            "ablation_paired": Table(
                "ablation_paired",
                f"Ablation of D̄: TAC vs TAC without D̄ on their {self.n_ablation_complete} complete pairs (both 'ok'): paired t, "
                "Wilcoxon, median per-pair ratio TAC / TAC w/o D̄ with its 95 % bootstrap CI, Hedges' g_z",
                self.ablation_paired,
            ),
            "ablation_failure_tests": Table(
                "ablation_failure_tests", "Ablation of D̄: exact McNemar test of the failure indicators of TAC and TAC without D̄",
                self.ablation_failure_tests,
            ),
        }


def _added_summary(df: pd.DataFrame, metrics: tuple[str, ...], controllers: tuple[str, ...]) -> pd.DataFrame:
    rows = []
    for m in metrics:
        if m not in df.columns:
            continue
        for c in controllers:
            v = pd.to_numeric(df.loc[df["controller"] == c, m], errors="coerce").to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if not v.size:
                continue
            rows.append({"metric": m, "label": METRIC_LABELS.get(m, m), "controller": c, "n": int(v.size),
                         "median": float(np.median(v)), "mean": float(np.mean(v)), "min": float(np.min(v)),
                         "max": float(np.max(v)), "trials_nonzero": int(np.sum(v != 0))})
    return pd.DataFrame(rows, columns=["metric", "label", "controller", "n", "median", "mean", "min", "max", "trials_nonzero"])


def campaign_analysis(
    df: pd.DataFrame,
    *,
    seed: int = 0,
    n_boot: int = 2000,
    alpha: float = ALPHA,
    controllers: tuple[str, ...] = CONTROLLERS,
) -> CampaignAnalysis:
    """Failures as outcomes, the paper's tables on the complete pairs, and the paired additions.

    Args:
        df: the campaign's metrics frame, one row per trial (``controller, pair, status,
            reason`` and the metric columns; unfinished trials may be rows with status
            ``"error"``; a ``fault_injected`` column marks the trials with injected sensor
            faults, whose pairs are left out of every comparison: :mod:`.claims`).
        seed, n_boot: the bootstrap's seed and resamples (:mod:`.claims`).
        alpha: α_analysis of the paper (α_adj = α/3 for its tables) and the level of the claims.

    Trials of ``"tac_nodbar"`` (TAC without D̄, the ablation; not in the paper) are left out of
    the paper's tables, the failure tests and the paired analysis; where TAC is there too they
    get their own row in the failure counts, the ablation's paired statistics and McNemar test
    on the pairs where TAC and TAC without D̄ both finished (``ablation_*``) and the claims
    "D̄ improves ..." (:data:`~dqadmittance.analysis.claims.ABLATION_CLAIMS`).  ``md_indefinite``
    lists the TAC trials (any status) in which M + D̄ left the positive-definite set.
    """
    from .claims import (
        ABLATION,
        complete_pairs,
        evaluate_claims,
        failure_table,
        failure_tests,
        fault_injected_pairs,
        fault_injected_table,
        md_indefinite_steps,
        md_indefinite_table,
        paired_long,
    )
    from .metrics import ADDED_METRICS

    if not isinstance(df, pd.DataFrame):
        raise InvalidInputError(f"metrics must be a pandas DataFrame, got {type(df).__name__}")
    names = df["controller"].astype(str).str.lower()
    d = df[names.isin(controllers)].copy()
    # the ablation of D̄ (TAC without D̄, not in the paper): its own rows and family, beside the paper's
    ablation = ABLATION[0] in controllers and bool((names == ABLATION[1]).any())
    with_ablation = df[names.isin((*controllers, ABLATION[1]) if ablation else controllers)].copy()
    metric_cols = [m for m in METRIC_NAMES if m in d.columns]
    complete, excluded = complete_pairs(d, metric_cols, controllers=controllers)
    injected = fault_injected_table(d)
    injected_pairs = fault_injected_pairs(d)
    n_pairs = int(d["pair"].nunique()) - len(injected_pairs)
    n_complete = int(complete["pair"].nunique()) if len(complete) else 0
    notes: list[str] = []
    if len(injected):
        outcomes = injected["outcome"].value_counts().sort_index()
        others = int(d["pair"].isin(injected_pairs).sum()) - len(injected)
        notes.append(
            f"{len(injected)} trials with injected faults ({', '.join(f'{n} {s}' for s, n in outcomes.items())}) on "
            f"{len(injected_pairs)} pairs: not counted as controller failures; these pairs are left out of the controller "
            "comparison (failure counts and tests, the paper's tables, the paired analysis, the claims)"
            + (f" with the {others} trials without a fault on them" if others else "")
            + "; the trials are listed in the table fault_injected."
        )
    if len(excluded):
        why = "; ".join(f"pair {r.pair}: {CONTROLLER_LABELS.get(r.controller, r.controller)}"
                        + (f" ({r.id})" if r.id else "") + f" {r.status}"
                        + (f" — {r.reason}" if r.reason else "") for r in excluded.itertuples())
        notes.append(
            f"The paper's tables and the paired analysis use the {n_complete} complete pairs (every controller finished 'ok'); "
            f"{n_pairs - n_complete} of {n_pairs} pairs excluded from the statistics of the metrics (not from the failure counts): {why}."
        )
    result = None
    try:
        result = compute_tables(complete, alpha=alpha, controllers=controllers)
    except InvalidInputError as err:
        notes.append(f"The paper's tables could not be computed on the complete pairs: {err}.")
    paired_metrics = [m for m in (*METRIC_NAMES, "max_u_late", "total_u_late") if m in complete.columns]
    paired = paired_long(complete, paired_metrics, seed=seed, n_boot=n_boot, complete=True) if n_complete else pd.DataFrame()
    if len(paired):
        paired.insert(1, "label", paired["metric"].map(lambda m: METRIC_LABELS.get(m, m)))
        paired.insert(4, "comparison", [f"{CONTROLLER_LABELS.get(a, a)}-{CONTROLLER_LABELS.get(b, b)}" for a, b in zip(paired["a"], paired["b"], strict=True)])
    ab_paired, ab_tests, n_ab = pd.DataFrame(), pd.DataFrame(), 0
    if ablation:
        ab = with_ablation[with_ablation["controller"].astype(str).str.lower().isin(ABLATION)]
        ab_complete, _ = complete_pairs(ab, metric_cols, controllers=ABLATION)
        n_ab = int(ab_complete["pair"].nunique()) if len(ab_complete) else 0
        ab_metrics = [m for m in (*METRIC_NAMES, "max_u_late", "total_u_late") if m in ab_complete.columns]
        if n_ab:
            ab_paired = paired_long(ab_complete, ab_metrics, comparisons=[ABLATION], seed=seed, n_boot=n_boot, complete=True)
            ab_paired.insert(1, "label", ab_paired["metric"].map(lambda m: METRIC_LABELS.get(m, m)))
        ab_tests = failure_tests(ab, controllers=ABLATION)
        ab_tests = ab_tests[ab_tests["test"] != "Cochran's Q"].reset_index(drop=True)  # two controllers: McNemar only
        notes.append(
            f"Ablation of D̄ (TAC without D̄, not in the paper): its {int((with_ablation['controller'] == ABLATION[1]).sum())} trials "
            "are left out of the paper's tables and tests; TAC vs TAC without D̄ is judged on their own "
            f"{n_ab} complete pairs (section 'Ablation: TAC without D̄')."
        )
    tac_rows = with_ablation[with_ablation["controller"].astype(str).str.lower() == "tac"]
    n_tac_counted = int(md_indefinite_steps(tac_rows).notna().sum()) if len(tac_rows) else 0
    return CampaignAnalysis(
        result=result,
        complete=complete,
        excluded=excluded,
        failures=failure_table(with_ablation, controllers=(*controllers, ABLATION[1]) if ablation else controllers),
        failure_tests=failure_tests(d, controllers=controllers),
        paired=paired,
        claims=evaluate_claims(with_ablation, seed=seed, n_boot=n_boot, alpha=alpha),
        added=_added_summary(complete, ADDED_METRICS, controllers),
        n_pairs=n_pairs,
        n_complete=n_complete,
        notes=tuple(notes),
        fault_injected=injected,
        n_fault_injected_pairs=len(injected_pairs),
        md_indefinite=md_indefinite_table(with_ablation),
        n_tac_counted=n_tac_counted,
        ablation_paired=ab_paired,
        ablation_failure_tests=ab_tests,
        n_ablation_complete=n_ab,
    )
