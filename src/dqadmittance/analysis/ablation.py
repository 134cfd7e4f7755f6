"""The README's answer to issue 20, "does TAC's D̄ buy anything?", generated from the tables.

:func:`ablation_bullet` writes the bullet from the shipped ablation study's ``claims_by_point.csv``
and ``failures.csv`` (``docs/studies/ablation/``: TAC and TAC without D̄ at the robustness study's
points) and the direction-wise responses' ``directions.csv`` (``docs/studies/directions/``), so
nothing in it is typed by hand and it cannot say more than they do; ``tests/analysis`` checks
that the README holds exactly this text.
"""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import pandas as pd

from .study_report import _fmt

#: the ablation claims the bullet gives: (claim, words)
BULLET_CLAIMS = (
    ("dbar_total_d_tac<nodbar", "∫d"),
    ("dbar_max_u_tac<nodbar", "max‖u‖"),
    ("dbar_fail_tac<nodbar", "failures"),
)


def _ci(r) -> str:
    lo, hi = _fmt(r["ci_low"]), _fmt(r["ci_high"])
    return f"{_fmt(r['effect'])}, CI {lo}–{hi}" if lo != "–" and hi != "–" else _fmt(r["effect"])


def _claim_text(cbp: pd.DataFrame, claim: str, words: str) -> str:
    """'D̄ improves <words>': where it holds / reverses / is undecided on the complete pairs, the
    span of its effect over the points and the base point's effect with its 95 % CI."""
    cp = cbp[(cbp["claim"] == claim) & (cbp["basis"] == "complete pairs")]
    counts = [f"holds at {int((cp['verdict'] == 'holds').sum())} of {len(cp)} points"]
    counts += [f"{v} at {int((cp['verdict'] == v).sum())}" for v in ("reverses", "undecided") if (cp["verdict"] == v).any()]
    eff = pd.to_numeric(cp["effect"], errors="coerce")
    eff = eff[eff.apply(math.isfinite)]
    what = "rate difference " if claim.startswith("dbar_fail") else "ratio "
    base = cp[cp["role"] == "base"]
    inner = f"{what}{_fmt(eff.min())}–{_fmt(eff.max())}" if len(eff) else ""
    if len(base):
        inner += f"; base {_ci(base.iloc[0])}"
    return f"'{words}' " + ", ".join(counts) + (f" ({inner})" if inner else "")


def direction_text(directions: pd.DataFrame) -> str:
    """TAC against TAC without D̄ in the direction-wise table: the span of the ratios of their
    push peak deviations and step rise times over world × direction where both finished (and
    reached 90 % of the step), and how many cases failed."""
    ratios = {"push": [], "step": []}
    failed = {"push": 0, "step": 0}
    for _, g in directions.groupby(["world", "direction"], sort=False):
        for task, metric in (("push", "peak_dev_mm"), ("step", "rise_s")):
            t = g[g["task"] == task].set_index("controller")
            if "tac" not in t.index or "tac_nodbar" not in t.index:
                continue
            if (t.loc["tac", "status"], t.loc["tac_nodbar", "status"]) != ("ok", "ok"):
                failed[task] += 1
                continue
            a, b = float(t.loc["tac", metric]), float(t.loc["tac_nodbar", metric])
            if math.isfinite(a) and math.isfinite(b) and b > 0:
                ratios[task].append(a / b)
    out = []
    for task, name in (("push", "push peak deviation"), ("step", "step rise time")):
        r = ratios[task]
        if r:
            span = f"{min(r):.2f}" if f"{min(r):.2f}" == f"{max(r):.2f}" else f"{min(r):.2f}–{max(r):.2f}"
            text = f"{name} {span} ({len(r)} cases"
            text += f"; both diverge in {failed[task]})" if failed[task] else ")"
            out.append(text)
    return ", ".join(out)


def ablation_bullet(ablation: str | Path, directions: str | Path, *, width: int = 100) -> str:
    """The README's D̄ bullet (see the module docstring), wrapped at ``width``."""
    ablation, directions = Path(ablation), Path(directions)
    cbp = pd.read_csv(ablation / "claims_by_point.csv")
    pts = pd.read_csv(ablation / "points.csv")
    claims = "; ".join(_claim_text(cbp, c, w) for c, w in BULLET_CLAIMS)
    dirs = direction_text(pd.read_csv(directions / "directions.csv"))
    text = (f"- **Does TAC's D̄ help?** (TAC vs TAC with D̄ ≡ 0: the ablation study, {len(pts)} points × "
            f"{int(pts['pairs'].iloc[0])} pairs, and steps and pushes along the arm's lowest- and highest-inertia "
            f"directions; `docs/ABLATION.md`, generated from `docs/studies/ablation/` and `docs/studies/directions/`) "
            f"'D̄ improves' (TAC/no-D̄, on the complete pairs): {claims}. Direction-wise (single trials), TAC/no-D̄: {dirs}.")
    return textwrap.fill(text, width=width, subsequent_indent="  ", break_long_words=False, break_on_hyphens=False)
