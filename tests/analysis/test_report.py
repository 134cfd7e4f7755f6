"""The HTML report is one self-contained file with the images, tables and statements."""

from __future__ import annotations

import base64
import re

import numpy as np
import pandas as pd
import pytest

from dqadmittance.analysis import figures as F
from dqadmittance.analysis import tables as T
from dqadmittance.analysis.metrics import METRIC_NAMES
from dqadmittance.analysis.report import agreement_statements, write_report


@pytest.fixture(scope="module")
def result():
    rng = np.random.default_rng(7)
    spec = {"tidfl": (3.0, 1.0), "tpid": (1.0, 0.1), "tac": (1.0, 0.1)}
    df = pd.DataFrame(
        [{"controller": c, "pair": k, **{m: mu + sd * rng.standard_normal() for m in METRIC_NAMES}}
         for c, (mu, sd) in spec.items() for k in range(12)]
    )
    return df, T.compute_tables(df)


def test_report_is_self_contained(tmp_path, result):
    df, res = result
    figs = F.fig9_error_boxplots(df, tmp_path / "figs")
    out = tmp_path / "report"
    path = write_report(
        out,
        config={"Ts": 0.005, "controllers": ["tidfl", "tpid", "tac"], "q0": np.zeros(3), "note": "<&>"},
        tables=res.tables(),
        figures=figs,
        comparison=res.comparison,
        notes=["choice <b>A</b> & B"],
    )
    assert path == out / "report.html"
    assert [p.name for p in out.glob("*.html")] == ["report.html"]
    text = path.read_text(encoding="utf-8")
    # embedded PNG, byte-identical to the file written
    m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert m and base64.b64decode(m.group(1)) == figs[0].read_bytes()
    # nothing external
    assert not re.search(r'(src|href)\s*=\s*["\']?\s*(https?:|//)', text, re.I)
    assert "<script" not in text.lower() and "<link" not in text.lower()
    # table values (ours and the paper's) and escaping
    p = res.welch.set_index(["metric", "a", "b"]).loc[("total_d", "tpid", "tac"), "p_value"]
    assert T.format_p(p) in text
    assert "1.80e-09" in text and "4.65e-05" in text  # paper Table 3/4 cells
    assert "choice &lt;b&gt;A&lt;/b&gt; &amp; B" in text and "&lt;&amp;&gt;" in text
    assert "Ts = 0.005" in text  # the configuration, as TOML
    assert "the paper&#39;s text says median TIDFL &gt; median TPID" in text
    # tables beside it
    for name in ("table1", "table2", "table3", "table4", "sample_size", "comparison"):
        assert (out / f"{name}.csv").is_file() and (out / f"{name}.md").is_file()


def test_statements_follow_the_numbers(result):
    _, res = result
    s = agreement_statements(res.comparison)
    n_agree = int((res.comparison["verdict"] == "agree").sum())
    n_dis = int((res.comparison["verdict"] == "disagree").sum())
    assert s[0].startswith(f"Summary: of {len(res.comparison)} paper cells, {n_agree} ")
    assert f"{n_dis} a different one" in s[0]
    assert len(s) == 1 + len(res.comparison)
    # flipping our p-value of one cell flips its statement
    c = res.comparison.copy()
    i = c.index[(c.table == "Table 3") & (c.comparison == "TIDFL-TPID") & (c.metric == "total_d")][0]
    c.loc[i, ["our_p", "our_decision", "verdict"]] = [0.9, "keep H0", "disagree"]
    s2 = agreement_statements(c)
    line = [x for x in s2 if x.startswith("Table 3, ∫d, TIDFL-TPID")][0]
    assert "disagree" in line and "not significant (p = 0.9)" in line
    assert agreement_statements(pd.DataFrame({"x": [1]})) == []


def test_campaign_sections_failures_paired_claims_added(tmp_path):
    """The sections beyond the paper: rendered in the HTML, each table also as CSV + Markdown;
    the paper's tables are computed on the complete pairs only (balanced groups)."""
    from dqadmittance.analysis.report import campaign_sections

    rng = np.random.default_rng(3)
    spec = {"tidfl": 3.0, "tpid": 1.0, "tac": 1.0}
    rows = []
    for k in range(12):
        base = rng.lognormal(0, 0.2)
        for c, s in spec.items():
            status, reason = ("diverged", "joint 4 speed beyond the bound") if (c, k) in {("tac", 2), ("tac", 7)} else ("ok", "")
            if (c, k) == ("tpid", 9):
                status, reason = "sensor_fault", "F/T reading implausible"
            r = {"id": f"{c}-{k:02d}", "controller": c, "pair": k, "status": status, "reason": reason}
            for m in METRIC_NAMES:
                r[m] = base * s * rng.lognormal(0, 0.05) if status == "ok" else np.nan
            r["max_u_late"] = r["total_u_late"] = base * rng.lognormal(0, 0.05) if status == "ok" else np.nan
            r["saturated_steps"] = 2.0
            r["cond_frac_improved"] = 1.0 if c == "tac" else np.nan
            r["cond_ratio_median"] = 0.4 if c == "tac" else np.nan
            rows.append(r)
    df = pd.DataFrame(rows)
    analysis = T.campaign_analysis(df, n_boot=300)
    assert analysis.n_pairs == 12 and analysis.n_complete == 9
    assert analysis.result.n_per_controller == {"tidfl": 9, "tpid": 9, "tac": 9}
    assert set(analysis.excluded["id"]) == {"tac-02", "tac-07", "tpid-09"}
    assert any("3 of 12 pairs excluded" in n and "tac-07" in n for n in analysis.notes)
    fail = analysis.failures.set_index("controller")
    assert fail.loc["tac", "failures"] == 2 and fail.loc["tpid", "sensor_fault"] == 1 and fail.loc["tpid", "failures"] == 0
    sections = campaign_sections(analysis)
    assert [s.title for s in sections] == ["Failures", "Paired analysis (addition)", "Claims", "Added metrics"]
    out = tmp_path / "rep"
    path = write_report(out, config={}, tables=analysis.result.tables(), figures=[], comparison=analysis.result.comparison,
                        sections=sections)
    html = path.read_text(encoding="utf-8")
    heads = ("Introduction", "The paper's tables, ours beside", "Failures", "Figures", "How our simulation departs from the paper",
             "Paired analysis (addition)", "Claims", "Added metrics", "Appendix", "Provenance")
    order = [html.index(f"<h2>{t}</h2>") for t in heads]
    assert order == sorted(order)
    assert "Cochran&#39;s Q over all controllers on 11 pairs" in html  # pair 9 (sensor fault) left out
    assert "TAC: 2 controller failures of 12 pairs" in html
    assert "err_total_d_tidfl&gt;tpid" in html and "absence of evidence" in html
    for name in ("failures", "failure_tests", "excluded_pairs", "paired", "claims", "added_metrics"):
        assert (out / f"{name}.csv").is_file() and (out / f"{name}.md").is_file()
    claims = pd.read_csv(out / "claims.csv")
    assert claims.set_index("claim").loc["err_total_d_tidfl>tpid", "verdict"] == "holds"
    paired = pd.read_csv(out / "paired.csv")
    assert {"p_paired_t_holm", "p_wilcoxon_bonferroni", "p_welch", "ratio_ci_low", "hedges_g"} <= set(paired.columns)
    with pytest.raises(Exception, match="already used"):
        write_report(tmp_path / "r2", config={}, tables={"claims": analysis.claims}, figures=[], comparison=None,
                     sections=sections)


def test_report_document_intro_departures_why_appendix_quick(tmp_path, result):
    """The document: citation and definitions, the departures with the run's values, "Why we
    differ" from the numbers, per-trial metrics with units in a collapsible appendix, the
    configuration as TOML that reads back, a banner in quick mode; autoescaped."""
    import tomllib

    from dqadmittance import departures as D
    from dqadmittance.analysis.report import why_we_differ

    df, res = result
    df = df.assign(id=[f"t{i}" for i in range(len(df))])
    tables = res.tables()
    tables["metrics"] = T.Table("metrics", "Per-trial metrics", df)
    why = why_we_differ(res.comparison, res.sample_size, df, table1_ours=res.table1_ours)
    config = {"quick": True, "sim": {"Ts": 0.005, "preset": "lwr4", "testbed": {}}, "campaign": {"screen": False, "q0": [[0.0, 1.0]]},
              "tac": {"projection": "fig3"}, "note": "<script>x</script>"}
    path = write_report(tmp_path / "r", config=config, tables=tables, figures=[], comparison=res.comparison, why=why,
                        facts={"n_pairs": 12, "n_complete": 12, "campaign_duration": 75.0}, provenance=["git revision abc"])
    html = path.read_text(encoding="utf-8")
    assert "QUICK MODE" in html and html.index("QUICK MODE") < html.index("<h2>Introduction</h2>")
    assert "Task-Space Admittance Controller with Adaptive Inertia Matrix Conditioning" in html and "Fraisse" in html
    for word in ("TIDFL</b> — task-space inverse dynamics", "TPID</b> — task-space PID", "TAC</b> —", "√(∫<sub>0</sub><sup>T</sup> d(t)² dt)", "N·m·√s"):
        assert word in html
    for d in D.DEPARTURES:
        assert d.title.replace("'", "&#39;") in html or d.title.replace("'", "&#x27;") in html
    assert "<code>campaign.screen</code> = <code>false</code>" in html and "<code>sim.testbed.ft_filter_hz</code> = <code>5.0</code>" in html
    assert "<h2>Why we differ</h2>" in html
    n_dis = int((res.comparison["verdict"] == "disagree").sum())
    assert f"{n_dis} of the {len(res.comparison)} paper cells have a different decision" in html
    # appendix: collapsible, units in the headers
    app = html[html.index("<h2>Appendix</h2>"):]
    assert "<details><summary>Per-trial metrics (36 rows" in app and "total_d (∫d) [√s]" in app and "mean_u (μ(‖u‖)) [N·m]" in app
    toml_text = re.search(r"<details><summary>Resolved configuration \(TOML\)</summary>\s*<pre>(.*?)</pre>", html, re.S).group(1)
    import html as H
    back = tomllib.loads(H.unescape(toml_text))
    assert back["sim"]["Ts"] == 0.005 and back["campaign"]["q0"] == [[0.0, 1.0]] and back["note"] == "<script>x</script>"
    assert "<script>" not in html  # autoescaped
    assert "git revision abc" in html[html.index("<h2>Provenance</h2>"):]
    # not quick: no banner
    html2 = write_report(tmp_path / "r2", config={"quick": False}, tables={}, figures=[], comparison=None).read_text(encoding="utf-8")
    assert "QUICK MODE" not in html2 and "<h2>Why we differ</h2>" not in html2


def test_every_table_of_the_report_scrolls_sideways(tmp_path, result):
    """Every table — the paper's side by side, ours, the comparison, the template's own (metric
    definitions, the disagreements), a section's, the appendix — sits in a container that scrolls
    sideways (a wide table is not cut at the page's width), the CSS rule in the page."""
    from dqadmittance.analysis.report import ReportSection, why_we_differ
    from tests.html_checks import assert_every_table_scrolls

    df, res = result
    df = df.assign(id=[f"t{i}" for i in range(len(df))])
    tables = res.tables()
    tables["metrics"] = T.Table("metrics", "Per-trial metrics", df)
    why = why_we_differ(res.comparison, res.sample_size, df, table1_ours=res.table1_ours)
    assert why["disagreements"]  # the template's table of them is rendered
    wide = pd.DataFrame(np.arange(3 * 40).reshape(3, 40) * 1e6, columns=[f"a long column name {i}" for i in range(40)])
    section = ReportSection("A wide table", paragraphs=("40 columns",), tables={"wide": wide})
    path = write_report(tmp_path / "r", config={"quick": False}, tables=tables, figures=[], comparison=res.comparison, why=why,
                        sections=[section])
    html = path.read_text(encoding="utf-8")
    n = assert_every_table_scrolls(html, at_least=10)
    # the ones named above are among them
    for caption in ("Cell-by-cell comparison", "The disagreements and the sample size each metric needs", "Paper — Table 3",
                    "Per-trial metrics", "wide"):
        assert f"<caption>{caption}" in html, caption
    assert "<th class=\"txt\">metric</th><th class=\"txt\">definition</th>" in html
    assert html.count('<div class="table-scroll"><table>') == n
    # side by side: the halves may shrink below their table's width (then it scrolls)
    assert ".side>div{flex:1 1 45%;min-width:0}" in html


def test_figure_captions_name_the_paper_figure(tmp_path, result):
    df, res = result
    figs = F.fig9_error_boxplots(df, tmp_path / "f") + F.fig10_control_boxplots(df, tmp_path / "f")
    snap = tmp_path / "f" / "fig4_snapshot_tac_t035.00s.png"
    snap.write_bytes(figs[0].read_bytes())
    html = write_report(tmp_path / "r", config={}, tables={}, figures=[*figs, snap], comparison=None,
                        figure_info={str(snap): {"t": 35.0, "event": "just before the payload's removal"}}).read_text(encoding="utf-8")
    assert "Reproduces Fig. 9" in html and "Reproduces Fig. 10" in html and "Reproduces Fig. 4" in html
    assert "t = 35.00 s — just before the payload&#39;s removal" in html or "t = 35.00 s — just before the payload&#x27;s removal" in html
    assert "<figcaption>fig9_error_boxplots.png" not in html  # a caption is not a file name


def test_why_we_differ_links_disagreements_to_power_and_kick():
    from dqadmittance.analysis.report import why_we_differ

    comp = pd.DataFrame([
        {"table": "Table 4", "metric": "mean_u", "label": "μ(‖u‖)", "comparison": "TIDFL-TPID", "paper_p": 1e-4, "our_p": 0.5, "level": 0.0167, "verdict": "disagree"},
        {"table": "Table 3", "metric": "total_d", "label": "∫d", "comparison": "TIDFL-TPID", "paper_p": 1e-9, "our_p": 1e-8, "level": 0.0167, "verdict": "agree"},
    ])
    ss = pd.DataFrame([{"metric": "mean_u", "delta": 1.0, "sd_mean": 7.0, "n_required_ceil": 1248, "n_available": 30, "sufficient": False},
                       {"metric": "total_d", "delta": 15.0, "sd_mean": 0.07, "n_required_ceil": 2, "n_available": 30, "sufficient": True}])
    rows = []
    for k in range(4):
        for c in ("tidfl", "tpid", "tac"):
            early = k < 3  # 3 of 4 trials peak in the first second
            rows.append({"controller": c, "pair": k, "mean_u": 30.0 + 5 * k + (c == "tac"), "total_u": 2.0, "total_u_late": 1.0,
                         "max_u": 100.0 if early else 50.0, "max_u_late": 50.0, "max_d": 0.1})
    w = why_we_differ(comp, ss, pd.DataFrame(rows))
    assert w["n_disagree"] == 1 and w["n_control"] == 1 and w["n_paper_only"] == 1 and w["n_underpowered"] == 1
    assert w["disagreements"][0]["n_required"] == 1248 and w["disagreements"][0]["n_available"] == 30
    assert [p["metric"] for p in w["insufficient"]] == ["mean_u"]
    kick = {k["controller"]: k for k in w["kick"]}
    assert kick["TPID"]["n_early"] == 3 and kick["TPID"]["frac_early"] == 0.75
    assert kick["TAC"]["share_first_median"] == pytest.approx(0.75)  # 1 − (1/2)²
    spread = {s["metric"]: s for s in w["spread"]}
    # the pair moves mean_u by 5 per pair; the controllers differ by a constant: per-pair differences have sd 0
    assert spread["mean_u"]["sd_trials"] == pytest.approx(np.std([30, 35, 40, 45], ddof=1)) and spread["mean_u"]["sd_diff"] == pytest.approx(0.0, abs=1e-12)
    assert why_we_differ(None, ss, None) is None


def test_gravity_share_against_direct_computation():
    """u = g(q): share 1; u = 2 g(q): share ½; against a direct trapezoid of the model's g."""
    from scipy.integrate import trapezoid

    from dqadmittance.analysis.report import gravity_share
    from dqadmittance.sim.testbed import lwr4_model

    model = lwr4_model()
    t = np.linspace(0.0, 2.0, 401)
    q = np.stack([0.3 * np.sin(t + j) for j in range(7)], axis=1)
    g = np.array([model.gravity(x) for x in q])
    assert gravity_share({"t": t, "q_true": q, "tau_cmd": g}, model, max_points=401) == pytest.approx(1.0, rel=1e-12)
    assert gravity_share({"t": t, "q_true": q, "tau_cmd": 2 * g}, model) == pytest.approx(0.5, rel=1e-4)
    u = g + 5.0
    want = np.sqrt(trapezoid(np.sum(g * g, axis=1), x=t) / trapezoid(np.sum(u * u, axis=1), x=t))
    assert gravity_share({"t": t, "q": q, "tau_cmd": u}, model, max_points=401) == pytest.approx(want, rel=1e-12)
    with pytest.raises(Exception, match="non-finite"):
        gravity_share({"t": t, "q": q, "tau_cmd": np.full_like(u, np.nan)}, model)


def test_toml_text_round_trips():
    import tomllib

    from dqadmittance.analysis.report import to_toml_text

    cfg = {"a": 1, "b": 0.1, "c": "x\"y", "d": [1.5, 2.0], "e": {"f": True, "g": {"h": [[0.0, 1.0]], "odd key": "v"}}, "n": None, "nan": float("nan")}
    back = tomllib.loads(to_toml_text(cfg, header="two\nlines"))
    assert back["a"] == 1 and back["b"] == 0.1 and back["c"] == 'x"y' and back["d"] == [1.5, 2.0]
    assert back["e"]["f"] is True and back["e"]["g"]["h"] == [[0.0, 1.0]] and back["e"]["g"]["odd key"] == "v"
    assert "n" not in back and np.isnan(back["nan"])
