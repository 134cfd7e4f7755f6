"""The table and figure of the direction-wise responses (:mod:`dqadmittance.experiments.directions`)."""

from __future__ import annotations

import math

#: the table's columns: (header, task, metric, format)
COLUMNS = (
    ("hold err [mm]", "step", "hold_err_mm", "{:.2f}"),
    ("rise [s]", "step", "rise_s", "{:.2f}"),
    ("overshoot [%]", "step", "overshoot_pct", "{:.1f}"),
    ("settling 2 % [s]", "step", "settle_s", "{:.2f}"),
    ("steady err [mm]", "step", "steady_err_mm", "{:.3f}"),
    ("step ∫d", "step", "int_d", "{:.2e}"),
    ("push peak dev [mm]", "push", "peak_dev_mm", "{:.2f}"),
    ("push ∫d", "push", "int_d", "{:.2e}"),
)


def _cell(value, fmt, status, metric=""):
    if metric == "hold_err_mm":  # the hold trial's own: shown whatever the step or push did
        return "—" if value is None or math.isnan(value) else fmt.format(value)
    if status != "ok":
        return status
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "not reached" if metric == "rise_s" else "not settled"
    return fmt.format(value)


def directions_table(df) -> str:
    """Markdown: one row per world × direction × controller, the step's and the push's metrics;
    a failed trial's cells name its status."""
    head = "| world | direction (Λ eigenvalue) | controller | " + " | ".join(c[0] for c in COLUMNS) + " |"
    lines = [head, "|" + " --- |" * (3 + len(COLUMNS))]
    for (world, direction), group in df.groupby(["world", "direction"], sort=False):
        for c in group.controller.unique():
            sub = group[group.controller == c]
            cells = []
            for _, task, metric, fmt in COLUMNS:
                r = sub[sub.task == task]
                cells.append("—" if r.empty else _cell(r[metric].iloc[0], fmt, r.status.iloc[0], metric))
            inertia = sub.inertia_kg.iloc[0]
            lines.append(f"| {world} | {direction} ({inertia:.2f} kg) | {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def directions_figure(rows, path) -> None:
    """Step responses y(t) (top) and push deviations |p − p_c| (bottom) per world × direction."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [(w, d) for w in dict.fromkeys(r["world"] for r in rows) for d in ("low", "high")]
    fig, axes = plt.subplots(2, len(keys), figsize=(4 * len(keys), 6), squeeze=False)
    for j, (w, d) in enumerate(keys):
        for r in rows:
            if r["world"] != w or r["direction"] != d or "t" not in r:
                continue
            i = 0 if r["task"] == "step" else 1
            y = r.get("y") if i == 0 else r.get("dev_mm")
            if y is None:
                continue
            axes[i, j].plot(r["t"][: len(y)], y, label=f"{r['controller']} ({r['status']})" if r["status"] != "ok" else r["controller"])
        axes[0, j].set_title(f"{w}, {d}-inertia direction")
        axes[0, j].set_ylabel("step fraction y")
        axes[0, j].set_ylim(-0.5, 2.0)
        axes[1, j].set_ylabel("push: |p - p_c| [mm]")
        axes[1, j].set_xlabel("t [s]")
        axes[0, j].legend(fontsize=7)
        axes[1, j].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
