"""A report of single trials: the output folder of ``dqadmittance simulate``.

``dqadmittance report DIR`` on a folder with ``trial-*.npz`` logs (and no results store) writes
``DIR/report/report.html``: the trials' figures — the error norm ``d(t)``, the external wrench
and the conditioning of M (and of M + D̄ for TAC) — and each trial's meta data (status, reason,
task, events).  The figures are also written as PNG and PDF in ``DIR/report/figures``.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from ..errors import ConfigError, InvalidInputError

#: the file names of trial logs written by ``simulate``
TRIAL_GLOB = "trial-*.npz"


def trial_logs_in(path: str | Path) -> list[Path]:
    """The ``simulate`` trial logs directly in ``path`` (sorted), or ``[]``."""
    p = Path(path)
    return sorted(q for q in p.glob(TRIAL_GLOB) if q.is_file()) if p.is_dir() else []


def _meta_rows(log: Any) -> list[tuple[str, str]]:
    m = log.meta
    spec = m.get("spec", {})
    payload = spec.get("payload")
    rows = [
        ("controller", m.get("controller")),
        ("status", m.get("status") + (f" ({m['reason']})" if m.get("reason") else "")),
        ("steps", f"{m.get('steps')} of {round(m.get('duration', 0) / m.get('Ts', 1))} (Ts = {m.get('Ts')} s)"),
        ("plant / testbed", f"{m.get('plant')} / {m.get('preset')}"),
        ("q0 [rad]", spec.get("q0")),
        ("target", "hold x(0)" if spec.get("q_d") is None and spec.get("x_d") is None
         else f"q_d = {spec.get('q_d')}" if spec.get("q_d") is not None else f"x_d = {spec.get('x_d')}"),
        ("payload", "none" if payload is None else f"{payload.get('mass')} kg, on at {payload.get('t_on')} s, "
         f"off at {payload.get('t_off')} s"),
        ("admittance M_d, B_d, K_d ([rotation; translation])", f"{spec.get('M_d')}, {spec.get('B_d')}, {spec.get('K_d')}"),
        ("events", json.dumps(m.get("events", {}))),
        ("saturated steps", f"{m.get('saturated_steps')} (control periods with at least one joint torque clipped to tau_max)"),
        ("seed", m.get("seed")),
        ("controller armature [kg m^2]", m.get("controller_armature")),
        ("versions", json.dumps(m.get("versions", {}))),
    ]
    if len(log):
        d = log.d
        rows.insert(3, ("d = |x - x_c| (vec8, dimensionless)", f"final {d[-1]:.4g}, max {d.max():.4g}"))
    return [(k, "" if v is None else str(v)) for k, v in rows]


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}" style="max-width:100%">'


def write_trial_report(results: str | Path, report_dir: str | Path | None = None) -> Path:
    """Write the single-trial report of the ``simulate`` folder ``results``; returns ``report.html``.

    Raises:
        ConfigError: ``results`` holds no ``trial-*.npz`` log.
    """
    from ..sim.trial import TrialLog
    from . import figures as figs
    from .report import TABLE_SCROLL, TABLE_SCROLL_CSS

    results = Path(results)
    paths = trial_logs_in(results)
    if not paths:
        raise ConfigError(f"{str(results)!r} holds no trial log ({TRIAL_GLOB}, written by dqadmittance simulate)")
    report_dir = Path(report_dir) if report_dir is not None else results / "report"
    fig_dir = report_dir / "figures"
    logs = {p.stem: TrialLog.load(p) for p in paths}
    shown = {name: log for name, log in logs.items() if len(log)}
    sections: list[str] = []
    notes: list[str] = []
    if shown:
        made = [
            ("Error norm d(t) = |vec8(x - x_c)|", figs.fig7_error_norm(shown, fig_dir, stem="trial_error_norm")),
            ("External wrench at the effector [f; m]", figs.fig5_wrench(shown, fig_dir, stem="trial_wrench")),
        ]
        try:
            made.append(("Conditioning: cond(M), and cond(M + D) for TAC", figs.fig8_conditioning(shown, fig_dir, stem="trial_conditioning")))
        except InvalidInputError as err:  # a log without the diagnostics (e.g. a custom controller)
            notes.append(f"no conditioning figure: {err}")
        for title, files in made:
            png = next(f for f in files if f.suffix == ".png")
            sections.append(f"<h2>{html.escape(title)}</h2>\n{_img(png)}")
    else:
        notes.append("no trial logged a step: there is nothing to plot")
    for name, log in logs.items():
        rows = "\n".join(f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in _meta_rows(log))
        sections.append(f"<h2>Trial {html.escape(name)}</h2>\n<div class=\"{TABLE_SCROLL}\"><table>\n{rows}\n</table></div>")
    body = "\n".join(sections + [f"<p class=note>{html.escape(n)}</p>" for n in notes])
    page = (
        "<!doctype html>\n<html><head><meta charset=utf-8><title>dqadmittance trial report</title>"
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}th{text-align:left;padding-right:1em;"
        f"vertical-align:top}}td{{font-family:monospace}}{TABLE_SCROLL_CSS}</style></head><body>\n"
        f"<h1>Trial report: {html.escape(str(results))}</h1>\n"
        "<p>One or more single trials of <code>dqadmittance simulate</code>; the campaign statistics need "
        "<code>dqadmittance reproduce</code>.</p>\n"
        f"{body}\n</body></html>\n"
    )
    report_dir.mkdir(parents=True, exist_ok=True)
    out = report_dir / "report.html"
    tmp = out.with_name(".report.html.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(out)
    return out


__all__ = ["TRIAL_GLOB", "trial_logs_in", "write_trial_report"]
