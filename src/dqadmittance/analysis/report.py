"""One self-contained HTML report of the Section 5 reproduction.

:func:`write_report` writes ``report.html`` (PNG figures embedded as base64 data URIs, inline
CSS, no scripts, no external references) and, beside it, every table as CSV and Markdown.
The statements of agreement and disagreement with the paper are generated from the
comparison DataFrame of :func:`dqadmittance.analysis.tables.compare_with_paper`.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InvalidInputError
from .tables import Table, format_p, paper_tables, write_tables

__all__ = ["write_report", "agreement_statements", "median_statements", "html_table"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1200px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.3em;border-bottom:1px solid #ccc;padding-bottom:.2em;margin-top:2em}
table{border-collapse:collapse;margin:.5em 0 1.5em 0;font-size:.9em}
th,td{border:1px solid #bbb;padding:.25em .6em;text-align:right}
th{background:#f0f0f0}td.txt,th.txt{text-align:left}
caption{caption-side:top;text-align:left;font-weight:600;padding:.3em 0}
tr.agree td.verdict{color:#17691f;font-weight:600}tr.disagree td.verdict{color:#a11;font-weight:600}
tr.disagree{background:#fff2f2}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.9em;color:#555}
pre{background:#f7f7f7;border:1px solid #ddd;padding:.8em;overflow:auto;font-size:.85em}
.side{display:flex;gap:2em;flex-wrap:wrap}.side>div{flex:1 1 45%}
"""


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
    cells are formatted with :func:`format_p` and escaped."""
    if isinstance(table, Table):
        df, bold, cap = table.data, table.bold, caption or table.caption
    elif isinstance(table, pd.DataFrame):
        df, bold, cap = table, None, caption
    else:
        raise InvalidInputError(f"expected a Table or DataFrame, got {type(table).__name__}")
    if index is None:
        index = not (isinstance(df.index, pd.RangeIndex) and df.index.name is None)
    out = ["<table>"]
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
    out.append("</tbody></table>")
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
            f"{format_p(r.our_median_larger)} vs {format_p(r.our_median_smaller)}: {r.verdict}."
        )
    return out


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


def _figure_html(paths: Sequence[str | Path]) -> tuple[str, list[str]]:
    """Embed each PNG; for a PDF with a sibling PNG in the list, skip it (named under the
    PNG); a PDF alone is only named.  Returns (html, missing paths)."""
    ps = [Path(p) for p in paths]
    pngs = {p.with_suffix("") for p in ps if p.suffix.lower() == ".png"}
    parts, missing = [], []
    for p in ps:
        if p.suffix.lower() == ".png":
            if not p.is_file():
                missing.append(str(p))
                continue
            data = base64.b64encode(p.read_bytes()).decode("ascii")
            pdf = p.with_suffix(".pdf")
            extra = f" (also {pdf.name})" if pdf in ps or pdf.is_file() else ""
            parts.append(
                f'<figure><img alt="{_e(p.stem)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{_e(p.name)}{_e(extra)}</figcaption></figure>"
            )
        elif p.with_suffix("") not in pngs:
            parts.append(f"<p>Figure file (not embedded): {_e(p.name)}</p>")
    return "\n".join(parts), missing


def write_report(
    out_dir: str | Path,
    *,
    config: Mapping[str, Any],
    tables: Mapping[str, Table | pd.DataFrame],
    figures: Sequence[str | Path],
    comparison: pd.DataFrame,
    notes: Sequence[str] = (),
    title: str = "Reproduction of Section 5 (admittance control with adaptive JSIM conditioning)",
    filename: str = "report.html",
) -> Path:
    """Write ``out_dir/report.html`` and the tables as CSV/Markdown beside it.

    Args:
        out_dir: output directory (created).
        config: resolved configuration (JSON-able; other objects are ``repr``-ed).
        tables: name -> :class:`~dqadmittance.analysis.tables.Table` or DataFrame, e.g.
            ``compute_tables(df).tables()``. Names ``table1``..``table4`` are shown beside the
            paper's tables.
        figures: figure paths (PNG embedded; PDFs named only).
        comparison: paper-vs-ours DataFrame (``TablesResult.comparison``).
        notes: free-text notes (choices, deviations), shown verbatim (escaped).

    Returns:
        The path of the HTML file.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not isinstance(tables, Mapping):
        raise InvalidInputError("tables must be a mapping name -> Table/DataFrame")
    all_tables = dict(tables)
    if comparison is not None:
        all_tables.setdefault("comparison", comparison)
    write_tables(all_tables, out)

    paper = paper_tables()
    fig_html, missing = _figure_html(figures)
    body = [f"<h1>{_e(title)}</h1>"]

    body.append("<h2>Paper vs ours</h2>")
    statements = agreement_statements(comparison) if comparison is not None else []
    if statements:
        body.append(f"<p><b>{_e(statements[0])}</b></p>")
        agree = [s for s in statements[1:] if ": agree" in s]
        disagree = [s for s in statements[1:] if ": agree" not in s]
        body.append("<h3>Where they differ</h3>")
        body.append("<ul>" + "".join(f"<li>{_e(s)}</li>" for s in disagree) + "</ul>" if disagree else "<p>Nowhere.</p>")
        body.append("<h3>Where they agree</h3>")
        body.append("<ul>" + "".join(f"<li>{_e(s)}</li>" for s in agree) + "</ul>" if agree else "<p>Nowhere.</p>")
    mo = all_tables.get("median_order")
    mo = mo.data if isinstance(mo, Table) else mo
    med = median_statements(mo) if isinstance(mo, pd.DataFrame) else []
    if med:
        body.append("<h3>Box-plot medians: orderings stated in the paper's text</h3>")
        body.append("<ul>" + "".join(f"<li>{_e(s)}</li>" for s in med) + "</ul>")
    if comparison is not None:
        rc = [str(v) for v in comparison["verdict"]] if "verdict" in comparison.columns else None
        body.append(html_table(comparison, caption="Cell-by-cell comparison (decision at the level shown)", row_class=rc))

    body.append("<h2>Tables</h2>")
    for name, tab in all_tables.items():
        if name == "comparison":
            continue
        if name in paper:
            ours = html_table(tab, caption=f"Ours — {tab.caption if isinstance(tab, Table) else name}")
            theirs = html_table(paper[name], caption=f"Paper — {name}")
            body.append(f'<div class="side"><div>{ours}</div><div>{theirs}</div></div>')
        else:
            body.append(html_table(tab, caption=tab.caption if isinstance(tab, Table) else name))

    body.append("<h2>Figures</h2>")
    body.append(fig_html or "<p>No figures.</p>")
    if missing:
        body.append("<p>Missing figure files: " + _e(", ".join(missing)) + "</p>")

    body.append("<h2>Notes</h2>")
    body.append("<ul>" + "".join(f"<li>{_e(n)}</li>" for n in notes) + "</ul>" if notes else "<p>None.</p>")

    body.append("<h2>Resolved configuration</h2>")
    cfg = json.dumps(dict(config), indent=2, sort_keys=True, default=_json_default)
    body.append(f"<pre>{html.escape(cfg, quote=False)}</pre>")

    doc = (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>\n"
        + "\n".join(body)
        + "\n</body></html>\n"
    )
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
