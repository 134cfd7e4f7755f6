"""The commands end to end: the analysis pipeline with a fake trial function, and
``dqadmittance reproduce --quick`` on the real simulation (a few short trials)."""

import json
import time

import pytest

from dqadmittance import cli
from dqadmittance.experiments.campaign import analysis_metrics, campaign_requests
from dqadmittance.experiments.config import load_config
from dqadmittance.experiments.executors import SerialExecutor
from dqadmittance.experiments.pipeline import reproduce

from .exp_fakes import FakeTrial



def test_pipeline_with_a_fake_trial(tmp_path):
    cfg = load_config(quick=True)
    diverging = campaign_requests(cfg)[0].id
    fake = FakeTrial(tmp_path / "calls", diverge=[diverging])
    result = reproduce(cfg, tmp_path / "out", executor=SerialExecutor(), trial_fn=fake, metrics_fn=analysis_metrics, progress=False)
    assert result.complete and result.report.exists()
    html = result.report.read_text()
    assert diverging in html and "excluded from the statistics" in html
    assert "Table 2" in html and "QUICK MODE" in html
    timing = json.loads((tmp_path / "out" / "timing.json").read_text())
    assert timing["trials_run"] == 21
    # a second reproduce resumes: nothing is rerun
    again = FakeTrial(tmp_path / "calls2")
    result = reproduce(cfg, tmp_path / "out", executor=SerialExecutor(), trial_fn=again, metrics_fn=analysis_metrics, progress=False)
    assert again.calls() == 0 and result.complete


def test_cli_refuses_a_changed_config_and_bad_values(tmp_path, capsys):
    out = tmp_path / "out"
    from dqadmittance.experiments.campaign import open_campaign_store

    open_campaign_store(load_config(quick=True), out / "campaign")
    rc = cli.main(["reproduce", "--quick", "--out", str(out), "--set", "campaign.sigma=0.4", "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2 and "different configuration" in err and "campaign.sigma: stored 0.5, requested 0.4" in err
    rc = cli.main(["campaign", "--out", str(tmp_path / "c"), "--trials-per-start", "0"])
    assert rc == 2 and "campaign.trials_per_start" in capsys.readouterr().err
    rc = cli.main(["report", str(tmp_path / "nothing")])
    assert rc == 2 and "does not exist" in capsys.readouterr().err


def test_cli_config_round_trip(tmp_path, capsys):
    path = tmp_path / "c.toml"
    assert cli.main(["config", "--quick", "--set", "seed=9", "--write", str(path)]) == 0
    cfg = load_config(path)
    assert cfg.seed == 9 and cfg.quick
    assert cli.main(["config"]) == 0
    assert "K_d = 100.0" in capsys.readouterr().out


def test_reproduce_quick_end_to_end(tmp_path, capsys):
    out = tmp_path / "rq"
    t0 = time.perf_counter()
    rc = cli.main(["reproduce", "--quick", "--out", str(out), "--jobs", "2", "--no-progress", "--pdf"])
    wall = time.perf_counter() - t0
    text = capsys.readouterr().out
    assert rc == 0, text
    # the quick campaign (seeded) has diverged trials: results, not errors, so still exit 0 (docs/GUIDE.md)
    assert "campaign: 18/18 trials finished" in text and " diverged" in text.split("campaign: ")[1].splitlines()[0], text
    report = out / "report" / "report.html"
    assert f"report: {report.resolve()}" in text
    html = report.read_text()
    assert html.startswith("<!DOCTYPE html>") and "data:image/png;base64" in html
    for name in ("table2", "table3", "table4"):
        assert (out / "report" / f"{name}.csv").exists() and (out / "report" / f"{name}.md").exists()
    figs = {p.name for p in (out / "report" / "figures").glob("*.png")}
    for stem in ("fig5_wrench", "fig7_error_norm", "fig8_conditioning", "fig9_error_boxplots", "fig10_control_boxplots"):
        assert f"{stem}.png" in figs and (out / "report" / "figures" / f"{stem}.pdf").exists()
    assert any(n.startswith("fig6_") for n in figs)
    assert any(n.startswith("fig4_snapshot_") for n in figs) or "Fig. 4) not rendered" in html
    manifest = json.loads((out / "campaign" / "manifest.json").read_text())
    assert manifest["config"]["quick"] is True and len(manifest["trial_ids"]) == 18
    assert len(list((out / "campaign" / "trials").glob("*.json"))) == 18
    assert len(list((out / "wrench" / "trials").glob("*.npz"))) == 3
    # compact logs (the campaign's decimated), the metrics in the records, PDFs as asked
    from dqadmittance.sim.trial import TrialLog

    assert TrialLog.load(next((out / "campaign" / "trials").glob("*.npz"))).storage["every"] == 10
    assert TrialLog.load(next((out / "wrench" / "trials").glob("*.npz"))).storage["precision"] == "float32"
    assert (out / "report" / "contact" / "figures" / "contact_force.pdf").exists()
    assert wall < 120
    # the report can be rebuilt from the results alone
    assert cli.main(["report", str(out), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "report.html").exists()
