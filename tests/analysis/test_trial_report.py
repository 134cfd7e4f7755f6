"""The single-trial report (``dqadmittance report`` on a ``simulate`` folder): its table of each
trial scrolls sideways, and its numbers are the log's."""

from __future__ import annotations

import numpy as np

from dqadmittance.analysis.trial_report import write_trial_report
from dqadmittance.sim.trial import TrialLog, TrialSpec, run_trial
from tests.html_checks import assert_every_table_scrolls


def test_trial_report_tables_scroll_and_state_the_log(tmp_path):
    for name in ("tac", "tpid"):
        run_trial(TrialSpec(controller=name, duration=0.25, seed=1)).save(tmp_path / f"trial-{name}.npz")
    page = write_trial_report(tmp_path, tmp_path / "report").read_text(encoding="utf-8")
    assert assert_every_table_scrolls(page, at_least=2) == 2  # one per trial
    for name in ("tac", "tpid"):
        log = TrialLog.load(tmp_path / f"trial-{name}.npz")
        d = np.asarray(log.d)
        row = f"<tr><th>d = |x - x_c| (vec8, dimensionless)</th><td>final {d[-1]:.4g}, max {d.max():.4g}</td></tr>"
        assert row in page, name
        assert len(log) == 50 and "<tr><th>steps</th><td>50 of 50 (Ts = 0.005 s)</td></tr>" in page
