"""Markdown tables of a shipped study's kept tables (``docs/studies/<name>/``): the failures per
point and controller, and a claim's effect over a two-parameter grid (the ``friction_link``
interaction). Written from the CSVs only, so a page that pastes them says no more than they do;
``tests/experiments/test_study_tables.py`` checks the pages hold exactly these tables."""

from __future__ import annotations

import math

import pandas as pd

from .study_report import _fmt


def failure_table_md(failures: pd.DataFrame) -> str:
    """One row per point, one column per controller: ``failures of trials`` (diverged / safety stop)."""
    ctrls = list(dict.fromkeys(failures["controller"]))
    lines = ["| point | " + " | ".join(c.upper() for c in ctrls) + " |", "|" + " --- |" * (1 + len(ctrls))]
    for point, g in failures.groupby("point", sort=False):
        g = g.set_index("controller")
        cells = [f"{int(g.loc[c, 'failures'])} of {int(g.loc[c, 'trials'])}" if c in g.index else "—" for c in ctrls]
        lines.append(f"| {point} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _levels(points: pd.Series, key: str) -> dict:
    """point label → the value of ``key`` in it (labels like ``friction=0.1_link_scale=1.1`` or
    ``friction=0.1,link_scale=1.1``); the base point's value is ``base``."""
    out = {}
    for p in points:
        val = None
        idx = str(p).find(key + "=")
        if idx >= 0:
            rest = str(p)[idx + len(key) + 1:]
            val = ""
            for ch in rest:
                if ch.isdigit() or ch in ".-e":
                    val += ch
                else:
                    break
        out[p] = val
    return out


def effect_grid_md(cbp: pd.DataFrame, claim: str, row_key: str, col_key: str, *, basis: str = "complete pairs",
                   base_values: tuple | None = None) -> str:
    """A claim's effect (95 % CI) and verdict over a grid of two keys: rows ``row_key``'s
    values, columns ``col_key``'s. ``base_values``: the (row, col) values of the base point,
    whose label names neither key."""
    sel = cbp[(cbp["claim"] == claim) & (cbp["basis"] == basis)].copy()
    rows = _levels(sel["point"], row_key)
    cols = _levels(sel["point"], col_key)
    sel["r"] = sel["point"].map(rows)
    sel["c"] = sel["point"].map(cols)
    if base_values is not None:
        base = sel["role"] == "base"
        sel.loc[base, "r"], sel.loc[base, "c"] = str(base_values[0]), str(base_values[1])
    sel = sel.dropna(subset=["r", "c"])
    rv = sorted(set(sel["r"]), key=float)
    cv = sorted(set(sel["c"]), key=float)
    lines = [f"| {row_key} \\ {col_key} | " + " | ".join(cv) + " |", "|" + " --- |" * (1 + len(cv))]
    for r in rv:
        cells = []
        for c in cv:
            hit = sel[(sel["r"] == r) & (sel["c"] == c)]
            if not len(hit):
                cells.append("—")
                continue
            h = hit.iloc[0]
            lo, hi = _fmt(h["ci_low"]), _fmt(h["ci_high"])
            ci = f" ({lo}–{hi})" if lo != "–" and hi != "–" else ""
            n = f", {int(h['n_pairs'])} pairs" if not (isinstance(h["n_pairs"], float) and math.isnan(h["n_pairs"])) else ""
            cells.append(f"{_fmt(h['effect'])}{ci} {h['verdict']}{n}")
        lines.append(f"| {r} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
