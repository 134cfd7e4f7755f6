"""Free-motion campaign (Section 5.3) and the resumable trial runner shared by both experiments.

Pairs.  For each initial configuration ``q0[s]`` (``campaign.q0``), ``trials_per_start``
desired configurations are drawn from ``N(q0[s], sigma² I₇)`` (``sigma`` read as a standard
deviation in rad per joint); a draw with any joint outside the joint limits is rejected and
the whole vector redrawn.  With ``campaign.screen`` (default off, as in the paper; an option) a draw is
also redrawn when the outer loop's reference path can only be followed through a kinematic
singularity (:mod:`.screening`) — such a pair diverges for every controller alike.  Each start has its own random stream
(``SeedSequence([seed, 2, s])``), so the pairs do not depend on the number of workers or on
the order of execution, and raising ``trials_per_start`` keeps the earlier pairs.

Common random numbers.  The trial list is controller × pair; every controller gets the same
pair and the same plant-noise seed (``SeedSequence([seed, 1, s, k])``) for that pair.

Injected faults.  ``campaign.sensor_faults`` (default none, as in the paper) schedules the same
sensor faults in every trial.  A trial whose spec schedules at least one fault — from the
configuration or from its trial function — is labelled: ``fault_injected: true`` and its
``sensor_faults`` in its record and in its log's meta.  Its ``status`` keeps its meaning (what
happened: ``"ok"``, ``"diverged"``, ``"sensor_fault"``, ...), but the trial is classified as
*fault injected*: the bench caused it, so it is never a controller outcome — the analysis
leaves its pair out of the controller comparison and lists it in its own table
(:mod:`dqadmittance.analysis.claims`), and :meth:`RunSummary.line` counts it apart.

Runner.  :func:`run_trials` runs the trials that are not finished yet through an
:class:`~dqadmittance.experiments.executors.Executor` (local process pool by default), with a
progress bar (trials done / total, ETA).  Each worker writes its own trial to the
:class:`~dqadmittance.experiments.store.ResultsStore` atomically as soon as it finishes, so an
interruption loses only the trials still running, and the next run skips every finished one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, DivergenceError
from .config import ExperimentConfig, _joint_limits, check_no_task
from .executors import Executor, make_executor
from .store import Damage, ResultsStore, atomic_write
from .trials import (
    SEED_TAG_CAMPAIGN_NOISE,
    SEED_TAG_DRAWS,
    TrialRequest,
    common_fields,
    derived_seed,
    simulate,
)

CAMPAIGN_SECTIONS = ("seed", "sim", "admittance", "gains", "tac", "campaign")
"""The configuration sections a campaign's results depend on (compared when resuming)."""


# --------------------------------------------------------------------------------------------
# pairs


@dataclass(frozen=True)
class Pair:
    """One initial/desired configuration pair of the campaign.

    Attributes:
        index: global pair index 0..(starts × trials_per_start − 1) — the ``pair`` column.
        start: index of q0 in ``campaign.q0``; k: index of the draw for that start.
        q0, q_d: initial and desired configurations [rad], (7,).
        draws: how many draws the rejection took (1 = first draw inside the limits).
        noise_seed: the plant-noise seed every controller uses on this pair.
    """

    index: int
    start: int
    k: int
    q0: tuple[float, ...]
    q_d: tuple[float, ...]
    draws: int
    noise_seed: int

    @property
    def label(self) -> str:
        return f"s{self.start}-d{self.k:02d}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "label": self.label,
            "start": self.start,
            "k": self.k,
            "q0": list(self.q0),
            "q_d": list(self.q_d),
            "draws": self.draws,
            "noise_seed": self.noise_seed,
        }


def campaign_pairs(cfg: ExperimentConfig) -> list[Pair]:
    """The campaign's (q0, q_d) pairs, deterministic in ``cfg.seed`` (see the module doc).

    Raises:
        ConfigError: no draw inside the joint limits within ``campaign.max_redraws``.
    """
    return list(_campaign_pairs(cfg.seed, cfg.campaign, cfg.admittance, cfg.robot, cfg.robot_effector))


@functools.lru_cache(maxsize=8)
def _campaign_pairs(seed, c, a, robot="lwr4", effector="") -> tuple[Pair, ...]:
    cfg = type("_Cfg", (), {"seed": seed})
    q_min, q_max = _joint_limits(robot, effector)
    pairs: list[Pair] = []
    screen_robot = None
    if c.screen:
        from ..sim.robot_choice import robot_model
        from .screening import kinematic_screen

        screen_robot = robot_model(robot, effector or None)
    for s, q0 in enumerate(c.q0):
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, SEED_TAG_DRAWS, s]))
        mean = np.asarray(q0, dtype=float)
        for k in range(c.trials_per_start):
            for draw in range(1, c.max_redraws + 1):
                q_d = rng.normal(mean, c.sigma)
                if not (np.all(q_d >= q_min) and np.all(q_d <= q_max)):
                    continue
                if screen_robot is None:
                    break
                if kinematic_screen(
                    screen_robot, mean, q_d, M_d=a.M_d, B_d=a.B_d, K_d=a.K_d, sigma_min=c.screen_sigma_min
                ).ok:
                    break
            else:
                raise ConfigError(
                    f"campaign.q0[{s}]: no desired configuration inside the joint limits in "
                    f"campaign.max_redraws = {c.max_redraws} draws; lower campaign.sigma or move q0 inwards"
                )
            pairs.append(
                Pair(
                    index=len(pairs),
                    start=s,
                    k=k,
                    q0=tuple(float(v) for v in mean),
                    q_d=tuple(float(v) for v in q_d),
                    draws=draw,
                    noise_seed=derived_seed(cfg.seed, SEED_TAG_CAMPAIGN_NOISE, s, k),
                )
            )
    return tuple(pairs)


def campaign_requests(cfg: ExperimentConfig, pairs: Sequence[Pair] | None = None) -> list[TrialRequest]:
    """Controller × pair, pair-major (all controllers of pair 0, then pair 1, ...), so a
    partial campaign stays balanced across controllers."""
    pairs = campaign_pairs(cfg) if pairs is None else pairs
    common = common_fields(cfg)
    faults = tuple(dict(f) for f in cfg.campaign.sensor_faults.values())
    return [
        TrialRequest(
            id=f"{ctrl}-{p.label}",
            experiment="campaign",
            controller=ctrl,
            q0=p.q0,
            q_d=p.q_d,
            duration=cfg.campaign.duration,
            seed=p.noise_seed,
            pair=p.index,
            start=p.start,
            label=p.label,
            sensor_faults=faults,
            **common,
        )
        for p in pairs
        for ctrl in cfg.campaign.controllers
    ]


# --------------------------------------------------------------------------------------------
# the runner


def analysis_metrics(log: Any) -> dict[str, float]:
    """Default metrics function: the paper's six metrics and the added ones
    (:func:`dqadmittance.analysis.metrics.campaign_metrics`), computed in the worker from the
    full-rate log, so the report does not reload the logs."""
    from ..analysis.metrics import campaign_metrics

    return campaign_metrics(log)


def analysis_derived(request: TrialRequest, log: Any) -> dict[str, Any]:
    """Default derived-values function, run in the worker on the full-rate float64 log before
    it is stored: for a campaign trial, the share of the control effort that is the arm's
    gravity (:func:`dqadmittance.analysis.report.gravity_share`, for the report's "why we
    differ"; ``None`` where it is undefined, e.g. a diverged trial), so that the report needs
    no log.  Other experiments: nothing."""
    if request.experiment != "campaign" or log is None:
        return {}
    from ..analysis.report import gravity_share
    from ..errors import DQAdmittanceError

    try:
        return {"gravity_share": gravity_share(log, _link_model(request.robot, request.robot_effector))}
    except (DQAdmittanceError, ValueError, KeyError):
        return {"gravity_share": None}


@functools.lru_cache(maxsize=4)
def _link_model(robot: str, effector: str | None) -> Any:
    """The link-side model the report's gravity share reads (one per worker process)."""
    from ..sim.robot_choice import robot_model

    return robot_model(robot, effector)


def default_log_format(request: TrialRequest) -> dict[str, Any]:
    """How a trial's log is stored when the caller says nothing: the default
    ``[output]`` (compact: :meth:`~.config.OutputConfig.log_format`)."""
    from .config import OutputConfig

    return OutputConfig().log_format(request.experiment)


@dataclass(frozen=True)
class _Job:
    request: TrialRequest
    store_root: str
    trial_fn: Callable[[TrialRequest], Any]
    metrics_fn: Callable[[Any], dict] | None
    log_format: dict[str, Any] | None = None
    derived_fn: Callable[[TrialRequest, Any], dict] | None = None

    def lost_record(self, err: BaseException) -> dict[str, Any]:
        """The record of this trial when the workers running it kept dying (a cluster's
        ``KilledWorker``): the error record :func:`execute_trial` writes for a trial that
        raised (``status = "error"``, an ``.error.json``; the next run retries it)."""
        record = {
            **_base_record(self.request),
            "status": "error",
            "reason": f"KilledWorker: {err} (the worker processes running this trial died: out of memory, "
            "killed or a crash in native code); rerun to retry it",
            "wall_s": None,
        }
        ResultsStore(self.store_root).write_error(self.request.id, record)
        return record


def _base_record(req: TrialRequest) -> dict[str, Any]:
    return {
        "id": req.id,
        "experiment": req.experiment,
        "controller": req.controller,
        "pair": req.pair,
        "start": req.start,
        "label": req.label,
        "seed": req.seed,
        "request": req.to_dict(),
    }


def scheduled_faults(request: TrialRequest, meta: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
    """The sensor faults scheduled in a trial: those of the spec it ran (``meta["spec"]``, as
    :func:`dqadmittance.sim.trial.run_trial` records it: what a trial function added is there
    too), else the request's (``[]``: none)."""
    spec = (meta or {}).get("spec")
    if isinstance(spec, Mapping) and spec.get("sensor_faults"):
        return [dict(f) for f in spec["sensor_faults"]]
    return [dict(f) for f in request.sensor_faults]


def fault_label(faults: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The label of a trial with injected faults, for its record and its log's meta
    (``{}`` for a trial without: its record reads as before)."""
    return {"fault_injected": True, "sensor_faults": [dict(f) for f in faults]} if faults else {}


def execute_trial(job: _Job) -> dict[str, Any]:
    """Run one trial and store it (runs in a worker).  Returns its record.

    ``status`` is ``"ok"`` / ``"diverged"`` / ``"safety_stop"`` / ``"sensor_fault"`` (finished:
    log + record written, with the trial's event counts in ``record["events"]``) or ``"error"``
    (the trial function raised something other than DivergenceError: an ``.error.json`` with
    the traceback is written and the trial is retried by the next run).  A trial with
    scheduled sensor faults (:func:`scheduled_faults`) also has ``fault_injected: true`` and
    its ``sensor_faults`` in its record and its log's meta (:func:`fault_label`; the status is
    unchanged: the module docstring says how such trials are counted).
    """
    req = job.request
    store = ResultsStore(job.store_root)
    base = _base_record(req)
    t0 = time.perf_counter()
    try:
        try:
            log = job.trial_fn(req)
            meta = dict(getattr(log, "meta", None) or {})
            status = str(meta.get("status", "ok"))
            reason = meta.get("reason")
        except DivergenceError as err:
            log, status, reason = err.log, "diverged", err.reason
            meta = dict(getattr(log, "meta", None) or {})
            meta.setdefault("stop_step", err.step)
        wall = time.perf_counter() - t0
        # everything computed from the log is computed here, from the full-rate float64 log,
        # before the store keeps a compact copy of it (job.log_format)
        metrics: dict[str, Any] = {}
        metrics_error = None
        if log is not None and job.metrics_fn is not None:
            try:
                metrics = {k: float(v) for k, v in dict(job.metrics_fn(log)).items()}
            except Exception as err:  # a diverged log has non-finite samples: no metrics
                metrics_error = f"{type(err).__name__}: {err}"
        derived = dict(job.derived_fn(req, log)) if job.derived_fn is not None and log is not None else {}
        label = fault_label(scheduled_faults(req, meta))
        record = {**base, "status": status, "reason": reason, "metrics": metrics, "metrics_error": metrics_error, "wall_s": wall,
                  "steps": meta.get("steps"), "stop_step": meta.get("stop_step"), "events": meta.get("events"), **label}
        if "outcome" in meta:  # what happened beside the status (sim.outcome): the stated limits kept or not
            record["outcome"], record["limits"] = meta["outcome"], dict(meta.get("limits") or {})
        if derived:
            record["derived"] = derived
        if label and isinstance(getattr(log, "meta", None), dict):
            log.meta.update(label)  # the stored log says so too
        return store.write_trial(req.id, log, record, log_format=job.log_format)
    except Exception as err:
        record = {
            **base,
            "status": "error",
            "reason": f"{type(err).__name__}: {err}",
            "traceback": traceback.format_exc(),
            "wall_s": time.perf_counter() - t0,
            **fault_label(scheduled_faults(req)),
        }
        store.write_error(req.id, record)
        return record


@dataclass(frozen=True)
class AnalysisJob:
    """A job that runs in the worker pool beside the trials (a figure, the snapshots):
    ``fn(**kwargs)`` with ``fn`` a module-level function.  ``store_root``: the store it reads
    (for executors that check their workers can see it).  Its result (any picklable value) or,
    if it raised, ``{"error": "<type>: <message>"}``, is what :func:`run_batches` hands back."""

    name: str
    fn: Callable[..., Any]
    kwargs: Mapping[str, Any]
    store_root: str
    after: tuple[tuple[str, tuple[str, ...]], ...] = ()
    """``((store_root, trial_ids), ...)``: the trials it needs finished (records written)."""
    wait_s: float = 0.0
    """Set by the runner for a job queued after the last trial: how long it may wait in the
    worker for its trials to be finished (by the other workers)."""

    def ready(self) -> bool:
        """Its trials are finished (their records exist)."""
        return all((Path(root) / "trials" / f"{tid}.json").exists() for root, ids in self.after for tid in ids)

    def _settled(self) -> bool:
        """Its trials are finished or failed (a trial that raised never gets a record)."""
        trials = [Path(root) / "trials" for root, _ in self.after]
        return all((t / f"{tid}.json").exists() or (t / f"{tid}.error.json").exists()
                   for t, (_, ids) in zip(trials, self.after) for tid in ids)

    def run(self) -> Any:
        deadline = time.monotonic() + self.wait_s
        while not (self.ready() or (self.wait_s and self._settled())):
            if time.monotonic() >= deadline:
                return {"error": "its trials were not finished"}
            time.sleep(0.05)
        try:
            return self.fn(**dict(self.kwargs))
        except Exception as err:  # the main process draws it again, and says why if it fails there too
            return {"error": f"{type(err).__name__}: {err}"}


def execute_job(job: Any) -> Any:
    """The pool's job function: a trial (:func:`execute_trial`) or an :class:`AnalysisJob`."""
    if isinstance(job, AnalysisJob):
        return job.run()
    return execute_trial(job)


def _job_stream(jobs: Sequence[_Job], after: Sequence[AnalysisJob], tail_wait_s: float):
    """The trials in order, each analysis job slipped in as soon as its trials are finished;
    those still waiting when the trials are all queued follow, allowed to wait ``tail_wait_s``
    for the trials still running."""
    waiting = list(after)

    def ready() -> list[AnalysisJob]:
        out = [a for a in waiting if a.ready()]
        for a in out:
            waiting.remove(a)
        return out

    for job in jobs:
        yield from ready()
        yield job
    yield from ready()
    for a in waiting:
        yield dataclasses.replace(a, wait_s=tail_wait_s)


@dataclass
class RunSummary:
    """What a run did.  ``errors`` holds the records of trials that raised (to be retried);
    ``damaged`` the trials found damaged when the run started (moved to ``trials/damaged/``
    and run again).  ``fault_injected``: the trials run now with injected sensor faults (also
    counted under their status), ``fault_outcomes`` their statuses; :meth:`line` says they are
    not counted as controller failures."""

    total: int
    already_done: int
    ran: int = 0
    ok: int = 0
    diverged: int = 0
    errors: list[dict[str, Any]] = field(default_factory=list)
    wall_s: float = 0.0
    safety_stop: int = 0
    sensor_fault: int = 0
    damaged: list[Damage] = field(default_factory=list)
    fault_injected: int = 0
    fault_outcomes: dict[str, int] = field(default_factory=dict)

    @property
    def finished(self) -> int:
        return self.already_done + self.ok + self.diverged + self.safety_stop + self.sensor_fault

    @property
    def complete(self) -> bool:
        return self.finished == self.total

    def trials_per_minute(self) -> float:
        return 60.0 * self.ran / self.wall_s if self.wall_s > 0 else float("nan")

    def line(self) -> str:
        parts = [f"{self.finished}/{self.total} trials finished"]
        if self.already_done:
            parts.append(f"{self.already_done} from earlier runs")
        parts.append(f"{self.ran} run now in {self.wall_s:.1f} s")
        if self.diverged:
            parts.append(f"{self.diverged} diverged")
        if self.safety_stop:
            parts.append(f"{self.safety_stop} safety stops")
        if self.sensor_fault:
            parts.append(f"{self.sensor_fault} sensor faults")
        if self.fault_injected:
            outcomes = ", ".join(f"{n} {status}" for status, n in sorted(self.fault_outcomes.items()))
            parts.append(f"{self.fault_injected} trials with injected faults: {outcomes} (not counted as controller failures)")
        if self.damaged:
            parts.append(f"{len(self.damaged)} found damaged, moved to trials/damaged/ and rerun")
        if self.errors:
            parts.append(f"{len(self.errors)} FAILED (rerun to retry; see trials/*.error.json)")
        return ", ".join(parts)


def run_trials(
    requests: Sequence[TrialRequest],
    store: ResultsStore,
    trial_fn: Callable[[TrialRequest], Any] = simulate,
    *,
    executor: Executor | None = None,
    metrics_fn: Callable[[Any], dict] | None = analysis_metrics,
    progress: bool = True,
    desc: str = "trials",
    log_format: Callable[[TrialRequest], Mapping[str, Any] | None] | None = default_log_format,
    derived_fn: Callable[[TrialRequest, Any], dict] | None = analysis_derived,
) -> RunSummary:
    """Run every request whose trial is not finished in ``store``; never reruns a finished one.

    Args:
        requests: the whole trial list (finished ones are skipped).
        store: where each trial is written as soon as it finishes.
        trial_fn: ``trial_fn(request) -> log`` (picklable for a process pool).
        executor: default :class:`LocalPoolExecutor` over every usable core.
        metrics_fn: ``log -> {name: value}`` computed in the worker (``None``: no metrics).
        progress: show a tqdm bar on stderr (trials done / total, ETA).
        log_format: ``request -> TrialLog.save options`` (how its log is stored; default
            :func:`default_log_format`, the compact logs; ``None``: the log's own ``save``
            defaults).  The metrics are computed before, from the full-rate log.
        derived_fn: ``(request, log) -> {name: value}`` computed in the worker from the
            full-rate log and kept in the record's ``derived`` (default
            :func:`analysis_derived`: the campaign's gravity share).

    Returns:
        :class:`RunSummary`.  ``metrics.parquet``/``.csv`` are rewritten from every finished
        trial, also when the run is interrupted (KeyboardInterrupt propagates afterwards).
    """
    return run_batches([(store, requests)], trial_fn, executor=executor, metrics_fn=metrics_fn, progress=progress, desc=desc,
                       log_format=log_format, derived_fn=derived_fn)[0]


def run_batches(
    batches: Sequence[tuple],
    trial_fn: Callable[[TrialRequest], Any] = simulate,
    *,
    executor: Executor | None = None,
    metrics_fn: Callable[[Any], dict] | None = analysis_metrics,
    progress: bool = True,
    desc: str = "trials",
    log_format: Callable[[TrialRequest], Mapping[str, Any] | None] | None = default_log_format,
    derived_fn: Callable[[TrialRequest, Any], dict] | None = analysis_derived,
    after: Sequence[AnalysisJob] = (),
    analysis_results: dict[str, Any] | None = None,
) -> list[RunSummary]:
    """:func:`run_trials` for several stores at once, through one executor and one progress
    bar (so the wrench trials and the campaign keep every core busy).  One summary per batch.
    A batch is ``(store, requests)`` or ``(store, requests, trial_fn, metrics_fn)`` (its own
    trial and metrics functions, e.g. the contact experiment's).

    Each store must hold its run lock (:meth:`ResultsStore.open` takes it, and the caller
    releases it with ``store.close()``); a store that does not is locked for this call only.
    ``after``: :class:`AnalysisJob` s (figures) run in the same pool, each queued as soon as
    the trials it needs are finished; their results go to ``analysis_results[job.name]``.
    Before anything runs, every finished trial is checked (:meth:`ResultsStore.scan`: record,
    schema, log size and SHA-256); a damaged one is named on stderr, moved to
    ``trials/damaged/`` and run again."""
    from tqdm.auto import tqdm

    executor = make_executor(None) if executor is None else executor
    with contextlib.ExitStack() as stack:
        summaries: list[RunSummary] = []
        jobs: list[_Job] = []
        owner: dict[str, RunSummary] = {}
        for batch in batches:
            store, requests = batch[0], batch[1]
            b_trial_fn, b_metrics_fn = (batch[2], batch[3]) if len(batch) > 2 else (trial_fn, metrics_fn)
            ids = [r.id for r in requests]
            if len(set(ids)) != len(ids):
                raise ConfigError("trial ids are not unique")  # internal invariant of the trial builders
            stack.enter_context(store.lock())
            store.clean_temp()
            damaged = _quarantine_damaged(store, set(ids))
            done = store.done_ids()
            pending = [r for r in requests if r.id not in done]
            summary = RunSummary(total=len(requests), already_done=len(requests) - len(pending), damaged=damaged)
            summaries.append(summary)
            for r in pending:
                fmt = log_format(r) if log_format is not None else None
                jobs.append(_Job(r, str(store.root), b_trial_fn, b_metrics_fn, None if fmt is None else dict(fmt), derived_fn))
                owner[f"{store.root}::{r.id}"] = summary
        total = sum(s.total for s in summaries)
        bar = tqdm(
            total=total,
            initial=sum(s.already_done for s in summaries),
            desc=desc,
            unit="trial",
            disable=not progress,
            dynamic_ncols=True,
        )
        counts = {"ok": 0, "diverged": 0, "failed": 0}
        t0 = time.perf_counter()
        stream: Any = jobs
        if after:
            # a serial executor runs the tail jobs after every trial; a pool queues them behind the
            # trials still running, which end within a trial's time (the cap is a safety net)
            stream = _job_stream(jobs, after, tail_wait_s=3600.0)
        try:
            for job, record in executor.run(execute_job if after else execute_trial, stream):
                if isinstance(job, AnalysisJob):
                    if analysis_results is not None:
                        analysis_results[job.name] = record
                    continue
                summary = owner[f"{job.store_root}::{job.request.id}"]
                summary.ran += 1
                status = record.get("status")
                if status == "error":
                    summary.errors.append(record)
                    counts["failed"] += 1
                elif status in ("diverged", "safety_stop", "sensor_fault"):
                    setattr(summary, status, getattr(summary, status) + 1)
                    counts[status] = counts.get(status, 0) + 1
                else:
                    summary.ok += 1
                    counts["ok"] += 1
                if record.get("fault_injected"):
                    summary.fault_injected += 1
                    summary.fault_outcomes[str(status)] = summary.fault_outcomes.get(str(status), 0) + 1
                bar.update(1)
                bar.set_postfix(counts, refresh=False)
        finally:
            wall = time.perf_counter() - t0
            for s in summaries:
                s.wall_s = wall
            bar.close()
            for batch in batches:
                batch[0].write_metrics()
    return summaries


def _quarantine_damaged(store: ResultsStore, ids: set[str]) -> list[Damage]:
    """Move every damaged finished trial of ``ids`` aside (it is then run again); say so."""
    _, damaged = store.scan()
    damaged = [d for d in damaged if d.trial_id in ids]
    for d in damaged:
        store.quarantine(d)
        print(
            f"warning: trial {d.trial_id} in {store.root} is damaged ({d.problem}); "
            f"moved to {store.damaged_dir} and run again",
            file=sys.stderr,
            flush=True,
        )
    return damaged


# --------------------------------------------------------------------------------------------
# the campaign as a whole


def open_campaign_store(cfg: ExperimentConfig, out: str | Path, pairs: Sequence[Pair] | None = None) -> ResultsStore:
    """Create or reopen the campaign's results directory (refused if its config differs, or
    if another run holds it), holding its lock: release it with ``store.close()`` / ``with``.
    A non-default ``[task]`` is refused (ConfigError): the campaign draws its own targets."""
    check_no_task(cfg, "the campaign")
    pairs = campaign_pairs(cfg) if pairs is None else pairs
    requests = campaign_requests(cfg, pairs)
    store = ResultsStore.open(
        out,
        experiment="campaign",
        config=cfg.to_dict(),
        config_key=cfg.store_key(*CAMPAIGN_SECTIONS),
        trial_ids=[r.id for r in requests],
        seeds={"root": cfg.seed, "noise": {p.label: p.noise_seed for p in pairs}},
        config_toml=cfg.to_toml(),
        extra={
            "pairs": [p.to_dict() for p in pairs],
            "sampling": (
                f"q_d ~ N(q0, {cfg.campaign.sigma}^2 I7) per start (sigma read as a standard deviation "
                "in rad per joint), redrawn whole while any joint is outside the joint limits"
            ),
        },
    )
    try:
        if not (store.root / "pairs.csv").exists():
            _write_pairs_csv(store.root / "pairs.csv", pairs)
    except BaseException:
        store.close()
        raise
    return store


def _write_pairs_csv(path: Path, pairs: Sequence[Pair]) -> None:
    import pandas as pd

    rows = []
    for p in pairs:
        row = {"pair": p.index, "label": p.label, "start": p.start, "k": p.k, "draws": p.draws, "noise_seed": p.noise_seed}
        row.update({f"q0_{i + 1}": v for i, v in enumerate(p.q0)})
        row.update({f"qd_{i + 1}": v for i, v in enumerate(p.q_d)})
        rows.append(row)
    df = pd.DataFrame(rows)
    atomic_write(path, lambda tmp: df.to_csv(tmp, index=False))


def run_campaign(
    cfg: ExperimentConfig,
    out: str | Path,
    *,
    trial_fn: Callable[[TrialRequest], Any] = simulate,
    executor: Executor | None = None,
    metrics_fn: Callable[[Any], dict] | None = analysis_metrics,
    progress: bool = True,
) -> tuple[ResultsStore, RunSummary]:
    """Run (or resume) the free-motion campaign into ``out``.  The directory is locked from
    the moment it is opened until the run ends (the returned store no longer holds the lock)."""
    pairs = campaign_pairs(cfg)
    with open_campaign_store(cfg, out, pairs) as store:
        summary = run_trials(
            campaign_requests(cfg, pairs), store, trial_fn, executor=executor, metrics_fn=metrics_fn, progress=progress,
            desc="campaign",
        )
    return store, summary


__all__ = [
    "CAMPAIGN_SECTIONS",
    "Pair",
    "RunSummary",
    "AnalysisJob",
    "analysis_derived",
    "analysis_metrics",
    "default_log_format",
    "execute_job",
    "campaign_pairs",
    "campaign_requests",
    "execute_trial",
    "fault_label",
    "open_campaign_store",
    "run_batches",
    "run_campaign",
    "run_trials",
    "scheduled_faults",
]
