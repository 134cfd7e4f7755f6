"""Figures 5-10 of Section 5 (matplotlib, Agg backend; each written as PNG, and as PDF too
inside ``with figure_formats(pdf=True)`` — the reproduction's ``output.pdf``).

* :func:`fig5_wrench` — external wrench ``wrench_eff`` over time, per controller.
* :func:`fig6_log_coefficients` — coefficients of ``2 log x``, ``2 log x_c``, ``2 log x_d``
  (``= nφ + ε p``): rotation row (φ n_x, φ n_y, φ n_z, rad) and translation row (p_x, p_y,
  p_z, m); one figure per controller.
* :func:`fig7_error_norm` — ``d(t) = ‖vec8(x − x_c)‖`` per controller (log scale).
* :func:`fig8_conditioning` — ``cond(M)`` (``diag_cond_M``) of every log and
  ``cond(M + D̄)`` (``diag_cond_MD``) where the log has it (TAC), log scale; the steps where
  M + D̄ was not positive definite (logged +inf, no point on the curve) are marked.
* :func:`fig9_error_boxplots`, :func:`fig10_control_boxplots` — box plots of the three
  discrepancy / control metrics per controller from the metrics DataFrame.

Logs are passed as ``{controller name: log}`` (a mapping or an object with the attributes of
``docs/INTERFACES.md``).  Every function takes an output directory and returns the written
paths ``[png, (pdf,) ...]``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..errors import InvalidInputError  # noqa: E402
from .metrics import (  # noqa: E402
    CONTROL_METRICS,
    ERROR_METRICS,
    METRIC_LABELS,
    METRIC_UNITS,
    TRANSIENT_S,
    get_array,
    has_array,
    md_indefinite,
)

__all__ = [
    "COLORS",
    "save_figure",
    "figure_formats",
    "log_coefficients",
    "fig5_wrench",
    "fig6_log_coefficients",
    "fig7_error_norm",
    "error_norm_floor",
    "FIG5_OWN_ROWS",
    "fig8_conditioning",
    "fig9_error_boxplots",
    "fig10_control_boxplots",
    "added_boxplots",
    "all_figures",
]

CONTROLLER_ORDER = ("tidfl", "tpid", "tac")
LABELS = {"tidfl": "TIDFL", "tpid": "TPID", "tac": "TAC"}
COLORS = {"tidfl": "tab:red", "tpid": "tab:blue", "tac": "tab:green"}
FORMATS = ("png",)
"""The formats :func:`save_figure` writes by default (see :func:`figure_formats`)."""
DPI = 150


@contextlib.contextmanager
def figure_formats(pdf: bool):
    """Within the block, :func:`save_figure` writes PNG and (``pdf``) PDF by default."""
    global FORMATS
    saved = FORMATS
    FORMATS = ("png", "pdf") if pdf else ("png",)
    try:
        yield FORMATS
    finally:
        FORMATS = saved


def _label(name: str) -> str:
    return LABELS.get(str(name).lower(), str(name))


def _color(name: str, i: int) -> str:
    return COLORS.get(str(name).lower(), f"C{i + 3}")


def _ordered(logs: Mapping[str, Any]) -> list[tuple[str, Any]]:
    if not isinstance(logs, Mapping) or not logs:
        raise InvalidInputError("logs must be a non-empty mapping {controller name: trial log}")
    keys = sorted(logs, key=lambda k: (CONTROLLER_ORDER.index(k) if k in CONTROLLER_ORDER else 99, str(k)))
    return [(k, logs[k]) for k in keys]


def save_figure(fig, out_dir: str | Path, stem: str, formats: Sequence[str] | None = None) -> list[Path]:
    """Save ``fig`` as ``out_dir/stem.<fmt>`` for every format (default :data:`FORMATS`), close
    it, return the paths."""
    formats = FORMATS if formats is None else formats
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for fmt in formats:
        p = out / f"{stem}.{fmt}"
        fig.savefig(p, dpi=DPI, bbox_inches="tight")
        paths.append(p)
    plt.close(fig)
    return paths


def _series(log: Any, key: str, ncols: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    t = get_array(log, "t")
    y = get_array(log, key)
    if y.shape[0] != t.shape[0] or (ncols is not None and (y.ndim != 2 or y.shape[1] != ncols)):
        want = f"({t.shape[0]}, {ncols})" if ncols else f"({t.shape[0]},)"
        raise InvalidInputError(f"{key} must have shape {want}, got {y.shape}")
    return t, y


def _positive_log_scale(ax, data: list[np.ndarray]) -> None:
    """Use a log y axis if there are positive finite values (non-positive ones are masked)."""
    vals = np.concatenate([np.ravel(d) for d in data]) if data else np.array([])
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if vals.size:
        ax.set_yscale("log", nonpositive="mask")


# ------------------------------------------------------------------------------------------


def _label_grid(axes, names, units: tuple[str, str]) -> None:
    """Label a 2×3 grid of time plots: first row in ``units[0]``, second in ``units[1]``."""
    for j, ax in enumerate(axes.flat):
        ax.set_ylabel(f"${names[j]}$ [{units[0] if j < 3 else units[1]}]")
        ax.grid(True, alpha=0.3)
        if j >= 3:
            ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best")


def wrench_in_base_frame(x_rows: np.ndarray, wrench_eff: np.ndarray) -> np.ndarray:
    """Rotate sensor-frame wrenches ``[f; m]`` (T, 6) into the base frame with the effector
    orientation ``r = P(x)`` of each row of ``x_rows`` (T, 8): ``f_base = R(r) f`` (R as
    :func:`dqadmittance.dq.quat_to_matrix`, all rows at once)."""
    x_rows = np.asarray(x_rows, dtype=float)
    w = np.asarray(wrench_eff, dtype=float)
    if x_rows.ndim != 2 or x_rows.shape[1] < 4 or w.ndim != 2 or w.shape[1] != 6 or x_rows.shape[0] != w.shape[0]:
        raise InvalidInputError(f"x rows (T, 8) and wrenches (T, 6) expected, got {x_rows.shape} and {w.shape}")
    r0, a, b, c = x_rows[:, 0], x_rows[:, 1], x_rows[:, 2], x_rows[:, 3]
    R = np.empty((w.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (b * b + c * c)
    R[:, 0, 1] = 2 * (a * b - r0 * c)
    R[:, 0, 2] = 2 * (a * c + r0 * b)
    R[:, 1, 0] = 2 * (a * b + r0 * c)
    R[:, 1, 1] = 1 - 2 * (a * a + c * c)
    R[:, 1, 2] = 2 * (b * c - r0 * a)
    R[:, 2, 0] = 2 * (a * c - r0 * b)
    R[:, 2, 1] = 2 * (b * c + r0 * a)
    R[:, 2, 2] = 1 - 2 * (a * a + b * b)
    out = np.empty_like(w)
    out[:, :3] = np.einsum("tij,tj->ti", R, w[:, :3])
    out[:, 3:] = np.einsum("tij,tj->ti", R, w[:, 3:])
    return out


#: Controllers that Fig. 5 draws on their own rows (TPID's limit cycle in the wrench
#: experiment, ±3 N at the sensor, would otherwise fill every panel and hide the others).
FIG5_OWN_ROWS: tuple[str, ...] = ("tpid",)
_OVERLAY_STYLES = (("-", 1.8, 0.9), ("--", 1.1, 1.0), (":", 1.1, 1.0))  # (linestyle, width, alpha) per overlaid curve


def fig5_wrench(
    logs: Mapping[str, Any],
    out_dir: str | Path,
    *,
    stem: str = "fig5_wrench",
    frame: str = "base",
    own_rows: Sequence[str] = FIG5_OWN_ROWS,
) -> list[Path]:
    """Fig. 5: external wrench at the end-effector vs time.

    The controllers in ``own_rows`` get their own pair of rows (forces, moments) with their
    own y scale; the others share the first pair of rows, drawn solid-thick then dashed-thin
    so that a curve drawn over a nearly equal one leaves it visible.

    Args:
        frame: ``"base"`` (default: ``wrench_eff`` rotated by the effector orientation, so the
            payload's weight reads on −z as in the paper's Fig. 5) or ``"sensor"`` (as measured).
        own_rows: controller names drawn on their own rows (default: TPID).
    """
    if frame not in ("base", "sensor"):
        raise InvalidInputError(f"frame must be 'base' or 'sensor', got {frame!r}")
    items = _ordered(logs)
    alone = {str(n).lower() for n in own_rows}
    shared = [(i, n, lg) for i, (n, lg) in enumerate(items) if str(n).lower() not in alone]
    groups = ([shared] if shared else []) + [[(i, n, lg)] for i, (n, lg) in enumerate(items) if str(n).lower() in alone]
    fig, axes = plt.subplots(2 * len(groups), 3, figsize=(12, 3.0 * 2 * len(groups)), sharex=True, squeeze=False)
    names = ["f_x", "f_y", "f_z", "m_x", "m_y", "m_z"]
    for g, group in enumerate(groups):
        block = axes[2 * g : 2 * g + 2]
        for k, (i, name, log) in enumerate(group):
            t, w = _series(log, "wrench_eff", 6)
            if frame == "base":
                w = wrench_in_base_frame(get_array(log, "x")[: len(t)], w)
            ls, lw, alpha = _OVERLAY_STYLES[k % len(_OVERLAY_STYLES)]
            for j, ax in enumerate(block.flat):
                ax.plot(t, w[:, j], color=_color(name, i), ls=ls, lw=lw, alpha=alpha, label=_label(name))
        for j, ax in enumerate(block.flat):
            ax.set_ylabel(f"${names[j]}$ [{'N' if j < 3 else 'N·m'}]")
            ax.grid(True, alpha=0.3)
        who = " and ".join(_label(n) for _, n, _ in group)
        block[0, 0].set_title(who + (" (own axes)" if len(group) == 1 and str(group[0][1]).lower() in alone else ""),
                              loc="left", fontsize=10)
        block[0, 0].legend(loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    where = "base frame" if frame == "base" else "sensor frame"
    fig.suptitle(f"External wrench acting at the end-effector ({where})")
    fig.tight_layout()
    return save_figure(fig, out_dir, stem)


def log_coefficients(vec8_rows: np.ndarray) -> np.ndarray:
    """``(T, 6)`` array of ``2 vec6(log x)`` = [φ n_x, φ n_y, φ n_z, p_x, p_y, p_z] per row,
    using dqrobotics ``DQ`` and ``log`` (rows must be unit dual quaternions)."""
    from dqrobotics import DQ, log, vec6

    rows = np.asarray(vec8_rows, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 8:
        raise InvalidInputError(f"vec8 rows must have shape (T, 8), got {rows.shape}")
    if not np.all(np.isfinite(rows)):
        raise InvalidInputError("vec8 rows contain non-finite values")
    out = np.empty((rows.shape[0], 6))
    for k, r in enumerate(rows):
        out[k] = 2.0 * np.asarray(vec6(log(DQ(r))), dtype=float)
    return out


def fig6_log_coefficients(
    logs: Mapping[str, Any], out_dir: str | Path, *, stem: str = "fig6_log", max_points: int = 3000
) -> list[Path]:
    """Fig. 6: coefficients of ``2 log x``, ``2 log x_c``, ``2 log x_d`` (one figure per
    controller, files ``<stem>_<controller>.png/.pdf``); rows are subsampled to at most
    ``max_points`` per curve for speed."""
    paths: list[Path] = []
    comps = ["φn_x", "φn_y", "φn_z", "p_x", "p_y", "p_z"]
    styles = {"x": ("-", "x"), "x_c": ("--", "x_c"), "x_d": (":", "x_d")}
    for i, (name, log) in enumerate(_ordered(logs)):
        t = get_array(log, "t")
        step = max(1, int(np.ceil(t.size / max_points)))
        idx = np.arange(0, t.size, step)
        if idx[-1] != t.size - 1:
            idx = np.append(idx, t.size - 1)
        fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
        for key, (ls, lab) in styles.items():
            _, v = _series(log, key, 8)
            c = log_coefficients(v[idx])
            for j, ax in enumerate(axes.flat):
                ax.plot(t[idx], c[:, j], ls=ls, lw=1.2, label=f"$2\\log\\,\\underline{{{lab}}}$")
        _label_grid(axes, comps, ("rad", "m"))
        fig.suptitle(f"{_label(name)}: rotation (first row) and translation (second row) of 2 log x")
        fig.tight_layout()
        paths += save_figure(fig, out_dir, f"{stem}_{str(name).lower()}")
    return paths


def error_norm_floor(logs: Mapping[str, Any], *, skip_s: float = TRANSIENT_S, factor: float = 0.5) -> float | None:
    """Lower limit of Fig. 7's log axis: ``factor`` × the smallest positive ``d`` after the
    first ``skip_s`` seconds over all logs (``d(0) ≈ 0`` since ``x_c(0) = x(0)``, which would
    stretch the axis down to round-off, ~1e-17).  ``None`` if no log has such a sample."""
    lows = []
    for _, log in _ordered(logs):
        t, d = _series(log, "d")
        keep = (t - t[0] >= skip_s) & np.isfinite(d) & (d > 0)
        if keep.any():
            lows.append(float(np.min(d[keep])))
    return factor * min(lows) if lows else None


def fig7_error_norm(logs: Mapping[str, Any], out_dir: str | Path, *, stem: str = "fig7_error_norm") -> list[Path]:
    """Fig. 7: error norm ``d(t) = ‖vec8(x − x_c)‖`` for all controllers (log y axis, floored
    at :func:`error_norm_floor`, the value written on the plot)."""
    fig, ax = plt.subplots(figsize=(8, 4))
    data = []
    for i, (name, log) in enumerate(_ordered(logs)):
        t, d = _series(log, "d")
        data.append(d)
        ax.plot(t, d, color=_color(name, i), lw=1.0, label=_label(name))
    _positive_log_scale(ax, data)
    floor = error_norm_floor(logs)
    if floor is not None and ax.get_yscale() == "log":
        top = max(float(np.nanmax(np.where(np.isfinite(d), d, np.nan))) for d in data)
        ax.set_ylim(floor, max(top * 1.5, floor * 10))
        ax.text(0.01, 0.02, f"axis floored at {floor:.2g} (½ × smallest d after t = {TRANSIENT_S:g} s)",
                transform=ax.transAxes, fontsize=7, color="0.35")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(r"$d(t)=\|\mathrm{vec}_8(\underline{x}-\underline{x}_c)\|$ [–]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best")
    ax.set_title("Error norm for all controllers")
    fig.tight_layout()
    return save_figure(fig, out_dir, stem)


def fig8_conditioning(logs: Mapping[str, Any], out_dir: str | Path, *, stem: str = "fig8_conditioning") -> list[Path]:
    """Fig. 8: ``cond(M)`` for every log and ``cond(M + D̄)`` for logs with ``diag_cond_MD``."""
    fig, ax = plt.subplots(figsize=(8, 4))
    data = []
    indefinite = []
    plotted = 0
    for i, (name, log) in enumerate(_ordered(logs)):
        if has_array(log, "diag_cond_M"):
            t, c = _series(log, "diag_cond_M")
            data.append(c)
            ax.plot(t, c, color=_color(name, i), lw=1.0, label=f"cond(M), {_label(name)}")
            plotted += 1
        if has_array(log, "diag_cond_MD"):
            t, c = _series(log, "diag_cond_MD")
            bad = md_indefinite(c)
            data.append(np.where(bad, np.nan, c))
            ax.plot(t, np.where(bad, np.nan, c), color=_color(name, i), ls="--", lw=1.2, label=f"cond(M + D̄), {_label(name)}")
            if bad.any():
                indefinite.append((t[bad], _color(name, i), _label(name)))
            plotted += 1
    if not plotted:
        plt.close(fig)
        raise InvalidInputError("no log has diag_cond_M or diag_cond_MD")
    finite = [v for d in data for v in np.ravel(d) if np.isfinite(v) and v > 0]
    for ts, color, label in indefinite:  # no condition number there: a mark at the top of the plot
        ax.plot(ts, np.full(ts.shape, max(finite) if finite else 1.0), "|", color=color, ms=12, mew=1.5,
                label=f"M + D̄ not positive definite, {label}")
    _positive_log_scale(ax, data)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("condition number [–]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best")
    ax.set_title("Condition number of M and M + D̄ (smaller is better)")
    fig.tight_layout()
    return save_figure(fig, out_dir, stem)


def _boxplots(df, metrics: Sequence[str], title: str, out_dir, stem) -> list[Path]:
    if "controller" not in df.columns or any(m not in df.columns for m in metrics):
        raise InvalidInputError(f"metrics DataFrame needs columns controller, {list(metrics)}")
    ctrls = [c for c in CONTROLLER_ORDER if c in set(df["controller"])]
    ctrls += sorted(set(df["controller"]) - set(ctrls))
    if not ctrls:
        raise InvalidInputError("metrics DataFrame is empty")
    fig, axes = plt.subplots(1, len(metrics), figsize=(4 * len(metrics), 4))
    for k, (ax, m) in enumerate(zip(np.atleast_1d(axes), metrics, strict=True)):
        groups = [df.loc[df["controller"] == c, m].to_numpy(dtype=float) for c in ctrls]
        bp = ax.boxplot(groups, patch_artist=True)
        ax.set_xticks(range(1, len(ctrls) + 1), [_label(c) for c in ctrls])
        for i, (patch, c) in enumerate(zip(bp["boxes"], ctrls, strict=True)):
            patch.set_facecolor(_color(c, i))
            patch.set_alpha(0.5)
        ax.set_ylabel(f"{METRIC_LABELS[m]} [{METRIC_UNITS[m]}]")
        ax.set_title(f"({'abc'[k]}) {METRIC_LABELS[m]}")
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, out_dir, stem)


def fig9_error_boxplots(df, out_dir: str | Path, *, stem: str = "fig9_error_boxplots") -> list[Path]:
    """Fig. 9: box plots of total, mean and max discrepancy per controller."""
    return _boxplots(df, ERROR_METRICS, "Error discrepancy", out_dir, stem)


def fig10_control_boxplots(df, out_dir: str | Path, *, stem: str = "fig10_control_boxplots") -> list[Path]:
    """Fig. 10: box plots of control effort, mean and max ‖u‖ per controller."""
    return _boxplots(df, CONTROL_METRICS, "Inner-loop control signal", out_dir, stem)


def added_boxplots(df, out_dir: str | Path, *, stem: str = "added_control_after_transient") -> list[Path]:
    """Addition (not in the paper): box plots of ``max ‖u‖`` and ``∫‖u‖`` after the start-up
    transient (``max_u_late``, ``total_u_late`` of :func:`~dqadmittance.analysis.metrics.added_metrics`)."""
    return _boxplots(df, ("max_u_late", "total_u_late"), "Control signal after the start-up transient (addition)", out_dir, stem)


def all_figures(
    wrench_logs: Mapping[str, Any] | None, metrics_df, out_dir: str | Path
) -> list[Path]:
    """Figs. 5-8 from the wrench-experiment logs (if given) and Figs. 9-10 from the metrics
    DataFrame (if given); returns all written paths."""
    paths: list[Path] = []
    if wrench_logs:
        paths += fig5_wrench(wrench_logs, out_dir)
        paths += fig6_log_coefficients(wrench_logs, out_dir)
        paths += fig7_error_norm(wrench_logs, out_dir)
        paths += fig8_conditioning(wrench_logs, out_dir)
    if metrics_df is not None:
        paths += fig9_error_boxplots(metrics_df, out_dir)
        paths += fig10_control_boxplots(metrics_df, out_dir)
        late = ("max_u_late", "total_u_late")
        if all(m in metrics_df.columns for m in late) and np.isfinite(metrics_df[list(late)].to_numpy(dtype=float)).all():
            paths += added_boxplots(metrics_df, out_dir)
    return paths
