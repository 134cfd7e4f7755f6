"""Experiment with an external wrench (Section 5.2).

q(0) = ``wrench.q0`` (paper: [0, 0.5, π/2, −π/2, 0, 0, 0]), x_c(0) = x_d(0) = x(0); a
``payload_mass`` object (0.44 kg) on the effector from ``attach_time`` (0: the start) until
``remove_time`` (35 s); one trial per controller, all with the same plant-noise seed.
``wrench.sensor_faults`` (default none, the paper) injects sensor faults into every trial
(labelled ``fault_injected``, see :func:`.campaign.execute_trial`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

from .campaign import RunSummary, analysis_metrics, run_trials
from .config import ExperimentConfig, check_no_task
from .executors import Executor
from .store import ResultsStore
from .trials import SEED_TAG_WRENCH_NOISE, Payload, TrialRequest, common_fields, derived_seed, simulate

WRENCH_SECTIONS = ("seed", "sim", "admittance", "gains", "tac", "wrench")
"""The configuration sections the wrench experiment's results depend on."""


def wrench_requests(cfg: ExperimentConfig) -> list[TrialRequest]:
    """One request per controller of ``wrench.controllers`` (ids ``wrench-<controller>``)."""
    w = cfg.wrench
    seed = derived_seed(cfg.seed, SEED_TAG_WRENCH_NOISE)
    payload = Payload(mass=w.payload_mass, attach_time=w.attach_time, remove_time=w.remove_time)
    common = common_fields(cfg)
    return [
        TrialRequest(
            id=f"wrench-{ctrl}",
            experiment="wrench",
            controller=ctrl,
            q0=tuple(w.q0),
            q_d=None,
            duration=w.duration,
            seed=seed,
            payload=payload,
            label="wrench",
            sensor_faults=tuple(dict(f) for f in w.sensor_faults.values()),
            **common,
        )
        for ctrl in w.controllers
    ]


def open_wrench_store(cfg: ExperimentConfig, out: str | Path) -> ResultsStore:
    """Create or reopen the wrench experiment's results directory, holding its lock (release
    it with ``store.close()`` / ``with``); a non-default ``[task]`` is refused (ConfigError)."""
    check_no_task(cfg, "the wrench experiment")
    requests = wrench_requests(cfg)
    return ResultsStore.open(
        out,
        experiment="wrench",
        config=cfg.to_dict(),
        config_key=cfg.store_key(*WRENCH_SECTIONS),
        trial_ids=[r.id for r in requests],
        seeds={"root": cfg.seed, "noise": requests[0].seed},
        config_toml=cfg.to_toml(),
    )


def run_wrench(
    cfg: ExperimentConfig,
    out: str | Path,
    *,
    trial_fn: Callable[[TrialRequest], Any] = simulate,
    executor: Executor | None = None,
    metrics_fn: Callable[[Any], dict] | None = analysis_metrics,
    progress: bool = True,
) -> tuple[ResultsStore, RunSummary]:
    """Run (or resume) the wrench experiment into ``out`` (locked while it runs)."""
    with open_wrench_store(cfg, out) as store:
        summary = run_trials(wrench_requests(cfg), store, trial_fn, executor=executor, metrics_fn=metrics_fn, progress=progress,
                             desc="wrench")
    return store, summary


__all__ = ["WRENCH_SECTIONS", "open_wrench_store", "run_wrench", "wrench_requests"]
