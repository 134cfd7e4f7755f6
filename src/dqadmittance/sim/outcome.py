"""What happened in a trial, beside its status: the stated limits it kept or violated.

A trial's ``meta["status"]`` says how it ended (``"ok"``: it ran to its end; ``"diverged"``,
``"safety_stop"``, ``"sensor_fault"``: it stopped); the campaign counts failures from it. A trial
that ran to its end may still have done what a real arm would not let it do: held a joint torque
at its limit for much of the time, driven a joint into its range's margin or past its speed limit.
The real arms stop there — libfranka ends a motion with a reflex error
(``tau_j_range_violation``, ``joint_position_limits_violation``, ``joint_velocity_violation``;
the Panda/FR3), KUKA's controllers stop the arm on their axis-range and axis-speed monitoring
(the LWR4+ behind FRI, the iiwa's Sunrise safety) — while the testbed clips the torque, counts the
periods and goes on (its speed reflex, ``TestbedConfig.speed_reflex``, is the one stop it can
make, off by default). This module turns those counts into a verdict:

* ``limits``: each stated limit the trial exceeded, as ``"value > limit"`` text:
  ``saturation_share`` (the share of control periods with a joint torque clipped to τ_max,
  against ``TestbedConfig.limit_saturation_share``, default 0.05), ``joint_limit_steps`` (periods
  with a joint within the limit margin of its range, ``limit_joint_limit_steps``, default 0) and
  ``overspeed_steps`` (periods with a joint beyond its speed limit, ``limit_overspeed_steps``,
  default 0); empty when every limit was kept. A contact trial (the contact experiment) adds
  ``contact_bounces`` (contact-off intervals after the first touch, ``limit_contact_bounces``,
  default 0) and ``contact_lost`` (never reached, or off the surface at the end).
* ``outcome``: ``"ok"`` (ran to its end, every limit kept), ``"limits_violated"`` (ran to its
  end, some limit exceeded), or the status of a trial that stopped (``"diverged"``, ...: the
  stop says what happened; its ``limits`` are judged on the steps it ran).

The status is unchanged: the failure counts keep their meaning, the outcome is a label beside it.
"""

from __future__ import annotations

from typing import Any

#: the judged limits: name → (the TestbedConfig key of its limit, what it counts)
LIMITS = {
    "saturation_share": ("limit_saturation_share", "share of control periods with a joint torque clipped to tau_max"),
    "joint_limit_steps": ("limit_joint_limit_steps", "control periods with a joint within the limit margin of its range"),
    "overspeed_steps": ("limit_overspeed_steps", "control periods with a joint beyond its speed limit"),
}
OUTCOMES = ("ok", "limits_violated")


def _measured(meta: dict) -> dict[str, float]:
    events = meta.get("events", {})
    steps = max(1, int(meta.get("steps", 0)))
    return {
        "saturation_share": int(meta.get("saturated_steps", events.get("saturated_steps", 0))) / steps,
        "joint_limit_steps": int(events.get("joint_limit_steps", 0)),
        "overspeed_steps": int(events.get("overspeed_steps", 0)),
    }


def _text(value: float, limit: float, share: bool) -> str:
    return f"{value:.3g} > {limit:g}" if share else f"{int(value)} > {int(limit)}"


def judge(meta: dict, cfg: Any) -> dict[str, Any]:
    """``{"outcome": ..., "limits": {name: "value > limit"}}`` of a trial's ``meta`` (its status,
    steps and events) against the limits of the testbed ``cfg`` (a :class:`~.testbed.TestbedConfig`)."""
    measured = _measured(meta)
    limits = {}
    for name, (key, _) in LIMITS.items():
        limit = getattr(cfg, key)
        if measured[name] > limit:
            limits[name] = _text(measured[name], limit, name == "saturation_share")
    status = meta.get("status", "ok")
    outcome = status if status != "ok" else ("limits_violated" if limits else "ok")
    return {"outcome": outcome, "limits": limits}


def judge_contact(verdict: dict, contact: dict, cfg: Any, status: str = "ok") -> dict[str, Any]:
    """``verdict`` (of :func:`judge`) with a contact trial's limits added: ``contact_bounces``
    (contact-off intervals after the first touch, :func:`dqadmittance.analysis.contact.contact_metrics`'
    ``bounces``, against ``TestbedConfig.limit_contact_bounces``, default 0) and ``contact_lost``
    (no touch at all, or off the surface at the trial's end: ``"lost at the end"`` / ``"never
    reached"``; no tolerance)."""
    limits = dict(verdict.get("limits") or {})
    bounces = int(contact.get("bounces", 0))
    if bounces > cfg.limit_contact_bounces:
        limits["contact_bounces"] = f"{bounces} > {cfg.limit_contact_bounces}"
    if not contact.get("reached_contact", 0.0):
        limits["contact_lost"] = "never reached"
    elif contact.get("lost_contact_at_end", 0.0):
        limits["contact_lost"] = "lost at the end"
    outcome = status if status != "ok" else ("limits_violated" if limits else "ok")
    return {"outcome": outcome, "limits": limits}


__all__ = ["LIMITS", "OUTCOMES", "judge", "judge_contact"]
