"""The study report: which claims of the paper hold at which point of a study.

For every point of a study (:mod:`dqadmittance.experiments.study`) the claims of Section 5.3
are judged on that point's campaign with :func:`dqadmittance.analysis.claims.evaluate_claims`
(paired, on the complete pairs; verdict "holds" / "reverses" / "undecided" by the rule stated
there; the same bootstrap seed at every point).  The report (``OUT/report/study.html``,
self-contained: PNG figures embedded, inline CSS, no scripts) shows

* findings in words, generated from the tables (:func:`study_findings`);
* the verdict of every claim at every point with the number of pairs it rests on beside it
  (``verdicts.csv``), on the complete pairs and again with the failures included
  (:func:`dqadmittance.analysis.claims.evaluate_claims_failures_included`:
  ``verdicts_failures_included.csv``), and, per claim, the points where it holds, reverses or
  stays undecided (``claim_summary.csv``, both bases);
* the long-horizon error claims (added, not the paper's: :data:`LONG_HORIZON_CLAIMS`, on the
  error in the last 10 s and after 20 s of a trial) and, per point and controller, the failures
  and the median whole-trial and long-horizon errors on the complete pairs (``controllers.csv``);
* per claim group (error TIDFL vs TPID, TIDFL vs TAC, TPID vs TAC; control signal of
  Table 4; cond(M + D̄) < cond(M); failures) and per swept parameter one figure: the effect
  with its confidence interval against the parameter's value, one panel per claim, markers
  coloured by verdict;
* a forest plot per claim group over every point;
* the power analysis at the base point (the pairs needed to detect the error effects seen
  there, paired design; ``power.csv``), the failure counts per point (``failures.csv``) and
  every claim row of every point (``claims_by_point.csv``).

Every table is also written as CSV beside the HTML.
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import DQAdmittanceError, InvalidInputError

__all__ = [
    "CLAIM_GROUPS",
    "LONG_HORIZON_CLAIMS",
    "claim_group",
    "controller_table",
    "evaluate_points",
    "failure_counts",
    "power_table",
    "readme_bullet",
    "study_findings",
    "verdict_table",
    "write_study_report",
]

#: (group id, title, test on a claim row) — the claims of the paper, grouped as the report shows them
CLAIM_GROUPS: tuple[tuple[str, str], ...] = (
    ("error_tidfl_tpid", "Error: TIDFL vs TPID (Table 3)"),
    ("error_tidfl_tac", "Error: TIDFL vs TAC (Table 3)"),
    ("error_tpid_tac", "Error: TPID vs TAC (Table 3, 'statistically equivalent')"),
    ("error_long", "Error at long horizon: the last 10 s, after 20 s (added claims, not the paper's)"),
    ("control", "Control signal (Table 4, Figs. 10)"),
    ("conditioning", "TAC: cond(M + D̄) < cond(M) (Sec. 5.3.2, Fig. 8)"),
    ("failures", "Failure counts (diverged / safety stop; not tested in the paper)"),
    ("ablation", "D̄ ablation: TAC vs TAC without D̄ (added claims, not the paper's)"),
    ("other", "Other claims"),
)
_GROUP_TITLE = dict(CLAIM_GROUPS)
_VERDICT_COLOR = {"holds": "#1a7f37", "reverses": "#c62828", "undecided": "#8c8c8c"}
_RATIO_DIRECTIONS = ("a > b", "a < b", "a ≠ b", "a ≈ b", "< 1")
_POINT_COLS = ["point_id", "point", "role"]


def claim_group(row: Mapping[str, Any]) -> str:
    """The group of a claim row of ``evaluate_claims`` (see :data:`CLAIM_GROUPS`)."""
    claim = str(row.get("claim", ""))
    if claim.startswith("long_"):
        return "error_long"
    if claim.startswith("err_"):
        pair = tuple(sorted((str(row.get("a")), str(row.get("b")))))
        return {("tidfl", "tpid"): "error_tidfl_tpid", ("tac", "tidfl"): "error_tidfl_tac",
                ("tac", "tpid"): "error_tpid_tac"}.get(pair, "other")
    if claim.startswith("u_"):
        return "control"
    if claim.startswith("cond_"):
        return "conditioning"
    if claim.startswith("fail_"):
        return "failures"
    if claim.startswith("dbar_"):
        return "ablation"
    return "other"


# --------------------------------------------------------------------------------------------
# evaluation


def _long_horizon_claims() -> tuple:
    from .claims import Claim

    out = []
    words = {"total_d_last_10s": "∫d in the last 10 s", "mean_d_last_10s": "μ(d) in the last 10 s",
             "total_d_after_20s": "∫d after t = 20 s", "mean_d_after_20s": "μ(d) after t = 20 s"}
    for m, w in words.items():
        for b in ("tpid", "tac"):
            out.append(Claim(f"long_{m}_tidfl>{b}", f"TIDFL has a larger {w} than {b.upper()}", m, "tidfl", b, "a > b",
                             "added: Table 3's claim at long horizon"))
        out.append(Claim(f"long_{m}_tpid≈tac", f"TPID and TAC are equivalent in {w}", m, "tpid", "tac", "a ≈ b",
                         "added: Table 3's claim at long horizon"))
    return tuple(out)


#: Table 3's error claims on the long-horizon metrics (:data:`dqadmittance.analysis.metrics.
#: LONG_HORIZON_METRICS`): added, not the paper's; judged apart from the paper's claims (a metric
#: a 20 s trial cannot have, after 20 s, must not make every pair incomplete)
LONG_HORIZON_CLAIMS = _long_horizon_claims()
#: the two bases every claim is judged on (:mod:`dqadmittance.analysis.claims`)
BASES = ("complete pairs", "failures included")


def _judge(df: pd.DataFrame, basis: str, controllers: Sequence[str] | None = None, **kw) -> pd.DataFrame:
    """The paper's claims and the long-horizon ones on one point's frame, on ``basis``; the
    claims of the ablation of D̄ where the point runs TAC and TAC without D̄.  ``controllers``
    (the point's ``campaign.controllers``; default: the paper's three): only the claims whose
    controllers the point runs."""
    from .claims import ABLATION, ABLATION_CLAIMS, CLAIMS, evaluate_claims, evaluate_claims_failures_included

    ran = set(("tidfl", "tpid", "tac") if controllers is None else controllers)
    fn = evaluate_claims if basis == BASES[0] else evaluate_claims_failures_included
    mine = [c for c in CLAIMS if {c.a, c.b} - {""} <= ran]
    parts = [fn(df, claims=mine, **kw)] if mine else []
    if set(ABLATION) <= ran:
        parts.append(fn(df, claims=ABLATION_CLAIMS, **kw))
    for metric in dict.fromkeys(c.metric for c in LONG_HORIZON_CLAIMS):
        mine = [c for c in LONG_HORIZON_CLAIMS if c.metric == metric and {c.a, c.b} <= ran]
        if not mine:
            continue
        vals = pd.to_numeric(df[metric], errors="coerce") if metric in df.columns else pd.Series(dtype=float)
        if not np.isfinite(vals.to_numpy(float)).any():  # e.g. "after 20 s" of 20 s trials: not judged
            parts.append(pd.DataFrame([{"claim": c.claim, "description": c.description, "metric": c.metric, "a": c.a,
                                        "b": c.b, "direction": c.direction, "source": c.source, "n_pairs": 0,
                                        "verdict": "undecided",
                                        "note": f"no trial has {metric} (the trials are too short for the window)"}
                                       for c in mine]))
            continue
        parts.append(fn(df, claims=mine, **kw))  # (complete pairs: on this metric only)
    out = pd.concat(parts, ignore_index=True)
    out["note"] = out["note"].fillna("")
    out["basis"] = basis
    return out


def evaluate_points(study, *, seed: int | None = None, n_boot: int = 2000, alpha: float = 0.05,
                    basis: str = "complete pairs") -> pd.DataFrame:
    """The claims at every point with finished trials: one row per (point, claim), with
    ``point_id, point, role``, a ``value:<parameter>`` column per parameter (the point's
    coordinate, or empty), ``group``, ``basis`` and ``pairs_at_point`` (the point's pairs).
    ``basis``: ``"complete pairs"`` (:func:`~dqadmittance.analysis.claims.evaluate_claims`) or
    ``"failures included"`` (:func:`~dqadmittance.analysis.claims.evaluate_claims_failures_included`);
    the paper's claims (:data:`~dqadmittance.analysis.claims.CLAIMS`) and
    :data:`LONG_HORIZON_CLAIMS`.  ``seed`` (default: the study's base seed) seeds the bootstrap
    identically at every point."""
    from ..experiments.study import point_frames

    if basis not in BASES:
        raise InvalidInputError(f"basis must be one of {BASES}, got {basis!r}")
    seed = study.base_config.seed if seed is None else int(seed)
    frames = point_frames(study)
    rows = []
    for p in study.points:
        if p.id not in frames:
            continue
        df = frames[p.id]
        ev = _judge(df, basis, controllers=p.cfg.campaign.controllers, seed=seed, n_boot=n_boot, alpha=alpha)
        ev["pairs_at_point"] = p.n_pairs
        ev.insert(0, "role", p.role)
        ev.insert(0, "point", p.label)
        ev.insert(0, "point_id", p.id)
        ev["trials_finished"] = len(df)
        ev["trials_expected"] = p.n_pairs * len(p.cfg.campaign.controllers)
        rows.append(ev)
    if not rows:
        raise InvalidInputError("no point of the study has finished trials: run it first (dqadmittance sweep ...)")
    out = pd.concat(rows, ignore_index=True)
    out["group"] = [claim_group(r) for r in out.to_dict("records")]
    return out


#: the column beside a point's verdicts in :func:`verdict_table`: the pairs each verdict rests on
PAIRS_SUFFIX = " pairs"


def verdict_table(claims: pd.DataFrame, study) -> pd.DataFrame:
    """Claims × points: the verdict of each claim at each point (columns in study order), each
    point's column followed by ``"<point> pairs"``: the number of pairs (complete pairs, or
    decided pairs with the failures included; TAC trials for the conditioning claims) the
    verdict rests on."""
    order = [p.label for p in study.points if p.label in set(claims["point"])]
    corder = list(dict.fromkeys(claims["claim"]))
    wide = claims.pivot(index="claim", columns="point", values="verdict").reindex(columns=order).reindex(corder)
    n = claims.pivot(index="claim", columns="point", values="n_pairs").reindex(columns=order).reindex(corder)
    out = pd.DataFrame(index=wide.index)
    desc = claims.drop_duplicates("claim").set_index("claim")["description"]
    out["description"] = desc.reindex(wide.index)
    for label in order:
        out[label] = wide[label]
        out[label + PAIRS_SUFFIX] = pd.to_numeric(n[label], errors="coerce").astype("Int64")
    out.index.name = "claim"
    return out


def claim_summary(claims: pd.DataFrame) -> pd.DataFrame:
    """Per claim (and basis, where ``claims`` has one): how many points it holds / reverses /
    stays undecided at, and where; and the fewest pairs a verdict rests on."""
    rows = []
    keys = ["basis", "claim"] if "basis" in claims.columns else ["claim"]
    for key, g in claims.groupby(keys, sort=False):
        claim = key[-1] if isinstance(key, tuple) else key
        row = {**({"basis": key[0]} if len(keys) == 2 else {}), "claim": claim, "description": g["description"].iloc[0],
               "points": len(g), "fewest pairs": int(pd.to_numeric(g["n_pairs"], errors="coerce").fillna(0).min())}
        for v in ("holds", "reverses", "undecided"):
            sel = g[g["verdict"] == v]
            row[v] = len(sel)
            row[f"{v} at"] = ", ".join(sel["point"]) if v != "holds" else ""
        rows.append(row)
    return pd.DataFrame(rows)


def failure_counts(study) -> pd.DataFrame:
    """Per point and controller: trials, ok, diverged, safety stops, sensor faults, not finished
    (and, where a point has any, the trials with injected faults, left out with their pairs)."""
    from ..experiments.study import point_frames
    from .claims import failure_table

    frames = point_frames(study)
    rows = []
    for p in study.points:
        if p.id not in frames:
            continue
        ft = failure_table(frames[p.id], pairs=[q.index for q in p.pairs])
        ft.insert(0, "point", p.label)
        rows.append(ft)
    out = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()
    if "fault_injected" in out.columns:  # a point without injected faults has none
        out["fault_injected"] = out["fault_injected"].fillna(0).astype(int)
    if "limits_violated" in out.columns:  # a point of trials made before sim.outcome has none
        out["limits"] = out["limits"].fillna("")
    return out


def controller_table(study) -> pd.DataFrame:
    """Per point and controller (every controller the point's configuration lists): pairs,
    ok trials, failures (diverged / safety stop), the complete pairs, and the medians over the
    complete pairs (the same pairs for every controller) of the whole-trial error and control
    effort and of the long-horizon error (empty where the trials are too short for a window)."""
    from ..experiments.study import point_frames
    from .claims import FAILURE_STATUSES, complete_pairs
    from .metrics import LONG_HORIZON_METRICS, METRIC_NAMES

    frames = point_frames(study)
    cols = ["total_d", "mean_d", "max_d", "total_u", *LONG_HORIZON_METRICS]
    rows = []
    for p in study.points:
        if p.id not in frames:
            continue
        df = frames[p.id]
        ctrls = tuple(p.cfg.campaign.controllers)
        cp, _ = complete_pairs(df, [m for m in METRIC_NAMES if m in df.columns], controllers=ctrls)
        n_cp = int(cp["pair"].nunique()) if len(cp) else 0
        for c in ctrls:
            g = df[df["controller"].astype(str).str.lower() == c]
            row = {"point": p.label, "controller": c, "pairs": p.n_pairs, "ok": int((g["status"] == "ok").sum()),
                   "failures": int(g["status"].isin(FAILURE_STATUSES).sum()), "complete_pairs": n_cp}
            gc = cp[cp["controller"] == c] if len(cp) else cp
            for m in cols:
                v = pd.to_numeric(gc[m], errors="coerce").to_numpy(float) if m in gc.columns else np.array([])
                v = v[np.isfinite(v)]
                row[f"median {m}"] = float(np.median(v)) if v.size else math.nan
            rows.append(row)
    return pd.DataFrame(rows)


#: the claims :func:`study_findings` puts in words (where the study has them)
HEADLINE_CLAIMS: tuple[str, ...] = (
    "err_total_d_tidfl>tpid", "err_total_d_tidfl>tac", "err_total_d_tpid≈tac", "long_total_d_last_10s_tidfl>tpid",
    "long_total_d_last_10s_tidfl>tac", "cond_always_smaller", "fail_tac≤tidfl", "fail_tac≤tpid",
)
_HEADLINE_COLS = ["basis", "point", "role", "claim", "description", "direction", "verdict", "n_pairs", "pairs_at_point",
                  "effect", "ci_low", "ci_high", "p_adjusted"]
#: a list of points is written out up to this many; more are counted
_LIST_AT_MOST = 6


def headline_table(claims: pd.DataFrame) -> pd.DataFrame:
    """The rows of :data:`HEADLINE_CLAIMS` of both bases (``headline.csv``): what
    :func:`study_findings` reads."""
    sel = claims[claims["claim"].isin(HEADLINE_CLAIMS)]
    return sel.reindex(columns=_HEADLINE_COLS).reset_index(drop=True)


def _fmt(v: Any) -> str:
    try:
        x = float(v)
    except (TypeError, ValueError):
        return "–"
    if x != x:
        return "–"
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    text = f"{x:.2f}" if abs(x) >= 0.1 or x == 0 else f"{x:.2g}"
    return "0.00" if text in ("-0.00", "-0") else text


def _effect_text(r: Mapping[str, Any]) -> str:
    lo, hi = _fmt(r["ci_low"]), _fmt(r["ci_high"])
    what = "rate difference " if str(r["direction"]) == "a ≤ b" else ("smallest fraction " if str(r["direction"]) == "= 1" else "ratio ")
    ci = f", CI {lo}–{hi}" if lo != "–" and hi != "–" else ""
    p = r.get("p_adjusted", math.nan)
    pt = f", p {float(p):.2g}" if p is not None and p == p and str(r["direction"]) != "= 1" else ""
    return f"{what}{_fmt(r['effect'])}{ci}{pt}, {int(r['n_pairs'])} of {int(r['pairs_at_point'])} pairs"


def study_findings(headline: pd.DataFrame, failures: pd.DataFrame) -> list[str]:
    """Findings in words, generated from the study's tables only (``headline.csv``:
    :func:`headline_table`, ``failures.csv``: :func:`failure_counts`), so that no sentence says
    more than its table: per headline claim the points where it holds on the complete pairs and
    with the failures included, the points where it does not (effect, 95 % interval and the
    pairs the verdict rests on, up to six points; more are counted), and the failures at the
    base point and the most per controller."""
    out = []
    if not len(headline):
        return out
    n_points = headline.loc[headline["basis"] == "complete pairs", "point"].nunique()
    for claim in HEADLINE_CLAIMS:
        cp = headline[(headline["claim"] == claim) & (headline["basis"] == "complete pairs")]
        fi = headline[(headline["claim"] == claim) & (headline["basis"] == "failures included")]
        if not len(cp):
            continue
        desc = str(cp["description"].iloc[0])
        holds = int((cp["verdict"] == "holds").sum())
        parts = [f"{desc} ({claim}): holds at {holds} of {len(cp)} points on the complete pairs"
                 + (f", at {int((fi['verdict'] == 'holds').sum())} of {len(fi)} with the failures included" if len(fi) else "")]
        for verdict in ("reverses", "undecided"):
            sel = cp[cp["verdict"] == verdict]
            if not len(sel):
                continue
            if len(sel) <= _LIST_AT_MOST:
                parts.append(f"{verdict} at " + "; ".join(f"{r['point']} ({_effect_text(r)})" for _, r in sel.iterrows()))
            else:
                parts.append(f"{verdict} at {len(sel)} points")
        if len(fi):
            was = dict(zip(cp["point"], cp["verdict"]))
            changed: dict[str, list[str]] = {}
            for pt, v in zip(fi["point"], fi["verdict"]):
                if pt in was and was[pt] != v:
                    changed.setdefault(str(v), []).append(str(pt))
            if changed:
                parts.append("with the failures included: " + "; ".join(
                    f"{v} at {', '.join(pts) if len(pts) <= _LIST_AT_MOST else f'{len(pts)} points'}"
                    for v, pts in changed.items()))
        out.append("; ".join(parts) + ".")
    if len(failures) and {"point", "controller", "failures", "trials"} <= set(failures.columns):
        f = failures.copy()
        base = f[f["point"] == f["point"].iloc[0]]
        text = (f"Failures (diverged / safety stop) at {base['point'].iloc[0]}: "
                + ", ".join(f"{str(r['controller']).upper()} {int(r['failures'])} of {int(r['trials'])}" for _, r in base.iterrows()))
        most = []
        for c, g in f.groupby("controller", sort=False):
            top = g[g["failures"] == g["failures"].max()]
            if int(top["failures"].iloc[0]) > 0:
                where = ", ".join(top["point"].astype(str)) if len(top) <= _LIST_AT_MOST else f"{len(top)} points"
                most.append(f"{str(c).upper()} {int(top['failures'].iloc[0])} of {int(top['trials'].iloc[0])} at {where}")
        out.append(text + (f"; the most: {'; '.join(most)}." if most else "; none at any point."))
    if n_points:
        out.insert(0, f"{n_points} points.")
    return out


#: the findings of the shipped robustness study that the README's bullet gives (:func:`readme_bullet`)
README_CLAIMS: tuple[str, ...] = ("err_total_d_tidfl>tpid", "err_total_d_tidfl>tac", "cond_always_smaller")
#: the tables of the shipped robustness study, as run (committed; the README's bullet is generated from them)
SHIPPED_TABLES = ("headline", "failures", "verdicts", "verdicts_failures_included", "claim_summary", "controllers", "points")


def _counts(values: pd.Series) -> str:
    vals = list(dict.fromkeys(f"{float(v):g}" for v in values))
    return vals[0] if len(vals) == 1 else f"{vals[0]} to {vals[-1]}"


def readme_bullet(folder: str | Path, *, width: int = 100) -> str:
    """The README's robustness bullet, generated from a study report's ``headline.csv`` and
    ``failures.csv`` in ``folder`` (the shipped study's: ``docs/studies/robustness/``): the
    findings (:func:`study_findings`) of :data:`README_CLAIMS` and the failures, wrapped at
    ``width``.  Nothing in it is typed by hand, so it cannot say more than the tables."""
    import textwrap

    folder = Path(folder)
    found = study_findings(pd.read_csv(folder / "headline.csv"), pd.read_csv(folder / "failures.csv"))
    picked = [t for c in README_CLAIMS for t in found if f"({c}):" in t]
    picked += [t for t in found if t.startswith("Failures")]
    pts = pd.read_csv(folder / "points.csv")
    design = (f"{len(pts)} points, {_counts(pts['pairs'])} pairs each ({pts['pairs selection'].iloc[0]}), "
              f"{_counts(pts['duration [s]'])} s trials")
    text = ("- **Robustness** (the shipped robustness study, `docs/STUDIES.md`; " + design
            + "; generated from its tables in `docs/studies/robustness/`): " + " ".join(picked))
    return textwrap.fill(text, width=width, subsequent_indent="  ", break_long_words=False, break_on_hyphens=False)


_N_MAX = 100000


def _paired_n(dz: float, alpha: float, power: float) -> float:
    """Smallest whole number of pairs n >= 2 whose two-sided paired t-test has at least
    ``power`` for the standardised effect ``dz`` (the exact noncentral-t power,
    :func:`dqadmittance.analysis.stats.paired_t_power`, equal to statsmodels' ``TTestPower``
    (tested), evaluated on whole n: no root finder that can fail to converge); inf above
    :data:`_N_MAX`."""
    from .stats import paired_t_power

    pw = lambda n: paired_t_power(n, dz, alpha)  # noqa: E731
    lo, hi = 2, 2
    if pw(2) >= power:
        return 2.0
    while pw(hi) < power:
        lo, hi = hi, hi * 2
        if hi > _N_MAX:
            return math.inf
    while hi - lo > 1:  # power rises with n: bisect on the integers
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if pw(mid) < power else (lo, mid)
    return float(hi)


def power_table(df: pd.DataFrame, *, alpha: float = 0.05, power: float = 0.85, k: int = 3) -> pd.DataFrame:
    """Pairs needed to detect the error effects seen in ``df`` (one campaign's metrics).

    For each error metric and comparison ``(a, b)`` on the complete pairs: the mean and
    standard deviation of the per-pair differences ``a − b``, ``d_z = mean / sd``, and

    * ``n_paired``: the smallest whole number of pairs for which a two-sided paired t-test at
      ``alpha / k`` (Bonferroni over the paper's K = 3 comparisons, conservative for Holm) has
      power ``power``: :func:`dqadmittance.analysis.stats.paired_t_power` (one-sample t on
      the differences; equal to statsmodels' ``TTestPower``);
    * ``n_two_sample``: the package's R-compatible two-sample ``power.t.test`` n per group
      (:func:`dqadmittance.analysis.stats.sample_size`, ``delta`` = |mean difference|, ``sd`` =
      the mean of the two groups' sds): what the paper's unpaired design would need.
    """
    from .claims import complete_pairs
    from .metrics import ERROR_METRICS
    from .stats import sample_size

    cp, _ = complete_pairs(df, list(ERROR_METRICS))
    rows = []
    for m in ERROR_METRICS:
        if m not in cp.columns:
            continue  # no trial has the metric (e.g. every metrics computation failed: see the records)
        wide = cp.pivot(index="pair", columns="controller", values=m)
        for a, b in (("tidfl", "tpid"), ("tidfl", "tac"), ("tpid", "tac")):
            if a not in wide or b not in wide:
                continue
            diff = (wide[a] - wide[b]).to_numpy(float)
            n = diff.size
            mean = float(np.mean(diff)) if n else math.nan
            sd = float(np.std(diff, ddof=1)) if n > 1 else math.nan
            dz = mean / sd if n > 1 and sd > 0 else math.nan
            n_p = n_2 = math.nan
            note = ""
            if math.isfinite(dz) and dz != 0:
                n_p = _paired_n(abs(dz), alpha / k, power)
                if not math.isfinite(n_p):
                    note = f"paired n: more than {_N_MAX} pairs"
                sd_groups = float(np.mean([np.std(wide[a], ddof=1), np.std(wide[b], ddof=1)]))
                try:
                    n_2 = float(sample_size(abs(mean), sd_groups, alpha / k, power))
                except DQAdmittanceError as err:
                    note = "; ".join(s for s in (note, f"two-sample n: {err}") if s)
            else:
                note = "no effect to detect (zero mean difference or too few pairs)"
            rows.append({"metric": m, "a": a, "b": b, "n_pairs_seen": n, "mean_diff": mean, "sd_diff": sd, "d_z": dz,
                         "median_ratio": float(np.median(wide[a] / wide[b])) if n else math.nan,
                         "alpha_adj": alpha / k, "power": power,
                         "n_paired": n_p,
                         "n_two_sample": n_2, "n_two_sample_ceil": math.ceil(n_2) if math.isfinite(n_2) else None,
                         "note": note})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# figures


def _axis(study, param) -> tuple[list[Any], list[Any], bool]:
    """Points on ``param``'s axis (with their x values) and whether x is numeric."""
    defn = study.definition
    on = []
    for p in study.points:
        if param.name not in p.coords:
            continue
        if defn.shape == "one-at-a-time" and p.role == "one-at-a-time":
            # a one-at-a-time point lies on its own parameter's axis only
            if any(p.coords[q.name] != study.points[0].coords.get(q.name) for q in defn.parameters if q.name != param.name):
                continue
        on.append(p)
    xs = [p.coords[param.name][0] for p in on]
    numeric = all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs)
    return on, xs, numeric


def _series_key(study, param, point) -> str:
    """For a grid: the other parameters' values (one line per combination)."""
    if study.definition.shape != "grid":
        return ""
    others = [q for q in study.definition.parameters if q.name != param.name]
    return ", ".join(f"{q.name}={q.value_text(point.coords[q.name])}" for q in others)


def _panel(ax, rows: pd.DataFrame, xs, numeric: bool, labels) -> None:
    direction = str(rows["direction"].iloc[0]) if len(rows) else ""
    ratio = direction in _RATIO_DIRECTIONS
    xpos = np.asarray(xs, dtype=float) if numeric else np.arange(len(xs), dtype=float)
    eff = rows["effect"].to_numpy(float)
    lo = rows["ci_low"].to_numpy(float)
    hi = rows["ci_high"].to_numpy(float)
    verdicts = rows["verdict"].tolist()
    for series in dict.fromkeys(rows["_series"]):
        sel = (rows["_series"] == series).to_numpy()
        order = np.argsort(xpos[sel], kind="stable")
        ax.plot(xpos[sel][order], eff[sel][order], "-", color="#555", lw=0.8, alpha=0.7, label=series or None)
    verdicts = np.asarray(verdicts, dtype=object)
    has_ci = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(eff)
    for v, c in _VERDICT_COLOR.items():  # one call per verdict colour (matplotlib is slow per artist)
        sel = (verdicts == v) & has_ci
        if sel.any():
            yerr = np.vstack([np.maximum(eff[sel] - lo[sel], 0.0), np.maximum(hi[sel] - eff[sel], 0.0)])
            ax.errorbar(xpos[sel], eff[sel], yerr=yerr, fmt="o", color=c, ms=4, capsize=2, lw=1)
        sel = (verdicts == v) & ~has_ci & np.isfinite(eff)
        if sel.any():
            ax.plot(xpos[sel], eff[sel], "o", mfc="none", color=c, ms=4)
    if ratio:
        ax.axhline(1.0, color="k", lw=0.8)
        if direction != "< 1":
            ax.axhspan(1 / 1.1, 1.1, color="#cfe3ff", alpha=0.5, lw=0)
        vals = np.concatenate([eff, lo, hi, [1 / 1.1, 1.1] if direction != "< 1" else [1.0]])
        vals = vals[np.isfinite(vals)]
        if len(vals) and np.all(vals > 0):
            _log_ratio_axis(ax, float(vals.min()), float(vals.max()))
        ax.set_ylabel("ratio a/b" if direction != "< 1" else "median ratio")
    elif direction == "a ≤ b":
        ax.axhline(0.0, color="k", lw=0.8)
        ax.axhline(0.10, color="#c62828", lw=0.8, ls="--")
        ax.set_ylabel("failure rate a − b")
    elif direction == "= 1":
        ax.axhline(1.0, color="k", lw=0.8)
        ax.set_ylabel("smallest fraction")
    if not numeric:
        ax.set_xticks(np.arange(len(labels)))
        ax.set_xticklabels(labels, rotation=20, fontsize=7)
    ax.tick_params(labelsize=7)


def _log_ratio_axis(ax, lo: float, hi: float) -> None:
    """Log scale with a few plainly written ticks (0.9, 1, 1.1, 3 ... rather than 10^0 forms)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator

    lo, hi = lo / 1.05, hi * 1.05
    ax.set_yscale("log")
    ax.set_ylim(lo, hi)
    ticks = {float(f"{v:.2g}") for v in np.geomspace(lo * 1.02, hi / 1.02, 5)}
    ticks = sorted({t for t in ticks if abs(math.log(t)) > 0.15 * math.log(hi / lo) or t == 1.0} | {1.0})  # none crowding 1
    ax.yaxis.set_major_locator(FixedLocator([t for t in ticks if lo <= t <= hi]))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_locator(NullLocator())
    ax.yaxis.set_minor_formatter(NullFormatter())


def _claim_title(row: Mapping[str, Any]) -> str:
    return str(row["claim"])


def _figure(claims: pd.DataFrame, group: str, panel_x, title: str, xlabel: str, numeric: bool, labels, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ids = list(dict.fromkeys(claims["claim"]))
    ncol = min(3, len(ids))
    nrow = math.ceil(len(ids) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 2.9 * nrow), squeeze=False)
    for ax, cid in zip(axes.flat, ids):
        rows = claims[claims["claim"] == cid].copy()
        xs = [panel_x[pid] for pid in rows["point_id"]]
        _panel(ax, rows, xs, numeric, labels)
        ax.set_title(cid, fontsize=8)
        ax.set_xlabel(xlabel, fontsize=7)
    for ax in list(axes.flat)[len(ids):]:
        ax.axis("off")
    handles = [plt.Line2D([], [], marker="o", ls="", color=c, label=v) for v, c in _VERDICT_COLOR.items()]
    series = [s for s in dict.fromkeys(claims["_series"]) if s]
    if series:
        axes.flat[0].legend(fontsize=6, loc="best")
    fig.legend(handles=handles, loc="upper right", fontsize=7, ncol=3)
    fig.suptitle(title, fontsize=10, x=0.02, ha="left")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.12 if nrow == 1 else 0.07, top=0.82 if nrow == 1 else 0.9,
                        wspace=0.3, hspace=0.75)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def parameter_figures(claims: pd.DataFrame, study, fig_dir: Path) -> list[tuple[str, str, Path]]:
    """One figure per claim group × parameter: ``[(group, parameter, path)]``."""
    out = []
    for param in study.definition.parameters:
        on, xs, numeric = _axis(study, param)
        if not on:
            continue
        ids = [p.id for p in on]
        if numeric:
            panel_x = {p.id: float(x) for p, x in zip(on, xs)}
            labels = None
        else:
            cats = sorted(dict.fromkeys(map(str, xs)), key=lambda s: (not _is_number(s), _num(s), s))
            panel_x = {p.id: float(cats.index(str(x))) for p, x in zip(on, xs)}
            labels = cats
        sub = claims[claims["point_id"].isin(ids)].copy()
        sub["_series"] = [_series_key(study, param, next(p for p in on if p.id == pid)) for pid in sub["point_id"]]
        xlabel = param.label
        for group, title in CLAIM_GROUPS:
            g = sub[sub["group"] == group]
            if not len(g):
                continue
            path = fig_dir / f"{group}__{_safe(param.name)}.png"
            _figure(g, group, panel_x, f"{title} — against {param.label}", xlabel, numeric, labels, path)
            out.append((group, param.name, path))
    return out


def forest_figures(claims: pd.DataFrame, study, fig_dir: Path) -> list[tuple[str, Path]]:
    """Per claim group: every point on one axis (categorical), the effect and its CI."""
    out = []
    labels = [p.label for p in study.points if p.id in set(claims["point_id"])]
    panel_x = {p.id: float(i) for i, p in enumerate(p for p in study.points if p.id in set(claims["point_id"]))}
    for group, title in CLAIM_GROUPS:
        g = claims[claims["group"] == group].copy()
        if not len(g):
            continue
        g["_series"] = ""
        path = fig_dir / f"{group}__all_points.png"
        _figure(g, group, panel_x, f"{title} — every point", "point", False, labels, path)
        out.append((group, path))
    return out


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _num(s: str) -> float:
    return float(s) if _is_number(s) else math.inf


def _safe(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


# --------------------------------------------------------------------------------------------
# HTML

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;max-width:1400px;
padding:0 1em;color:#222;line-height:1.4}h1{font-size:1.6em}h2{font-size:1.3em;border-bottom:1px solid #ccc;
padding-bottom:.2em;margin-top:2em}h3{font-size:1.1em}
table{border-collapse:collapse;margin:.5em 0 1.5em 0;font-size:.8em}th,td{border:1px solid #bbb;padding:.2em .45em;
text-align:right}th{background:#f0f0f0}td.txt,th.txt{text-align:left}caption{caption-side:top;text-align:left;
font-weight:600;padding:.3em 0}td.holds{background:#e3f4e6;color:#1a7f37}td.reverses{background:#fde4e4;color:#c62828;
font-weight:600}td.undecided{color:#777}span.n{color:#555;font-size:.85em}figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.85em;color:#555}pre{background:#f7f7f7;border:1px solid #ddd;padding:.8em;overflow:auto;font-size:.8em}
"""


def _e(s: Any) -> str:
    return html.escape(str(s), quote=True)


def _verdict_html(wide: pd.DataFrame, pairs_at: Mapping[str, int] | None = None, caption: str = "") -> str:
    """The verdict table (:func:`verdict_table`): each cell the verdict and ``n/N``, the pairs it
    rests on of the point's pairs."""
    pairs_at = pairs_at or {}
    cols = [c for c in wide.columns if not str(c).endswith(PAIRS_SUFFIX)]
    caption = caption or ("Verdict of each claim (rows) at each point (columns): holds / reverses / undecided "
                          "(rule: dqadmittance.analysis.claims), and n/N: the verdict rests on n of the point's N pairs")
    out = [f"<div class='table-scroll'><table><caption>{_e(caption)}</caption><thead><tr><th class='txt'>claim</th>"]
    out += [f"<th class='txt'>{_e(c)}</th>" for c in cols] + ["</tr></thead><tbody>"]
    for claim, row in wide.iterrows():
        cells = [f"<th class='txt'>{_e(claim)}</th>"]
        for c in cols:
            v = row[c]
            if c == "description":
                cells.append(f"<td class='txt'>{_e(v)}</td>")
            elif isinstance(v, str):
                n = row.get(c + PAIRS_SUFFIX)
                frac = "" if n is None or pd.isna(n) else f" {int(n)}/{pairs_at[c]}" if c in pairs_at else f" ({int(n)})"
                cells.append(f"<td class='txt {_e(v)}'>{_e(v)}<span class='n'>{_e(frac)}</span></td>")
            else:
                cells.append("<td class='txt'>–</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table></div>")
    return "\n".join(out)


def _img(path: Path, caption: str) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return (f'<figure><img alt="{_e(Path(path).stem)}" src="data:image/png;base64,{data}">'
            f"<figcaption>{_e(caption)} ({_e(Path(path).name)})</figcaption></figure>")


def _table(df: pd.DataFrame, caption: str) -> str:
    from .report import html_table

    return html_table(df.reset_index(drop=True), caption=caption)


def write_study_report(
    study,
    out_dir: str | Path,
    *,
    n_boot: int = 2000,
    alpha: float = 0.05,
    notes: Sequence[str] = (),
) -> Path:
    """Evaluate every point and write ``out_dir/study.html`` with its CSV tables and figures.

    Returns:
        The path of ``study.html``.

    Raises:
        InvalidInputError: no point has finished trials.
    """
    from ..experiments.store import atomic_write, atomic_write_text, package_versions

    out = Path(out_dir)
    fig_dir = out / "figures"
    out.mkdir(parents=True, exist_ok=True)
    cp = evaluate_points(study, n_boot=n_boot, alpha=alpha)
    fi = evaluate_points(study, n_boot=n_boot, alpha=alpha, basis="failures included")
    claims = pd.concat([cp, fi], ignore_index=True)
    wide = verdict_table(cp, study)
    wide_fi = verdict_table(fi, study)
    summary = claim_summary(claims)
    fails = failure_counts(study)
    per_controller = controller_table(study)
    headline = headline_table(claims)
    findings = study_findings(headline, fails)
    base = next((p for p in study.points if p.role == "base"), None)
    power = pd.DataFrame()
    if base is not None:
        from ..experiments.study import point_frames

        frames = point_frames(study)
        if base.id in frames:
            power = power_table(frames[base.id], alpha=alpha)
    tables = {"claims_by_point": claims, "verdicts": wide, "verdicts_failures_included": wide_fi, "claim_summary": summary,
              "failures": fails, "power": power, "controllers": per_controller, "headline": headline}
    for name, df in tables.items():
        if len(df):
            atomic_write(out / f"{name}.csv", lambda tmp, df=df, name=name: df.to_csv(tmp, index=name.startswith("verdicts")))

    # figures: the complete-pairs effects, of the claims with an effect somewhere
    drawn = cp[cp.groupby("claim")["effect"].transform(lambda v: bool(np.isfinite(pd.to_numeric(v, errors="coerce")).any()))]
    figs = parameter_figures(drawn, study, fig_dir)
    forests = forest_figures(drawn, study, fig_dir)
    pairs_at = {p.label: p.n_pairs for p in study.points}
    defn = study.definition
    body = [f"<h1>Study {_e(defn.name)}: where do the paper's claims hold?</h1>"]
    if defn.description:
        body.append(f"<p>{_e(defn.description)}</p>")
    body.append("<h2>Design</h2><ul>")
    bc = study.base_config
    body.append(f"<li>{len(study.points)} points ({_e(defn.shape)}), each a free-motion campaign; "
                f"base: {_e(json.dumps(dict(defn.base)) if defn.base else 'the defaults')}.</li>")
    from ..experiments.campaign import campaign_pairs

    n_all = len(campaign_pairs(bc))
    n_run = study.points[0].n_pairs if study.points else 0
    body.append(f"<li>Trials: {bc.campaign.duration:g} s each (study setting; the paper: 75 s), "
                f"{n_run} pairs per point at the base: {_e(defn.pairs_text(n_all))}"
                f"{' (the paper-sized --full study)' if defn.full else ''}; Ts and everything else as the point sets.</li>")
    body.append("<li>Common random numbers: every point uses the base's pairs (q0, q_d) and plant-noise seeds, "
                "unless it changes a draw key; then its pairs differ (listed under Notes).</li>")
    body.append(f"<li>Verdicts per point: dqadmittance.analysis.claims.evaluate_claims (paired, complete pairs, "
                f"Holm over the three comparisons of a metric, α = {alpha}, {n_boot} bootstrap resamples, seed {bc.seed}); "
                "and every claim again with the failures included (evaluate_claims_failures_included: a failed trial "
                "ranked worst, on every pair both controllers decided), so that the complete-pairs rule cannot hide "
                "the controller that fails.</li>")
    body.append("</ul>")
    for n in defn.notes:
        body.append(f"<p>{_e(n)}</p>")

    body.append("<h2>Findings</h2>")
    body.append("<p>Generated from the tables of this report (headline.csv, failures.csv); nothing here says more "
                "than they do.</p>")
    body.append("<ul>" + "".join(f"<li>{_e(t)}</li>" for t in findings) + "</ul>")

    body.append("<h2>Verdicts</h2>")
    body.append(_verdict_html(wide, pairs_at, "Verdict of each claim (rows) at each point (columns) on the complete pairs "
                              "(every controller finished): holds / reverses / undecided (rule: dqadmittance.analysis.claims); "
                              "n/N: the verdict rests on n of the point's N pairs (TAC trials for the conditioning claims; "
                              "decided pairs for the failure claims)"))
    body.append(_verdict_html(wide_fi, pairs_at, "The same claims with the failures included: a failed trial ranked worst, "
                              "on every pair where both controllers have a decided outcome; the conditioning claims on every "
                              "finished TAC trial; n/N as above"))
    body.append(_table(summary, "Per claim and basis: the points where it holds, reverses or stays undecided, and the "
                                "fewest pairs a verdict rests on"))
    if len(per_controller):
        body.append(_table(per_controller, "Per point and controller: failures, and the medians over the complete pairs "
                                           "of the whole-trial and the long-horizon error (last 10 s; after 20 s) and ∫‖u‖"))

    body.append("<h2>Effects against each parameter</h2>")
    body.append("<p>Effect (a/b: the median per-pair ratio; failures: the difference in failure rate; conditioning: "
                "the median ratio cond(M + D̄)/cond(M) or the smallest fraction of improved steps) with its 95 % interval, "
                "markers coloured by verdict (green holds, red reverses, grey undecided; open: no interval). "
                "Blue band: the equivalence margin of the ≈ claims; dashed red: the failure non-inferiority margin.</p>")
    by_param: dict[str, list] = {}
    for group, pname, path in figs:
        by_param.setdefault(pname, []).append((group, path))
    for pname, items in by_param.items():
        param = next(q for q in defn.parameters if q.name == pname)
        body.append(f"<h3>{_e(param.label)} ({_e(', '.join(param.keys))})</h3>")
        for group, path in items:
            body.append(_img(path, f"{_GROUP_TITLE[group]} against {param.label}"))
    body.append("<h2>Every point</h2>")
    for group, path in forests:
        body.append(_img(path, f"{_GROUP_TITLE[group]} at every point"))

    body.append("<h2>Power at the base point</h2>")
    if len(power):
        body.append("<p>Pairs needed to detect the error effects seen at the base point with the paired design "
                    "(two-sided paired t-test on the per-pair differences at α/3, power 0.85: n_paired), and what "
                    "the paper's unpaired two-sample design would need per group (R's power.t.test: n_two_sample).</p>")
        body.append(_table(power, "Power analysis of the error claims at the base point"))
    else:
        body.append("<p>No base point with finished trials.</p>")
    if len(fails):
        body.append("<h2>Failures per point</h2>")
        body.append(_table(fails, "Trials per point and controller: ok, diverged, safety stop, sensor fault, not finished"))

    body.append("<h2>Points</h2>")
    prow = []
    for p in study.points:
        got = claims[claims["point_id"] == p.id]
        prow.append({"point": p.label, "id": p.id, "role": p.role, "overrides": json.dumps(p.overrides),
                     "pairs": p.n_pairs, "pairs as the base's": p.pairs_shared,
                     "trials finished": int(got["trials_finished"].iloc[0]) if len(got) else 0,
                     "trials": p.n_pairs * len(p.cfg.campaign.controllers), "duration [s]": p.cfg.campaign.duration,
                     "pairs selection": defn.pairs_text(n_all), "description": p.description})
    ptab = pd.DataFrame(prow)
    atomic_write(out / "points.csv", lambda tmp: ptab.to_csv(tmp, index=False))
    body.append(_table(ptab, "Points of the study"))

    all_notes = list(study.notes()) + list(notes)
    for p in study.points:
        got = claims[claims["point_id"] == p.id]
        fin = int(got["trials_finished"].iloc[0]) if len(got) else 0
        exp = p.n_pairs * len(p.cfg.campaign.controllers)
        if fin < exp:
            all_notes.append(f"Point {p.label}: {fin} of {exp} trials finished (rerun the sweep to complete).")
    all_notes.append(f"Packages: {json.dumps(package_versions())}.")
    body.append("<h2>Notes</h2><ul>" + "".join(f"<li>{_e(n)}</li>" for n in all_notes) + "</ul>")
    body.append("<h2>Study definition</h2>")
    body.append(f"<pre>{html.escape(defn.to_toml(), quote=False)}</pre>")
    from .report import TABLE_SCROLL_CSS

    doc = ('<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
           f"<title>Study {_e(defn.name)}</title><style>{_CSS}{TABLE_SCROLL_CSS}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")
    return atomic_write_text(out / "study.html", doc)
