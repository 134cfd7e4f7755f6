"""One self-contained HTML report of the Section 5 reproduction, as a document.

:func:`write_report` renders ``report.html`` from the Jinja2 template
``templates/report.html.j2`` (autoescaped; the prose is editable text in the template): an
introduction (the paper, the controllers, the metrics with units), the paper's tables with
ours beside, the failures, the figures with captions saying which paper figure each
reproduces, how the simulation departs from the paper (:mod:`dqadmittance.departures`), why
our results differ (:func:`why_we_differ`, computed from the data), the additions (paired
analysis, claims, added metrics), collapsible appendices (per-trial metrics, configuration as
TOML) and the provenance.  PNG figures are embedded as base64 data URIs; CSS inline; no
scripts, no external references.  Every table is also written as CSV and Markdown beside it.
The statements of agreement and disagreement with the paper are generated from the comparison
DataFrame of :func:`dqadmittance.analysis.tables.compare_with_paper`.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import re
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InvalidInputError
from .metrics import CONTROL_METRICS, METRIC_LABELS, METRIC_NAMES, METRIC_UNITS, TRANSIENT_S, get_array, require_full_rate
from .tables import CONTROLLER_LABELS, CONTROLLERS, Table, format_p, paper_tables, with_units, write_tables

__all__ = [
    "ReportSection",
    "write_report",
    "agreement_statements",
    "median_statements",
    "html_table",
    "TABLE_SCROLL",
    "TABLE_SCROLL_CSS",
    "failures_section",
    "paired_section",
    "claims_section",
    "added_metrics_section",
    "ablation_section",
    "campaign_sections",
    "why_we_differ",
    "gravity_share",
    "to_toml_text",
    "PAPER_CITATION",
]

TEMPLATE_DIR = Path(__file__).with_name("templates")

#: The paper reproduced (from the text in shared/paper; venue and year are not in that text).
PAPER_CITATION: dict[str, Any] = {
    "title": "Task-Space Admittance Controller with Adaptive Inertia Matrix Conditioning",
    "authors": ("Mariana de Paula Assis Fonseca", "Bruno Vilhena Adorno", "Philippe Fraisse"),
    "short": "Fonseca, Adorno, Fraisse",
    "affiliations": (
        "Graduate Program in Electrical Engineering, Universidade Federal de Minas Gerais (UFMG), Belo Horizonte, Brazil",
        "Department of Electrical and Electronic Engineering, The University of Manchester, Manchester, UK",
        "LIRMM UMR 5506 CNRS, Université de Montpellier, Montpellier, France",
    ),
}

#: the class of the container every HTML table of the reports sits in, and its CSS rule (in each
#: page's style sheet): a table wider than the page scrolls sideways instead of being cut
TABLE_SCROLL = "table-scroll"
TABLE_SCROLL_CSS = ".table-scroll{overflow-x:auto;max-width:100%}"


def _e(s: Any) -> str:
    return html.escape(str(s), quote=True)


def _is_num(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def html_table(
    table: Table | pd.DataFrame,
    *,
    caption: str | None = None,
    index: bool | None = None,
    row_class: Sequence[str] | None = None,
) -> str:
    """Render a DataFrame (or :class:`Table`, whose ``bold`` mask is honoured) as an HTML table;
    cells are formatted with :func:`format_p` and escaped. The table sits in a
    ``<div class="table-scroll">`` (:data:`TABLE_SCROLL_CSS`: a wide table scrolls sideways
    instead of being cut at the page's width)."""
    if isinstance(table, Table):
        df, bold, cap = table.data, table.bold, caption or table.caption
    elif isinstance(table, pd.DataFrame):
        df, bold, cap = table, None, caption
    else:
        raise InvalidInputError(f"expected a Table or DataFrame, got {type(table).__name__}")
    if index is None:
        index = not (isinstance(df.index, pd.RangeIndex) and df.index.name is None)
    out = [f'<div class="{TABLE_SCROLL}"><table>']
    if cap:
        out.append(f"<caption>{_e(cap)}</caption>")
    head = ([f'<th class="txt">{_e(df.index.name or "")}</th>'] if index else []) + [
        f"<th>{_e(c)}</th>" for c in df.columns
    ]
    out.append("<thead><tr>" + "".join(head) + "</tr></thead><tbody>")
    for i, (idx, row) in enumerate(df.iterrows()):
        cls = f' class="{_e(row_class[i])}"' if row_class is not None else ""
        cells = [f'<th class="txt">{_e(format_p(idx))}</th>'] if index else []
        for j, (col, v) in enumerate(zip(df.columns, row.tolist(), strict=True)):
            s = _e(format_p(v))
            if bold is not None and bool(bold.iloc[i, j]) and s != "-":
                s = f"<b>{s}</b>"
            klass = [] if _is_num(v) else ["txt"]
            if col == "verdict":
                klass.append("verdict")
            kattr = f' class="{" ".join(klass)}"' if klass else ""
            cells.append(f"<td{kattr}>{s}</td>")
        out.append(f"<tr{cls}>" + "".join(cells) + "</tr>")
    out.append("</tbody></table></div>")
    return "\n".join(out)


def agreement_statements(comparison: pd.DataFrame) -> list[str]:
    """Plain sentences from the paper-vs-ours comparison, one per cell plus a summary.

    Expects the columns of :func:`~dqadmittance.analysis.tables.compare_with_paper`
    (``table, label, comparison, paper_p, our_p, level, paper_decision, our_decision,
    verdict``; ``our_direction`` optional).  Returns ``[]`` if they are absent.
    """
    need = {"table", "label", "comparison", "paper_p", "our_p", "level", "verdict"}
    if comparison is None or not need.issubset(comparison.columns):
        return []
    out = []
    counts = comparison["verdict"].value_counts().to_dict()
    n = len(comparison)
    out.append(
        f"Summary: of {n} paper cells, {counts.get('agree', 0)} have the same decision as ours, "
        f"{counts.get('disagree', 0)} a different one"
        + (f", {counts['not computed']} could not be computed" if counts.get("not computed") else "")
        + "."
    )

    def sig_word(p: float, level: float) -> str:
        return "significant" if p < level else "not significant"

    for r in comparison.itertuples():
        what = f"{r.table}, {r.label}, {r.comparison}"
        if r.verdict == "not computed" or not math.isfinite(float(r.our_p)):
            out.append(f"{what}: the paper reports p = {format_p(r.paper_p)}; ours could not be computed.")
            continue
        paper_s = sig_word(r.paper_p, r.level)
        our_s = sig_word(r.our_p, r.level)
        direction = getattr(r, "our_direction", "") or ""
        dtxt = f" ({direction} in our data)" if direction else ""
        if r.verdict == "agree":
            out.append(
                f"{what}: agree — {'both significant' if paper_s == 'significant' else 'neither significant'}"
                f" at {format_p(r.level)} "
                f"(paper p = {format_p(r.paper_p)}, ours p = {format_p(r.our_p)}){dtxt}."
            )
        else:
            out.append(
                f"{what}: disagree — the paper is {paper_s} (p = {format_p(r.paper_p)}), "
                f"ours is {our_s} (p = {format_p(r.our_p)}) at {format_p(r.level)}{dtxt}."
            )
    return out


def median_statements(median_order: pd.DataFrame) -> list[str]:
    """Sentences for the median orderings stated in the paper's text vs ours (the
    ``median_order`` table of :class:`~dqadmittance.analysis.tables.TablesResult`)."""
    need = {"label", "paper_claim", "verdict", "our_median_larger", "our_median_smaller"}
    if median_order is None or not need.issubset(median_order.columns):
        return []
    out = []
    for r in median_order.itertuples():
        out.append(
            f"{r.label}: the paper's text says {r.paper_claim}; our medians are "
            f"{format_p(r.our_median_larger)} vs {format_p(r.our_median_smaller)}: "
            + (f"tie ({r.tie_rule})" if r.verdict == "tie" and hasattr(r, "tie_rule") else str(r.verdict))
            + "."
        )
    return out


# ------------------------------------------------------------------------------------------
# sections beyond the paper (each a separate function; rendered by write_report)


@dataclass(frozen=True)
class ReportSection:
    """A report section: a title, plain-text paragraphs (escaped), a list of bullet points
    and tables (each also written as CSV + Markdown).  ``before_tables``: shown before the
    paper's tables (else after them)."""

    title: str
    paragraphs: tuple[str, ...] = ()
    bullets: tuple[str, ...] = ()
    tables: Mapping[str, Table | pd.DataFrame] = field(default_factory=dict)
    before_tables: bool = False


def failures_section(analysis: Any) -> ReportSection:
    """"Failures": per controller counts and reasons, Cochran's Q and exact McNemar, the
    pairs excluded from the paper's tables and, where there are any, the trials with injected
    sensor faults, which are not counted (``analysis``: a
    :class:`~dqadmittance.analysis.tables.CampaignAnalysis`)."""
    ft = analysis.failures
    bullets = []
    injected = getattr(analysis, "fault_injected", None)
    n_injected = 0 if injected is None else len(injected)
    if n_injected:
        outcomes = injected["outcome"].value_counts().sort_index()
        bullets.append(
            f"{n_injected} trials with injected faults: {', '.join(f'{n} {s}' for s, n in outcomes.items())} "
            f"(not counted as controller failures; their {analysis.n_fault_injected_pairs} pairs are left out of the comparison, "
            "table fault_injected)"
        )
    for r in ft.itertuples():
        bullets.append(
            f"{r.controller.upper()}: {r.failures} controller failures of {r.trials} pairs "
            f"({r.diverged} diverged, {r.safety_stop} safety stops); {r.sensor_fault} sensor faults (not a controller failure); "
            f"{r.not_finished} not finished" + (f" — {r.reasons}" if r.reasons else "")
        )
    tests = analysis.failure_tests
    for r in tests.itertuples():
        if r.test == "Cochran's Q":
            bullets.append(f"Cochran's Q over all controllers on {r.n_pairs} pairs: Q = {format_p(r.statistic)}, df = {format_p(r.df)}, "
                           f"p = {format_p(r.p_value)}" + (f" ({r.note})" if r.note else ""))
        else:
            bullets.append(f"Exact McNemar {r.a.upper()} vs {r.b.upper()}: {r.n_a_only} pairs only {r.a.upper()} failed, {r.n_b_only} only "
                           f"{r.b.upper()}; p = {format_p(r.p_value)} (Holm {format_p(r.p_holm)}, Bonferroni {format_p(r.p_bonferroni)})")
    paras = (
        "A trial that diverges or is stopped by the safety layer is an outcome of its controller, not a missing value. "
        "Failure = status 'diverged' or 'safety_stop'; 'sensor_fault' is listed separately and never counted against a controller; "
        "'not finished' = the trial raised (status 'error', retried by the next run) or has no record yet. "
        "The tests compare the failure indicators of the controllers on the same pairs (pairs with a sensor fault or an unfinished trial are left out of them).",
        f"The paper's Tables 2-4 and the paired analysis use the complete pairs (every controller 'ok'): "
        f"{analysis.n_complete} of {analysis.n_pairs} pairs; the excluded pairs are listed below.",
    )
    if n_injected:
        paras += (
            "Injected faults: a trial whose spec scheduled a sensor fault (campaign.sensor_faults) was corrupted by the bench, "
            "not by its controller — on a robot such readings cannot be told from real ones, here they were injected. Such a "
            "trial keeps its status (what happened) but is classified 'fault injected': its pair is left out of the whole "
            "controller comparison (the counts and tests above, the paper's tables, the paired analysis and the claims), and "
            "it is listed in the table fault_injected with its faults and outcome.",
        )
    return ReportSection("Failures", paras, tuple(bullets), analysis.failure_tables(), before_tables=True)


def paired_section(analysis: Any) -> ReportSection:
    """"Paired analysis (addition)": per metric and comparison on the complete pairs."""
    paras = (
        "Addition, shown beside the paper's tests, never instead of them. The three controllers ran on the same pairs with the same "
        "noise seeds, so the pair is the unit: per-pair differences a − b and ratios a / b. Paired t-test (scipy.stats.ttest_rel) and "
        "Wilcoxon signed-rank (scipy.stats.wilcoxon), each raw and adjusted over the three comparisons of a metric by Holm and by "
        "Bonferroni (the paper's adjustment); effect sizes: the median of the per-pair ratios and Hedges' g_z (mean difference / "
        "sd of the differences, exact small-sample correction), each with a 95 % percentile bootstrap interval over resampled "
        "pairs with a fixed seed. p_welch is the paper's unpaired Welch test on the same pairs.",
        "max(‖u‖), t > 1 s and ∫‖u‖, t > 1 s are added metrics (the paper's max ‖u‖ is nearly always the start-up kick at t = 0).",
    )
    return ReportSection("Paired analysis (addition)", paras, (), analysis.paired_tables())


def claims_section(analysis: Any, *, alpha: float = 0.05, margin: float = 0.10, failure_margin: float = 0.10) -> ReportSection:
    """"Claims": :func:`~dqadmittance.analysis.claims.evaluate_claims`'s table and its rule."""
    cl = analysis.claims
    counts = cl["verdict"].value_counts().to_dict() if len(cl) else {}
    paras = (
        f"Each claim of Section 5.3 judged on the complete pairs: {counts.get('holds', 0)} hold, {counts.get('reverses', 0)} reverse, "
        f"{counts.get('undecided', 0)} are undecided. effect = median of per-pair ratios a/b (for failure claims: failure rate a − b); "
        f"p_adjusted = Wilcoxon signed-rank, Holm over the three comparisons of a metric (exact McNemar for failures).",
        f"Rule: 'a > b' holds if p_adjusted < {alpha:g} and the ratio's CI lies above 1 (reverses: significant and below 1); 'a < b' mirrors it; "
        f"'a ≠ b' holds if significant and the CI excludes 1, reverses if the CI lies inside the equivalence margin "
        f"[1/{1 + margin:g}, {1 + margin:g}]; 'a ≈ b' holds only if the CI lies inside that margin — a non-significant test alone is absence "
        f"of evidence, 'undecided' — and reverses if significant with the CI outside the margin; 'cond always smaller' holds if every TAC "
        f"trial has the fraction 1 and reverses on any counter-example; 'TAC fails no more often' holds if the upper end of the "
        f"Agresti–Min interval of the rate difference is ≤ {failure_margin:g}, reverses if McNemar is significant with TAC failing more. "
        f"Fewer than 5 pairs: undecided.",
        "'cond always smaller' also reverses where a TAC trial of its pairs had M + D̄ not positive definite at some step "
        "(an indefinite step is a violation, never an improvement); its note counts such TAC trials over every TAC trial, "
        "any status (table md_indefinite).",
    )
    if len(cl) and cl["claim"].astype(str).str.startswith("dbar_").any():
        paras += (
            "The 'D̄ improves ...' claims (dbar_*, not the paper's) compare TAC with TAC without D̄ (the ablation, same law "
            "with â ≡ 0) on the pairs where those two finished 'ok', one comparison per metric (no adjustment within it); "
            "'fails less often' holds only if the exact McNemar test is significant with TAC failing less, reverses if "
            "significant the other way, else undecided.",
        )
    return ReportSection("Claims", paras, (), analysis.claims_tables())


def added_metrics_section(analysis: Any) -> ReportSection:
    """"Added metrics": per-controller summaries of the metrics added beside the paper's."""
    paras = (
        "Not in the paper's tables (a reviewer's request): max ‖u‖ and ∫‖u‖ after the start-up transient (t > 1 s), the number of "
        "saturated steps, speed-limit and joint-limit steps per trial (from the trial's event counts), and for TAC the fraction of "
        "steps with cond(M + D̄) < cond(M), the median of cond(M + D̄)/cond(M) over a trial and the number of steps at which "
        "M + D̄ was not positive definite (an eigenvalue σᵢ + âᵢ ≤ 0: cond(M + D̄) is logged as +inf there and counted as "
        "not improved); and the long-horizon error "
        "∫d and μ(d) after t = 20 s and ∫d, μ(d), max d in the last 10 s of a trial (the whole-trial error is mostly the first "
        "seconds' transient).",
    )
    bullets: tuple[str, ...] = ()
    n_counted = getattr(analysis, "n_tac_counted", 0)
    if n_counted:
        md = analysis.md_indefinite
        bullets = (
            f"M + D̄ not positive definite at some step in {len(md)} of {n_counted} TAC trials (any status)"
            + (": " + "; ".join(f"{r.trial} ({r.status}, {r.md_indefinite_steps} steps)" for r in md.itertuples()) if len(md) else "")
            + " (table md_indefinite).",
        )
    return ReportSection("Added metrics", paras, bullets, analysis.added_tables())


def ablation_section(analysis: Any) -> ReportSection | None:
    """"Ablation: TAC without D̄": TAC against the same law with D̄ ≡ 0 (``tac_nodbar``), where
    the campaign ran it (None otherwise)."""
    tables = analysis.ablation_tables() if hasattr(analysis, "ablation_tables") else {}
    if not tables:
        return None
    ft = analysis.failures.set_index("controller") if len(analysis.failures) else None
    bullets = []
    if ft is not None and "tac" in ft.index and "tac_nodbar" in ft.index:
        for c, lab in (("tac", "TAC"), ("tac_nodbar", "TAC without D̄")):
            r = ft.loc[c]
            bullets.append(f"{lab}: {r['failures']} controller failures of {r['trials']} pairs ({r['diverged']} diverged, "
                           f"{r['safety_stop']} safety stops)")
    for r in analysis.ablation_failure_tests.itertuples():
        bullets.append(f"Exact McNemar TAC vs TAC without D̄: {r.n_a_only} pairs only TAC failed, {r.n_b_only} only TAC without D̄; "
                       f"p = {format_p(r.p_value)}")
    paras = (
        "Not in the paper. TAC without D̄ (controller 'tac_nodbar') is eq. 24 with Y â ≡ 0: the same code path as TAC with the "
        "conditioning term and the adaptation switched off (â ≡ 0). It is not one of the paper's other laws (TIDFL multiplies "
        "its correction by M, TPID has no model term). Comparing it with TAC on the same pairs and noise seeds isolates what "
        "D̄ does; its trials take no part in the paper's tables and tests.",
        f"Paired statistics on the {analysis.n_ablation_complete} pairs where both finished 'ok' (ratio = TAC / TAC without D̄: "
        "below 1 means D̄ lowered the metric); the verdicts are the claims dbar_* in the Claims section.",
    )
    return ReportSection("Ablation: TAC without D̄", paras, tuple(bullets), tables)


def campaign_sections(analysis: Any) -> list[ReportSection]:
    """All sections beyond the paper, in report order."""
    ablation = ablation_section(analysis)
    return [failures_section(analysis), paired_section(analysis), claims_section(analysis), added_metrics_section(analysis),
            *([ablation] if ablation is not None else [])]


def _json_default(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    if isinstance(o, Path):
        return str(o)
    return repr(o)


# ------------------------------------------------------------------------------------------
# "why we differ": measured reasons, computed from the data


def gravity_share(log: Any, model: Any = None, *, max_points: int = 2000) -> float:
    """``√(∫‖g(q)‖² dt) / √(∫‖u‖² dt)`` of one trial: the share of the control effort that
    the gravity torque of the arm's own links would be at the logged true joint positions.

    ``g`` is the link-side LWR4 model's gravity (``dqadmittance.sim.testbed.lwr4_model()``: no
    link-scale error, no payload) unless ``model`` (anything with ``gravity(q)``) is given;
    ``u = tau_cmd``.  Both integrals by the trapezoidal rule over time; ``g`` on at most
    ``max_points`` evenly spaced samples (it varies with q only, which is smooth).
    """
    from scipy.integrate import trapezoid

    if model is None:
        from ..sim.testbed import lwr4_model

        model = lwr4_model()
    require_full_rate(log, "gravity share")
    t = get_array(log, "t")
    u = get_array(log, "tau_cmd")
    q_key = "q_true" if _has(log, "q_true") else "q"
    q = get_array(log, q_key)
    if t.ndim != 1 or t.size < 2 or u.shape[0] != t.size or q.shape[0] != t.size:
        raise InvalidInputError(f"log arrays t, tau_cmd, {q_key} must have the same length >= 2")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(q))):
        raise InvalidInputError("log has non-finite tau_cmd or q")
    idx = np.unique(np.linspace(0, t.size - 1, min(int(max_points), t.size)).round().astype(int))
    g = np.array([np.linalg.norm(model.gravity(q[k])) for k in idx])
    eu = trapezoid(np.sum(u * u, axis=1), x=t)
    if not eu > 0:
        raise InvalidInputError("the control signal is zero: the gravity share is undefined")
    return float(np.sqrt(trapezoid(g * g, x=t[idx]) / eu))


def _has(log: Any, key: str) -> bool:
    try:
        get_array(log, key)
    except (InvalidInputError, KeyError, AttributeError):
        return False
    return True


def why_we_differ(
    comparison: pd.DataFrame | None,
    sample_size: pd.DataFrame | None,
    metrics: pd.DataFrame | None,
    *,
    gravity: pd.DataFrame | None = None,
    table1_ours: pd.DataFrame | None = None,
) -> dict[str, Any] | None:
    """Numbers behind the report's "Why we differ" section (the prose is in the template).

    Args:
        comparison: :func:`~dqadmittance.analysis.tables.compare_with_paper`'s frame.
        sample_size: the ``sample_size`` table (required n per metric vs the pairs available).
        metrics: the per-trial metrics of the complete pairs (``controller, pair`` and the
            metric columns; ``max_u_late``/``total_u_late`` for the start-up kick if present).
        gravity: optional ``controller, gravity_share`` per trial (:func:`gravity_share`).
        table1_ours: :func:`~dqadmittance.analysis.tables.table1_ours`'s frame.

    Returns ``None`` without a comparison.  Keys: ``disagreements`` (rows with the metric's
    required n), ``n_cells``, ``n_disagree``, ``n_control``, ``n_paper_only`` (the paper
    significant, ours not), ``n_underpowered`` (disagreements on a metric whose required n
    exceeds the pairs), ``power`` (per metric), ``scale`` (Table 1's δ against our scale),
    ``spread`` (per control metric: sd across trials vs sd of per-pair differences),
    ``kick`` (per controller: trials whose max ‖u‖ is in the first second), ``gravity``.
    """
    if comparison is None or not len(comparison):
        return None
    ss = sample_size.set_index("metric") if sample_size is not None and len(sample_size) else None
    dis = comparison[comparison["verdict"] == "disagree"]
    rows = []
    for r in dis.itertuples():
        n_req = ss.loc[r.metric, "n_required_ceil"] if ss is not None and r.metric in ss.index else None
        n_av = ss.loc[r.metric, "n_available"] if ss is not None and r.metric in ss.index else None
        n_req = None if n_req is None or (isinstance(n_req, float) and not math.isfinite(n_req)) else int(n_req)
        rows.append({
            "table": r.table, "label": r.label, "metric": r.metric, "comparison": r.comparison,
            "paper_p": float(r.paper_p), "our_p": float(r.our_p), "level": float(r.level),
            "paper_sig": bool(r.paper_p < r.level), "our_sig": bool(r.our_p < r.level),
            "control": r.metric in CONTROL_METRICS, "n_required": n_req,
            "n_available": None if n_av is None else int(n_av),
            "underpowered": bool(n_req is not None and n_av is not None and n_req > n_av),
        })
    power = []
    if ss is not None:
        for m, r in ss.iterrows():
            n_req = r["n_required_ceil"]
            power.append({"metric": m, "label": METRIC_LABELS.get(m, m), "unit": METRIC_UNITS.get(m, ""),
                          "delta": float(r["delta"]), "sd": float(r["sd_mean"]),
                          "n_required": None if n_req is None or (isinstance(n_req, float) and not math.isfinite(n_req)) else int(n_req),
                          "n_available": int(r["n_available"]), "sufficient": bool(r["sufficient"])})
    out: dict[str, Any] = {
        "disagreements": rows,
        "n_cells": int(len(comparison)),
        "n_disagree": len(rows),
        "n_control": sum(r["control"] for r in rows),
        "n_paper_only": sum(r["paper_sig"] and not r["our_sig"] for r in rows),
        "n_underpowered": sum(r["underpowered"] for r in rows),
        "power": power,
        "insufficient": [p for p in power if not p["sufficient"]],
        "scale": [],
        "spread": [],
        "kick": [],
        "gravity": [],
        "transient_s": TRANSIENT_S,
    }
    if table1_ours is not None:
        for m, r in table1_ours.iterrows():
            out["scale"].append({"metric": m, "label": r["metric"], "unit": r["unit"], "delta": float(r["δ used"]),
                                 "med_min": float(r["our medians, min"]), "med_max": float(r["our medians, max"]),
                                 "dmax": float(r["our largest |Δ mean|"]), "ratio": float(r["δ / largest |Δ mean|"])})
    if metrics is not None and len(metrics):
        m = metrics
        for metric in CONTROL_METRICS:
            if metric not in m.columns:
                continue
            wide = m.pivot_table(index="pair", columns="controller", values=metric, aggfunc="first")
            cols = [c for c in CONTROLLERS if c in wide.columns]
            wide = wide[cols].dropna()
            if len(wide) < 2 or len(cols) < 2:
                continue
            sd_trials = float(np.mean([np.std(wide[c], ddof=1) for c in cols]))
            diffs = [wide[a] - wide[b] for i, a in enumerate(cols) for b in cols[i + 1:]]
            sd_diff = float(np.mean([np.std(d, ddof=1) for d in diffs]))
            out["spread"].append({"metric": metric, "label": METRIC_LABELS[metric], "unit": METRIC_UNITS[metric],
                                  "sd_trials": sd_trials, "sd_diff": sd_diff,
                                  "ratio": sd_trials / sd_diff if sd_diff > 0 else math.nan, "n_pairs": int(len(wide))})
        if {"max_u", "max_u_late", "total_u", "total_u_late"} <= set(m.columns):
            for c in CONTROLLERS:
                g = m[m["controller"] == c][["max_u", "max_u_late", "total_u", "total_u_late"]].astype(float).dropna()
                if not len(g):
                    continue
                early = g["max_u"] > g["max_u_late"]
                first = 1.0 - (g["total_u_late"] / g["total_u"]) ** 2
                out["kick"].append({"controller": CONTROLLER_LABELS.get(c, c), "n": int(len(g)), "n_early": int(early.sum()),
                                    "frac_early": float(early.mean()), "share_first_median": float(first.median())})
    if gravity is not None and len(gravity):
        for c in CONTROLLERS:
            v = gravity.loc[gravity["controller"] == c, "gravity_share"].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            if v.size:
                out["gravity"].append({"controller": CONTROLLER_LABELS.get(c, c), "n": int(v.size), "median": float(np.median(v)),
                                       "min": float(np.min(v)), "max": float(np.max(v))})
    return out


# ------------------------------------------------------------------------------------------
# configuration as TOML, figures, the document


_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _toml_key(k: Any) -> str:
    k = str(k)
    return k if _BARE_KEY.match(k) else json.dumps(k, ensure_ascii=False)


def _toml_value(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return "nan" if math.isnan(f) else ("inf" if f == math.inf else ("-inf" if f == -math.inf else repr(f)))
    if isinstance(v, np.ndarray):
        return _toml_value(v.tolist())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items() if x is not None) + "}"
    if isinstance(v, (str, Path)):
        return json.dumps(str(v), ensure_ascii=False)
    return json.dumps(repr(v), ensure_ascii=False)


def to_toml_text(config: Mapping[str, Any], *, header: str = "") -> str:
    """A nested mapping as TOML (tables for mappings, inline values otherwise; ``None`` values,
    which TOML cannot hold, become comments).  ``tomllib.loads`` reads it back."""
    if not isinstance(config, Mapping):
        raise InvalidInputError(f"config must be a mapping, got {type(config).__name__}")
    lines = [f"# {line}" for line in header.splitlines()] if header else []

    def walk(d: Mapping[str, Any], path: tuple[str, ...]) -> None:
        subs = [(k, v) for k, v in d.items() if isinstance(v, Mapping)]
        for k, v in d.items():
            if isinstance(v, Mapping):
                continue
            lines.append(f"# {_toml_key(k)} = (none)" if v is None else f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs:
            lines.append("")
            lines.append("[" + ".".join(_toml_key(p) for p in (*path, k)) + "]")
            walk(v, (*path, k))

    walk(config, ())
    return "\n".join(lines).strip("\n") + "\n"


_FIGURE_KINDS = (
    (re.compile(r"^fig4_snapshot_(?P<controller>[a-z0-9]+)_t"), "fig4"),
    (re.compile(r"^fig5_wrench"), "fig5"),
    (re.compile(r"^fig6_log_(?P<controller>[a-z0-9]+)$"), "fig6"),
    (re.compile(r"^fig7_error_norm"), "fig7"),
    (re.compile(r"^fig8_conditioning"), "fig8"),
    (re.compile(r"^fig9_error_boxplots"), "fig9"),
    (re.compile(r"^fig10_control_boxplots"), "fig10"),
    (re.compile(r"^added_"), "added"),
)


def _figure_kind(stem: str) -> tuple[str, str]:
    for rx, kind in _FIGURE_KINDS:
        m = rx.match(stem)
        if m:
            return kind, CONTROLLER_LABELS.get(m.groupdict().get("controller") or "", (m.groupdict().get("controller") or "").upper())
    return "other", ""


def _figures(paths: Sequence[str | Path], info: Mapping[str, Mapping[str, Any]]) -> tuple[list[dict[str, Any]], list[str], list[str]]:
    """Embed each PNG (a PDF with a sibling PNG is named under it; a PDF alone is only named).
    Returns (figure entries, names of figures not embedded, missing paths)."""
    ps = [Path(p) for p in paths]
    pngs = {p.with_suffix("") for p in ps if p.suffix.lower() == ".png"}
    figs, only_named, missing = [], [], []
    for p in ps:
        if p.suffix.lower() == ".png":
            if not p.is_file():
                missing.append(str(p))
                continue
            kind, controller = _figure_kind(p.stem)
            pdf = p.with_suffix(".pdf")
            extra = dict(info.get(str(p), info.get(p.name, {})))
            figs.append({"kind": kind, "controller": controller, "name": p.name, "stem": p.stem,
                         "pdf": pdf.name if (pdf in ps or pdf.is_file()) else None,
                         "src": "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode("ascii"), **extra})
        elif p.with_suffix("") not in pngs:
            only_named.append(p.name)
    return figs, only_named, missing


def _environment():
    import jinja2
    from markupsafe import Markup

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATE_DIR)),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )
    env.filters["p"] = format_p
    env.filters["pct"] = lambda v, nd=0: "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{100.0 * float(v):.{nd}f} %"
    env.filters["sig"] = lambda v, nd=3: "-" if v is None else (f"{float(v):.{nd}g}" if math.isfinite(float(v)) else "-")
    env.globals["table"] = lambda tab, **kw: Markup(html_table(tab, **kw))
    env.globals["table_scroll_css"] = Markup(TABLE_SCROLL_CSS)
    return env


def _section_dict(sec: ReportSection) -> dict[str, Any]:
    from markupsafe import Markup

    tables = []
    for name, tab in sec.tables.items():
        data = tab.data if isinstance(tab, Table) else tab
        rc = None
        if "verdict" in data.columns:
            rc = [{"holds": "agree", "reverses": "disagree"}.get(str(v), "") for v in data["verdict"]]
        tables.append(Markup(html_table(tab, caption=tab.caption if isinstance(tab, Table) else name, row_class=rc)))
    return {"title": sec.title, "paragraphs": sec.paragraphs, "bullets": sec.bullets, "tables": tables,
            "before_tables": sec.before_tables}


def write_report(
    out_dir: str | Path,
    *,
    config: Mapping[str, Any],
    tables: Mapping[str, Table | pd.DataFrame],
    figures: Sequence[str | Path],
    comparison: pd.DataFrame,
    notes: Sequence[str] = (),
    sections: Sequence[ReportSection] = (),
    title: str = "Reproduction of Section 5 (admittance control with adaptive JSIM conditioning)",
    filename: str = "report.html",
    figure_info: Mapping[str, Mapping[str, Any]] | None = None,
    why: Mapping[str, Any] | None = None,
    facts: Mapping[str, Any] | None = None,
    provenance: Sequence[str] = (),
    departures: Sequence[Any] | None = None,
) -> Path:
    """Write ``out_dir/report.html`` and the tables as CSV/Markdown beside it.

    Args:
        out_dir: output directory (created).
        config: resolved configuration (shown as TOML in a collapsible appendix; ``quick``
            true puts a banner on top; the departures' keys are read from it).
        tables: name -> :class:`~dqadmittance.analysis.tables.Table` or DataFrame, e.g.
            ``compute_tables(df).tables()``. Names ``table1``..``table4`` are shown beside the
            paper's tables; ``metrics`` (per-trial) and the long forms go to the appendix.
        figures: figure paths (PNG embedded; PDFs named only).
        comparison: paper-vs-ours DataFrame (``TablesResult.comparison``).
        notes: free-text notes about this run (choices, unfinished or damaged trials), escaped.
        sections: further sections (:class:`ReportSection`, e.g. :func:`campaign_sections`);
            ``before_tables`` ones (Failures) follow the paper's tables, the others are the
            additions; their tables are written as CSV/Markdown too (names must not clash).
        figure_info: per figure path (or file name) extra fields for its caption (Fig. 4:
            ``t``, ``event``; Fig. 7: ``floor``).
        why: :func:`why_we_differ`'s numbers (section "Why we differ"; omitted if ``None``).
        facts: numbers for the introduction (``n_pairs``, ``n_complete``, ``duration``, ...).
        provenance: lines for the provenance section.
        departures: default :data:`dqadmittance.departures.DEPARTURES`.

    Returns:
        The path of the HTML file.
    """
    from .. import departures as dep_mod

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not isinstance(tables, Mapping):
        raise InvalidInputError("tables must be a mapping name -> Table/DataFrame")
    if not isinstance(config, Mapping):
        raise InvalidInputError("config must be a mapping")
    all_tables = dict(tables)
    if comparison is not None:
        all_tables.setdefault("comparison", comparison)
    write_tables(all_tables, out)
    for sec in sections:
        clash = sorted(set(sec.tables) & set(all_tables))
        if clash:
            raise InvalidInputError(f"section {sec.title!r}: table names {clash} are already used")
        write_tables(sec.tables, out)

    from markupsafe import Markup

    paper = paper_tables()
    figs, only_named, missing = _figures(figures, figure_info or {})
    statements = agreement_statements(comparison) if comparison is not None else []
    mo = all_tables.get("median_order")
    mo = mo.data if isinstance(mo, Table) else mo
    paper_side = []
    for name in ("table1", "table2", "table3", "table4"):
        if name in all_tables:
            tab = all_tables[name]
            paper_side.append({"name": name,
                               "ours": Markup(html_table(tab, caption=f"Ours — {tab.caption if isinstance(tab, Table) else name}")),
                               "paper": Markup(html_table(paper[name], caption=f"Paper — {name.replace('table', 'Table ')}"))})
    appendix_names = ("metrics", "fligner", "welch")
    shown = {"comparison", "median_order", "sample_size", *(p["name"] for p in paper_side), *appendix_names}
    other_tables = [Markup(html_table(t, caption=t.caption if isinstance(t, Table) else n)) for n, t in all_tables.items() if n not in shown]
    appendix = []
    for name in appendix_names:
        if name in all_tables:
            tab = all_tables[name]
            data = tab.data if isinstance(tab, Table) else tab
            cap = tab.caption if isinstance(tab, Table) else name
            appendix.append({"name": name, "caption": cap, "rows": int(len(data)),
                             "html": Markup(html_table(with_units(data) if name == "metrics" else data, caption=cap))})
    ss = all_tables.get("sample_size")
    deps = []
    for d in (dep_mod.DEPARTURES if departures is None else departures):
        deps.append({"title": d.title, "what": d.what, "why": d.why, "evidence": d.evidence, "keys": d.config,
                     "values": {k: json.dumps(v, default=_json_default, ensure_ascii=False) for k, v in dep_mod.config_values(d, config).items()}})
    rc = [str(v) for v in comparison["verdict"]] if comparison is not None and "verdict" in comparison.columns else None
    ctx = {
        "title": title,
        "quick": bool(config.get("quick")) or any(isinstance(v, Mapping) and v.get("quick") for v in config.values()),
        "citation": PAPER_CITATION,
        "config": config,
        "facts": dict(facts or {}),
        "metric_units": METRIC_UNITS,
        "metric_labels": METRIC_LABELS,
        "summary": statements[0] if statements else None,
        "disagree": [s for s in statements[1:] if ": agree" not in s],
        "agree": [s for s in statements[1:] if ": agree" in s],
        "median": median_statements(mo) if isinstance(mo, pd.DataFrame) else [],
        "comparison_html": Markup(html_table(comparison, caption="Cell-by-cell comparison (decision at the level shown)", row_class=rc)) if comparison is not None else None,
        "paper_side": paper_side,
        "sample_size_html": Markup(html_table(ss)) if ss is not None else None,
        "other_tables": other_tables,
        "failures": [_section_dict(s) for s in sections if s.before_tables],
        "additions": [_section_dict(s) for s in sections if not s.before_tables],
        "figures": figs,
        "snapshots": [f for f in figs if f["kind"] == "fig4"],
        "only_named": only_named,
        "missing": missing,
        "departures": deps,
        "why": why,
        "notes": list(notes),
        "appendix": appendix,
        "config_toml": to_toml_text(config, header="resolved configuration of this run (read back with: dqadmittance --config FILE)"),
        "provenance": list(provenance),
    }
    doc = _environment().get_template("report.html.j2").render(**ctx)
    path = out / filename
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".report-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(doc)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
