"""The shipped ablation study (TAC against TAC without D̄ at the robustness study's points) and
the study report's handling of the ablation's claims."""

import math

import numpy as np
import pandas as pd

from dqadmittance.analysis.claims import ABLATION_CLAIMS
from dqadmittance.analysis.metrics import METRIC_NAMES
from dqadmittance.analysis.study_report import _judge, claim_group
from dqadmittance.experiments.study import load_study_file, shipped_study_path, study_points


def test_the_ablation_study_runs_tac_and_tac_without_dbar_on_the_robustness_studys_trials():
    abl = {p.name: p for p in study_points(load_study_file(shipped_study_path("ablation")))}
    rob = {p.name: p for p in study_points(load_study_file(shipped_study_path("robustness")))}
    assert all(p.cfg.campaign.controllers == ("tac", "tac_nodbar") for p in abl.values())
    assert set(abl) <= set(rob) and len(abl) == 21
    for name, p in abl.items():  # the same TAC trials: pairs, seeds, settings
        mine = [r for r in p.requests() if r.controller == "tac"]
        theirs = [r for r in rob[name].requests() if r.controller == "tac"]
        assert [r.to_dict() for r in mine] == [r.to_dict() for r in theirs], name


def _frame(controllers, n=8, seed=0):
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(n):
        base = rng.lognormal(0, 0.3)
        for c in controllers:
            r = {"id": f"{c}-{p}", "controller": c, "pair": p, "status": "ok", "reason": ""}
            for m in METRIC_NAMES:
                r[m] = base * (1.2 if c == "tac_nodbar" else 1.0) * rng.lognormal(0, 0.02)
            r["cond_frac_improved"] = 1.0 if c == "tac" else (0.0 if c == "tac_nodbar" else math.nan)
            r["cond_ratio_median"] = 0.5 if c == "tac" else (1.0 if c == "tac_nodbar" else math.nan)
            rows.append(r)
    return pd.DataFrame(rows)


def test_a_point_judges_only_the_claims_of_the_controllers_it_runs():
    ab = _judge(_frame(("tac", "tac_nodbar")), "complete pairs", controllers=("tac", "tac_nodbar"), n_boot=200)
    assert set(ab["claim"]) == {"cond_always_smaller", "cond_ratio<1"} | {c.claim for c in ABLATION_CLAIMS}
    assert {claim_group(r) for r in ab.to_dict("records") if r["claim"].startswith("dbar_")} == {"ablation"}
    assert (ab.set_index("claim").loc["dbar_total_d_tac<nodbar", "verdict"]) == "holds"
    paper = _judge(_frame(("tidfl", "tpid", "tac")), "failures included", n_boot=200)
    assert not paper["claim"].str.startswith("dbar_").any() and "err_total_d_tidfl>tpid" in set(paper["claim"])
    four = _judge(_frame(("tidfl", "tpid", "tac", "tac_nodbar")), "complete pairs",
                  controllers=("tidfl", "tpid", "tac", "tac_nodbar"), n_boot=200).set_index("claim")
    three = _judge(_frame(("tidfl", "tpid", "tac", "tac_nodbar")).query("controller != 'tac_nodbar'"), "complete pairs",
                   n_boot=200).set_index("claim")
    assert set(four.index) == set(three.index) | {c.claim for c in ABLATION_CLAIMS}
    pd.testing.assert_frame_equal(four.loc[three.index], three)  # the paper's claims as without the ablation
