"""Compact trial logs (issue 12, item 4): the store keeps float32 / decimated / deflated logs,
the metrics are those of the full-rate float64 log, old logs still load, damage is detected."""

from __future__ import annotations

import json
import math
import zipfile

import numpy as np
import pytest

from dqadmittance.analysis.metrics import added_metrics, campaign_metrics, trial_metrics
from dqadmittance.errors import InvalidInputError
from dqadmittance.experiments.campaign import (
    AnalysisJob,
    analysis_derived,
    campaign_requests,
    default_log_format,
    run_trials,
)
from dqadmittance.experiments.config import OutputConfig, load_config
from dqadmittance.experiments.executors import SerialExecutor
from dqadmittance.experiments.store import ResultsStore
from dqadmittance.sim.trial import LOG_FORMAT, TrialLog

STEPS = 1503  # not a multiple of the decimation: the last row is kept on its own


def synthetic_log(steps: int = STEPS, seed: int = 0, controller: str = "tac") -> TrialLog:
    """A log shaped like a campaign trial's (smooth motion + sensor noise, unit-DQ poses)."""
    from dqrobotics import vec8

    from dqadmittance.sim.testbed import lwr4_model

    rng = np.random.default_rng(seed)
    Ts = 0.005
    t = Ts * np.arange(steps, dtype=float)
    q_true = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0]) + 0.3 * np.sin(np.outer(t, np.arange(1, 8)) / 7.0)
    model = lwr4_model()
    x = np.array([vec8(model.fkm(q)) for q in q_true[:: max(1, steps // 50)]])
    x = np.repeat(x, max(1, steps // 50), axis=0)[:steps]
    x = np.vstack([x, np.repeat(x[-1:], steps - len(x), axis=0)])
    tau = 20.0 * np.cos(q_true) + rng.normal(0.0, 0.5, (steps, 7))
    arrays = {
        "t": t, "q": q_true + rng.normal(0, 1e-4, q_true.shape), "dq": np.gradient(q_true, Ts, axis=0), "q_true": q_true,
        "tau_cmd": tau, "tau_applied": np.clip(tau, -50, 50), "x": x, "x_c": x.copy(), "x_d": np.repeat(x[-1:], steps, axis=0),
        "wrench_eff": rng.normal(0, 0.2, (steps, 6)), "wrench_c": rng.normal(0, 0.2, (steps, 6)),
        "d": np.abs(rng.normal(1e-3, 2e-4, steps)) * np.exp(-t), "diag_cond_M": 30 + np.sin(t),
        "diag_cond_MD": 20 + np.sin(t), "diag_projected": rng.random((steps, 7)) < 0.1,
    }
    meta = {"controller": controller, "status": "ok", "reason": None, "steps": steps, "Ts": Ts,
            "events": {"saturated_steps": 3, "overspeed_steps": 0, "joint_limit_steps": 0}}
    return TrialLog(arrays, meta)


def format1_save(log: TrialLog, path) -> None:
    """How a log was stored before the compact logs (format 1: plain float64 np.savez)."""
    np.savez(path, **log.arrays, __meta__=np.array(json.dumps(log.meta, sort_keys=True)))


# -- the file format -------------------------------------------------------------------------


def test_full_log_round_trip_is_bit_identical(tmp_path):
    log = synthetic_log()
    loaded = TrialLog.load(log.save(tmp_path / "a.npz"))  # default: float64, every step, deflated
    assert loaded.equals(log)
    assert loaded.storage == {"format": LOG_FORMAT, "precision": "float64", "every": 1, "steps": STEPS, "rows": STEPS,
                              "compressed": True}
    assert loaded.full_rate
    with zipfile.ZipFile(tmp_path / "a.npz") as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    # np.load reads it as any .npz
    assert np.array_equal(np.load(tmp_path / "a.npz")["tau_cmd"], log.tau_cmd)


def test_compact_log_keeps_every_kth_row_the_last_row_and_float64_poses(tmp_path):
    log = synthetic_log()
    loaded = TrialLog.load(log.save(tmp_path / "c.npz", precision="float32", every=10))
    rows = list(range(0, STEPS, 10)) + [STEPS - 1]
    assert len(loaded) == len(rows) and loaded.storage["every"] == 10 and loaded.storage["steps"] == STEPS
    assert not loaded.full_rate
    for k in ("t", "x", "x_c", "x_d"):  # times and unit dual quaternions stay float64, exactly
        assert loaded[k].dtype == np.float64 and np.array_equal(loaded[k], log[k][rows])
    for k in ("q", "q_true", "tau_cmd", "d", "diag_cond_M"):
        assert loaded[k].dtype == np.float32
        assert np.array_equal(loaded[k], log[k][rows].astype(np.float32))
        assert np.allclose(loaded[k], log[k][rows], rtol=1e-6, atol=0)
    assert loaded["diag_projected"].dtype == bool and np.array_equal(loaded["diag_projected"], log["diag_projected"][rows])
    assert loaded.meta == log.meta


def test_compact_log_is_much_smaller_than_the_format_1_log(tmp_path):
    log = synthetic_log()
    format1_save(log, tmp_path / "old.npz")
    old = (tmp_path / "old.npz").stat().st_size
    full = log.save(tmp_path / "full.npz").stat().st_size
    f32 = log.save(tmp_path / "f32.npz", precision="float32").stat().st_size
    compact = log.save(tmp_path / "compact.npz", precision="float32", every=10).stat().st_size
    assert full < old and f32 < 0.6 * old
    assert compact < old / 15, (old, compact)


def test_the_poses_of_a_compact_log_are_unit_for_dqrobotics(tmp_path):
    from dqadmittance.analysis.figures import log_coefficients

    loaded = TrialLog.load(synthetic_log().save(tmp_path / "c.npz", precision="float32", every=10))
    assert np.all(np.isfinite(log_coefficients(loaded.x)))


def test_a_format_1_log_still_loads(tmp_path):
    log = synthetic_log(steps=200)
    format1_save(log, tmp_path / "old.npz")
    loaded = TrialLog.load(tmp_path / "old.npz")
    assert loaded.equals(log) and loaded.full_rate
    assert loaded.storage == {"format": 1, "precision": "float64", "every": 1, "steps": 200, "rows": 200, "compressed": False}
    assert trial_metrics(loaded) == trial_metrics(log)


def test_a_log_of_a_newer_format_is_refused_clearly(tmp_path):
    log = synthetic_log(steps=20)
    fmt = {"format": LOG_FORMAT + 1, "precision": "float16", "every": 1}
    np.savez(tmp_path / "new.npz", **log.arrays, __meta__=np.array("{}"), __format__=np.array(json.dumps(fmt)))
    with pytest.raises(InvalidInputError, match="newer dqadmittance"):
        TrialLog.load(tmp_path / "new.npz")


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_a_damaged_compact_file_does_not_load(tmp_path, damage):
    path = synthetic_log().save(tmp_path / "c.npz", precision="float32", every=10)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"not a zip archive")
    with pytest.raises(InvalidInputError, match="cannot read trial log"):
        TrialLog.load(path)


def test_save_options_are_checked(tmp_path):
    log = synthetic_log(steps=20)
    with pytest.raises(InvalidInputError):
        log.save(tmp_path / "x.npz", precision="float16")
    with pytest.raises(InvalidInputError):
        log.save(tmp_path / "x.npz", every=0)


# -- metrics come from the full-rate log -------------------------------------------------------


def test_metrics_refuse_a_decimated_log_and_agree_on_a_float64_one(tmp_path):
    log = synthetic_log()
    compact = TrialLog.load(log.save(tmp_path / "c.npz", precision="float32", every=10))
    for fn in (trial_metrics, added_metrics):
        with pytest.raises(InvalidInputError, match="every 10-th control step"):
            fn(compact)
    full = TrialLog.load(log.save(tmp_path / "f.npz"))
    a, b = campaign_metrics(full), campaign_metrics(log)
    assert a.keys() == b.keys()
    for k in a:  # equal, or both NaN (a window the synthetic log is too short for)
        assert a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])), k
    assert sum(math.isnan(v) for v in a.values()) <= 5  # at most the long-horizon windows


def test_gravity_share_refuses_a_decimated_log(tmp_path):
    from dqadmittance.analysis.report import gravity_share

    log = synthetic_log()
    compact = TrialLog.load(log.save(tmp_path / "c.npz", precision="float32", every=10))
    with pytest.raises(InvalidInputError):
        gravity_share(compact)
    assert 0 < gravity_share(log) < 10


class SyntheticTrial:
    """Picklable trial function: a synthetic full-rate log per request."""

    def __call__(self, request):
        log = synthetic_log(seed=request.seed % 1000, controller=request.controller)
        log.meta["spec"] = {"controller": request.controller}
        return log


def _campaign(tmp_path, output=None):
    cfg = load_config(None, {"campaign.trials_per_start": 1, "campaign.duration": 2.0, "campaign.q0": [[0, 0.6, 0, -1.2, 0, 0.9, 0]],
                             **(output or {})})
    reqs = campaign_requests(cfg)
    store = ResultsStore.open(tmp_path / "campaign", experiment="campaign", config=cfg.to_dict(), config_key={"k": 1},
                              trial_ids=[r.id for r in reqs])
    return cfg, reqs, store


def test_the_store_keeps_compact_logs_with_the_metrics_of_the_full_rate_log(tmp_path):
    cfg, reqs, store = _campaign(tmp_path)
    with store:
        summary = run_trials(reqs, store, SyntheticTrial(), executor=SerialExecutor(), progress=False,
                             log_format=lambda r: cfg.output.log_format(r.experiment))
    assert summary.ok == len(reqs)
    for r in reqs:
        rec = store.record(r.id)
        full = SyntheticTrial()(r)
        # exactly the full-rate values (a NaN, a window this 2 s log is too short for, is stored as null)
        assert rec["metrics"] == {k: None if math.isnan(v) else float(v) for k, v in campaign_metrics(full).items()}
        assert rec["derived"]["gravity_share"] == analysis_derived(r, full)["gravity_share"]
        assert rec["log_format"] == {"precision": "float32", "every": 10, "compress": True}
        stored = store.load_log(r.id)
        assert stored.storage["every"] == 10 and len(stored) == len(range(0, STEPS, 10)) + 1
    # the metrics table is the records' (nothing recomputed from the compact logs)
    df = store.metrics_frame()
    assert df.loc[df["id"] == reqs[0].id, "total_d"].item() == store.record(reqs[0].id)["metrics"]["total_d"]


def test_full_logs_on_request(tmp_path):
    cfg, reqs, store = _campaign(tmp_path, {"output.logs": "full"})
    with store:
        run_trials(reqs[:1], store, SyntheticTrial(), executor=SerialExecutor(), progress=False,
                   log_format=lambda r: cfg.output.log_format(r.experiment))
    stored = store.load_log(reqs[0].id)
    assert stored.storage["precision"] == "float64" and stored.full_rate
    assert stored.equals(SyntheticTrial()(reqs[0]))


def test_default_formats():
    assert OutputConfig().log_format("campaign") == {"precision": "float32", "every": 10, "compress": True}
    assert OutputConfig().log_format("wrench")["every"] == 1 and OutputConfig().log_format("contact")["every"] == 1
    assert OutputConfig(logs="full").log_format("campaign") == {"precision": "float64", "every": 1, "compress": True}
    assert not OutputConfig().pdf
    req = campaign_requests(load_config(None, {"campaign.trials_per_start": 1}))[0]
    assert default_log_format(req) == OutputConfig().log_format("campaign")


@pytest.mark.parametrize("damage", ["flip", "truncate"])
def test_a_damaged_compact_log_is_found_quarantined_and_rerun(tmp_path, damage):
    cfg, reqs, store = _campaign(tmp_path)
    fmt = lambda r: cfg.output.log_format(r.experiment)  # noqa: E731
    with store:
        run_trials(reqs, store, SyntheticTrial(), executor=SerialExecutor(), progress=False, log_format=fmt)
    victim = store.log_path(reqs[1].id)
    data = bytearray(victim.read_bytes())
    if damage == "flip":
        data[len(data) // 2] ^= 0xFF
    else:
        data = data[: len(data) - 100]
    victim.write_bytes(bytes(data))
    _, damaged = store.scan()
    assert [d.trial_id for d in damaged] == [reqs[1].id]
    assert ("SHA-256" if damage == "flip" else "bytes") in damaged[0].problem
    with store.lock():
        summary = run_trials(reqs, store, SyntheticTrial(), executor=SerialExecutor(), progress=False, log_format=fmt)
    assert summary.ran == 1 and [d.trial_id for d in summary.damaged] == [reqs[1].id]
    assert store.scan()[1] == [] and store.load_log(reqs[1].id).storage["every"] == 10


def test_an_old_store_reads_and_resumes(tmp_path):
    """A store of format-1 logs (records without log_format/derived) still reads, and a resumed
    run adds compact logs beside them."""
    cfg, reqs, store = _campaign(tmp_path)
    old = reqs[0]
    log = SyntheticTrial()(old)
    rec = {"id": old.id, "experiment": "campaign", "controller": old.controller, "pair": old.pair, "start": old.start,
           "status": "ok", "reason": None, "metrics": campaign_metrics(log), "wall_s": 1.0, "events": log.meta["events"]}

    class OldLog:  # saves the way the store did before
        meta = log.meta

        def save(self, path):
            format1_save(log, path)

    with store:
        store.write_trial(old.id, OldLog(), rec)
        run_trials(reqs, store, SyntheticTrial(), executor=SerialExecutor(), progress=False,
                   log_format=lambda r: cfg.output.log_format(r.experiment))
    records, damaged = store.scan()
    assert not damaged and len(records) == len(reqs)
    assert store.load_log(old.id).storage["format"] == 1 and store.load_log(old.id).equals(log)
    assert store.load_log(reqs[1].id).storage["format"] == LOG_FORMAT
    # the report's gravity share: from the record where the worker put it, else from the old full log
    from dqadmittance.experiments.pipeline import _gravity_shares

    df = store.metrics_frame(records)
    derived = {r["id"]: r.get("derived") or {} for r in records}
    notes: list[str] = []
    g = _gravity_shares(store, df, None, notes, derived=derived)
    assert not notes and g["gravity_share"].notna().all() and len(g) == len(reqs)


# -- analysis jobs in the pool ----------------------------------------------------------------


def _job_result(tag):
    return {"tag": tag}


def test_analysis_jobs_run_in_the_stream_once_their_trials_are_finished(tmp_path):
    from dqadmittance.experiments.campaign import _job_stream

    cfg, reqs, store = _campaign(tmp_path)
    root = str(store.root)
    job = AnalysisJob("late", _job_result, {"tag": 1}, root, ((root, (reqs[0].id,)),))
    seen = []
    stream = _job_stream(["trial-a", "trial-b"], [job], tail_wait_s=5.0)
    seen.append(next(stream))  # the first trial: the job's trial is not finished
    assert seen == ["trial-a"]
    (store.trials_dir / f"{reqs[0].id}.json").write_text("{}")  # now it is
    assert next(stream) is job and next(stream) == "trial-b"
    # a job whose trials are not finished when the trials are all queued follows them, and may wait
    job2 = AnalysisJob("tail", _job_result, {"tag": 2}, root, ((root, ("never",)),))
    items = list(_job_stream(["t"], [job2], tail_wait_s=0.2))
    assert items[0] == "t" and items[1].name == "tail" and items[1].wait_s == 0.2
    assert items[1].run() == {"error": "its trials were not finished"}
    (store.trials_dir / "never.error.json").write_text("{}")  # a trial that raised: the job goes on without it
    assert items[1].run() == {"tag": 2}


def test_run_trials_hands_back_the_analysis_results(tmp_path):
    cfg, reqs, store = _campaign(tmp_path)
    root = str(store.root)
    results: dict = {}
    with store:
        run_trials(reqs, store, SyntheticTrial(), executor=SerialExecutor(), progress=False)
    from dqadmittance.experiments.campaign import run_batches

    with store.lock():
        run_batches([(store, reqs)], SyntheticTrial(), executor=SerialExecutor(), progress=False,
                    after=[AnalysisJob("x", _job_result, {"tag": 3}, root, ((root, tuple(r.id for r in reqs)),))],
                    analysis_results=results)
    assert results == {"x": {"tag": 3}}
