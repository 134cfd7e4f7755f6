"""Studies (experiments/study.py): definition and --grid parsing with validation, one-at-a-time
and grid points, common random numbers across points, one run over every point's store,
resume after an interruption, refusal of a changed study, the CLI and the study report (verdicts with
their pairs, failures included, long-horizon claims, per-controller table, generated findings),
a study's seeded random subset of pairs, and the README's robustness bullet generated from the
shipped study's tables (docs/studies/robustness/)."""

import html
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from dqadmittance.errors import ConfigError
from dqadmittance.experiments.campaign import campaign_pairs
from dqadmittance.experiments.executors import SerialExecutor
from dqadmittance.experiments.store import ResultsStore
from dqadmittance.experiments.study import (
    build_definition,
    grid_definition,
    load_study_file,
    open_study,
    overrides_hash,
    parse_grid,
    run_study,
    shipped_study_path,
    shipped_studies,
    study_points,
)

from tests.html_checks import assert_every_table_scrolls

from .exp_fakes import FakeTrial, fake_metrics

SERIAL = SerialExecutor()
BASE = {"campaign.trials_per_start": 1, "campaign.duration": 1.0, "campaign.screen": False}  # no screen: fast pairs


def tiny(**extra):
    data = {
        "study": {"name": "tiny"},
        "base": dict(BASE),
        "parameter": [
            {"name": "friction", "keys": ["sim.testbed.friction_viscous_fraction", "sim.testbed.friction_coulomb_fraction"],
             "values": [0.0, 0.1, 0.5]},
        ],
    }
    data.update(extra)
    return build_definition(data)


# ----------------------------------------------------------------------------- parsing / validation


def test_parse_grid_values_and_coupled_keys():
    assert parse_grid("campaign.sigma=0.2,0.5") == {"name": "sigma", "keys": ["campaign.sigma"], "values": [0.2, 0.5]}
    g = parse_grid("sim.testbed.controller_armature=0,0.05,plant")
    assert g["values"] == [0, 0.05, "plant"]
    g = parse_grid("sim.testbed.ft_force_noise+sim.testbed.ft_torque_noise=0, 0.3")
    assert g["keys"] == ["sim.testbed.ft_force_noise", "sim.testbed.ft_torque_noise"] and g["values"] == [0, 0.3]
    g = parse_grid("sim.testbed.ft_bias=[0,0,0,0,0,0],[1,0,0,0,0,0]")
    assert g["values"] == [[0] * 6, [1, 0, 0, 0, 0, 0]]
    for bad in ("campaign.sigma", "campaign.sigma=", "campaign.sigma=0.1,,0.2", "1x=2"):
        with pytest.raises(ConfigError, match="--grid"):
            parse_grid(bad)


@pytest.mark.parametrize(
    "grid, words",
    [
        ("sim.testbed.frictio=0,1", ["sim.testbed.frictio", "unknown key"]),
        ("campaign.sigm=0.1,0.2", ["campaign.sigm", "unknown key"]),
        ("campaign.sigma=0.3,-1", ["campaign.sigma", "-1", "out of range"]),
        ("sim.testbed.link_scale=1.0,0", ["sim.testbed.link_scale", "link_scale"]),
        ("sim.Ts=0.005,0.0025", ["sim.Ts", "0.0025", "multiple"]),
        ("wrench.duration=1,2", ["wrench.duration", "cannot be swept"]),
        ("campaign.sigma=0.3,0.3", ["repeat"]),
    ],
)
def test_grid_validation_names_the_key_and_value(grid, words):
    with pytest.raises(ConfigError) as info:
        grid_definition([grid], base_overrides=BASE)
    for w in words:
        assert w in str(info.value)


def test_definition_validation():
    with pytest.raises(ConfigError, match="unknown study table"):
        build_definition({"study": {}, "bases": {}})
    with pytest.raises(ConfigError, match="study.shape"):
        build_definition({"study": {"shape": "diagonal"}, "parameter": [{"keys": ["campaign.sigma"], "values": [0.1]}]})
    with pytest.raises(ConfigError, match="per_key"):
        build_definition({"parameter": [{"keys": ["campaign.sigma", "seed"], "values": [0.1], "per_key": True}]})
    with pytest.raises(ConfigError, match="more than one parameter"):
        build_definition({"parameter": [{"keys": ["campaign.sigma"], "values": [0.1]},
                                        {"name": "s2", "keys": ["campaign.sigma"], "values": [0.2]}]})
    with pytest.raises(ConfigError, match="at least one"):
        build_definition({"study": {"name": "x"}})
    with pytest.raises(ConfigError, match=r"study point 'corner'.*sim.testbed.nope"):
        build_definition({"point": [{"name": "corner", "set": {"sim.testbed.nope": 1.0}}]})
    # an explicit point equal to a parameter's point is that point under a second name
    pts = study_points(tiny(point=[{"name": "again", "set": {"sim.testbed.friction_viscous_fraction": 0.5,
                                                             "sim.testbed.friction_coulomb_fraction": 0.5}}]))
    assert [p.label for p in pts] == ["base", "friction=0", "friction=0.5 (= again)"]


def test_one_at_a_time_points_share_the_base_and_ids_are_stable():
    defn = build_definition({
        "study": {"name": "oat"},
        "base": dict(BASE),
        "parameter": [
            {"name": "friction", "keys": ["sim.testbed.friction_viscous_fraction", "sim.testbed.friction_coulomb_fraction"],
             "values": [0.0, 0.1, 1]},
            {"name": "armature", "keys": ["sim.testbed.controller_armature"], "values": [0, 0.1, "plant"]},
        ],
        "point": [{"name": "paper-like", "set": {"sim.testbed.controller_armature": 0.0, "campaign.screen": True}}],
    })
    pts = study_points(defn)
    # 0.1 is the preset's value for both parameters: it is the base point, not a new one
    assert [p.name for p in pts] == ["base", "friction=0", "friction=1", "armature=0", "armature=plant", "paper-like"]
    assert pts[0].overrides == {} and pts[0].role == "base"
    assert pts[2].overrides == {"sim.testbed.friction_viscous_fraction": 1.0, "sim.testbed.friction_coulomb_fraction": 1.0}
    assert pts[2].cfg.sim.testbed_config().friction_coulomb_fraction == 1.0
    assert pts[2].coords == {"friction": (1.0, 1.0), "armature": (0.1,)}
    assert pts[0].coords == {"friction": (0.1, 0.1), "armature": (0.1,)}
    ids = [p.id for p in pts]
    assert len(set(ids)) == len(ids)
    assert pts[1].id == f"friction=0-{overrides_hash(pts[1].overrides)}"
    assert all(all(c.isalnum() or c in "._=-" for c in i) for i in ids)
    assert [p.id for p in study_points(defn)] == ids  # deterministic
    # 0 and 0.0 are the same point (canonical values)
    same = build_definition({"base": dict(BASE), "parameter": [{"keys": ["sim.testbed.controller_armature"], "values": [0.0]}]})
    assert study_points(same)[1].id.rsplit("-", 1)[1] == pts[3].id.rsplit("-", 1)[1]


def test_grid_is_the_cartesian_product():
    defn = grid_definition(["campaign.sigma=0.3,0.4", "sim.testbed.link_scale=1.0,1.2,1.3"], base_overrides=BASE)
    pts = study_points(defn)
    assert len(pts) == 6 and {p.role for p in pts} == {"grid"}
    assert {(p.cfg.campaign.sigma, p.cfg.sim.testbed["link_scale"]) for p in pts} == {
        (s, k) for s in (0.3, 0.4) for k in (1.0, 1.2, 1.3)}


def test_common_pairs_across_points_and_draw_keys_say_so():
    defn = build_definition({
        "base": {"campaign.trials_per_start": 2, "campaign.duration": 1.0, "campaign.screen": False},
        "parameter": [
            {"keys": ["sim.testbed.link_scale"], "values": [1.0, 1.3]},
            {"keys": ["campaign.sigma"], "values": [0.3]},
            {"keys": ["campaign.trials_per_start"], "values": [3]},
        ],
    })
    pts = {p.name: p for p in study_points(defn)}
    base = pts["base"]
    for name in ("link_scale=1", "link_scale=1.3"):
        p = pts[name]
        assert p.pairs_note == "" and p.pairs_shared == p.n_pairs == 6
        ra, rb = base.requests(), p.requests()
        assert [(r.id, r.q0, r.q_d, r.seed) for r in ra] == [(r.id, r.q0, r.q_d, r.seed) for r in rb]
        assert ra[0].testbed != rb[0].testbed
    sig = pts["sigma=0.3"]
    assert sig.pairs_shared == 0 and "campaign.sigma changes the draws" in sig.pairs_note
    # same labels and noise seeds, other q_d
    assert [r.seed for r in sig.requests()] == [r.seed for r in base.requests()]
    more = pts["trials_per_start=3"]
    assert more.n_pairs == 9 and more.pairs_shared == 6 and "campaign.trials_per_start" in more.pairs_note


def test_shipped_studies_are_valid():
    assert {"robustness", "dls", "friction_link"} <= set(shipped_studies())
    for name in shipped_studies():
        defn = load_study_file(shipped_study_path(name))
        pts = study_points(defn)
        assert len(pts) > 1 and len({p.id for p in pts}) == len(pts)
        assert pts[0].name == "base" or defn.shape == "grid"
        # no study runs the first draws of each start: all 30 pairs, or a seeded random subset of them
        assert all(len(campaign_pairs(p.cfg)) == 30 for p in pts)
        assert defn.pairs == "all" or (defn.pairs == "random" and defn.pairs_seed is not None)
        full = load_study_file(shipped_study_path(name), full=True)
        assert full.base["campaign.trials_per_start"] == 10 and full.base["campaign.duration"] == 75.0 and full.full
        assert full.pairs == "all" and all(p.n_pairs == 30 for p in study_points(full))
    with pytest.raises(ConfigError, match="unknown study 'nope'"):
        shipped_study_path("nope")


# ----------------------------------------------------------------------------- running


def _count_trials(study):
    return sum(len(ResultsStore(study.point_dir(p)).done_ids()) for p in study.points)


def test_study_runs_every_point_through_one_run_and_resumes(tmp_path):
    defn = tiny()
    study = open_study(defn, tmp_path / "s")
    total = study.total_trials()
    assert total == 3 * 3 * 3  # 3 points x 3 pairs x 3 controllers
    first = FakeTrial(tmp_path / "calls", interrupt_after=10)
    with pytest.raises(KeyboardInterrupt):
        run_study(study, trial_fn=first, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert _count_trials(study) == 10 == first.calls()
    again = open_study(defn, tmp_path / "s")
    second = FakeTrial(tmp_path / "calls2")
    result = run_study(again, trial_fn=second, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert second.calls() == total - 10  # no finished trial ran again
    assert result.complete and _count_trials(again) == total
    assert sum(s.already_done for s in result.summaries.values()) == 10
    # a third run has nothing to do
    third = FakeTrial(tmp_path / "calls3")
    run_study(open_study(defn, tmp_path / "s"), trial_fn=third, executor=SERIAL, metrics_fn=fake_metrics, progress=False)
    assert third.calls() == 0
    # common random numbers in the stored trials: the same pair has the same seed and q_d at every point
    recs = {p.id: {r["id"]: r for r in again.store(p).records()} for p in again.points}
    a, b = (recs[p.id] for p in again.points[:2])
    assert a.keys() == b.keys()
    for tid in a:
        assert a[tid]["seed"] == b[tid]["seed"] and a[tid]["request"]["q_d"] == b[tid]["request"]["q_d"]
        assert a[tid]["request"]["testbed"] != b[tid]["request"]["testbed"]
    manifest = json.loads((tmp_path / "s" / "study.json").read_text())
    assert [p["id"] for p in manifest["points"]] == [p.id for p in again.points]
    assert len(manifest["runs"]) == 3 and "numpy" in manifest["runs"][0]["versions"]
    assert manifest["definition"]["parameters"]["friction"]["values"] == [0.0, 0.1, 0.5]
    pts = pd.read_csv(tmp_path / "s" / "points.csv")
    assert list(pts["id"]) == [p.id for p in again.points]


def test_a_changed_study_is_refused(tmp_path):
    open_study(tiny(), tmp_path / "s")
    changed = build_definition({
        "study": {"name": "tiny"}, "base": dict(BASE),
        "parameter": [{"name": "friction", "keys": ["sim.testbed.friction_viscous_fraction",
                                                    "sim.testbed.friction_coulomb_fraction"], "values": [0.0, 0.1, 0.7]}],
    })
    with pytest.raises(ConfigError) as info:
        open_study(changed, tmp_path / "s")
    msg = str(info.value)
    assert "holds another study" in msg and "parameters.friction.values" in msg and "0.7" in msg
    longer = build_definition({"study": {"name": "tiny"}, "base": {**BASE, "campaign.duration": 2.0},
                               "parameter": [{"name": "friction", "keys": ["sim.testbed.friction_viscous_fraction",
                                                                           "sim.testbed.friction_coulomb_fraction"],
                                              "values": [0.0, 0.1, 0.5]}]})
    with pytest.raises(ConfigError, match=r"base.campaign.duration: stored 1.0, requested 2.0"):
        open_study(longer, tmp_path / "s")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x.txt").write_text("x")
    with pytest.raises(ConfigError, match="not a study directory"):
        open_study(tiny(), tmp_path / "other")


def test_study_toml_round_trip(tmp_path):
    defn = tiny(point=[{"name": "corner", "set": {"sim.testbed.controller_armature": 0.0, "campaign.sigma": 0.4}}])
    study = open_study(defn, tmp_path / "s")
    again = load_study_file(tmp_path / "s" / "study.toml")
    assert again.to_dict() == defn.to_dict()
    assert [p.id for p in study_points(again)] == [p.id for p in study.points]
    from dqadmittance.experiments.study import existing_study

    reopened = existing_study(tmp_path / "s")
    assert [p.id for p in reopened.points] == [p.id for p in study.points] and reopened.definition.to_dict() == defn.to_dict()
    full = open_study(load_study_file(tmp_path / "s" / "study.toml", full=True), tmp_path / "f")
    assert existing_study(tmp_path / "f").definition.full and all(p.n_pairs == 30 for p in full.points)
    with pytest.raises(ConfigError, match="not a study directory"):
        existing_study(tmp_path / "nothing")


# ----------------------------------------------------------------------------- the study report

_FACTOR = {"tidfl": 3.0, "tpid": 1.0, "tac": 1.01}


def claim_metrics(log):
    """Fake metrics with every column the claims need: TIDFL's error 3x the others'."""
    ctrl = log.meta["controller"]
    base = float(np.sqrt(np.sum(log.d ** 2)))
    wobble = 1.0 + 0.01 * float(log.tau_cmd[0, 0])
    out = {m: _FACTOR[ctrl] * base * wobble for m in ("total_d", "mean_d", "max_d")}
    out.update({m: 10.0 * wobble * (1.2 if ctrl == "tac" else 1.0) for m in ("total_u", "mean_u", "max_u")})
    out["cond_frac_improved"] = 1.0 if ctrl == "tac" else float("nan")
    out["cond_ratio_median"] = 0.5 * wobble if ctrl == "tac" else float("nan")
    # the long-horizon error: the last 10 s as the whole trial's scaled; after 20 s: none (1 s trials)
    out.update({m: 0.1 * _FACTOR[ctrl] * base * wobble for m in ("total_d_last_10s", "mean_d_last_10s", "max_d_last_10s")})
    out.update({m: float("nan") for m in ("total_d_after_20s", "mean_d_after_20s")})
    return out


def test_study_report_has_a_figure_per_claim_group_and_parameter_and_the_verdicts(tmp_path):
    defn = build_definition({
        "study": {"name": "rep"},
        "base": {**BASE, "campaign.trials_per_start": 3},  # 9 pairs, 8 complete: Wilcoxon can reach p < 0.05/3
        "parameter": [
            {"name": "friction", "keys": ["sim.testbed.friction_viscous_fraction"], "values": [0.5]},
            {"name": "armature", "keys": ["sim.testbed.controller_armature"], "values": ["plant"]},
        ],
    })
    study = open_study(defn, tmp_path / "s")
    run_study(study, trial_fn=FakeTrial(tmp_path / "calls", diverge={"tpid-s1-d01"}), executor=SERIAL,
              metrics_fn=claim_metrics, progress=False)
    from dqadmittance.analysis.study_report import CLAIM_GROUPS
    from dqadmittance.experiments.study import write_study_report

    path = write_study_report(study, n_boot=100)
    assert path == tmp_path / "s" / "report" / "study.html"
    text = path.read_text()
    assert_every_table_scrolls(text, at_least=2)  # the verdicts and the points: wide, they scroll sideways
    rep = path.parent
    judged = set(pd.read_csv(rep / "claims_by_point.csv").query("basis == 'complete pairs'")["group"])
    groups = [g for g, _ in CLAIM_GROUPS if g != "other" and g in judged]  # (the claims of the controllers run)
    assert {"error_tidfl_tpid", "error_tidfl_tac", "error_tpid_tac", "error_long", "control", "conditioning",
            "failures"} <= set(groups)
    for g in groups:
        for pname in ("friction", "armature"):
            png = rep / "figures" / f"{g}__{pname}.png"
            assert png.is_file() and png.stat().st_size > 1000
            assert png.name in text
        assert (rep / "figures" / f"{g}__all_points.png").is_file()
    assert text.count("data:image/png;base64,") == len(groups) * 3
    assert "http://" not in text and "<script" not in text
    wide = pd.read_csv(rep / "verdicts.csv", index_col="claim")
    labels = [p.label for p in study.points]
    # each point's verdicts, then the number of pairs each rests on
    assert list(wide.columns)[1:] == [c for lab in labels for c in (lab, f"{lab} pairs")]
    verdicts = wide[labels]
    assert set(verdicts.to_numpy().ravel()) <= {"holds", "reverses", "undecided"}
    # TIDFL's error is 3x: the claim holds at every point; the paper's TPID ≈ TAC holds too (ratio 1.01)
    assert (verdicts.loc["err_total_d_tidfl>tpid"] == "holds").all()
    assert (verdicts.loc["err_total_d_tpid≈tac"] == "holds").all()
    assert (verdicts.loc["cond_ratio<1"] == "holds").all()
    # TAC's control signal is 1.2x TPID's: "μ‖u‖ of TPID and TAC do not differ" reverses
    assert (verdicts.loc["u_mean_u_tpid≈tac"] == "reverses").all()
    # TPID diverges on 1 of the 9 pairs at every point: 8 complete pairs, 9 decided for the failure claims
    n = wide[[f"{lab} pairs" for lab in labels]]
    assert (n.loc["err_total_d_tidfl>tpid"] == 8).all() and (n.loc["fail_tac≤tpid"] == 9).all()
    assert text.count("holds<span class='n'> 8/9</span>") >= len(labels)
    # the long-horizon claims: the last 10 s judged (TIDFL 3x); after 20 s of 1 s trials: not judged, said why
    assert (verdicts.loc["long_total_d_last_10s_tidfl>tpid"] == "holds").all()
    assert (verdicts.loc["long_mean_d_after_20s_tidfl>tac"] == "undecided").all()
    # with the failures included: TIDFL vs TAC keeps the pair TPID failed; TPID's failure ranks it worst
    fi = pd.read_csv(rep / "verdicts_failures_included.csv", index_col="claim")
    assert list(fi.columns) == list(wide.columns)
    assert (fi[[f"{lab} pairs" for lab in labels]].loc["err_total_d_tidfl>tac"] == 9).all()
    assert (fi[labels].loc["err_total_d_tidfl>tac"] == "holds").all()
    claims = pd.read_csv(rep / "claims_by_point.csv")
    assert set(claims["basis"]) == {"complete pairs", "failures included"}
    lh = claims[claims["claim"] == "long_total_d_after_20s_tidfl>tpid"]
    assert (lh["n_pairs"] == 0).all() and lh["note"].str.contains("too short").all()
    for name in ("claims_by_point", "claim_summary", "failures", "power", "points", "controllers", "headline"):
        assert (rep / f"{name}.csv").is_file(), name
    # per point and controller: every controller the configuration lists, failures and medians on the complete pairs
    ctl = pd.read_csv(rep / "controllers.csv")
    assert len(ctl) == 3 * len(labels) and set(ctl["controller"]) == {"tidfl", "tpid", "tac"}
    assert ctl.groupby("controller")["failures"].sum().to_dict() == {"tac": 0, "tidfl": 0, "tpid": len(labels)}
    assert (ctl["complete_pairs"] == 8).all() and ctl["median total_d_after_20s"].isna().all()
    med = ctl.set_index(["point", "controller"])["median total_d_last_10s"]
    for lab in labels:
        assert med[(lab, "tidfl")] == pytest.approx(3 * med[(lab, "tpid")], rel=0.05)
    # the findings are generated from headline.csv and failures.csv, and are in the page
    from dqadmittance.analysis.study_report import study_findings

    found = study_findings(pd.read_csv(rep / "headline.csv"), pd.read_csv(rep / "failures.csv"))
    assert found and all(html.escape(t, quote=True) in text for t in found)
    assert "TIDFL has a larger total error ∫d than TAC (err_total_d_tidfl>tac): holds at 3 of 3 points on the complete " \
           "pairs, at 3 of 3 with the failures included." in found
    # TPID's failure ranked worst: one large difference against "TIDFL > TPID" leaves it undecided at 9 pairs
    assert "TIDFL has a larger total error ∫d than TPID (err_total_d_tidfl>tpid): holds at 3 of 3 points on the complete " \
           "pairs, at 0 of 3 with the failures included; with the failures included: undecided at base, friction=0.5, " \
           "armature=plant." in found
    assert any(t.startswith("Failures (diverged / safety stop) at base: TIDFL 0 of 9, TPID 1 of 9, TAC 0 of 9") for t in found)
    fails = pd.read_csv(rep / "failures.csv")
    assert fails.groupby("controller")["diverged"].sum().to_dict() == {"tac": 0, "tidfl": 0, "tpid": len(study.points)}
    power = pd.read_csv(rep / "power.csv")
    assert set(power["metric"]) == {"total_d", "mean_d", "max_d"} and (power["n_paired"] >= 2).all()
    assert set(claims["point_id"]) == {p.id for p in study.points}


# ----------------------------------------------------------------------------- the command


def test_cli_sweep_errors(tmp_path, capsys):
    from dqadmittance import cli

    rc = cli.main(["sweep", "--grid", "sim.testbed.frictio=0,1", "--out", str(tmp_path / "a")])
    assert rc == 2 and "sim.testbed.frictio" in capsys.readouterr().err
    rc = cli.main(["sweep", "--study", "robustness", "--grid", "campaign.sigma=0.1,0.2"])
    assert rc == 2 and "exactly one of" in capsys.readouterr().err
    rc = cli.main(["sweep", "--study", "nope"])
    assert rc == 2 and "unknown study 'nope'" in capsys.readouterr().err
    rc = cli.main(["sweep", "--grid", "campaign.sigma=0.3,0.4", "--set", "campaign.duration=-1", "--dry-run"])
    assert rc == 2 and "campaign.duration" in capsys.readouterr().err
    rc = cli.main(["sweep", "--study", "robustness", "--dry-run", "--out", str(tmp_path / "dry")])
    out = capsys.readouterr().out
    assert rc == 0 and "study robustness: 21 points, 945 trials" in out and "(= paper-like)" in out and "Ts = 1 ms" in out
    assert "pairs: a seeded random subset: 15 of the campaign's 30 pairs drawn without replacement (pairs_seed = 1)" in out
    rc = cli.main(["sweep", "--study", "robustness", "--set", "campaign.trials_per_start=1", "--dry-run"])
    assert rc == 2 and "pairs_count = 15 but the campaign has only 3 pairs" in capsys.readouterr().err
    assert not (tmp_path / "dry").exists()  # a dry run writes nothing
    rc = cli.main(["sweep", "--study", "friction_link", "--cluster", "head:8786", "--out", str(tmp_path / "c")])
    assert rc == 2 and "did you mean tcp://head:8786" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()  # refused before the study folder is made


def test_cli_sweep_runs_a_tiny_real_study_and_resumes(tmp_path, capsys):
    from dqadmittance import cli

    out = tmp_path / "s"
    argv = ["sweep", "--grid", "sim.testbed.link_scale=1.0,1.2", "--one-at-a-time", "--set", "campaign.trials_per_start=1",
            "--set", "campaign.duration=1.2", "--set", "campaign.controllers=['tpid','tac']", "--out", str(out),
            "--jobs", "1", "--no-progress", "--no-report"]  # the report: test_study_report_... (figures are slow)
    assert cli.main(argv) == 0
    text = capsys.readouterr().out
    assert "study grid: 3 points, 18 trials" in text and "18/18 trials finished, 18 run now" in text
    manifest = json.loads((out / "study.json").read_text())
    assert [p["name"] for p in manifest["points"]] == ["base", "link_scale=1", "link_scale=1.2"]
    # the real trials carry every metric the claims need (TAC's conditioning included)
    from dqadmittance.experiments.study import existing_study, point_frames

    frames = point_frames(existing_study(out))
    assert len(frames) == 3
    for df in frames.values():  # (one unscreened pair diverges for TAC within 1.2 s: a result, kept)
        assert set(df["status"]) <= {"ok", "diverged"} and len(df) == 6
        ok = df[df["status"] == "ok"]
        tac = ok[ok["controller"] == "tac"]
        assert len(tac) and (tac["cond_ratio_median"] > 0).all() and (tac["cond_frac_improved"] >= 0).all()
        assert np.isfinite(ok[["total_d", "mean_d", "max_d", "total_u", "mean_u", "max_u"]].to_numpy()).all()
    # the same command again runs nothing; a changed grid is refused, naming the change
    assert cli.main(argv) == 0
    assert "0 run now" in capsys.readouterr().out
    changed = [a if a != "sim.testbed.link_scale=1.0,1.2" else "sim.testbed.link_scale=1.0,1.3" for a in argv]
    assert cli.main(changed) == 2
    err = capsys.readouterr().err
    assert "holds another study" in err and "parameters.link_scale.values" in err


# ----------------------------------------------------------------------------- which pairs a study runs


def _random(count=4, seed=7, **base):
    return build_definition({
        "study": {"name": "r", "pairs": "random", "pairs_count": count, "pairs_seed": seed},
        "base": {**BASE, "campaign.trials_per_start": 3, **base},
        "parameter": [{"name": "link_scale", "keys": ["sim.testbed.link_scale"], "values": [1.0, 1.3]}],
    })


def test_a_study_runs_a_seeded_random_subset_of_the_pairs_the_same_at_every_point():
    from dqadmittance.experiments.study import select_pairs

    defn = _random()
    pts = study_points(defn)
    every = campaign_pairs(pts[0].cfg)
    assert len(every) == 9
    chosen = [q.index for q in pts[0].pairs]
    rng = np.random.default_rng(np.random.SeedSequence([7, 0x5E1EC7]))
    assert chosen == sorted(rng.choice(9, size=4, replace=False).tolist())  # the draw, in campaign order
    assert [q.index for q in select_pairs(every, 4, 7)] == chosen
    for p in pts:  # common random numbers: the same pairs (label, q_d, noise seed) at every point, all shared
        assert [q.index for q in p.pairs] == chosen and p.pairs_shared == 4 and p.pairs_note == ""
        assert [r.id.split("-", 1)[1] for r in p.requests()][::3] == [q.label for q in p.pairs]
        assert p.pairs == [every[i] for i in chosen]
    # a pair's chance does not depend on its start or draw: over many seeds every pair is chosen 4/9 of the time
    counts = np.zeros(9)
    for seed in range(3000):
        counts[[q.index for q in select_pairs(every, 4, seed)]] += 1
    assert np.allclose(counts / 3000, 4 / 9, atol=0.035)
    # another seed is another subset; "all" is every pair
    assert [q.index for q in study_points(_random(seed=8))[0].pairs] != chosen
    assert study_points(tiny())[0].n_pairs == 3


def test_the_pairs_selection_is_validated_part_of_the_definition_and_full_runs_every_pair(tmp_path):
    for head, words in [({"pairs": "first"}, "study.pairs = 'first' is not allowed"),
                        ({"pairs": "random", "pairs_seed": 1}, "study.pairs_count = None"),
                        ({"pairs": "random", "pairs_count": 1, "pairs_seed": 1}, "integer >= 2"),
                        ({"pairs": "random", "pairs_count": 3}, "study.pairs_seed = None"),
                        ({"pairs": "random", "pairs_count": 3, "pairs_seed": True}, "study.pairs_seed = True"),
                        ({"pairs_count": 3}, "applies to pairs = 'random' only"),
                        ({"pairs": "random", "pairs_count": 10, "pairs_seed": 1}, "pairs_count = 10 but the campaign has only 9")]:
        with pytest.raises(ConfigError, match=words.replace("(", r"\(").replace(")", r"\)")):
            study_points(build_definition({"study": {"name": "v", **head}, "base": {**BASE, "campaign.trials_per_start": 3},
                                           "parameter": [{"keys": ["campaign.sigma"], "values": [0.4]}]}))
    study = open_study(_random(), tmp_path / "s")
    manifest = json.loads((tmp_path / "s" / "study.json").read_text())
    assert manifest["definition"]["pairs"] == {"selection": "random", "count": 4, "seed": 7}
    assert manifest["points"][0]["pairs"] == [q.label for q in study.points[0].pairs]
    again = load_study_file(tmp_path / "s" / "study.toml")  # the resolved file keeps the selection
    assert again.to_dict() == _random().to_dict()
    with pytest.raises(ConfigError, match=r"pairs.seed: stored 7, requested 8"):
        open_study(_random(seed=8), tmp_path / "s")
    # a study of all pairs has the definition it had before the selection existed
    assert "pairs" not in tiny().to_dict()
    full = build_definition({"study": {"name": "r", "pairs": "random", "pairs_count": 4, "pairs_seed": 7},
                             "base": dict(BASE), "parameter": [{"keys": ["sim.testbed.link_scale"], "values": [1.3]}]},
                            full=True)
    assert full.pairs == "all" and all(p.n_pairs == 30 for p in study_points(full))


def test_the_shipped_robustness_study_draws_15_of_the_30_pairs_and_names_the_armature_0_point():
    defn = load_study_file(shipped_study_path("robustness"))
    assert (defn.pairs, defn.pairs_count, defn.pairs_seed) == ("random", 15, 1)
    pts = study_points(defn)
    assert all(p.n_pairs == 15 for p in pts) and len({tuple(q.index for q in p.pairs) for p in pts}) == 1
    idx = [q.index for q in pts[0].pairs]
    assert idx != list(range(0, 5)) + list(range(10, 15)) + list(range(20, 25))  # not the first 5 draws per start
    assert {q.start for q in pts[0].pairs} == {0, 1, 2}
    assert idx == [1, 3, 10, 12, 13, 14, 18, 19, 20, 21, 22, 23, 24, 26, 29]  # as docs/STUDIES.md says
    # "paper-like" is a second name of the point controller_armature = 0, not another corner
    arm0 = next(p for p in pts if p.name == "controller_armature=0")
    assert arm0.aliases == ["paper-like"] and arm0.label == "controller_armature=0 (= paper-like)"
    assert "paper-like" not in [p.name for p in pts]
    assert "corner" not in defn.description


# ----------------------------------------------------------------------------- the README's study bullet

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "docs" / "studies" / "robustness"


def test_the_readme_robustness_bullet_is_generated_from_the_shipped_study_tables():
    from dqadmittance.analysis.study_report import SHIPPED_TABLES, readme_bullet

    for name in SHIPPED_TABLES:
        assert (SHIPPED / f"{name}.csv").is_file(), name
    norm = lambda t: " ".join(t.split())  # noqa: E731 - the README wraps its lines
    bullet = readme_bullet(SHIPPED)
    assert bullet.startswith("- **Robustness** (the shipped robustness study") and "holds at" in bullet
    assert norm(bullet) in norm((ROOT / "README.md").read_text(encoding="utf-8"))
    # the tables are the shipped study's as it is defined now: its points (an id hashes the point's
    # overrides), its 15 random pairs, 20 s, every trial finished
    pts = study_points(load_study_file(shipped_study_path("robustness")))
    points = pd.read_csv(SHIPPED / "points.csv")
    assert list(points["id"]) == [p.id for p in pts] and list(points["point"]) == [p.label for p in pts]
    assert (points["pairs"] == 15).all() and (points["duration [s]"] == 20.0).all()
    assert (points["trials finished"] == points["trials"]).all()
    assert points["pairs selection"].str.contains("15 of the campaign's 30").all()
    # the rows the bullet reads agree with the verdict tables of both bases and with the failures
    head = pd.read_csv(SHIPPED / "headline.csv")
    assert set(head["point"]) == set(points["point"]) and set(head["basis"]) == {"complete pairs", "failures included"}
    for basis, name in (("complete pairs", "verdicts"), ("failures included", "verdicts_failures_included")):
        wide = pd.read_csv(SHIPPED / f"{name}.csv", index_col="claim")
        for r in head[head["basis"] == basis].itertuples():
            assert wide.loc[r.claim, r.point] == r.verdict and wide.loc[r.claim, f"{r.point} pairs"] == r.n_pairs, (basis, r)
    fails = pd.read_csv(SHIPPED / "failures.csv")
    ctl = pd.read_csv(SHIPPED / "controllers.csv")
    assert fails.set_index(["point", "controller"])["failures"].to_dict() == ctl.set_index(["point", "controller"])["failures"].to_dict()
