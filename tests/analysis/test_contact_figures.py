"""The contact experiment's peak-force plot: log axes that show a 5 N and a 992 N peak on one
plot, the F/T sensor's range marked, the trial that did not finish named, no-contact trials on
the floor; every value inside the axis limits."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from dqadmittance.analysis.contact import peak_figure, peak_plot, sensor_force_range
from dqadmittance.errors import InvalidInputError
from dqadmittance.sim import testbed

DEPTH, K_T = 0.2, 25.0  # the experiment's default depth [m] and K_d / 4 [N/m]
PEAKS = {"tidfl": (5.2, 8.1, 14.0), "tpid": (6.3, 21.0, 992.0), "tac": (5.6, 12.0, 47.0)}
KS = (1e3, 1e4, 1e5)


def _frame(peaks=PEAKS, fault=("tpid", 1e5)) -> pd.DataFrame:
    rows = []
    for ctrl, values in peaks.items():
        for k, peak in zip(KS, values):
            predicted = DEPTH / (1 / K_T + 1 / k)
            status = "sensor_fault" if (ctrl, k) == fault else "ok"
            rows.append({"controller": ctrl, "stiffness": k, "peak_force": peak, "status": status, "predicted_force": predicted,
                         "steady_force": np.nan if status != "ok" else 0.98 * predicted})
    return pd.DataFrame(rows)


def _line(ax, label):
    (line,) = [h for h in ax.get_lines() if h.get_label() == label]
    return line


def test_peak_plot_is_logarithmic_and_every_trial_is_inside_it():
    df = _frame()
    fig = peak_plot(df, sensor_range=290.0)
    try:
        ax = fig.axes[0]
        assert ax.get_yscale() == "log" and ax.get_xscale() == "log"
        lo, hi = ax.get_ylim()
        for col in ("peak_force", "steady_force", "predicted_force"):
            v = df[col].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            assert ((lo < v) & (v < hi)).all(), (col, lo, hi, v)
        assert lo < 5.2 and hi > 992.0  # the smallest and the largest peak
        k_lo, k_hi = ax.get_xlim()
        assert k_lo < min(KS) and max(KS) < k_hi
        # each controller's peak line holds its trials' peaks, in stiffness order
        for ctrl, name in (("tidfl", "TIDFL"), ("tpid", "TPID"), ("tac", "TAC")):
            line = _line(ax, f"{name} peak")
            assert np.array_equal(line.get_xdata(), KS) and np.array_equal(line.get_ydata(), PEAKS[ctrl])
        # the sensor's range: a horizontal line at 290 N, named in the legend
        ranges = [h for h in ax.get_lines() if np.array_equal(h.get_ydata(), [290.0, 290.0])]
        assert len(ranges) == 1 and ranges[0].get_linestyle() == "-."
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert "F/T sensor range (Fz, 290 N)" in labels and "did not finish ok" in labels
        # the trial that overloaded it is marked and named where it is drawn
        (note,) = ax.texts
        assert note.get_text() == "TPID: sensor_fault" and note.xy == (1e5, 992.0)
        assert not any(lab.startswith("no contact") for lab in labels)  # every trial touched
    finally:
        plt.close(fig)


def test_without_contact_the_trial_sits_on_the_floor_inside_the_axis():
    peaks = {"tidfl": (0.0, 8.1, 14.0), "tpid": (6.3, 21.0, 992.0), "tac": (5.6, 12.0, 47.0)}
    df = _frame(peaks)
    df.loc[(df.controller == "tidfl") & (df.stiffness == 1e3), "steady_force"] = 0.0
    fig = peak_plot(df, threshold=0.01)
    try:
        ax = fig.axes[0]
        assert ax.get_yscale() == "log"
        lo, hi = ax.get_ylim()
        floor = min(v for v in df[["peak_force", "steady_force", "predicted_force"]].to_numpy().ravel() if v > 0.01) / 2
        tri = [h for h in ax.get_lines() if h.get_marker() == "v"]
        assert len(tri) == 2 and all(np.array_equal(h.get_ydata(), [floor]) and np.array_equal(h.get_xdata(), [1e3]) for h in tri)
        assert lo < floor < hi and hi > 992.0
        # the peak line runs to the floor there (a log axis cannot show 0 N), without its marker
        line = _line(ax, "TIDFL peak")
        assert np.array_equal(line.get_ydata(), [floor, 8.1, 14.0]) and list(line.get_markevery()) == [False, True, True]
        assert "no contact (<= 0.01 N)" in [t.get_text() for t in ax.get_legend().get_texts()]
        assert not [h for h in ax.get_lines() if np.array_equal(h.get_ydata(), [290.0, 290.0])]  # no range given
    finally:
        plt.close(fig)


def test_peak_figure_writes_png_and_pdf_and_closes(tmp_path):
    from dqadmittance.analysis.figures import figure_formats

    before = set(plt.get_fignums())
    with figure_formats(pdf=True):
        paths = peak_figure(_frame(), tmp_path, sensor_range=290.0)
    assert [p.name for p in paths] == ["contact_peak.png", "contact_peak.pdf"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and paths[1].read_bytes()[:5] == b"%PDF-"
    assert set(plt.get_fignums()) == before
    with pytest.raises(InvalidInputError, match="sensor_range"):
        peak_plot(_frame(), sensor_range=0.0)


def test_sensor_force_range_is_the_testbeds_fz_range():
    # the default testbed: an ATI Mini45 SI-145-5, +-290 N along z (the tool axis)
    fz = testbed.TestbedConfig().ft_range[2]
    assert fz == 290.0
    logs = {(1e3, "tac"): SimpleNamespace(meta={"spec": {"testbed": testbed.TestbedConfig().to_dict()}}),
            (1e4, "tac"): SimpleNamespace(meta={"spec": {"testbed": {"ft_range": [1, 1, 500.0, 1, 1, 1]}}})}
    assert sensor_force_range(logs) == 500.0
    assert sensor_force_range({(1e3, "tac"): logs[(1e3, "tac")]}) == fz
    assert sensor_force_range({(1e3, "tac"): SimpleNamespace(meta={})}) is None
