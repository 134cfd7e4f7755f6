"""The whole reproduction: wrench experiment + campaign → analysis → report.

Layout of a reproduction directory ``OUT``::

    OUT/wrench/     results store of the wrench experiment (Section 5.2)
    OUT/campaign/   results store of the free-motion campaign (Section 5.3)
    OUT/report/     report.html (self-contained), tables as CSV + Markdown, figures/ (PNG + PDF)
    OUT/timing.json wall time and trials per minute of the last run

The analysis layer (``dqadmittance.analysis.tables/figures/report``) is imported inside the
functions, so the experiment layer works without it.
"""

from __future__ import annotations

import contextlib
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

from ..errors import ConfigError, DQAdmittanceError
from .campaign import (
    CAMPAIGN_SECTIONS,
    RunSummary,
    analysis_metrics,
    campaign_pairs,
    campaign_requests,
    open_campaign_store,
    run_batches,
)
from .config import ExperimentConfig, check_no_task
from .executors import Executor, make_executor
from .store import ResultsStore, atomic_write_json, git_revision, package_versions
from .trials import TrialRequest, simulate
from .wrench import WRENCH_SECTIONS, open_wrench_store, wrench_requests

WRENCH_DIR = "wrench"
CAMPAIGN_DIR = "campaign"
CONTACT_DIR = "contact"
REPORT_DIR = "report"


@dataclass
class Reproduction:
    """What :func:`reproduce` did."""

    out: Path
    summaries: dict[str, RunSummary]
    report: Path | None
    wall_s: float
    notes: list[str] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        return all(s.complete for s in self.summaries.values())


def check_plant_for_wrench(cfg: ExperimentConfig) -> None:
    if cfg.sim.plant == "ideal" and cfg.wrench.payload_mass > 0:
        raise ConfigError(
            "sim.plant = 'ideal' has no payload, and the wrench experiment needs one: "
            "use sim.plant = 'mujoco' (the default) or wrench.payload_mass = 0"
        )


def run_experiments(
    cfg: ExperimentConfig,
    out: str | Path,
    *,
    wrench: bool = True,
    campaign: bool = True,
    trial_fn: Callable[[TrialRequest], Any] = simulate,
    executor: Executor | None = None,
    metrics_fn: Callable[[Any], dict] | None = analysis_metrics,
    progress: bool = True,
    contact: bool = False,
    jobs_after: Callable[[dict[str, tuple[str, list[str]]]], Sequence[Any]] | None = None,
    analysis_results: dict[str, Any] | None = None,
) -> dict[str, tuple[ResultsStore, RunSummary]]:
    """Run (or resume) the wrench experiment into ``out/wrench``, the campaign into
    ``out/campaign`` and (``contact``) the contact experiment into ``out/contact``, all trials
    through one executor (so the cores stay busy).  Each log is stored as ``cfg.output`` says,
    after its metrics were computed from the full-rate log.  ``jobs_after(stores)`` (``stores``:
    ``{name: (root, trial ids)}``) gives analysis jobs (:class:`~.campaign.AnalysisJob`, the
    figures) to run in the same pool as soon as their trials are finished; their results go to
    ``analysis_results``."""
    out = Path(out)
    batches = []
    with contextlib.ExitStack() as stack:  # each store is locked from its opening to the end of the run
        if wrench:
            check_plant_for_wrench(cfg)
            batches.append(("wrench", stack.enter_context(open_wrench_store(cfg, out / WRENCH_DIR)), wrench_requests(cfg)))
        if campaign:
            pairs = campaign_pairs(cfg)
            batches.append(
                ("campaign", stack.enter_context(open_campaign_store(cfg, out / CAMPAIGN_DIR, pairs)), campaign_requests(cfg, pairs))
            )
        if contact:
            from .contact import check_plant_for_contact, contact_metrics_of_log, contact_requests, contact_trial, open_contact_store

            check_plant_for_contact(cfg)
            batches.append(("contact", stack.enter_context(open_contact_store(cfg, out / CONTACT_DIR)), contact_requests(cfg),
                            contact_trial, contact_metrics_of_log))
        after = list(jobs_after({b[0]: (str(b[1].root), [r.id for r in b[2]]) for b in batches})) if jobs_after else []
        summaries = run_batches(
            [b[1:] for b in batches],
            trial_fn,
            executor=executor,
            metrics_fn=metrics_fn,
            progress=progress,
            desc="trials",
            log_format=lambda r: cfg.output.log_format(r.experiment),
            after=after,
            analysis_results=analysis_results,
        )
    return {b[0]: (b[1], s) for b, s in zip(batches, summaries)}


# --------------------------------------------------------------------------------------------
# analysis + report


def _stores_in(path: Path) -> dict[str, ResultsStore]:
    """``{"wrench": store, "campaign": store}`` found at ``path`` (a reproduction directory or
    a single store)."""
    found: dict[str, ResultsStore] = {}
    if (path / "manifest.json").exists():
        store = ResultsStore.existing(path)
        found[store.manifest().get("experiment", "campaign")] = store
        return found
    for name in (WRENCH_DIR, CAMPAIGN_DIR):
        if (path / name / "manifest.json").exists():
            found[name] = ResultsStore.existing(path / name)
    if not found:
        raise ConfigError(
            f"{str(path)!r} holds no results: expected {WRENCH_DIR}/ and/or {CAMPAIGN_DIR}/ with a manifest.json "
            "(made by dqadmittance reproduce / wrench / campaign)"
        )
    return found


def _config_notes(config: dict[str, Any]) -> list[str]:
    c, t = config.get("campaign", {}), config.get("tac", {})
    notes = []
    robot = config.get("robot", "lwr4")
    if c:
        q0 = "; ".join("[" + ", ".join(f"{v:g}" for v in q) + "]" for q in c.get("q0", []))
        if robot == "lwr4":
            notes.append(
                f"Campaign initial configurations q0 (not listed in the paper; our choice: reachable, well separated, "
                f"at least 0.6 rad from the q2/q4/q6 = 0 singularities and inside the joint limits): {q0}."
            )
        elif robot == "panda":
            notes.append(
                f"Robot: the Franka Emika Panda (not the paper's LWR4+), at Ts = {config.get('sim', {}).get('Ts')} s (its FCI's "
                f"1 kHz), testbed preset {config.get('sim', {}).get('preset')!r}. Campaign q0 (our choice, chosen as for the "
                f"LWR4+): {q0} — reachable (effector 0.44–0.59 m above the base plane), well separated (base angle 0, +1.2, "
                "−1.3 rad; effectors 0.7–1.1 m apart), away from singularities (σ₆ of the pose Jacobian 0.105, 0.094, 0.083, "
                "like the LWR4+'s 0.086–0.090) and at least 0.87 rad (1.7 σ) inside the joint limits (joint 4's "
                "[−3.07, −0.07] rad is the tight one). Wrench q0: Franka's ready pose [0, −π/4, 0, −3π/4, 0, π/2, π/4]."
            )
        else:
            notes.append(
                f"Robot: the URDF arm {robot} (effector link {config.get('robot_effector')!r}), testbed preset "
                f"{config.get('sim', {}).get('preset')!r}, Ts = {config.get('sim', {}).get('Ts')} s. Campaign q0: {q0}."
            )
        notes.append(
            f"Desired configurations: {c.get('trials_per_start')} per q0 from N(q0, {c.get('sigma')}² I₇) — the paper's "
            "'N(q0, 0.5)' read as a standard deviation of 0.5 rad per joint — redrawn while any joint is outside the "
            "joint limits; x_d = fkm(q_d), x(0) = x_c(0) = fkm(q0); the same pairs and plant-noise seeds for every "
            f"controller (common random numbers); T = {c.get('duration')} s."
        )
    if t:
        notes.append(
            f"TAC: Λ = diag({', '.join(f'{v:g}' for v in t.get('Lambda', []))}) (not given in the paper), "
            f"projection rule '{t.get('projection')}'; α = {t.get('alpha')}, L = {t.get('L')}."
        )
    if c:
        notes.append(
            "Campaign draws: " + ("screened kinematically (campaign.screen = true; not in the paper — it removes the draws "
                                 "where the controllers differ most in failing)" if c.get("screen") else
                                 "not screened (campaign.screen = false, the paper's procedure): every drawn pair is run, and a "
                                 "controller that diverges or is stopped by the safety layer on a pair is counted as a failure "
                                 "(section Failures)") + "."
        )
    notes.append(
        "Statistics: the paper's Fligner-Killeen and Welch tests (Tables 2-4) on the complete pairs; beside them, as additions, "
        "paired t and Wilcoxon tests, bootstrap CIs of the median per-pair ratio and of Hedges' g_z, Holm beside Bonferroni, and "
        "a verdict per claim of the paper (sections Paired analysis, Claims)."
    )
    if config.get("quick"):
        notes.append("QUICK MODE: a few short trials to exercise the pipeline; the statistics mean nothing.")
    return notes


def analyse(
    results: str | Path,
    report_dir: str | Path | None = None,
    *,
    extra_notes: Sequence[str] = (),
    log_loader: Callable[[Path], Any] | None = None,
    prerendered: Mapping[str, Any] | None = None,
    pdf: bool | None = None,
) -> Path:
    """Tables, figures and the HTML report from a reproduction directory (or a single store).

    Failures are outcomes: the report's "Failures" section counts them per controller with
    their reasons and tests them on the same pairs (Cochran's Q, exact McNemar).  The paper's
    tables and the paired analysis use the *complete pairs* (every controller finished "ok");
    the pairs excluded, and why, are listed.  Trials that raised ("error") count as not finished.

    ``prerendered``: results of the figure jobs the run drew in its worker pool
    (:mod:`.figure_jobs`), used where they were drawn from the same inputs; every other figure
    is drawn here.  ``pdf``: figures also as PDF (default: the stored ``output.pdf``, false).
    Nothing here reloads a campaign log when the records carry what the report needs (the
    metrics and the gravity share, computed in the workers from the full-rate logs).

    Returns:
        The path of ``report.html`` (in ``report_dir``, default ``results/report``).
    """
    from ..analysis import figures as figs
    from ..analysis import report as rep
    from ..analysis import tables as tabs

    results = Path(results)
    stores = _stores_in(results)
    report_dir = Path(report_dir) if report_dir is not None else results / REPORT_DIR
    fig_dir = report_dir / "figures"
    notes: list[str] = []
    manifests = {name: s.manifest() for name, s in stores.items()}
    config = (manifests.get("campaign") or manifests.get("wrench"))["config"]
    notes += _config_notes(config)
    if pdf is None:
        pdf = bool((config.get("output") or {}).get("pdf", False))
    prerendered = dict(prerendered or {})

    # the wrench experiment: logs for Figs. 5-8
    wrench_logs: dict[str, Any] = {}
    wrench_used: list[dict[str, Any]] = []
    if "wrench" in stores:
        ws = stores["wrench"]
        records, damaged = _sound_records(ws, "Wrench experiment", notes)
        for rec in records:
            if rec.get("log_file"):
                try:
                    wrench_logs[rec["controller"]] = ws.load_log(rec["id"], log_loader)
                except Exception as err:  # a log the checks could not vouch for (older record): never crash
                    damaged.append(rec["id"])
                    _damaged_note(notes, "Wrench experiment", rec["id"], f"its log cannot be read: {type(err).__name__}: {err}")
                    continue
                wrench_used.append(rec)
            if rec.get("fault_injected"):
                from ..analysis.claims import describe_faults

                notes.append(f"Wrench experiment, {rec['controller']}: sensor faults injected by the bench "
                             f"({describe_faults(rec.get('sensor_faults'))}); its status '{rec.get('status')}' is not a result of the controller.")
            if rec.get("status") != "ok":
                notes.append(f"Wrench experiment, {rec['controller']}: {rec.get('status')} — {rec.get('reason')} (its partial log is plotted).")
        missing = sorted(set(manifests["wrench"].get("trial_ids", [])) - {r["id"] for r in records} - set(damaged))
        if missing:
            notes.append(f"Wrench experiment: trials not finished: {', '.join(missing)}.")
        wcfg = manifests["wrench"]["config"]
        if "campaign" in manifests:
            shared = [k for k in ("seed", "sim", "admittance", "gains", "tac") if wcfg.get(k) != config.get(k)]
            if shared:
                notes.append(f"The wrench and campaign results were made with different settings of: {', '.join(shared)}.")

    # the campaign: metrics → tables, Figs. 9-10
    tables: dict[str, Any] = {}
    sections: list[Any] = []
    comparison = None
    metrics_df = None
    derived: dict[str, Any] = {}
    if "campaign" in stores:
        cs = stores["campaign"]
        records, damaged = _sound_records(cs, "Campaign", notes)
        derived = {rec["id"]: rec.get("derived") or {} for rec in records}
        df = cs.write_metrics(records)
        from ..analysis.claims import label_fault_injected

        df = label_fault_injected(df, records)  # the trials with injected faults (left out of the comparison)
        expected = manifests["campaign"].get("trial_ids", [])
        not_done = sorted(set(expected) - {r["id"] for r in records} - set(damaged))
        if not_done:
            notes.append(f"Campaign: {len(not_done)} of {len(expected)} trials not finished (rerun to complete): {', '.join(not_done[:10])}{' ...' if len(not_done) > 10 else ''}.")
        errors = cs.errors()
        for err in errors:
            notes.append(f"Campaign trial {err.get('id')} FAILED: {err.get('reason')}.")
        if len(df):
            walls = df["wall_s"].dropna()
            if len(walls):
                notes.append(
                    f"Campaign: {len(df)} trials finished, mean {walls.mean():.1f} s wall time per trial "
                    f"({60.0 / walls.mean():.1f} trials per minute per core)."
                )
            df = _with_added_metrics(cs, df, log_loader, notes)
            analysis = _campaign_statistics(df, errors, notes)
            if analysis is not None:
                sections = rep.campaign_sections(analysis)
                metrics_df = analysis.complete
                result = analysis.result
                if result is not None:
                    tables = result.tables()
                    comparison = result.comparison
                    notes += list(result.notes)
                tables["metrics"] = tabs.Table(
                    "metrics", "Per-trial metrics of the campaign (every finished trial; the statistics use the complete pairs)",
                    df.reset_index(drop=True))
        else:
            notes.append("Campaign: no finished trials.")

    from . import figure_jobs as fj

    figure_paths: list[Path] = []
    figure_info: dict[str, dict[str, Any]] = {}
    drawn_here: list[str] = []
    with figs.figure_formats(pdf):
        try:
            if wrench_logs:
                digest = fj.records_digest(wrench_used)
                for part in fj.WRENCH_PARTS:
                    res = fj.usable(prerendered.get(part), digest, pdf)
                    if res is None:
                        res = fj.draw_wrench_part(wrench_logs, fig_dir, part)
                        drawn_here.append(part)
                    figure_paths += [Path(p) for p in res["paths"]]
                    figure_info.update(res["info"])
            if metrics_df is not None and len(metrics_df):
                res = fj.usable(prerendered.get("boxplots"), fj.frame_digest(metrics_df), pdf)
                if res is None:
                    res = {"paths": fj.draw_boxplots(metrics_df, fig_dir)}
                    drawn_here.append("boxplots")
                figure_paths += [Path(p) for p in res["paths"]]
        except DQAdmittanceError as err:
            notes.append(f"Some figures could not be drawn: {err}.")
    res = fj.usable(prerendered.get("snapshots"), fj.records_digest(wrench_used), False) if wrench_logs else None
    if res is not None:
        figure_paths += [Path(p) for p in res["paths"]]
        figure_info.update(res["info"])
        notes += list(res["notes"])
    else:
        figure_paths += _snapshots(wrench_logs, fig_dir, notes, config, figure_info)
        if wrench_logs:
            drawn_here.append("snapshots")

    contact_dir = results / CONTACT_DIR
    if (contact_dir / "manifest.json").exists():
        sections.append(_contact_section(contact_dir, report_dir, notes, prerendered.get("contact"), pdf))

    why = None
    if comparison is not None:
        gravity = (_gravity_shares(stores["campaign"], metrics_df, log_loader, notes, _robot_of(manifests), derived)
                   if metrics_df is not None else None)
        why = rep.why_we_differ(comparison, result.sample_size, metrics_df, gravity=gravity, table1_ours=result.table1_ours)

    provenance = []
    for name, m in manifests.items():
        last = (m.get("runs") or [{}])[-1]
        provenance.append(f"{name}: git revision {last.get('git_revision') or 'unknown'}, created {m.get('created')}, "
                          f"{len(m.get('runs') or [])} run(s) into the store")
    provenance.append(f"packages: {json.dumps(package_versions())}")
    provenance += list(extra_notes)

    full_config = {name: m["config"] for name, m in manifests.items()}
    shown_config = config if len({json.dumps(c, sort_keys=True) for c in full_config.values()}) == 1 else full_config
    return rep.write_report(
        report_dir,
        config=shown_config,
        tables=tables,
        figures=[p for p in figure_paths if str(p).endswith(".png")] + [p for p in figure_paths if not str(p).endswith(".png")],
        comparison=comparison,
        notes=notes,
        sections=sections,
        figure_info=figure_info,
        why=why,
        facts=_facts(manifests, analysis if "campaign" in stores and comparison is not None else None),
        provenance=provenance,
        **_robot_title(manifests),
    )


def _contact_section(contact_dir: Path, report_dir: Path, notes: list[str], prerendered: Any = None, pdf: bool = False) -> Any:
    """The contact experiment (an addition): its own page ``report_dir/contact/report.html``
    (figures of force vs time and peak force vs stiffness) and a section of the main report
    with the per-controller outcomes and the metrics table."""
    from ..analysis import contact as con
    from ..analysis.report import ReportSection

    from . import figure_jobs as fj

    try:
        done = fj.usable(prerendered, fj.records_digest(ResultsStore.existing(contact_dir).scan()[0]), pdf)
        if done is not None:
            page = Path(done["paths"][0])
        else:
            from ..analysis.figures import figure_formats

            with figure_formats(pdf):
                page = con.write_contact_report(contact_dir, report_dir / CONTACT_DIR)
        _, df, _, contact_notes = con.load_contact(contact_dir)
    except (DQAdmittanceError, OSError, ValueError, KeyError) as err:
        notes.append(f"Contact experiment not reported: {type(err).__name__}: {err}.")
        return ReportSection("Contact with a stiff surface (addition, not in the paper)", paragraphs=(f"Not reported: {err}.",))
    cfg = ResultsStore.existing(contact_dir).manifest().get("config", {}).get("contact", {})
    paragraphs = (
        "The paper motivates compliant control by interaction with rigid environments but does not test it. Here the "
        "tool presses against a MuJoCo surface of stiffness "
        + ", ".join(f"{k:g}" for k in cfg.get("stiffnesses", ()))
        + f" N/m; x_d lies {cfg.get('depth', float('nan')):g} m beyond the surface, so the admittance's translational "
        "stiffness (K_d/4 = 25 N/m with the paper's K_d) sets the steady force. Failures (diverged, sensor overload) "
        "are outcomes, as in the campaign.",
        f"Figures (force vs time, peak force vs stiffness): {page.relative_to(report_dir).as_posix()}.",
    )
    return ReportSection(
        "Contact with a stiff surface (addition, not in the paper)",
        paragraphs=paragraphs,
        bullets=tuple(con.contact_outcomes(df)) + tuple(contact_notes),
        tables={"contact": con.contact_table(df)},
    )


def _robot_of(manifests: dict[str, Any]) -> tuple[str, str | None]:
    """``(robot, effector)`` of the stores' configuration (the LWR4+ for a store made before
    the robot was a configuration key)."""
    for name in ("campaign", "wrench"):
        c = (manifests.get(name) or {}).get("config") or {}
        if c:
            return c.get("robot", "lwr4"), c.get("robot_effector") or None
    return "lwr4", None


def _robot_title(manifests: dict[str, Any]) -> dict[str, str]:
    """The report's title naming the robot (nothing for the paper's LWR4+: the default title)."""
    from ..sim.robot_choice import label

    robot, effector = _robot_of(manifests)
    if robot == "lwr4":
        return {}
    return {"title": f"Reproduction of Section 5 (admittance control with adaptive JSIM conditioning) on the {label(robot, effector)}"}


def _facts(manifests: dict[str, Any], analysis: Any) -> dict[str, Any]:
    """Numbers for the report's introduction, from the stores' configurations (and the
    campaign's analysis: pairs drawn and complete)."""
    facts: dict[str, Any] = {}
    w = (manifests.get("wrench") or {}).get("config", {})
    c = (manifests.get("campaign") or {}).get("config", {})
    if w.get("wrench"):
        facts.update(payload_mass=w["wrench"].get("payload_mass"), attach_time=w["wrench"].get("attach_time"),
                     remove_time=w["wrench"].get("remove_time"), wrench_duration=w["wrench"].get("duration"))
    if c.get("campaign"):
        facts.update(campaign_duration=c["campaign"].get("duration"))
        facts["n_pairs"] = len(c["campaign"].get("q0", [])) * int(c["campaign"].get("trials_per_start") or 0) or None
    from ..sim.robot_choice import label

    robot, effector = _robot_of(manifests)
    facts["robot_label"] = label(robot, effector)
    if robot != "lwr4":
        facts["robot_note"] = (
            f"This run is on the {label(robot, effector)}, not the paper's KUKA LWR4+: the paper's numbers are for "
            "another arm, and the comparison below asks whether its conclusions carry over."
        )
    ts = (c or w).get("sim", {}).get("Ts")
    if ts:
        facts["Ts"] = ts
    if analysis is not None:  # drawn pairs: those compared and those with injected faults
        facts.update(n_pairs=analysis.n_pairs + getattr(analysis, "n_fault_injected_pairs", 0), n_complete=analysis.n_complete)
    return {k: v for k, v in facts.items() if v is not None}


def _gravity_shares(cs: ResultsStore, metrics_df: Any, log_loader: Callable[[Path], Any] | None, notes: list[str],
                    robot: tuple[str, str | None] = ("lwr4", None), derived: Mapping[str, Any] | None = None) -> Any:
    """Per complete-pair trial, the share of the control effort that is gravity
    (:func:`dqadmittance.analysis.report.gravity_share`): the value the worker computed from
    the full-rate log (the record's ``derived``), else (a store made before) from the stored
    full-rate log; ``None`` (with a note) if neither is there."""
    import pandas as pd

    from ..analysis.report import gravity_share
    from ..sim.robot_choice import robot_model

    if metrics_df is None or not len(metrics_df) or "id" not in metrics_df.columns:
        return None
    derived = derived or {}
    model = None
    rows, failed = [], 0
    for r in metrics_df.itertuples():
        known = (derived.get(r.id) or {}).get("gravity_share")
        if known is not None:
            rows.append({"controller": r.controller, "pair": r.pair, "gravity_share": float(known)})
            continue
        try:
            if model is None:
                model = robot_model(*robot)  # link side, as the report's gravity share reads it
            rows.append({"controller": r.controller, "pair": r.pair, "gravity_share": gravity_share(cs.load_log(r.id, log_loader), model)})
        except (DQAdmittanceError, OSError, ValueError, KeyError):
            failed += 1
    if failed:
        notes.append(f"Gravity share of ‖u‖ not computed for {failed} of {len(metrics_df)} trials (log unreadable or incomplete).")
    return pd.DataFrame(rows) if rows else None


def _damaged_note(notes: list[str], label: str, trial_id: str, problem: str) -> None:
    text = f"{label}: trial {trial_id} is DAMAGED ({problem}); reported without it — run the experiment again to redo it."
    notes.append(text)
    print(f"warning: {text}", file=sys.stderr, flush=True)


def _sound_records(store: ResultsStore, label: str, notes: list[str]) -> tuple[list[dict[str, Any]], list[str]]:
    """The store's sound records and the ids of its damaged trials (each named on stderr and
    in ``notes``; nothing is moved: a report only reads).  Trials an earlier run moved to
    ``trials/damaged/`` are noted too."""
    records, damaged = store.scan()
    for d in damaged:
        _damaged_note(notes, label, d.trial_id, d.problem)
    for q in store.quarantined():
        notes.append(
            f"{label}: trial {q.get('id')} was found damaged on {q.get('found', '?')} ({q.get('problem')}); "
            "its files were moved to trials/damaged/ and the trial was set to run again."
        )
    return records, [d.trial_id for d in damaged]


def _with_added_metrics(cs: ResultsStore, df: Any, log_loader: Callable[[Path], Any] | None, notes: list[str]) -> Any:
    """Add the columns of :data:`dqadmittance.analysis.metrics.ADDED_METRICS` to the metrics
    frame where the records lack them, computed from the stored logs of the "ok" trials."""
    from ..analysis.metrics import ADDED_METRICS, added_metrics

    df = df.copy()
    for m in ADDED_METRICS:
        if m not in df.columns:
            df[m] = float("nan")
    todo = df[(df["status"] == "ok") & df[list(ADDED_METRICS[:2])].isna().any(axis=1)]
    failed = []
    for idx, r in zip(todo.index, todo.itertuples()):
        try:
            values = added_metrics(cs.load_log(r.id, log_loader))
        except (DQAdmittanceError, OSError, ValueError, KeyError) as err:
            failed.append(f"{r.id} ({type(err).__name__}: {err})")
            continue
        for k, v in values.items():
            if k in df.columns and not (df.at[idx, k] == df.at[idx, k]):  # fill NaN only
                df.at[idx, k] = v
    if failed:
        notes.append(f"Added metrics not computed for {len(failed)} trials: {'; '.join(failed[:5])}{' ...' if len(failed) > 5 else ''}.")
    return df


def _error_rows(df: Any, errors: Sequence[dict]) -> Any:
    """The metrics frame plus one row of status "error" per trial that raised (not finished)."""
    import pandas as pd

    from ..analysis.claims import describe_faults

    rows = [{"id": e.get("id"), "controller": e.get("controller"), "pair": e.get("pair"), "status": "error",
             "reason": e.get("reason") or ""} | ({"fault_injected": True, "sensor_faults": describe_faults(e.get("sensor_faults"))}
                                                if e.get("fault_injected") is True else {})
            for e in errors if e.get("pair") is not None and e.get("controller")]
    done = set(zip(df["controller"], df["pair"]))
    rows = [r for r in rows if (r["controller"], r["pair"]) not in done]
    return pd.concat([df, pd.DataFrame(rows)], ignore_index=True) if rows else df


def _campaign_statistics(df: Any, errors: Sequence[dict], notes: list[str]) -> Any:
    """Failures, complete pairs, the paper's tables and the paired additions
    (:func:`dqadmittance.analysis.tables.campaign_analysis`); trials that raised enter as
    status "error" (not finished)."""
    import pandas as pd

    from ..analysis import tables as tabs

    full = _error_rows(df, errors)
    try:
        analysis = tabs.campaign_analysis(full)
    except DQAdmittanceError as err:
        notes.append(f"No statistics: {err}.")
        return None
    notes += list(analysis.notes)
    return analysis


def _snapshots(wrench_logs: dict[str, Any], fig_dir: Path, notes: list[str], config: dict[str, Any],
               info: dict[str, dict[str, Any]] | None = None) -> list[Path]:
    """Fig. 4: snapshots of the testbed during the wrench experiment (the TAC trial, or the
    first available): at the start, with the payload on, just before its removal, after it,
    and at the end; each snapshot's time and event go to ``info[path]`` (the caption).
    Optional: skipped with a note when no offscreen GL back-end is available."""
    if not wrench_logs:
        return []
    name = "tac" if "tac" in wrench_logs else sorted(wrench_logs)[0]
    log = wrench_logs[name]
    meta = getattr(log, "meta", None)
    if not isinstance(meta, dict) or "spec" not in meta:
        return []
    try:
        from ..sim.render import snapshot_log
    except ImportError:
        return []
    w = config.get("wrench", {})
    Ts = float(meta.get("Ts", config.get("sim", {}).get("Ts", 0.005)))
    n = len(log)
    t_on = float(w.get("attach_time", 0.0))
    t_off = float(w.get("remove_time", 0.0))
    moments = [
        (0.0, "start" + (", payload on" if t_on <= 0.0 else "")),
        ((t_on + t_off) / 2, "payload on, halfway to its removal"),
        (t_off - Ts, "just before the payload's removal"),
        (min(t_off + 2.0, (n - 1) * Ts), "2 s after the removal"),
        ((n - 1) * Ts, "end"),
    ]
    import numpy as np

    times = np.asarray(log.t, dtype=float)  # the rows' times (a compact log may keep every k-th step)
    events: dict[int, str] = {}
    for t, event in moments:
        k = int(np.argmin(np.abs(times - t))) if n else 0
        events.setdefault(k, event)
    paths = []
    try:
        for k in sorted(events):
            t_k = float(times[k]) if n else 0.0
            path = snapshot_log(log, fig_dir / f"fig4_snapshot_{name}_t{t_k:06.2f}s.png", step=k)
            paths.append(path)
            if info is not None:
                info[str(path)] = {"t": t_k, "event": events[k]}
    except Exception as err:  # rendering is optional (needs an OpenGL back-end such as OSMesa)
        notes.append(f"Testbed snapshots (Fig. 4) not rendered: {type(err).__name__}: {err}.")
    return paths


# --------------------------------------------------------------------------------------------
# everything


def reproduce(
    cfg: ExperimentConfig,
    out: str | Path,
    *,
    jobs: int | None = None,
    executor: Executor | None = None,
    trial_fn: Callable[[TrialRequest], Any] = simulate,
    metrics_fn: Callable[[Any], dict] | None = analysis_metrics,
    progress: bool = True,
    report: bool = True,
    contact: bool | None = None,
) -> Reproduction:
    """Run the wrench experiment and the campaign (resuming what is finished), the contact
    experiment (an addition to the paper, into ``out/contact``), then the analysis and the
    report.  Returns a :class:`Reproduction`.

    ``contact``: run the contact experiment too; default ``None`` = only with the real trial
    function (a custom ``trial_fn`` cannot run it: it has its own, see
    :mod:`dqadmittance.experiments.contact`).  A non-default ``[task]`` is refused (ConfigError)."""
    check_no_task(cfg, "reproduce")
    out = Path(out)
    executor = make_executor(jobs) if executor is None else executor
    t0 = time.perf_counter()
    if contact is None:
        contact = trial_fn is simulate
    contact = bool(contact and cfg.sim.plant == "mujoco")
    drawn: dict[str, Any] = {}
    jobs_after = None
    if report:
        from .figure_jobs import reproduction_jobs

        config = cfg.to_dict()

        def jobs_after(stores):  # the figures, drawn in the pool as soon as their trials are finished
            return reproduction_jobs(out, out / REPORT_DIR, stores, config, cfg.output.pdf)

    results = run_experiments(cfg, out, trial_fn=trial_fn, executor=executor, metrics_fn=metrics_fn, progress=progress,
                              contact=contact, jobs_after=jobs_after, analysis_results=drawn)
    run_wall = time.perf_counter() - t0
    summaries = {name: s for name, (_, s) in results.items()}
    ran = sum(s.ran for s in summaries.values())
    timing = {
        "trials_wall_s": run_wall,
        "trials_run": ran,
        "trials_per_minute": 60.0 * ran / run_wall if run_wall > 0 and ran else None,
        "jobs": getattr(executor, "jobs", None),
        "executor": repr(executor),
        "campaign_trials": summaries["campaign"].total,
        "campaign_duration_s": cfg.campaign.duration,
        "wrench_duration_s": cfg.wrench.duration,
        "git_revision": git_revision(),
    }
    notes = [
        f"This run: {ran} trials in {run_wall:.1f} s with {timing['executor']}"
        + (f" ({timing['trials_per_minute']:.1f} trials per minute)." if timing["trials_per_minute"] else ".")
    ]
    report_path = None
    if report:
        t1 = time.perf_counter()
        report_path = analyse(out, out / REPORT_DIR, extra_notes=notes, prerendered=drawn, pdf=cfg.output.pdf)
        timing["analysis_wall_s"] = time.perf_counter() - t1
    timing["total_wall_s"] = time.perf_counter() - t0
    atomic_write_json(out / "timing.json", timing)
    return Reproduction(out=out, summaries=summaries, report=report_path, wall_s=timing["total_wall_s"], notes=notes)


__all__ = [
    "CAMPAIGN_SECTIONS",
    "Reproduction",
    "WRENCH_SECTIONS",
    "analyse",
    "check_plant_for_wrench",
    "reproduce",
    "run_experiments",
]
