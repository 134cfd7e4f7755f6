"""A trial's outcome beside its status (sim.outcome): ok only if every stated limit was kept."""

import warnings

import numpy as np
import pytest

from dqadmittance.errors import InvalidInputError
from dqadmittance.sim import outcome
from dqadmittance.sim.testbed import TestbedConfig as Config
from dqadmittance.sim.testbed import get_preset
from dqadmittance.sim.trial import Q_PAPER, TrialSpec, run_trial

FR3 = "tests/robots/data/fr3.urdf"


def test_defaults_and_validation_of_the_limit_keys():
    cfg = Config()
    assert (cfg.limit_saturation_share, cfg.limit_joint_limit_steps, cfg.limit_overspeed_steps) == (0.05, 0, 0)
    assert Config(**cfg.to_dict()) == cfg
    assert cfg.replace(limit_overspeed_steps=3.0).limit_overspeed_steps == 3
    for key, bad in (("limit_saturation_share", 1.5), ("limit_saturation_share", -0.1), ("limit_joint_limit_steps", 1.5),
                     ("limit_overspeed_steps", -1), ("limit_overspeed_steps", True)):
        with pytest.raises(InvalidInputError, match=key):
            cfg.replace(**{key: bad})


def test_judge_names_each_exceeded_limit_and_keeps_a_stop_as_the_outcome():
    cfg = Config()
    meta = {"status": "ok", "steps": 1000, "saturated_steps": 680,
            "events": {"saturated_steps": 680, "joint_limit_steps": 0, "overspeed_steps": 16}}
    assert outcome.judge(meta, cfg) == {"outcome": "limits_violated",
                                        "limits": {"saturation_share": "0.68 > 0.05", "overspeed_steps": "16 > 0"}}
    assert outcome.judge(meta, cfg.replace(limit_saturation_share=0.7, limit_overspeed_steps=16)) == {"outcome": "ok", "limits": {}}
    assert outcome.judge({**meta, "status": "diverged"}, cfg)["outcome"] == "diverged"


def test_a_trial_is_ok_within_the_limits_and_limits_violated_beyond_them():
    """The FR3's 10 N push of examples/your_arm.py saturates 5 of 2000 periods: ok at the default
    5 %, limits_violated with the share's limit at 0 (the status stays ok)."""
    from dqadmittance.inner_gains import resolve_auto
    from dqadmittance.robots import from_urdf
    from dqadmittance.sim import robot_choice

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the URDF's note on the dropped fingers
        fr3 = from_urdf(FR3, "fr3_hand_tcp")
        q0 = robot_choice.hold_q0(FR3, "fr3_hand_tcp")
        gains = resolve_auto({"K_Pq": "auto", "K_Dq": "auto", "K_Iq": "auto"}, controller="tac", robot=FR3,
                             effector="fr3_hand_tcp", Ts=0.001, q0=q0, testbed="urdf")
        spec = {"robot": fr3, "duration": 1.5, "push": [{"kind": "step", "t": 0.5, "f": [10, 0, 0]}],
                "stiffness": [500, 500, 500, 50, 50, 50], "controller_options": gains}
        base = run_trial(TrialSpec(**spec))
        strict = run_trial(TrialSpec(**spec, testbed=get_preset("urdf").replace(limit_saturation_share=0.0)))
    n = base.meta["saturated_steps"]
    assert 0 < n < 0.05 * len(base)
    assert (base.meta["status"], base.meta["outcome"], base.meta["limits"]) == ("ok", "ok", {})
    assert strict.meta["status"] == "ok" and strict.meta["saturated_steps"] == n  # the limit changes no simulated value
    np.testing.assert_array_equal(strict.q, base.q)
    assert strict.meta["outcome"] == "limits_violated"
    assert strict.meta["limits"] == {"saturation_share": f"{n / len(base):.3g} > 0"}


def test_a_joint_held_at_its_limit_is_a_limit_violation():
    q0 = np.array(Q_PAPER)
    q0[0] = np.radians(170.0) - 5e-4  # the LWR4+'s joint 1 within the 1e-3 rad margin of its limit
    log = run_trial(TrialSpec(controller="tpid", q0=q0.tolist(), duration=0.2), on_divergence="return")
    steps = log.meta["events"]["joint_limit_steps"]
    assert steps > 0 and log.meta["outcome"] == ("limits_violated" if log.meta["status"] == "ok" else log.meta["status"])
    assert log.meta["limits"]["joint_limit_steps"] == f"{steps} > 0"


def test_a_campaign_records_the_outcomes_and_counts_them_beside_the_failures(tmp_path):
    """A real campaign (3 laws x 6 pairs, 1 s): every record carries its trial's outcome and
    limits (those judge gives on the record's status, steps and events with the campaign's
    testbed), the metrics frame has them, and the failure table counts the ok trials beyond a
    limit beside the failures, which stay the diverged and safety-stopped trials."""
    from dqadmittance.analysis.claims import failure_table
    from dqadmittance.experiments.campaign import run_campaign
    from dqadmittance.experiments.config import load_config
    from dqadmittance.experiments.executors import SerialExecutor

    cfg = load_config(overrides={"campaign.trials_per_start": 2, "campaign.duration": 1.0})
    store, _ = run_campaign(cfg, tmp_path / "out", executor=SerialExecutor(), progress=False)
    testbed = cfg.sim.testbed_config()
    records = store.records()
    assert len(records) == 18
    for r in records:
        meta = {"status": r["status"], "steps": r["steps"], "saturated_steps": r["events"]["saturated_steps"], "events": r["events"]}
        assert {"outcome": r["outcome"], "limits": r["limits"]} == outcome.judge(meta, testbed), r["id"]
    df = store.metrics_frame()
    ft = failure_table(df).set_index("controller")
    for c, row in ft.iterrows():
        g = df[df["controller"] == c]
        assert row["failures"] == g["status"].isin(("diverged", "safety_stop")).sum()
        assert row["limits_violated"] == ((g["status"] == "ok") & (g["outcome"] == "limits_violated")).sum()
    # a stricter stated limit labels more trials and changes no failure count
    strict = testbed.replace(limit_saturation_share=0.0)
    relabel = [outcome.judge({"status": r["status"], "steps": r["steps"], "saturated_steps": r["events"]["saturated_steps"],
                              "events": r["events"]}, strict) for r in records]
    assert sum(j["outcome"] == "limits_violated" for j in relabel) >= sum(r["outcome"] == "limits_violated" for r in records)


def test_a_contact_trial_adds_its_contact_limits():
    """The contact experiment's trial (quick, one stiffness, TIDFL): its outcome adds
    contact_bounces and contact_lost to the trial's limits, from the bounces and the touch that
    analysis.contact.contact_metrics computes on its logged contact force; judge_contact's texts."""
    from dqadmittance.analysis.contact import contact_metrics
    from dqadmittance.experiments.config import load_config
    from dqadmittance.experiments.contact import contact_requests, contact_trial

    cfg = load_config(quick=True, overrides={"contact.stiffnesses": [1000.0], "contact.duration": 1.5, "contact.controllers": ["tidfl"]})
    (req,) = contact_requests(cfg)
    log = contact_trial(req)
    c = log.meta["contact"]
    m = contact_metrics(log.t, np.asarray(log["contact_force"]), band=c["settle_band"], steady_window=c["steady_window"],
                        threshold=c["contact_threshold"])
    testbed = cfg.sim.testbed_config()
    base = outcome.judge(log.meta, testbed)
    expected = outcome.judge_contact(base, m, testbed, log.meta["status"])
    assert {"outcome": log.meta["outcome"], "limits": log.meta["limits"]} == expected
    assert m["reached_contact"] == 1.0 and ("contact_bounces" in log.meta["limits"]) == (m["bounces"] > 0)
    ok = {"outcome": "ok", "limits": {}}
    assert outcome.judge_contact(ok, {"reached_contact": 1.0, "bounces": 2.0, "lost_contact_at_end": 1.0}, testbed) == {
        "outcome": "limits_violated", "limits": {"contact_bounces": "2 > 0", "contact_lost": "lost at the end"}}
    assert outcome.judge_contact(ok, {"reached_contact": 0.0}, testbed)["limits"] == {"contact_lost": "never reached"}
    assert outcome.judge_contact(ok, {"reached_contact": 1.0, "bounces": 2.0}, testbed.replace(limit_contact_bounces=2)) == ok
    assert outcome.judge_contact(ok, {"reached_contact": 1.0, "bounces": 3.0}, testbed, "diverged")["outcome"] == "diverged"
