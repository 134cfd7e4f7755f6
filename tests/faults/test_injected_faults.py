"""Faults the bench injects are never a controller's: a campaign with scheduled sensor faults
(``campaign.sensor_faults``) labels every such trial (record and log meta), keeps its status,
lists it in the "fault injected" table, and leaves its pair out of the failure counts, the
failure tests, the paper's tables and the claims; a campaign without faults is analysed
exactly as before (``dqadmittance.analysis.claims``, "Injected faults are not outcomes")."""

import json
from argparse import Namespace

import numpy as np
import pandas as pd
import pytest

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from dqadmittance.analysis import tables as T
from dqadmittance.analysis.claims import (
    evaluate_claims,
    failure_table,
    failure_tests,
    fault_injected_table,
    label_fault_injected,
)
from dqadmittance.errors import ConfigError
from dqadmittance.experiments.campaign import CAMPAIGN_SECTIONS, campaign_requests, run_campaign
from dqadmittance.experiments.config import ExperimentConfig, load_config
from dqadmittance.experiments.executors import SerialExecutor
from dqadmittance.experiments.pipeline import analyse
from dqadmittance.experiments.sim_adapter import to_trial_spec
from dqadmittance.experiments.store import ResultsStore, config_differences
from dqadmittance.experiments.wrench import wrench_requests
from dqadmittance.sim.safety import SensorFault
from dqadmittance.sim.trial import run_trial

#: +20 N on the F/T sensor's fz from 0.2 s to the end: plausible reading by reading (passed on),
#: the admittance follows it and most trials diverge within 2 s
BIAS = {"kind": "ft_bias_step", "time": 0.2, "channel": 2, "magnitude": 20.0}
BIAS_FULL = {**BIAS, "duration": None}
SMALL = {"campaign.trials_per_start": 2, "campaign.duration": 2.0}
FAILURE_COLS = ["controller", "trials", "ok", "diverged", "safety_stop", "failures", "failure_rate", "sensor_fault",
                "not_finished", "reasons"]


def _campaign(out, faults=None, trial_fn=None):
    cfg = load_config(quick=True, overrides={**SMALL, "campaign.sensor_faults": faults or {}})
    kwargs = {} if trial_fn is None else {"trial_fn": trial_fn}
    store, summary = run_campaign(cfg, out, executor=SerialExecutor(), progress=False, **kwargs)
    return cfg, store, summary, {r["id"]: r for r in ResultsStore(out).records()}


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """The quick campaign without faults (18 trials; pair s2-d00 meets a singularity: all diverge)."""
    out = tmp_path_factory.mktemp("clean") / "campaign"
    return (out, *_campaign(out))


@pytest.fixture(scope="module")
def biased(tmp_path_factory):
    """The same campaign with the +20 N fz bias step injected into every trial."""
    out = tmp_path_factory.mktemp("biased") / "campaign"
    return (out, *_campaign(out, {"bias": BIAS}))


# -- the label ----------------------------------------------------------------------------------


def test_every_trial_with_an_injected_fault_is_labelled_in_record_and_log(biased):
    out, cfg, store, summary, records = biased
    assert summary.complete and len(records) == 18
    statuses = [r["status"] for r in records.values()]
    # the bias step makes controllers diverge: without the label these would be controller failures
    assert statuses.count("diverged") >= 6 and {"ok", "diverged"} >= set(statuses)
    for controller in ("tidfl", "tpid", "tac"):
        assert any(r["status"] == "diverged" for r in records.values() if r["controller"] == controller)
    for rec in records.values():
        assert rec["fault_injected"] is True and rec["sensor_faults"] == [BIAS_FULL]
        assert rec["request"]["sensor_faults"] == [BIAS_FULL]
        assert rec["status"] in ("ok", "diverged")  # the status is what happened, unchanged
    rec = next(r for r in records.values() if r["status"] == "diverged")
    meta = ResultsStore(out).load_log(rec["id"]).meta
    assert meta["fault_injected"] is True and meta["sensor_faults"] == [BIAS_FULL]
    assert meta["spec"]["sensor_faults"] == [BIAS_FULL] and meta["status"] == "diverged"
    # the printed summary counts them apart
    n_div = statuses.count("diverged")
    assert summary.fault_injected == 18 and summary.diverged == n_div
    assert f"18 trials with injected faults: {n_div} diverged, {18 - n_div} ok (not counted as controller failures)" in summary.line()


def test_a_campaign_without_faults_has_no_label_and_the_same_tables(clean):
    out, cfg, store, summary, records = clean
    assert cfg.campaign.sensor_faults == {} and summary.fault_injected == 0
    assert "injected" not in summary.line()
    for rec in records.values():
        assert "fault_injected" not in rec and "sensor_faults" not in rec and "sensor_faults" not in rec["request"]
    rec = records["tac-s0-d00"]
    assert "fault_injected" not in ResultsStore(out).load_log(rec["id"]).meta
    df = ResultsStore(out).metrics_frame()
    assert label_fault_injected(df, list(records.values())) is df  # nothing added
    analysis = T.campaign_analysis(df, n_boot=200)
    # the failure table as it always was: no new column (but sim.outcome's label of every real trial), no new row, no new table
    ft = analysis.failures
    assert list(ft.columns) == [*FAILURE_COLS, "limits_violated", "limits"]
    assert ft[["controller", "trials", "ok", "diverged", "failures", "sensor_fault", "not_finished"]].values.tolist() == [
        ["tidfl", 6, 5, 1, 1, 0, 0], ["tpid", 6, 5, 1, 1, 0, 0], ["tac", 6, 5, 1, 1, 0, 0]]
    assert list(analysis.failure_tables()) == ["failures", "failure_tests", "excluded_pairs"]
    assert len(analysis.fault_injected) == 0 and analysis.n_fault_injected_pairs == 0
    assert analysis.n_pairs == 6 and analysis.n_complete == 5
    # a label column that marks nothing changes nothing either
    marked = df.assign(fault_injected=False)
    pd.testing.assert_frame_equal(failure_table(marked), ft)
    pd.testing.assert_frame_equal(failure_tests(marked), analysis.failure_tests)
    assert fault_injected_table(df).empty


# -- out of the comparison ----------------------------------------------------------------------


def test_injected_faults_are_not_controller_failures_in_the_report(biased, tmp_path):
    out, cfg, store, summary, records = biased
    report = analyse(out, tmp_path / "report")
    ft = pd.read_csv(tmp_path / "report" / "failures.csv").set_index("controller")
    # every pair has an injected fault: no pair is compared, no failure is counted
    assert (ft[["trials", "ok", "diverged", "safety_stop", "failures", "sensor_fault", "not_finished"]] == 0).all().all()
    assert ft["fault_injected"].to_dict() == {"tidfl": 6, "tpid": 6, "tac": 6}
    tests = pd.read_csv(tmp_path / "report" / "failure_tests.csv")
    assert (tests["n_pairs"] == 0).all()
    assert "pairs with injected faults left out" in tests.loc[tests["test"] == "Cochran's Q", "note"].iloc[0]
    claims = pd.read_csv(tmp_path / "report" / "claims.csv").set_index("claim")
    for claim in ("fail_tac≤tidfl", "fail_tac≤tpid"):
        assert claims.loc[claim, "n_pairs"] == 0 and claims.loc[claim, "verdict"] == "undecided"
    assert (claims["n_pairs"].fillna(0) == 0).all()
    assert pd.read_csv(tmp_path / "report" / "excluded_pairs.csv").empty  # not "excluded": never compared
    # the fault-injected table: every trial with its fault and outcome
    fi = pd.read_csv(tmp_path / "report" / "fault_injected.csv", keep_default_na=False)
    assert list(fi.columns) == ["trial", "controller", "pair", "faults", "outcome", "reason"]
    assert sorted(fi["trial"]) == sorted(records)
    for row in fi.itertuples():
        assert row.outcome == records[row.trial]["status"]
        assert row.reason == (records[row.trial]["reason"] or "")
        assert row.faults == "ft_bias_step fz +20 N from 0.2 s to the end"
    assert (tmp_path / "report" / "fault_injected.md").read_text(encoding="utf-8").startswith("**Fault injected: 18 trials")
    html = report.read_text(encoding="utf-8")
    assert "Fault injected: 18 trials with sensor faults injected by the bench" in html
    assert "18 trials with injected faults:" in html and "not counted as controller failures" in html
    assert "TAC: 0 controller failures of 0 pairs" in html


def test_a_pair_with_an_injected_fault_leaves_the_comparison_with_all_its_trials(clean, biased):
    """Mixed: the biased trials of the s1 pairs, the clean trials of the others. The failure
    counts, tests and claims are those of the clean campaign without the s1 pairs."""
    c_out, *_, c_records = clean
    b_out, *_, b_records = biased
    mixed = [b_records[i] if "-s1-" in i else c_records[i] for i in c_records]
    df = label_fault_injected(ResultsStore(c_out).metrics_frame(mixed), mixed)
    assert int(df["fault_injected"].sum()) == 6
    s1 = {p for p, i in zip(df["pair"], df["id"]) if "-s1-" in i}
    # the s1 pairs hold diverged biased trials: counted, they would be controller failures
    assert any(b_records[i]["status"] == "diverged" for i in b_records if "-s1-" in i)
    reference = ResultsStore(c_out).metrics_frame([c_records[i] for i in c_records if "-s1-" not in i])
    got = failure_table(df)
    assert got["fault_injected"].tolist() == [2, 2, 2]
    pd.testing.assert_frame_equal(got.drop(columns="fault_injected"), failure_table(reference))
    got_tests = failure_tests(df).drop(columns="note")
    pd.testing.assert_frame_equal(got_tests, failure_tests(reference).drop(columns="note"))
    a, b = T.campaign_analysis(df, n_boot=200), T.campaign_analysis(reference, n_boot=200)
    assert (a.n_pairs, a.n_complete, a.n_fault_injected_pairs) == (b.n_pairs, b.n_complete, 2) == (4, 3, 2)
    pd.testing.assert_frame_equal(a.claims, b.claims)
    pd.testing.assert_frame_equal(a.excluded, b.excluded)
    assert set(a.complete["pair"]) == set(b.complete["pair"]) and not (set(a.complete["pair"]) & s1)
    assert sorted(a.fault_injected["trial"]) == sorted(i for i in c_records if "-s1-" in i)
    assert any("6 trials with injected faults" in n and "not counted as controller failures" in n for n in a.notes)
    pd.testing.assert_frame_equal(evaluate_claims(df, n_boot=200), evaluate_claims(reference, n_boot=200))


def test_faults_added_by_a_trial_function_are_labelled_too(tmp_path):
    """The label comes from the spec the trial ran: a fault a trial function schedules counts."""

    cfg = load_config(quick=True, overrides={"campaign.trials_per_start": 1, "campaign.duration": 0.5,
                                             "campaign.controllers": ["tpid"]})
    _, _, summary, records = _campaign_from(cfg, tmp_path / "out", freeze_encoders)
    assert summary.fault_injected == 3
    for rec in records.values():
        assert rec["fault_injected"] is True and rec["sensor_faults"][0]["kind"] == "encoder_freeze"
        assert "sensor_faults" not in rec["request"]  # the request had none


def freeze_encoders(request):
    spec = to_trial_spec(request).replace(sensor_faults=(SensorFault("encoder_freeze", 0.1, 0.2),))
    return run_trial(spec, plant=request.plant)


def _campaign_from(cfg, out, trial_fn):
    store, summary = run_campaign(cfg, out, trial_fn=trial_fn, executor=SerialExecutor(), progress=False)
    return cfg, store, summary, {r["id"]: r for r in ResultsStore(out).records()}


# -- the configuration key ----------------------------------------------------------------------


def test_sensor_faults_key_from_toml_and_set_round_trips(tmp_path):
    from dqadmittance.experiments.commands import _config_from_args

    args = Namespace(config=None, quick=True, set=[
        'campaign.sensor_faults.bias={kind = "ft_bias_step", time = 0.2, channel = 2, magnitude = 20.0}',
        "wrench.sensor_faults.frozen.kind=encoder_freeze", "wrench.sensor_faults.frozen.time=0.5",
        "wrench.sensor_faults.frozen.duration=1.0"])
    cfg = _config_from_args(args, None)
    assert {k: dict(v) for k, v in cfg.campaign.sensor_faults.items()} == {"bias": BIAS_FULL}
    assert dict(cfg.wrench.sensor_faults["frozen"]) == {"kind": "encoder_freeze", "time": 0.5, "duration": 1.0, "channel": None,
                                                        "magnitude": 0.0}
    hash(cfg.campaign)  # the frozen section stays hashable
    with pytest.raises(TypeError):
        cfg.campaign.sensor_faults["bias"]["magnitude"] = 0.0  # and read-only
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    assert "[campaign.sensor_faults]" in path.read_text()
    assert load_config(path) == cfg
    assert json.loads(json.dumps(cfg.to_dict()))["campaign"]["sensor_faults"] == {"bias": BIAS_FULL}
    hand = tmp_path / "hand.toml"
    hand.write_text('[campaign.sensor_faults.bias]\nkind = "ft_bias_step"\ntime = 0.2\nchannel = 2\nmagnitude = 20\n')
    assert load_config(hand).campaign.sensor_faults == load_config(path).campaign.sensor_faults
    # it reaches every trial's spec, the wrench experiment's too
    assert all(to_trial_spec(r).sensor_faults == (SensorFault(**BIAS),) for r in campaign_requests(cfg))
    assert to_trial_spec(wrench_requests(cfg)[0]).sensor_faults == (SensorFault("encoder_freeze", 0.5, 1.0),)
    # default: none (the paper); the empty table is no key, so the stores made before it reopen
    assert ExperimentConfig().campaign.sensor_faults == {} == ExperimentConfig().wrench.sensor_faults
    assert all(to_trial_spec(r).sensor_faults == () for r in campaign_requests(load_config(quick=True)))
    old = ExperimentConfig().store_key(*CAMPAIGN_SECTIONS)
    del old["campaign"]["sensor_faults"]  # a store written before the key existed
    assert config_differences(old, ExperimentConfig().store_key(*CAMPAIGN_SECTIONS)) == []
    assert config_differences(old, load_config(overrides={"campaign.sensor_faults.bias": BIAS}).store_key(*CAMPAIGN_SECTIONS)) == [
        f"campaign.sensor_faults.bias.{k}: stored '<absent>', requested {v!r}" for k, v in sorted(BIAS_FULL.items())]


@pytest.mark.parametrize(
    "value, message",
    [
        ("ft_bias_step", "campaign.sensor_faults has the wrong type"),
        ({"bias": [BIAS]}, "campaign.sensor_faults.bias has the wrong type"),
        ({"bias": {"kind": "ft_glitch", "time": 0.1}}, "campaign.sensor_faults.bias = .* is not allowed: sensor fault kind must be one of"),
        ({"bias": {"kind": "ft_spike"}}, "campaign.sensor_faults.bias has no time"),
        ({"bias": BIAS, "spike": {"kind": "ft_spike", "time": 0.1, "chanel": 2}}, "unknown key campaign.sensor_faults.spike.chanel"),
        ({"a b": BIAS}, "fault name 'a b' is not allowed"),
        ({"bias": {"kind": "ft_spike", "time": -0.1}}, "time must be >= 0 s"),
        ({"bias": {"kind": "ft_spike", "time": 0.1, "duration": 0.0}}, "duration must be > 0 s"),
        ({"bias": {"kind": "ft_spike", "time": 0.1, "channel": 6}}, "F/T channel 0-5"),
        ({"bias": {"kind": "encoder_glitch", "time": 0.1, "channel": 7}}, "joint index 0-6"),
        ({"bias": {"kind": "encoder_freeze", "time": 0.1, "magnitude": 0.1}}, "has no magnitude"),
        ({"bias": {"kind": "ft_spike", "time": 0.1, "magnitude": True}}, "must be a number"),
        ({"late": {"kind": "ft_spike", "time": 2.0}}, "campaign.sensor_faults.late.time = 2.0 s is after the trial's last reading"),
    ],
)
def test_bad_sensor_faults_are_named(value, message):
    with pytest.raises(ConfigError, match=message):
        load_config(quick=True, overrides={"campaign": {"sensor_faults": value}})


def test_fault_injected_table_reads_its_label_from_csv_text():
    df = pd.DataFrame({"id": ["a", "b"], "controller": ["tac", "tpid"], "pair": [0, 0], "status": ["diverged", "ok"],
                       "reason": ["joint 4 speed beyond the bound", ""], "fault_injected": ["True", np.nan],
                       "sensor_faults": ["ft_bias_step fz +20 N from 0.2 s to the end", np.nan]})
    t = fault_injected_table(df)
    assert t.values.tolist() == [["a", "tac", 0, "ft_bias_step fz +20 N from 0.2 s to the end", "diverged",
                                  "joint 4 speed beyond the bound"]]
    assert failure_table(df)["failures"].sum() == 0 and failure_table(df)["trials"].tolist() == [0, 0]
