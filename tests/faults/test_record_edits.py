"""Edited trial records (issue 18, item 4): a metric or a status edited in a record that is still
valid JSON is caught — by the record's content hash (``record_sha256``), and, where the log is
stored at full rate, by recomputing the metrics from the log — then moved aside and redone like
a damaged log, and the edited value never reaches ``metrics.csv``.  Real short trials (the wrench
and contact experiments' every-step float32 logs, ``--full-logs`` float64 logs, the campaign's
decimated logs)."""

from __future__ import annotations

import hashlib
import json
import shutil

import pandas as pd
import pytest

from dqadmittance.experiments.campaign import campaign_requests, open_campaign_store, run_trials
from dqadmittance.experiments.config import load_config
from dqadmittance.experiments.contact import run_contact
from dqadmittance.experiments.executors import SerialExecutor
from dqadmittance.experiments.store import ResultsStore, record_digest
from dqadmittance.experiments.wrench import open_wrench_store, run_wrench, wrench_requests

WRENCH = load_config(quick=True, overrides={"wrench.duration": 1.0, "wrench.remove_time": 0.5})
WRENCH_FULL = load_config(quick=True, overrides={"wrench.duration": 1.0, "wrench.remove_time": 0.5, "output.logs": "full"})
# s1-d04 (default seed, no screening) meets a singularity: it diverges within 2 s; s0-d00 is sound
CAMPAIGN = load_config(quick=True, overrides={"campaign.trials_per_start": 5})
CAMPAIGN_IDS = ("tac-s0-d00", "tidfl-s1-d04")
CONTACT = load_config(quick=True, overrides={"contact.stiffnesses": [1e4], "contact.controllers": ["tidfl", "tac"],
                                             "contact.duration": 1.0, "contact.steady_window": 0.25})
EDITED = "record edited: its content hash does not match"


def run(kind, out):
    """Run (or resume) one of the small real stores; returns its RunSummary."""
    ser = SerialExecutor()
    if kind == "wrench":
        return run_wrench(WRENCH, out, executor=ser, progress=False)[1]
    if kind == "wrench_full":  # as `--full-logs` stores it: float64, every step
        with open_wrench_store(WRENCH_FULL, out) as store:
            return run_trials(wrench_requests(WRENCH_FULL), store, executor=ser, progress=False,
                              log_format=lambda r: WRENCH_FULL.output.log_format(r.experiment))
    if kind == "campaign":  # the default compact logs: float32, every 10th step
        with open_campaign_store(CAMPAIGN, out) as store:
            reqs = [r for r in campaign_requests(CAMPAIGN) if r.id in CAMPAIGN_IDS]
            return run_trials(reqs, store, executor=ser, progress=False)
    if kind == "contact":
        return run_contact(CONTACT, out, executor=ser, progress=False)[1]
    raise ValueError(kind)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    """``{kind: directory}`` of the finished small stores (copy before damaging)."""
    base = tmp_path_factory.mktemp("pristine")
    out = {}
    for kind in ("wrench", "wrench_full", "campaign", "contact"):
        summary = run(kind, base / kind)
        assert summary.ran == summary.total and not summary.errors, summary.line()
        out[kind] = base / kind
    return out


def copy(pristine, kind, tmp_path):
    dst = tmp_path / kind
    shutil.copytree(pristine[kind], dst)
    return ResultsStore(dst)


def read(store, tid):
    return json.loads(store.record_path(tid).read_text())


def edit(store, tid, fn):
    """Edit a record, keeping it valid JSON (its hash left as it was)."""
    store.record_path(tid).write_text(json.dumps(fn(read(store, tid)), indent=2))


def canonical_hash(rec):
    """The documented canonical form, written out here on its own (what an attacker who knows
    the scheme computes): SHA-256 of the sorted, compact JSON of every field but the hash."""
    body = {k: v for k, v in rec.items() if k != "record_sha256"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()).hexdigest()


def forge(store, tid, fn):
    """Edit a record and write a matching content hash."""
    rec = fn(read(store, tid))
    rec["record_sha256"] = canonical_hash(rec)
    store.record_path(tid).write_text(json.dumps(rec, indent=2))


def with_metric(name, value):
    return lambda r: {**r, "metrics": {**r["metrics"], name: value}}


def damaged(store):
    return {d.trial_id: d.problem for d in store.scan()[1]}


# -- an honest store passes --------------------------------------------------------------------


def test_untouched_stores_pass_and_every_record_carries_its_documented_hash(pristine):
    for kind, root in pristine.items():
        store = ResultsStore(root)
        records, found = store.scan()
        assert found == [] and len(records) == len(store.done_ids()) >= 2, kind
        assert store.manifest()["format"] == 2 and store.hashes_required()
        for rec in records:
            assert rec["record_sha256"] == canonical_hash(rec) == record_digest(rec), (kind, rec["id"])
    statuses = {r["id"]: r["status"] for r in ResultsStore(pristine["campaign"]).records()}
    assert statuses == {"tac-s0-d00": "ok", "tidfl-s1-d04": "diverged"}
    formats = {kind: ResultsStore(root).load_log(ResultsStore(root).records()[0]["id"]).storage
               for kind, root in pristine.items()}
    assert formats["wrench"]["precision"] == formats["contact"]["precision"] == "float32"
    assert formats["wrench"]["every"] == formats["contact"]["every"] == formats["wrench_full"]["every"] == 1
    assert formats["wrench_full"]["precision"] == "float64" and formats["campaign"]["every"] == 10


# -- an edit the hash catches: quarantined, redone, never in metrics.csv -----------------------


def test_edited_total_d_is_caught_quarantined_redone_and_never_in_metrics_csv(pristine, tmp_path, capsys):
    store = copy(pristine, "wrench", tmp_path)
    tid = "wrench-tac"
    honest = read(store, tid)["metrics"]["total_d"]
    assert honest != 123.0
    edit(store, tid, with_metric("total_d", 123.0))
    assert read(store, tid)["metrics"]["total_d"] == 123.0  # still valid JSON, still the right types

    assert damaged(store) == {tid: EDITED + " (record_sha256)"}
    rec, problem = store.check(tid, logs=False)  # the cheap check (the metrics table's) catches it too
    assert rec is None and problem.startswith(EDITED)
    assert tid not in set(store.metrics_frame().id)

    summary = run("wrench", store.root)
    assert summary.ran == 1 and [d.trial_id for d in summary.damaged] == [tid]
    assert "is damaged (record edited: its content hash does not match" in capsys.readouterr().err
    (why,) = store.quarantined()
    assert why["id"] == tid and why["problem"].startswith(EDITED)
    kept = {p.suffix for p in store.damaged_dir.glob(f"{tid}.*")}
    assert {".json", ".npz"} <= kept  # the edited record is kept for inspection

    assert damaged(store) == {}
    assert read(store, tid)["metrics"]["total_d"] == honest  # redone: the simulation's own value
    csv = pd.read_csv(store.root / "metrics.csv")
    assert csv.set_index("id").loc[tid, "total_d"] == pytest.approx(honest, rel=1e-12)
    assert 123.0 not in set(csv["total_d"])


def test_edited_status_is_caught_and_the_trial_redone(pristine, tmp_path):
    store = copy(pristine, "campaign", tmp_path)
    tid = "tidfl-s1-d04"
    assert read(store, tid)["status"] == "diverged"
    edit(store, tid, lambda r: {**r, "status": "ok", "reason": None})
    assert damaged(store) == {tid: EDITED + " (record_sha256)"}
    summary = run("campaign", store.root)
    assert summary.ran == 1 and [d.trial_id for d in summary.damaged] == [tid]
    assert read(store, tid)["status"] == "diverged" and damaged(store) == {}
    assert pd.read_csv(store.root / "metrics.csv").set_index("id").loc[tid, "status"] == "diverged"


@pytest.mark.parametrize("change", [
    pytest.param(lambda r: {**r, "fault_injected": True}, id="a field added"),
    pytest.param(lambda r: {k: v for k, v in r.items() if k != "events"}, id="a field removed"),
    pytest.param(lambda r: {**r, "events": {**r["events"], "saturated_steps": r["events"]["saturated_steps"] + 1}}, id="an event count"),
    pytest.param(lambda r: {**r, "derived": {"gravity_share": 0.5}}, id="derived values"),
    pytest.param(lambda r: {**r, "reason": "edited"}, id="the reason"),
])
def test_any_field_edited_is_caught(pristine, tmp_path, change):
    """The hash covers every field, those another version adds included."""
    store = copy(pristine, "campaign", tmp_path)
    edit(store, "tac-s0-d00", change)
    assert damaged(store) == {"tac-s0-d00": EDITED + " (record_sha256)"}


def test_a_removed_hash_is_caught_in_a_store_that_writes_them(pristine, tmp_path):
    store = copy(pristine, "campaign", tmp_path)
    edit(store, "tac-s0-d00", lambda r: {k: v for k, v in with_metric("total_d", 1e-3)(r).items() if k != "record_sha256"})
    (problem,) = damaged(store).values()
    assert problem.startswith("record edited: it has no content hash")


# -- an attacker who knows the scheme: the recompute from a full-rate log ----------------------


@pytest.mark.parametrize("kind, tid, metric, factor", [
    ("wrench", "wrench-tac", "total_d", 123.0 / 0.128),
    ("wrench", "wrench-tpid", "mean_u", 1 + 1e-5),          # 10x the float32 tolerance: still caught
    ("wrench", "wrench-tac", "cond_frac_improved", 0.5),
    ("wrench_full", "wrench-tidfl", "max_d", 1 + 1e-7),     # float64: far tighter
    ("contact", "contact-tac-k10000", "peak_force", 1.01),
])
def test_edit_with_a_recomputed_hash_is_caught_where_the_log_is_full_rate(pristine, tmp_path, kind, tid, metric, factor):
    store = copy(pristine, kind, tmp_path)
    assert tid in store.done_ids()
    honest = read(store, tid)["metrics"][metric]
    assert honest and honest > 0
    forge(store, tid, with_metric(metric, honest * factor))
    assert store.check(tid, logs=False)[1] is None  # the hash matches: only the log can tell
    (problem,) = damaged(store).values()
    assert problem.startswith(f"record edited: metric {metric!r} is ") and "its log gives" in problem
    summary = run(kind, store.root)
    assert [d.trial_id for d in summary.damaged] == [tid] and summary.ran == 1
    assert read(store, tid)["metrics"][metric] == honest and damaged(store) == {}


def test_another_trials_metrics_copied_in_are_caught(pristine, tmp_path):
    """The whole metrics table of another trial (plausible numbers, the right names), with a
    matching hash: its log gives other values."""
    store = copy(pristine, "wrench", tmp_path)
    other = read(store, "wrench-tac")["metrics"]
    forge(store, "wrench-tidfl", lambda r: {**r, "metrics": other})
    assert damaged(store)["wrench-tidfl"].startswith("record edited: metric ")


def test_forged_record_of_a_decimated_log_is_beyond_the_checks(pristine, tmp_path):
    """The documented limit: the campaign's compact log keeps every 10th step and cannot give
    the metrics, so a record edited with a matching hash passes; the hash alone protects it."""
    store = copy(pristine, "campaign", tmp_path)
    forge(store, "tac-s0-d00", with_metric("total_d", 123.0))
    assert damaged(store) == {}


# -- records of the older format ---------------------------------------------------------------


def make_old(store):
    """The store as an older version wrote it: manifest format 1, records without a hash."""
    store.manifest_path.write_text(json.dumps({**store.manifest(), "format": 1}, indent=2))
    for tid in store.done_ids():
        edit(store, tid, lambda r: {k: v for k, v in r.items() if k != "record_sha256"})


def test_old_records_without_a_hash_still_load_and_resume(pristine, tmp_path):
    store = copy(pristine, "wrench", tmp_path)
    make_old(store)
    assert not store.hashes_required()
    records, found = store.scan()
    assert found == [] and len(records) == 3 and all("record_sha256" not in r for r in records)
    assert len(store.metrics_frame()) == 3
    summary = run("wrench", store.root)  # reopened by this version: nothing is redone
    assert summary.ran == 0 and summary.already_done == 3 and store.manifest()["format"] == 1


def test_old_records_still_get_the_recompute(pristine, tmp_path):
    store = copy(pristine, "wrench", tmp_path)
    make_old(store)
    edit(store, "wrench-tac", with_metric("total_d", 123.0))
    assert damaged(store)["wrench-tac"].startswith("record edited: metric 'total_d' is 123.0")
    summary = run("wrench", store.root)
    assert [d.trial_id for d in summary.damaged] == ["wrench-tac"] and damaged(store) == {}
    assert "record_sha256" in read(store, "wrench-tac")  # the redone trial's record carries it
