"""The paper's experiments (Section 5): configuration, the wrench experiment, the free-motion
campaign, the resumable parallel runner, the results store and the reproduction pipeline.

Light to import (no MuJoCo): the simulation and the analysis are imported when used.
"""

from __future__ import annotations

from .campaign import Pair, RunSummary, campaign_pairs, campaign_requests, run_campaign, run_trials
from .config import ExperimentConfig, load_config
from .executors import Executor, LocalPoolExecutor, SerialExecutor, make_executor
from .pipeline import analyse, reproduce
from .store import ResultsStore
from .trials import TrialRequest, simulate
from .wrench import run_wrench, wrench_requests

__all__ = [
    "Executor",
    "ExperimentConfig",
    "LocalPoolExecutor",
    "Pair",
    "ResultsStore",
    "RunSummary",
    "SerialExecutor",
    "TrialRequest",
    "analyse",
    "campaign_pairs",
    "campaign_requests",
    "load_config",
    "make_executor",
    "reproduce",
    "run_campaign",
    "run_trials",
    "run_wrench",
    "simulate",
    "wrench_requests",
]
