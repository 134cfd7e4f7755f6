"""dqadmittance.departures is the one list of departures: docs/DEPARTURES.md is its Markdown
(the README points there), the report renders it with the run's values."""

from pathlib import Path

import pytest

from dqadmittance import departures as D
from dqadmittance.errors import InvalidInputError

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / D.DOC_PATH


def _doc_section() -> str:
    text = DOC.read_text(encoding="utf-8")
    start = text.index(D.DOC_HEADING + "\n") + len(D.DOC_HEADING) + 1
    end = text.find("\n## ", start)
    return text[start:end if end >= 0 else len(text)].strip("\n") + "\n"


def test_doc_section_is_the_rendered_list():
    assert DOC.read_text(encoding="utf-8").startswith(D.DOC_HEADING + "\n")
    assert _doc_section() == D.to_markdown()


def test_readme_points_to_the_list():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert f"`{D.DOC_PATH}`" in readme and "departs from the paper" in readme


def test_every_departure_is_complete_and_named_in_the_markdown():
    md = D.to_markdown()
    titles = [d.title for d in D.DEPARTURES]
    assert len(set(titles)) == len(titles) >= 9
    for d in D.DEPARTURES:
        assert d.what and d.why and d.evidence
        assert f"**{d.title}.**" in md
        for k in d.config:
            assert f"`{k}`" in md


def test_evidence_tests_exist():
    root = ROOT
    for d in D.DEPARTURES:
        for ref in (r.strip() for r in d.evidence.split(",")):
            if "::" not in ref:
                continue
            path, name = ref.split("::")
            assert f"def {name}(" in (root / path).read_text(encoding="utf-8"), ref


def test_config_keys_exist_and_values_come_from_the_run():
    from dqadmittance.experiments.config import load_config

    cfg = load_config().to_dict()
    for d in D.DEPARTURES:
        vals = D.config_values(d, cfg)
        assert set(vals) == set(d.config), (d.title, set(d.config) - set(vals))
    ft = next(d for d in D.DEPARTURES if "sim.testbed.ft_filter_hz" in d.config)
    assert D.config_values(ft, cfg)["sim.testbed.ft_filter_hz"] == 5.0  # from preset lwr4
    cfg["sim"]["testbed"] = {"ft_filter_hz": 10.0}
    assert D.config_values(ft, cfg)["sim.testbed.ft_filter_hz"] == 10.0  # the run's override
    scr = next(d for d in D.DEPARTURES if "campaign.screen" in d.config)
    cfg["campaign"]["screen"] = True
    assert D.config_values(scr, cfg)["campaign.screen"] is True
    assert D.config_values(scr, {}) == {}  # an old run without the keys: nothing guessed
    with pytest.raises(InvalidInputError):
        D.config_values(scr, [1])
