"""The README's D̄ bullet (issue 20) is generated from the shipped ablation study's tables
(docs/studies/ablation/) and the direction-wise table (docs/studies/directions/), and those
tables belong to the study and the experiment as they are defined now."""

from pathlib import Path

import pandas as pd

from dqadmittance.analysis.ablation import ablation_bullet, direction_text
from dqadmittance.experiments import directions as D
from dqadmittance.experiments.study import (
    load_study_file,
    shipped_study_path,
    study_points,
)

ROOT = Path(__file__).resolve().parents[2]
ABL = ROOT / "docs" / "studies" / "ablation"
DIRS = ROOT / "docs" / "studies" / "directions"


def _norm(t: str) -> str:
    return " ".join(t.split())


def test_the_readme_holds_the_generated_bullet():
    bullet = ablation_bullet(ABL, DIRS)
    assert bullet.startswith("- **Does TAC's D̄ help?**")
    assert _norm(bullet) in _norm((ROOT / "README.md").read_text(encoding="utf-8"))


def test_the_ablation_tables_are_the_shipped_study_as_defined_now():
    pts = study_points(load_study_file(shipped_study_path("ablation")))
    points = pd.read_csv(ABL / "points.csv")
    assert list(points["id"]) == [p.id for p in pts]
    assert (points["trials finished"] == points["trials"]).all() and (points["duration [s]"] == 20.0).all()
    cbp = pd.read_csv(ABL / "claims_by_point.csv")
    verdicts = pd.read_csv(ABL / "verdicts.csv", index_col="claim")
    for r in cbp[(cbp["basis"] == "complete pairs") & cbp["claim"].str.startswith("dbar_")].itertuples():
        assert verdicts.loc[r.claim, r.point] == r.verdict and verdicts.loc[r.claim, f"{r.point} pairs"] == r.n_pairs
    # the failure claim's effect is the failure-rate difference of failures.csv at each point
    fails = pd.read_csv(ABL / "failures.csv").set_index(["point", "controller"])
    fc = cbp[(cbp["basis"] == "complete pairs") & (cbp["claim"] == "dbar_fail_tac<nodbar")]
    for r in fc.itertuples():
        diff = fails.loc[(r.point, "tac"), "failure_rate"] - fails.loc[(r.point, "tac_nodbar"), "failure_rate"]
        assert abs(diff - r.effect) < 1e-9, r.point


def test_the_directions_table_is_the_experiment_as_defined_now():
    df = pd.read_csv(DIRS / "directions.csv")
    assert set(df["controller"]) == set(D.CONTROLLERS) and set(df["world"]) == set(D.WORLDS)
    assert len(df) == len(D.WORLDS) * 2 * 2 * len(D.CONTROLLERS)
    assert set(df["task"]) == {"step", "push"} and set(df["direction"]) == {"low", "high"}
    for world in D.WORLDS:  # the eigenvalues in the table are the experiment's directions
        d = D.directions(D.plant_model(world))
        for name in ("low", "high"):
            got = df[(df["world"] == world) & (df["direction"] == name)]["inertia_kg"].unique()
            assert len(got) == 1 and abs(got[0] - d[f"{name}_inertia"]) < 1e-9
    # the ratios the bullet gives, recomputed here
    text = direction_text(df)
    piv = df[df["status"] == "ok"].pivot_table(index=["world", "direction", "task"], columns="controller", values="peak_dev_mm")
    r = (piv["tac"] / piv["tac_nodbar"]).dropna()
    assert f"{r.min():.2f}" in text
