"""The reproduction's figures as jobs that run in the worker pool beside the trials.

Each part (``fig5``, ``fig6_<controller>``, ``fig7_8``, ``snapshots`` of the wrench experiment;
``boxplots`` of the campaign; ``contact`` page) is a module-level function that reads what it
needs from the results store — the stored logs of the wrench experiment (every step, float32)
or the records' metrics — draws its files and returns ``{"paths", "info", "notes", "digest",
"pdf"}``.  :func:`dqadmittance.experiments.pipeline.reproduce` queues them with the trials
(:class:`~.campaign.AnalysisJob`, each as soon as the trials it needs are finished), and
:func:`~dqadmittance.experiments.pipeline.analyse` uses a part's result only if its ``digest``
(of the records, or of the metrics frame, it was drawn from) and its ``pdf`` flag are those of
the report being written, and its files exist; otherwise it draws the part itself, in
process, with the same functions.  So a figure never depends on whether a pool drew it.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Mapping, Sequence

WRENCH_PARTS = ("fig5", "fig6_tidfl", "fig6_tpid", "fig6_tac", "fig7_8")
"""The wrench experiment's figure parts, in the report's order (Figs. 5-8)."""


def records_digest(records: Sequence[Mapping[str, Any]]) -> str:
    """SHA-256 of the records a figure is drawn from (their logs' SHA-256 are in them)."""
    text = json.dumps(sorted((dict(r) for r in records), key=lambda r: str(r.get("id"))), sort_keys=True, default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def frame_digest(df: Any) -> str:
    """SHA-256 of a metrics frame (its CSV text, all digits)."""
    return hashlib.sha256(df.to_csv(index=False, float_format="%.17g").encode("utf-8")).hexdigest()


def wrench_inputs(root: str | Path, loader: Any = None) -> tuple[dict[str, Any], list[dict[str, Any]], list[str]]:
    """``({controller: log}, records, problems)`` of a wrench store: its sound records with a
    readable log (the checks of :meth:`~.store.ResultsStore.scan`, SHA-256 included)."""
    from .store import ResultsStore

    store = ResultsStore.existing(root)
    records, _ = store.scan()
    logs, used, problems = {}, [], []
    for rec in records:
        if not rec.get("log_file"):
            continue
        try:
            logs[rec["controller"]] = store.load_log(rec["id"], loader)
        except Exception as err:  # noqa: BLE001 - named by the report
            problems.append(f"{rec['id']}: {type(err).__name__}: {err}")
            continue
        used.append(rec)
    return logs, used, problems


def draw_wrench_part(logs: Mapping[str, Any], fig_dir: str | Path, part: str) -> dict[str, Any]:
    """Draw one part of Figs. 5-8 from ``{controller: log}`` (in this process)."""
    from ..analysis import figures as figs

    info: dict[str, dict[str, Any]] = {}
    if part == "fig5":
        paths = figs.fig5_wrench(logs, fig_dir)
    elif part.startswith("fig6_"):
        ctrl = part[len("fig6_"):]
        paths = figs.fig6_log_coefficients({ctrl: logs[ctrl]}, fig_dir) if ctrl in logs else []
    elif part == "fig7_8":
        paths = figs.fig7_error_norm(logs, fig_dir) + figs.fig8_conditioning(logs, fig_dir)
        floor = figs.error_norm_floor(logs)
        if floor is not None:
            info[str(Path(fig_dir) / "fig7_error_norm.png")] = {"floor": floor}
    else:
        raise ValueError(f"unknown wrench figure part {part!r}")
    return {"paths": [str(p) for p in paths], "info": info, "notes": []}


def wrench_part(root: str, fig_dir: str, part: str, pdf: bool) -> dict[str, Any]:
    """Job: one part of Figs. 5-8 from the wrench store at ``root``."""
    from ..analysis.figures import figure_formats

    logs, used, _ = wrench_inputs(root)
    with figure_formats(pdf):
        out = draw_wrench_part(logs, fig_dir, part) if logs else {"paths": [], "info": {}, "notes": []}
    return {**out, "digest": records_digest(used), "pdf": bool(pdf)}


def snapshots_part(root: str, fig_dir: str, config: Mapping[str, Any]) -> dict[str, Any]:
    """Job: Fig. 4, the testbed snapshots of the wrench experiment (PNG)."""
    from .pipeline import _snapshots

    logs, used, _ = wrench_inputs(root)
    info: dict[str, dict[str, Any]] = {}
    notes: list[str] = []
    paths = _snapshots(logs, Path(fig_dir), notes, dict(config), info)
    return {"paths": [str(p) for p in paths], "info": info, "notes": notes, "digest": records_digest(used), "pdf": False}


def complete_frame(root: str | Path) -> Any:
    """The campaign's complete-pairs metrics frame, as the report's statistics use it
    (records → metrics frame → added metrics → trials that raised as "error" → complete pairs)."""
    from ..analysis.claims import complete_pairs
    from ..analysis.metrics import METRIC_NAMES
    from ..analysis.tables import CONTROLLERS
    from .pipeline import _error_rows, _with_added_metrics
    from .store import ResultsStore

    cs = ResultsStore.existing(root)
    records, _ = cs.scan()
    df = cs.metrics_frame(records)
    if not len(df):
        return df
    df = _with_added_metrics(cs, df, None, [])
    full = _error_rows(df, cs.errors())
    d = full[full["controller"].astype(str).str.lower().isin(CONTROLLERS)].copy()
    return complete_pairs(d, [m for m in METRIC_NAMES if m in d.columns], controllers=CONTROLLERS)[0]


def draw_boxplots(metrics_df: Any, fig_dir: str | Path) -> list[str]:
    """Figs. 9-10 and the added box plots from the complete-pairs frame (in this process)."""
    from ..analysis import figures as figs

    return [str(p) for p in figs.all_figures(None, metrics_df, fig_dir)]


def boxplots_part(root: str, fig_dir: str, pdf: bool) -> dict[str, Any]:
    """Job: Figs. 9-10 and the added box plots from the campaign store at ``root``."""
    from ..analysis.figures import figure_formats

    df = complete_frame(root)
    paths: list[str] = []
    if len(df):
        with figure_formats(pdf):
            paths = draw_boxplots(df, fig_dir)
    return {"paths": paths, "info": {}, "notes": [], "digest": frame_digest(df) if len(df) else None, "pdf": bool(pdf)}


def contact_part(root: str, out_dir: str, pdf: bool) -> dict[str, Any]:
    """Job: the contact experiment's page (its figures and ``report.html``)."""
    from ..analysis import contact as con
    from ..analysis.figures import figure_formats
    from .store import ResultsStore

    records, _ = ResultsStore.existing(root).scan()
    with figure_formats(pdf):
        page = con.write_contact_report(root, out_dir)
    return {"paths": [str(page)], "info": {}, "notes": [], "digest": records_digest(records), "pdf": bool(pdf)}


def usable(result: Any, digest: str | None, pdf: bool) -> dict[str, Any] | None:
    """``result`` of a part's job if it was drawn from the same inputs and formats and its files
    are there; else ``None`` (the caller draws the part itself)."""
    if not isinstance(result, Mapping) or "error" in result or digest is None:
        return None
    if result.get("digest") != digest or bool(result.get("pdf")) != bool(pdf):
        return None
    paths = [Path(p) for p in result.get("paths", ())]
    if not all(p.is_file() for p in paths):
        return None
    if pdf and not all(p.with_suffix(".pdf").is_file() for p in paths if p.suffix == ".png" and not p.name.startswith("fig4_")):
        return None
    return dict(result)


def reproduction_jobs(out: str | Path, report_dir: str | Path, stores: Mapping[str, tuple[str, Sequence[str]]],
                      config: Mapping[str, Any], pdf: bool) -> list[Any]:
    """The figure jobs of a reproduction (:class:`~.campaign.AnalysisJob`): ``stores`` maps
    ``"wrench" | "campaign" | "contact"`` to ``(store root, trial ids)``."""
    from .campaign import AnalysisJob

    fig_dir = str(Path(report_dir) / "figures")
    jobs = []
    if "wrench" in stores:
        root, ids = stores["wrench"]
        after = ((str(root), tuple(ids)),)
        # the longest first: Fig. 6's three figures, then Fig. 5, the snapshots, Figs. 7-8
        for part in ("fig6_tac", "fig6_tpid", "fig6_tidfl", "fig5"):
            jobs.append(AnalysisJob(part, wrench_part, {"root": str(root), "fig_dir": fig_dir, "part": part, "pdf": pdf},
                                    str(root), after))
        jobs.append(AnalysisJob("snapshots", snapshots_part, {"root": str(root), "fig_dir": fig_dir, "config": dict(config)},
                                str(root), after))
        jobs.append(AnalysisJob("fig7_8", wrench_part, {"root": str(root), "fig_dir": fig_dir, "part": "fig7_8", "pdf": pdf},
                                str(root), after))
    if "campaign" in stores:
        root, ids = stores["campaign"]
        jobs.append(AnalysisJob("boxplots", boxplots_part, {"root": str(root), "fig_dir": fig_dir, "pdf": pdf}, str(root),
                                ((str(root), tuple(ids)),)))
    if "contact" in stores:
        root, ids = stores["contact"]
        jobs.append(AnalysisJob("contact", contact_part, {"root": str(root), "out_dir": str(Path(report_dir) / "contact"),
                                                          "pdf": pdf}, str(root), ((str(root), tuple(ids)),)))
    return jobs


__all__ = ["WRENCH_PARTS", "frame_digest", "records_digest", "reproduction_jobs", "usable"]
