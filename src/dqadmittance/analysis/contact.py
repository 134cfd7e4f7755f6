"""Analysis of the contact experiment (:mod:`dqadmittance.experiments.contact`): metrics,
figures, a report section and a report page.

* :func:`contact_metrics` — per trial, from the normal contact force f(t) (MuJoCo's, at every
  control instant): peak, steady force (mean over the last ``steady_window``), overshoot
  ``(peak − steady)/steady``, bounces (contact-off intervals after the first touch, where "on"
  is ``f > threshold``; a loss of contact that lasts to the end counts), settling time (the
  first instant after which f stays within ``±band × steady`` for good; NaN if the last sample
  is outside), time of the first touch.
* :func:`force_figure` (force vs time, one panel per stiffness, one line per controller, the
  predicted steady force dashed) and :func:`peak_figure` (peak and steady force vs stiffness,
  log-log, with the F/T sensor's range).
* :func:`contact_section` — the section's HTML and its table as CSV text, for the main report.
* :func:`write_contact_report` — ``report.html`` of a contact results directory
  (``templates/contact.html.j2``), what ``dqadmittance report DIR`` writes for one.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InvalidInputError

CONTROLLER_ORDER = ("tidfl", "tpid", "tac")
LABELS = {"tidfl": "TIDFL", "tpid": "TPID", "tac": "TAC"}
COLORS = {"tidfl": "tab:red", "tpid": "tab:blue", "tac": "tab:green"}

#: metric name → (label, unit) of the contact table
CONTACT_METRICS: dict[str, tuple[str, str]] = {
    "peak_force": ("peak force", "N"),
    "steady_force": ("steady force", "N"),
    "predicted_force": ("predicted steady force", "N"),
    "steady_error": ("steady vs predicted", "fraction"),
    "overshoot": ("overshoot", "fraction"),
    "bounces": ("bounces", "count"),
    "settle_time": ("settling time", "s"),
    "settle_after_touch": ("settling after first touch", "s"),
    "first_touch": ("first touch", "s"),
    "steady_ripple": ("steady force std", "N"),
    "peak_penetration": ("peak penetration", "m"),
}


def contact_metrics(t, force, *, band: float = 0.05, steady_window: float = 1.0, threshold: float = 0.01) -> dict[str, float]:
    """The contact metrics of one force series (module docstring). ``t`` [s] increasing,
    ``force`` [N] >= 0, same length (>= 1). Quantities that do not exist are NaN (no touch:
    no first touch, overshoot or settling; steady force <= threshold: no overshoot or settling)."""
    t = np.asarray(t, dtype=float)
    f = np.asarray(force, dtype=float)
    if t.ndim != 1 or f.shape != t.shape or len(t) == 0:
        raise InvalidInputError(f"t and force must be 1-D of the same non-zero length, got {t.shape} and {f.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(f))):
        raise InvalidInputError("t and force must be finite")
    if len(t) > 1 and np.any(np.diff(t) <= 0):
        raise InvalidInputError("t must be increasing")
    for name, v in (("band", band), ("steady_window", steady_window), ("threshold", threshold)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InvalidInputError(f"{name} must be a positive number, got {v!r}")
    nan = float("nan")
    on = f > threshold
    touched = bool(on.any())
    i0 = int(np.argmax(on)) if touched else None
    window = t >= t[-1] - steady_window
    steady = float(f[window].mean())
    peak_i = int(np.argmax(f))
    out = {
        "reached_contact": float(touched),
        "first_touch": float(t[i0]) if touched else nan,
        "peak_force": float(f[peak_i]),
        "t_peak": float(t[peak_i]),
        "steady_force": steady,
        "steady_ripple": float(f[window].std()),
        "overshoot": nan,
        "bounces": 0.0,
        "lost_contact_at_end": 0.0,
        "settle_time": nan,
        "settle_after_touch": nan,
    }
    if not touched:
        return out
    after = on[i0:]
    # an off-interval starts where on goes True → False
    out["bounces"] = float(np.count_nonzero(after[:-1] & ~after[1:]))
    out["lost_contact_at_end"] = float(not on[-1])
    if steady > threshold:
        out["overshoot"] = (out["peak_force"] - steady) / steady
        outside = np.abs(f - steady) > band * steady
        if not outside[-1]:
            last = int(np.flatnonzero(outside)[-1]) if outside.any() else -1
            out["settle_time"] = float(t[last + 1])
            out["settle_after_touch"] = out["settle_time"] - out["first_touch"]
    return out


# ------------------------------------------------------------------------------------------
# loading


def _order(names) -> list[str]:
    return sorted(set(names), key=lambda k: (CONTROLLER_ORDER.index(k) if k in CONTROLLER_ORDER else 99, str(k)))


def load_contact(results: str | Path) -> tuple[Any, pd.DataFrame, dict[tuple[float, str], Any], list[str]]:
    """``(store, metrics frame, {(stiffness, controller): log}, notes)`` of a contact results
    directory; damaged trials and unreadable logs are named in the notes, never fatal."""
    from ..experiments.store import ResultsStore

    store = ResultsStore.existing(results)
    manifest = store.manifest()
    if manifest.get("experiment") != "contact":
        raise InvalidInputError(f"{str(results)!r} holds a {manifest.get('experiment')!r} experiment, not 'contact'")
    records, damaged = store.scan()
    notes = [f"trial {d.trial_id} is DAMAGED ({d.problem}); reported without it — run the experiment again to redo it"
             for d in damaged]
    df = store.metrics_frame(records)
    logs: dict[tuple[float, str], Any] = {}
    for rec in records:
        try:
            log = store.load_log(rec["id"])
        except Exception as err:  # noqa: BLE001 - reported, never fatal
            notes.append(f"trial {rec['id']}: its log cannot be read ({type(err).__name__}: {err})")
            continue
        k = float(log.meta.get("contact", {}).get("stiffness", rec.get("metrics", {}).get("stiffness", float("nan"))))
        logs[(k, rec["controller"])] = log
        if rec.get("status") != "ok":
            notes.append(f"{rec['id']}: {rec.get('status')} — {rec.get('reason')} (its partial log is plotted)")
    expected = manifest.get("trial_ids", [])
    missing = sorted(set(expected) - {r["id"] for r in records} - {d.trial_id for d in damaged})
    if missing:
        notes.append(f"trials not finished (rerun to complete): {', '.join(missing)}")
    for err in store.errors():
        notes.append(f"trial {err.get('id')} FAILED: {err.get('reason')}")
    return store, df, logs, notes


# ------------------------------------------------------------------------------------------
# figures


def force_figure(logs: Mapping[tuple[float, str], Any], out_dir: str | Path, stem: str = "contact_force") -> list[Path]:
    """Normal contact force vs time, one panel per stiffness, one line per controller; the
    predicted steady force dashed. PNG + PDF."""
    from .figures import plt, save_figure

    if not logs:
        raise InvalidInputError("no contact logs to plot")
    ks = sorted({k for k, _ in logs})
    fig, axes = plt.subplots(1, len(ks), figsize=(4.2 * len(ks), 3.4), squeeze=False, sharey=False)
    for ax, k in zip(axes[0], ks):
        pred = None
        for ctrl in _order(c for kk, c in logs if kk == k):
            log = logs[(k, ctrl)]
            status = log.meta.get("status", "ok")
            label = LABELS.get(ctrl, ctrl) + ("" if status == "ok" else f" ({status})")
            ax.plot(log.t, log.contact_force, color=COLORS.get(ctrl), lw=1.0, label=label)
            pred = log.meta.get("contact", {}).get("predicted_force", pred)
        if pred is not None:
            ax.axhline(pred, color="k", ls="--", lw=0.8, label=f"predicted {pred:.2f} N")
        ax.set_title(f"K = {k:g} N/m")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("normal contact force [N]")
    fig.tight_layout()
    return save_figure(fig, out_dir, stem)


def sensor_force_range(logs: Mapping[tuple[float, str], Any]) -> float | None:
    """The F/T sensor's force range along the tool axis [N] (``ft_range`` Fz of the trials'
    testbed: the contact force is normal to the surface, along the flange z axis), or ``None``
    if no log records it; the largest if the trials differ."""
    ranges = []
    for log in logs.values():
        ft = log.meta.get("spec", {}).get("testbed", {}).get("ft_range")
        if ft is not None and len(ft) == 6:
            ranges.append(float(ft[2]))
    return max(ranges) if ranges else None


def peak_plot(df: pd.DataFrame, *, sensor_range: float | None = None, threshold: float = 0.01):
    """The figure of :func:`peak_figure`, open (the caller saves or closes it): peak (filled) and
    steady (open) contact force vs surface stiffness per controller on **log-log** axes (peaks
    from a few N to ~1000 N on one plot), the predicted steady force dotted, a trial that did not
    finish ``ok`` an x with its status written beside it, and the F/T sensor's range
    ``sensor_range`` [N] (dash-dot, the band above it shaded) if given. A force at or below
    ``threshold`` (no contact: 0 N) cannot sit on a log axis: it is drawn as a triangle on
    the axis floor. Every finite value is inside the axis limits."""
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    from .figures import plt

    need = {"controller", "stiffness", "peak_force", "steady_force", "status"}
    if not need <= set(df.columns) or not len(df):
        raise InvalidInputError(f"the contact metrics need the columns {sorted(need)}")
    if sensor_range is not None and not (math.isfinite(sensor_range) and sensor_range > 0):
        raise InvalidInputError(f"sensor_range must be a positive number [N], got {sensor_range!r}")
    values = [df["peak_force"], df["steady_force"]] + ([df["predicted_force"]] if "predicted_force" in df.columns else [])
    v = np.concatenate([np.asarray(x, dtype=float) for x in values])
    v = v[np.isfinite(v)]
    above = v[v > threshold]
    lo = float(above.min()) if len(above) else 1.0
    hi = max(float(above.max()) if len(above) else 1.0, sensor_range or 0.0)
    floor = lo / 2.0  # where a no-contact value is drawn
    ylim = (floor / 1.5, hi * 2.0)

    def shown(y):  # no contact → the floor; NaN stays NaN (not drawn)
        y = np.asarray(y, dtype=float)
        return np.where(np.isfinite(y) & (y <= threshold), floor, y)

    ks = np.asarray(df["stiffness"], dtype=float)
    xlim = (ks.min() / 1.6, ks.max() * 1.6)
    fig, ax = plt.subplots(figsize=(7.6, 4.2))
    any_floor = False
    for ctrl in _order(df["controller"]):
        d = df[df["controller"] == ctrl].sort_values("stiffness")
        c = COLORS.get(ctrl)
        name = LABELS.get(ctrl, ctrl)
        for col, style, fill, what in (("peak_force", "o-", c, "peak"), ("steady_force", "s--", "none", "steady")):
            y = np.asarray(d[col], dtype=float)
            none = np.isfinite(y) & (y <= threshold)
            # the line through every point; its marker only where there was contact
            ax.plot(d["stiffness"], shown(y), style, color=c, mfc=fill, markevery=list(~none), label=f"{name} {what}")
            if none.any():
                any_floor = True
                ax.plot(d["stiffness"][none], np.full(none.sum(), floor), "v", color=c, ms=8, mfc=fill)
        bad = d[d["status"] != "ok"]
        for _, r in bad.iterrows():
            y = float(shown([r["peak_force"]])[0])
            if np.isfinite(y):
                ax.plot(r["stiffness"], y, "x", color="k", ms=10, mew=2)
                right = r["stiffness"] > math.sqrt(xlim[0] * xlim[1])  # the label towards the middle
                ax.annotate(f"{name}: {r['status']}", (r["stiffness"], y), textcoords="offset points",
                            xytext=(-8 if right else 8, -5), fontsize=7, ha="right" if right else "left", va="top")
    if "predicted_force" in df.columns:
        p = df.drop_duplicates("stiffness").sort_values("stiffness")
        ax.plot(p["stiffness"], shown(p["predicted_force"]), "k:", lw=1.0, label="predicted steady")
    handles, labels = ax.get_legend_handles_labels()
    if sensor_range is not None:
        ax.axhline(sensor_range, color="tab:purple", ls="-.", lw=1.2)
        ax.axhspan(sensor_range, ylim[1], color="tab:purple", alpha=0.07, lw=0)
        handles.append(Line2D([], [], color="tab:purple", ls="-.", lw=1.2))
        labels.append(f"F/T sensor range (Fz, {sensor_range:g} N)")
    if (df["status"] != "ok").any():
        handles.append(Line2D([], [], color="k", marker="x", ls="none", ms=8, mew=2))
        labels.append("did not finish ok")
    if any_floor:
        handles.append(Line2D([], [], color="0.4", marker="v", ls="none", ms=7))
        labels.append(f"no contact (<= {threshold:g} N)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_ylim(*ylim)
    ax.set_xlim(*xlim)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.set_xlabel("surface stiffness K [N/m]")
    ax.set_ylabel("normal contact force [N] (log scale)")
    ax.set_title("Peak and steady contact force", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(handles, labels, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return fig


def peak_figure(df: pd.DataFrame, out_dir: str | Path, stem: str = "contact_peak", *, sensor_range: float | None = None,
                threshold: float = 0.01) -> list[Path]:
    """Peak (filled) and steady (open) contact force vs surface stiffness per controller, log-log
    (:func:`peak_plot`, with the F/T sensor's range ``sensor_range`` [N] if given). PNG (and PDF
    inside :func:`~dqadmittance.analysis.figures.figure_formats`)."""
    from .figures import save_figure

    return save_figure(peak_plot(df, sensor_range=sensor_range, threshold=threshold), out_dir, stem)


# ------------------------------------------------------------------------------------------
# tables and the report section


def contact_table(df: pd.DataFrame) -> pd.DataFrame:
    """One row per trial: controller, stiffness, status and the metrics of :data:`CONTACT_METRICS`
    (columns named with their units), stiffness-major in controller order."""
    if not len(df):
        return pd.DataFrame(columns=["controller", "stiffness [N/m]", "status"])
    d = df.copy()
    d["_o"] = [CONTROLLER_ORDER.index(c) if c in CONTROLLER_ORDER else 99 for c in d["controller"]]
    d = d.sort_values(["stiffness", "_o"])
    out = pd.DataFrame({"controller": [LABELS.get(c, c) for c in d["controller"]],
                        "stiffness [N/m]": d["stiffness"].to_numpy(), "status": d["status"].to_numpy()})
    for key, (label, unit) in CONTACT_METRICS.items():
        if key in d.columns:
            out[f"{label} [{unit}]"] = d[key].to_numpy()
    return out.reset_index(drop=True)


def _settings(config: Mapping[str, Any]) -> dict[str, Any]:
    from ..experiments.config import ExperimentConfig
    from ..experiments.contact import translational_stiffness

    defaults = ExperimentConfig().to_dict()
    c = {**defaults["contact"], **dict(config.get("contact", {}))}
    kd = config.get("admittance", {}).get("K_d", defaults["admittance"]["K_d"])

    c["K_d"] = kd
    c["K_trans"] = translational_stiffness(kd)
    return c


def contact_section(df: pd.DataFrame, figures: list[str | Path] = (), config: Mapping[str, Any] | None = None,
                    notes: list[str] = ()) -> tuple[str, str]:
    """``(section HTML, table CSV text)`` of the contact experiment, for the main report (the
    figures are embedded as PNG data URIs)."""
    from .report import _environment, _figures

    table = contact_table(df)
    figs, _, _ = _figures([p for p in figures if str(p).endswith(".png")], {})
    html = _environment().get_template("contact_section.html.j2").render(
        contact_table=table, figures=figs, settings=_settings(config or {}), notes=list(notes),
        outcomes=_outcomes(df),
    )
    return html, table.to_csv(index=False)


def _outcomes(df: pd.DataFrame) -> list[str]:
    """Plain sentences, one per controller: statuses over the stiffness range, bounces."""
    out = []
    if not len(df):
        return out
    for ctrl in _order(df["controller"]):
        d = df[df["controller"] == ctrl].sort_values("stiffness")
        parts = []
        for _, r in d.iterrows():
            s = f"K = {r['stiffness']:g}: {r['status']}"
            if r.get("reached_contact", 1.0) == 0:
                s += ", never touched"
            else:
                s += (f", peak {r['peak_force']:.3g} N, steady {r['steady_force']:.3g} N, {int(r['bounces'])} bounce(s)"
                      + (", not settled" if not np.isfinite(r.get("settle_time", np.nan)) else f", settled at {r['settle_time']:.2f} s"))
            parts.append(s)
        out.append(f"{LABELS.get(ctrl, ctrl)}: " + "; ".join(parts) + ".")
    return out


contact_outcomes = _outcomes  # public name: the main report's contact section uses it


def write_contact_report(results: str | Path, out_dir: str | Path) -> Path:
    """The contact experiment's report page ``out_dir/report.html`` (+ ``contact.csv`` and the
    figures in ``out_dir/figures``) from a contact results directory."""
    from .report import _environment, to_toml_text

    store, df, logs, notes = load_contact(results)
    out = Path(out_dir)
    fig_dir = out / "figures"
    figures: list[Path] = []
    if logs:
        figures += force_figure(logs, fig_dir)
    config = store.manifest().get("config", {})
    if len(df) and "stiffness" in df.columns:
        figures += peak_figure(df, fig_dir, sensor_range=sensor_force_range(logs),
                               threshold=float(_settings(config)["contact_threshold"]))
    section_html, csv_text = contact_section(df, figures, config, notes)
    out.mkdir(parents=True, exist_ok=True)
    (out / "contact.csv").write_text(csv_text)
    from markupsafe import Markup

    doc = _environment().get_template("contact.html.j2").render(
        title="Contact experiment: pressing against a stiff surface", section=Markup(section_html),
        quick=bool(config.get("quick")),
        config_toml=to_toml_text(config, header="resolved configuration of this run"),
    )
    path = out / "report.html"
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".report-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(doc)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


__all__ = [
    "CONTACT_METRICS",
    "contact_outcomes",
    "contact_metrics",
    "contact_section",
    "contact_table",
    "force_figure",
    "load_contact",
    "peak_figure",
    "peak_plot",
    "sensor_force_range",
    "write_contact_report",
]
