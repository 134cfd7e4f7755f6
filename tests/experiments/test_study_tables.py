"""The kept tables of the pre-registered studies dls and friction_link (docs/studies/<name>/):
they belong to the study as it is defined now (point ids, pairs, trial length, every trial
finished), agree with each other, and the pages that show them hold exactly the tables
analysis.study_grids writes from them."""

from pathlib import Path

import pandas as pd
import pytest

from dqadmittance.analysis.study_grids import effect_grid_md, failure_table_md
from dqadmittance.analysis.study_report import SHIPPED_TABLES
from dqadmittance.experiments.study import (
    load_study_file,
    shipped_study_path,
    study_points,
)

ROOT = Path(__file__).resolve().parents[2]

#: the friction_link grid tables its README shows: (claim, basis)
FRICTION_LINK_GRIDS = (
    ("err_total_d_tidfl>tpid", "complete pairs"),
    ("err_total_d_tidfl>tac", "complete pairs"),
    ("err_total_d_tpid≈tac", "complete pairs"),
)


def _norm(t: str) -> str:
    return " ".join(t.split())


@pytest.mark.parametrize("name, pairs", [("dls", 30), ("friction_link", 15)])
def test_the_kept_tables_are_the_study_as_defined_now(name, pairs):
    folder = ROOT / "docs" / "studies" / name
    for t in (*SHIPPED_TABLES, "claims_by_point"):
        assert (folder / f"{t}.csv").is_file(), t
    pts = study_points(load_study_file(shipped_study_path(name)))
    points = pd.read_csv(folder / "points.csv")
    assert list(points["id"]) == [p.id for p in pts] and list(points["point"]) == [p.label for p in pts]
    assert (points["pairs"] == pairs).all() and (points["duration [s]"] == 20.0).all()
    assert (points["trials finished"] == points["trials"]).all()
    fails = pd.read_csv(folder / "failures.csv")
    ctl = pd.read_csv(folder / "controllers.csv")
    assert fails.set_index(["point", "controller"])["failures"].to_dict() == ctl.set_index(["point", "controller"])["failures"].to_dict()
    assert (fails["trials"] == pairs).all()
    page = _norm((folder / "README.md").read_text(encoding="utf-8"))
    assert _norm(failure_table_md(fails)) in page


def test_the_friction_link_page_holds_the_grids():
    folder = ROOT / "docs" / "studies" / "friction_link"
    cbp = pd.read_csv(folder / "claims_by_point.csv")
    page = _norm((folder / "README.md").read_text(encoding="utf-8"))
    for claim, basis in FRICTION_LINK_GRIDS:
        grid = effect_grid_md(cbp, claim, "friction", "link_scale", basis=basis, base_values=("0.1", "1.1"))
        assert grid.count("\n") == 4, grid  # 3 x 3: header, rule, three rows
        assert _norm(grid) in page, claim


def test_effect_grid_reads_the_labels():
    cbp = pd.DataFrame({
        "claim": ["c"] * 4, "basis": ["complete pairs"] * 4, "role": ["base", "grid", "grid", "grid"],
        "point": ["base", "a=1_b=2", "a=2_b=1", "a=2_b=2"], "effect": [1.0, 2.0, 3.0, 4.0],
        "ci_low": [0.9, 1.5, float("nan"), 3.5], "ci_high": [1.1, 2.5, float("nan"), 4.5],
        "verdict": ["holds", "holds", "undecided", "reverses"], "n_pairs": [5, 6, 7, 8]})
    md = effect_grid_md(cbp, "c", "a", "b", base_values=("1", "1"))
    assert md.splitlines()[2] == "| 1 | 1.00 (0.90–1.10) holds, 5 pairs | 2.00 (1.50–2.50) holds, 6 pairs |"
    assert md.splitlines()[3] == "| 2 | 3.00 undecided, 7 pairs | 4.00 (3.50–4.50) reverses, 8 pairs |"


def test_the_readme_dls_clause_is_the_dls_tables():
    """README: 'with either below that TAC still diverges on 2 to 5 of 30 pairs'; the default
    corner and every DLS point of TIDFL/TPID: none."""
    f = pd.read_csv(ROOT / "docs" / "studies" / "dls" / "failures.csv")
    dls = f[f["point"] != "paper-pinv"]
    corner = "dls_epsilon=0.03_dls_lambda_max=0.03"
    assert (dls[dls["controller"] != "tac"]["failures"] == 0).all()
    assert (dls[dls["point"] == corner]["failures"] == 0).all()
    tac = dls[(dls["controller"] == "tac") & (dls["point"] != corner)]["failures"]
    clause = f"TAC still diverges on {tac.min()} to {tac.max()} of 30 pairs"
    assert _norm(clause) in _norm((ROOT / "README.md").read_text(encoding="utf-8"))
