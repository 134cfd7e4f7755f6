"""Campaign pairs (deterministic, inside the limits, common random numbers) and the runner
(all trials, resume after interruption without rerunning, refusal of a changed config,
diverged/failed trials recorded, atomic writes) with fake trial functions."""

import json

import numpy as np
import pandas as pd
import pytest

from dqadmittance.errors import ConfigError
from dqadmittance.experiments.campaign import (
    campaign_pairs,
    campaign_requests,
    open_campaign_store,
    run_campaign,
)
from dqadmittance.experiments.config import load_config
from dqadmittance.experiments.executors import LocalPoolExecutor, SerialExecutor
from dqadmittance.experiments.store import ResultsStore
from dqadmittance.experiments.wrench import run_wrench, wrench_requests
from dqadmittance.robots.params import load_lwr4_params

from .exp_fakes import FakeLog, FakeTrial, fake_metrics

SERIAL = SerialExecutor()


def small_cfg(**over):
    base = {"campaign.trials_per_start": 2, "campaign.duration": 1.0, "wrench.duration": 1.0, "wrench.remove_time": 0.5}
    base.update(over)
    return load_config(overrides=base)


# ----------------------------------------------------------------------------- pairs


def test_pairs_are_deterministic_inside_limits_and_30():
    cfg = load_config()
    a, b = campaign_pairs(cfg), campaign_pairs(cfg)
    assert a == b and len(a) == 30
    p = load_lwr4_params()
    qd = np.array([x.q_d for x in a])
    assert np.all(qd >= p.q_min) and np.all(qd <= p.q_max)
    assert [x.index for x in a] == list(range(30))
    assert [x.start for x in a] == [s for s in range(3) for _ in range(10)]
    for x in a:
        assert x.q0 == cfg.campaign.q0[x.start] and x.draws >= 1
    assert len({x.noise_seed for x in a}) == 30
    other = campaign_pairs(load_config(overrides={"seed": cfg.seed + 1}))
    assert all(x.q_d != y.q_d for x, y in zip(a, other))


def test_pairs_follow_the_normal_reading():
    # the paper's draw alone: the kinematic screen (not in the paper) rejects draws whose path
    # meets a singularity, which shifts the accepted distribution slightly (joint 4 mean ~−0.08)
    cfg = load_config(overrides={"campaign.trials_per_start": 400, "campaign.screen": False})
    pairs = campaign_pairs(cfg)
    dev = np.array([np.subtract(x.q_d, x.q0) for x in pairs if x.start == 0])
    # joints 1, 3, 5, 7 have a 2.97 rad margin: the rejection hardly truncates them
    assert np.allclose(dev[:, [0, 2, 4, 6]].std(axis=0), 0.5, atol=0.05)
    assert np.allclose(dev.mean(axis=0), 0.0, atol=0.08)


def test_more_trials_per_start_keep_the_earlier_pairs():
    few = campaign_pairs(load_config(overrides={"campaign.trials_per_start": 3}))
    many = campaign_pairs(load_config(overrides={"campaign.trials_per_start": 5}))
    for p in few:
        match = next(m for m in many if (m.start, m.k) == (p.start, p.k))
        assert (match.q_d, match.noise_seed) == (p.q_d, p.noise_seed)


def test_redraw_exhaustion_is_a_config_error():
    cfg = load_config(overrides={"campaign.sigma": 3.0, "campaign.max_redraws": 1, "campaign.trials_per_start": 50})
    with pytest.raises(ConfigError, match="max_redraws"):
        campaign_pairs(cfg)


def test_requests_use_common_random_numbers():
    cfg = load_config()
    reqs = campaign_requests(cfg)
    assert len(reqs) == 90 and len({r.id for r in reqs}) == 90
    by_pair = {}
    for r in reqs:
        by_pair.setdefault(r.pair, []).append(r)
    for group in by_pair.values():
        assert sorted(r.controller for r in group) == ["tac", "tidfl", "tpid"]
        assert len({(r.q0, r.q_d, r.seed, r.duration, r.Ts) for r in group}) == 1
    assert all(r.duration == 75.0 and r.payload is None and r.q_d is not None for r in reqs)
    json.dumps([r.to_dict() for r in reqs])


def test_wrench_requests():
    cfg = load_config()
    reqs = wrench_requests(cfg)
    assert [r.controller for r in reqs] == ["tidfl", "tpid", "tac"]
    assert len({r.seed for r in reqs}) == 1
    assert all(r.q_d is None and r.payload.mass == 0.44 and r.payload.remove_time == 35.0 for r in reqs)
    assert tuple(reqs[2].controller_options()["Lambda"]) == cfg.tac.Lambda
    assert "alpha" not in reqs[0].controller_options()


# ----------------------------------------------------------------------------- runner


def test_runs_every_trial_and_writes_the_store(tmp_path):
    cfg = small_cfg()
    fake = FakeTrial(tmp_path / "calls")
    store, summary = run_campaign(cfg, tmp_path / "out", trial_fn=fake, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    n = 3 * 2 * 3
    assert summary.complete and summary.ok == n and summary.ran == n and fake.calls() == n
    ids = {r.id for r in campaign_requests(cfg)}
    assert store.done_ids() == ids
    for tid in ids:
        assert store.log_path(tid).exists()
        rec = store.record(tid)
        assert rec["status"] == "ok" and rec["log_file"] == f"{tid}.npz" and "total_d" in rec["metrics"]
    manifest = store.manifest()
    assert manifest["experiment"] == "campaign" and manifest["config"] == cfg.to_dict()
    assert manifest["seeds"]["root"] == cfg.seed and len(manifest["pairs"]) == 6
    assert "numpy" in manifest["runs"][0]["versions"]
    assert load_config(store.root / "config.toml") == cfg
    df = pd.read_parquet(store.root / "metrics.parquet")
    assert len(df) == n and set(df.controller) == {"tidfl", "tpid", "tac"}
    assert {"controller", "pair", "status", "total_d", "max_u"} <= set(df.columns)
    assert df.groupby("pair").size().eq(3).all()
    assert len(pd.read_csv(store.root / "pairs.csv")) == 6
    loaded = store.load_log(next(iter(ids)), FakeLog.load)
    assert loaded["t"].shape == (50,)


def test_resume_after_interruption_never_reruns_a_finished_trial(tmp_path):
    cfg = small_cfg()
    n = 18
    first = FakeTrial(tmp_path / "calls1", interrupt_after=7)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(cfg, tmp_path / "out", trial_fn=first, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    store = ResultsStore(tmp_path / "out")
    finished = store.done_ids()
    assert len(finished) == 7 and set(first.called_ids()) == finished
    assert len(pd.read_csv(store.root / "metrics.csv")) == 7  # the table is written on interrupt too
    before = {t: store.log_path(t).read_bytes() for t in finished}

    second = FakeTrial(tmp_path / "calls2")
    _, summary = run_campaign(cfg, tmp_path / "out", trial_fn=second, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert summary.already_done == 7 and summary.ran == n - 7 and summary.complete
    assert second.calls() == n - 7 and not (set(second.called_ids()) & finished)
    assert all(store.log_path(t).read_bytes() == b for t, b in before.items())  # nothing lost or rewritten
    assert store.done_ids() == {r.id for r in campaign_requests(cfg)}
    assert len(store.manifest()["runs"]) == 2

    third = FakeTrial(tmp_path / "calls3")
    _, summary = run_campaign(cfg, tmp_path / "out", trial_fn=third, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert third.calls() == 0 and summary.ran == 0 and summary.complete


def test_process_pool_runs_and_resumes(tmp_path):
    cfg = small_cfg()
    pool = LocalPoolExecutor(jobs=2)
    first = FakeTrial(tmp_path / "calls1", interrupt_after=5)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(cfg, tmp_path / "out", trial_fn=first, executor=pool, metrics_fn=fake_metrics, progress=False)
    store = ResultsStore(tmp_path / "out")
    finished = store.done_ids()
    assert 1 <= len(finished) <= 6
    assert not [p for p in store.trials_dir.iterdir() if ".tmp-" in p.name]
    second = FakeTrial(tmp_path / "calls2")
    _, summary = run_campaign(cfg, tmp_path / "out", trial_fn=second, executor=pool, metrics_fn=fake_metrics, progress=True)
    assert summary.complete and not (set(second.called_ids()) & finished)
    assert sorted(second.called_ids() + sorted(finished)) == sorted(r.id for r in campaign_requests(cfg))


def test_changed_config_is_refused(tmp_path):
    cfg = small_cfg()
    fake = FakeTrial(tmp_path / "calls")
    run_campaign(cfg, tmp_path / "out", trial_fn=fake, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    changed = small_cfg(**{"campaign.duration": 2.0, "gains.K_Pq": 30.0})
    with pytest.raises(ConfigError) as err:
        run_campaign(changed, tmp_path / "out", trial_fn=fake, executor=SERIAL, progress=False)
    msg = str(err.value)
    assert "different configuration" in msg and "campaign.duration: stored 1.0, requested 2.0" in msg
    assert "gains.K_Pq" in msg and "config.toml" in msg
    assert fake.calls() == 18  # nothing ran
    # a change the campaign does not depend on (the wrench section) is accepted
    run_campaign(small_cfg(**{"wrench.duration": 3.0}), tmp_path / "out", trial_fn=fake, executor=SERIAL, progress=False)
    assert fake.calls() == 18
    # the wrench experiment cannot write into a campaign directory
    with pytest.raises(ConfigError, match="'campaign' experiment"):
        run_wrench(cfg, tmp_path / "out", trial_fn=fake, executor=SERIAL, progress=False)


def test_foreign_directory_is_refused(tmp_path):
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="not a results store"):
        open_campaign_store(small_cfg(), tmp_path / "out")
    with pytest.raises(ConfigError, match="not a results directory"):
        ResultsStore.existing(tmp_path / "out")


def test_diverged_and_failed_trials_are_recorded(tmp_path):
    cfg = small_cfg()
    reqs = campaign_requests(cfg)
    diverging, failing = reqs[1].id, reqs[4].id
    fake = FakeTrial(tmp_path / "calls", diverge=[diverging], fail=[failing])
    store, summary = run_campaign(cfg, tmp_path / "out", trial_fn=fake, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert summary.diverged == 1 and len(summary.errors) == 1 and not summary.complete
    assert "FAILED" in summary.line()
    rec = store.record(diverging)
    assert rec["status"] == "diverged" and "speed beyond bound" in rec["reason"] and store.log_path(diverging).exists()
    assert not store.is_done(failing)
    err = json.loads(store.error_path(failing).read_text())
    assert err["status"] == "error" and "simulated bug" in err["reason"] and "Traceback" in err["traceback"]
    df = store.metrics_frame()
    assert df.set_index("id").loc[diverging, "status"] == "diverged" and failing not in set(df.id)
    # the failed trial (only) is retried; once it succeeds its error file goes away
    retry = FakeTrial(tmp_path / "calls2")
    _, summary = run_campaign(cfg, tmp_path / "out", trial_fn=retry, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert retry.called_ids() == [failing] and summary.complete
    assert not store.error_path(failing).exists()


def test_failed_save_leaves_no_partial_file(tmp_path):
    cfg = small_cfg()
    victim = campaign_requests(cfg)[2].id
    fake = FakeTrial(tmp_path / "calls", broken_save=[victim])
    store, summary = run_campaign(cfg, tmp_path / "out", trial_fn=fake, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert [e["id"] for e in summary.errors] == [victim] and "disk full" in summary.errors[0]["reason"]
    assert not store.log_path(victim).exists() and not store.is_done(victim)
    leftovers = [p.name for p in store.root.rglob("*") if ".tmp-" in p.name]
    assert leftovers == []


def test_second_run_on_the_same_directory_is_refused(tmp_path):
    store = open_campaign_store(small_cfg(), tmp_path / "out")
    with store.lock():
        with pytest.raises(ConfigError, match="in use by another run"):
            with ResultsStore(tmp_path / "out").lock():
                pass


def test_stale_temp_files_are_cleaned_on_reopen(tmp_path):
    cfg = small_cfg()
    with open_campaign_store(cfg, tmp_path / "out") as store:  # the lock is held until the block ends
        stale = store.trials_dir / ".tidfl-s0-d00.tmp-abc.npz"
        stale.write_bytes(b"half")
    open_campaign_store(cfg, tmp_path / "out").close()
    assert not stale.exists()


def test_wrench_experiment_runs(tmp_path):
    cfg = small_cfg()
    fake = FakeTrial(tmp_path / "calls")
    store, summary = run_wrench(cfg, tmp_path / "w", trial_fn=fake, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert summary.complete and store.done_ids() == {"wrench-tidfl", "wrench-tpid", "wrench-tac"}
    assert store.manifest()["experiment"] == "wrench"


# ----------------------------------------------------------------------------- the ablation of D̄


def test_a_real_campaign_with_the_ablation_judges_the_dbar_claims_beside_the_papers(tmp_path):
    """campaign.controllers = the paper's three and tac_nodbar (TAC without D̄), real trials (2 s,
    friction at the identified values, 6 pairs): the ablation's trials leave the paper's analysis
    as it is without them, and the claims "D̄ improves ..." are judged on TAC and TAC without D̄;
    every TAC record carries its count of steps with M + D̄ not positive definite."""
    from dqadmittance.analysis.claims import ABLATION_CLAIMS
    from dqadmittance.analysis.report import campaign_sections
    from dqadmittance.analysis.tables import campaign_analysis

    four = ("tidfl", "tpid", "tac", "tac_nodbar")
    cfg = small_cfg(**{"campaign.trials_per_start": 2, "campaign.duration": 2.0, "campaign.controllers": list(four),
                       "sim.testbed.friction_viscous_fraction": 1.0, "sim.testbed.friction_coulomb_fraction": 1.0})
    store, summary = run_campaign(cfg, tmp_path / "out", executor=SERIAL, progress=False)
    records = store.records()
    assert len(records) == 24 and {r["controller"] for r in records} == set(four)
    for r in records:
        if r["controller"] in ("tac", "tac_nodbar"):
            assert r["events"]["md_indefinite_steps"] >= 0
            if r["controller"] == "tac_nodbar":
                assert r["events"]["md_indefinite_steps"] == 0
                if r["status"] == "ok":
                    assert r["metrics"]["cond_frac_improved"] == 0.0  # D̄ = 0: cond(M + D̄) = cond(M), never below
        else:
            assert "md_indefinite_steps" not in r["events"]
    df = store.metrics_frame()
    with_ab = campaign_analysis(df, n_boot=200)
    without = campaign_analysis(df[df["controller"] != "tac_nodbar"], n_boot=200)
    cl = with_ab.claims.set_index("claim")
    ref = without.claims.set_index("claim")
    assert set(cl.index) == set(ref.index) | {c.claim for c in ABLATION_CLAIMS}
    pd.testing.assert_frame_equal(cl.loc[ref.index], ref)  # the paper's claims: as without the ablation
    pd.testing.assert_frame_equal(with_ab.failure_tests, without.failure_tests)
    assert with_ab.n_complete == without.n_complete
    ok = {c: set(df[(df["controller"] == c) & (df["status"] == "ok")]["pair"]) for c in ("tac", "tac_nodbar")}
    both_ok = len(ok["tac"] & ok["tac_nodbar"])
    for c in ABLATION_CLAIMS:
        row = cl.loc[c.claim]
        assert row["verdict"] in ("holds", "reverses", "undecided")
        assert row["n_pairs"] == (6 if c.metric == "failure" else both_ok), c.claim
    assert with_ab.n_ablation_complete == both_ok and len(with_ab.ablation_failure_tests) == 1
    assert "tac_nodbar" in set(with_ab.failures["controller"]) and "tac_nodbar" not in set(without.failures["controller"])
    titles = [s.title for s in campaign_sections(with_ab)]
    assert "Ablation: TAC without D̄" in titles and "Ablation: TAC without D̄" not in [s.title for s in campaign_sections(without)]
    assert with_ab.n_tac_counted == 6 and "md_indefinite" in with_ab.added_tables()
