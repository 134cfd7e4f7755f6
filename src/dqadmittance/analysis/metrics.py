"""Per-trial performance metrics of Section 5.3 (error discrepancy and control signal).

From one trial log (keys ``t``, ``d``, ``tau_cmd`` as in ``docs/INTERFACES.md``):

* error discrepancy ``d(t) = ‖vec8(x − x_c)‖`` (the log's ``d``):
  total ``sqrt(∫ d² dt)``, time mean ``(1/(t_end − t_0)) ∫ d dt``, maximum ``max d``;
* control signal ``u = tau_cmd``: effort ``sqrt(∫ ‖u‖² dt)``, time mean of ``‖u‖``,
  maximum ``max ‖u‖`` (Euclidean norm over the joints, per sample).

Integration rule: the composite trapezoidal rule over the logged sample times
(:func:`scipy.integrate.trapezoid` with ``x=t``), i.e. piecewise-linear interpolation of the
integrand between control steps.  The maximum is over the logged samples.  For the uniform
sampling of a trial (``Ts`` = 5 ms) the time mean equals the arithmetic sample mean up to
``O(Ts/T)`` from the two half-weighted end points.

A log may be a mapping (``log["d"]``) or an object with attributes (``log.d``); an object
with an ``arrays`` mapping is also accepted.

Added metrics (a reviewer's request; NOT in the paper's tables), :func:`added_metrics`:

* ``max_u_late``, ``total_u_late``: ``max ‖u‖`` and ``sqrt(∫ ‖u‖² dt)`` over the samples with
  ``t − t_0 > transient`` (:data:`TRANSIENT_S` = 1 s): the paper's ``max ‖u‖`` is almost always
  the start-up kick at ``t = 0``;
* ``saturated_steps``, ``overspeed_steps``, ``joint_limit_steps``: the trial's event counts
  (``meta["events"]``; older logs: ``meta["saturated_steps"]`` and ``meta["safety"]``);
* ``cond_frac_improved``, ``cond_ratio_median`` (TAC only, else NaN): the fraction of logged
  steps with ``cond(M + D̄) < cond(M)`` (:func:`cond_improved`: a step where M + D̄ is not
  positive definite is *not* improved) and the median over steps of ``cond(M + D̄) / cond(M)``
  (+inf at such a step) (log arrays ``diag_cond_MD``, ``diag_cond_M``);
* ``md_indefinite_steps`` (TAC only, else NaN): the logged steps where M + D̄ was not positive
  definite (``meta["events"]["md_indefinite_steps"]``, else the log's ``diag_md_indefinite``,
  else — a log written before the flag — the steps whose logged ``cond(M + D̄)`` is not a
  condition number ≥ 1: the old formula logged a negative ratio there);
* long-horizon error (the whole-trial ``total_d`` / ``mean_d`` are dominated by the first
  seconds: on the default 75 s campaign most of TPID's and TAC's ∫d² falls in the first 20 s,
  docs/STUDIES.md): ``total_d_after_20s``, ``mean_d_after_20s`` — ``sqrt(∫ d² dt)`` and the time mean of
  ``d`` over the samples with ``t − t_0 > 20 s`` (:data:`LONG_HORIZON_S`; NaN for a trial
  not longer than that) — and ``total_d_last_10s``, ``mean_d_last_10s``, ``max_d_last_10s``
  over the samples with ``t ≥ t_end − 10 s`` (:data:`FINAL_WINDOW_S`; NaN for a trial shorter
  than the window).  Same integration rule as the paper's metrics.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from scipy.integrate import trapezoid

from ..errors import InvalidInputError

__all__ = [
    "METRIC_NAMES",
    "ERROR_METRICS",
    "CONTROL_METRICS",
    "METRIC_LABELS",
    "METRIC_UNITS",
    "TrialMetrics",
    "get_array",
    "has_array",
    "get_meta",
    "require_full_rate",
    "trial_metrics",
    "metrics_frame",
    "ADDED_METRICS",
    "cond_improved",
    "md_indefinite",
    "FINAL_WINDOW_S",
    "LONG_HORIZON_METRICS",
    "LONG_HORIZON_S",
    "TRANSIENT_S",
    "long_horizon_metrics",
    "added_metrics",
    "campaign_metrics",
]

ERROR_METRICS: tuple[str, ...] = ("total_d", "mean_d", "max_d")
CONTROL_METRICS: tuple[str, ...] = ("total_u", "mean_u", "max_u")
METRIC_NAMES: tuple[str, ...] = ERROR_METRICS + CONTROL_METRICS

#: Paper notation of each metric (Tables 1-4).
METRIC_LABELS: dict[str, str] = {
    "total_d": "∫d",
    "mean_d": "μ(d)",
    "max_d": "max(d)",
    "total_u": "∫‖u‖",
    "mean_u": "μ(‖u‖)",
    "max_u": "max(‖u‖)",
}

#: Metrics added beside the paper's (see the module docstring); not in Tables 1-4.
ADDED_METRICS: tuple[str, ...] = (
    "max_u_late",
    "total_u_late",
    "saturated_steps",
    "overspeed_steps",
    "joint_limit_steps",
    "cond_frac_improved",
    "cond_ratio_median",
    "md_indefinite_steps",
    "total_d_after_20s",
    "mean_d_after_20s",
    "total_d_last_10s",
    "mean_d_last_10s",
    "max_d_last_10s",
)
#: Length of the start-up transient left out of ``max_u_late`` / ``total_u_late`` (s).
TRANSIENT_S: float = 1.0
#: The long-horizon error metrics (part of :data:`ADDED_METRICS`; module docstring).
LONG_HORIZON_METRICS: tuple[str, ...] = (
    "total_d_after_20s", "mean_d_after_20s", "total_d_last_10s", "mean_d_last_10s", "max_d_last_10s")
#: ``*_after_20s``: the error over the samples with ``t − t_0 >`` this (s).
LONG_HORIZON_S: float = 20.0
#: ``*_last_10s``: the error over the samples with ``t ≥ t_end −`` this (s).
FINAL_WINDOW_S: float = 10.0

METRIC_LABELS.update(
    {
        "max_u_late": "max(‖u‖), t > 1 s",
        "total_u_late": "∫‖u‖, t > 1 s",
        "saturated_steps": "saturated steps",
        "overspeed_steps": "speed-limit steps",
        "joint_limit_steps": "joint-limit steps",
        "cond_frac_improved": "frac. cond(M+D̄) < cond(M)",
        "cond_ratio_median": "median cond(M+D̄)/cond(M)",
        "md_indefinite_steps": "steps M+D̄ not pos. def.",
        "total_d_after_20s": "∫d, t > 20 s",
        "mean_d_after_20s": "μ(d), t > 20 s",
        "total_d_last_10s": "∫d, last 10 s",
        "mean_d_last_10s": "μ(d), last 10 s",
        "max_d_last_10s": "max(d), last 10 s",
    }
)

#: Units.  ``d`` is the norm of a vec8 difference, which mixes the dimensionless rotation
#: part with the dual part (metres/2): we label it "–".  ``u`` is a joint torque (N·m).
METRIC_UNITS: dict[str, str] = {
    "total_d": "√s",
    "mean_d": "–",
    "max_d": "–",
    "total_u": "N·m·√s",
    "mean_u": "N·m",
    "max_u": "N·m",
    "max_u_late": "N·m",
    "total_u_late": "N·m·√s",
    "saturated_steps": "steps",
    "overspeed_steps": "steps",
    "joint_limit_steps": "steps",
    "cond_frac_improved": "–",
    "cond_ratio_median": "–",
    "md_indefinite_steps": "steps",
    "total_d_after_20s": "√s",
    "mean_d_after_20s": "–",
    "total_d_last_10s": "√s",
    "mean_d_last_10s": "–",
    "max_d_last_10s": "–",
}


def md_indefinite(cond_md: np.ndarray) -> np.ndarray:
    """Per step: M + D̄ was not positive definite, read from the logged ``cond(M + D̄)``.  A
    condition number is ≥ 1 (max/min of positive eigenvalues); the core logs +inf where M + D̄
    is indefinite or singular (and flags it, ``diag_md_indefinite``); a log written before the
    flag has max/min of the eigenvalues ``σᵢ + âᵢ`` there — negative, NaN or below 1.  So:
    +inf, NaN or < 1."""
    c = np.asarray(cond_md, dtype=float)
    return ~((c >= 1.0) & (c < np.inf))


def cond_improved(cond_md: np.ndarray, cond_m: np.ndarray) -> np.ndarray:
    """Per step: ``cond(M + D̄) < cond(M)`` with ``M + D̄`` positive definite
    (:func:`md_indefinite` false) — an indefinite or singular M + D̄ is a violation, never an
    improvement (the negative ratio logged before the flag passed a plain ``<``)."""
    cmd = np.asarray(cond_md, dtype=float)
    return (cmd < np.asarray(cond_m, dtype=float)) & ~md_indefinite(cmd)


def get_array(log: Any, key: str) -> np.ndarray:
    """Return ``log[key]`` (mapping), ``log.key`` (attribute) or ``log.arrays[key]`` as float array.

    Raises:
        InvalidInputError: the key is absent.
    """
    value = None
    if isinstance(log, Mapping):
        value = log.get(key)
    else:
        try:
            value = getattr(log, key, None)
        except Exception:  # a __getattr__ that raises something other than AttributeError
            value = None
        if value is None:
            arrays = getattr(log, "arrays", None)
            if isinstance(arrays, Mapping):
                value = arrays.get(key)
        if value is None and hasattr(log, "__getitem__") and not isinstance(log, (str, bytes)):
            try:
                value = log[key]
            except (KeyError, IndexError, TypeError, ValueError):
                value = None
    if value is None:
        raise InvalidInputError(f"trial log has no array {key!r} (log type {type(log).__name__})")
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"trial log array {key!r} is not numeric: {exc}") from exc


def has_array(log: Any, key: str) -> bool:
    """Whether :func:`get_array` would find ``key``."""
    try:
        get_array(log, key)
    except InvalidInputError:
        return False
    return True


def require_full_rate(log: Any, what: str = "metrics") -> None:
    """Refuse a decimated stored log (``log.storage["every"] > 1``: a compact log of the
    results store, :meth:`dqadmittance.sim.trial.TrialLog.save`): integrals and maxima over
    it are not the trial's.  The metrics of a stored trial are in its record, computed in the
    worker from the full-rate float64 log before it was stored.

    Raises:
        InvalidInputError: the log keeps only every k-th step (k > 1).
    """
    storage = None if isinstance(log, Mapping) else getattr(log, "storage", None)
    every = storage.get("every", 1) if isinstance(storage, Mapping) else 1
    if every != 1:
        raise InvalidInputError(
            f"this stored log keeps every {every}-th control step only (a compact log): its {what} would not be the "
            "trial's; read them from the trial's record (computed from the full-rate log), or store full logs "
            "(output.logs = 'full')"
        )


def get_meta(log: Any) -> dict:
    """The log's ``meta`` dict (``log["meta"]`` or ``log.meta``), ``{}`` if it has none."""
    meta = log.get("meta") if isinstance(log, Mapping) else getattr(log, "meta", None)
    return dict(meta) if isinstance(meta, Mapping) else {}


@dataclass(frozen=True)
class TrialMetrics:
    """The six metrics of one trial (see the module docstring for definitions and units)."""

    total_d: float
    mean_d: float
    max_d: float
    total_u: float
    mean_u: float
    max_u: float

    def as_dict(self) -> dict[str, float]:
        """``{metric name: value}`` in :data:`METRIC_NAMES` order."""
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}


def _check_time(t: np.ndarray) -> np.ndarray:
    if t.ndim != 1:
        raise InvalidInputError(f"t must be one-dimensional (T,), got shape {t.shape}")
    if t.size < 2:
        raise InvalidInputError(f"a trial needs at least 2 samples to integrate, got {t.size}")
    if not np.all(np.isfinite(t)):
        raise InvalidInputError("t contains non-finite values")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InvalidInputError("t must be strictly increasing")
    return t


def trial_metrics(log: Any) -> TrialMetrics:
    """Compute :class:`TrialMetrics` from one trial log (mapping or object with attributes).

    Uses ``t (T,)``, ``d (T,)`` and ``tau_cmd (T, n)`` (``(T,)`` is read as n = 1).

    Raises:
        InvalidInputError: a key is missing, shapes disagree, fewer than 2 samples, ``t`` not
            strictly increasing, or any value is NaN/inf.
    """
    require_full_rate(log)
    t = _check_time(get_array(log, "t"))
    d = get_array(log, "d")
    u = get_array(log, "tau_cmd")
    T = t.size
    if d.shape != (T,):
        raise InvalidInputError(f"d must have shape ({T},) like t, got {d.shape}")
    if u.ndim == 1:
        u = u[:, None]
    if u.ndim != 2 or u.shape[0] != T or u.shape[1] == 0:
        raise InvalidInputError(f"tau_cmd must have shape ({T}, n), got {u.shape}")
    if not np.all(np.isfinite(d)):
        raise InvalidInputError("d contains non-finite values (diverged trial?)")
    if not np.all(np.isfinite(u)):
        raise InvalidInputError("tau_cmd contains non-finite values (diverged trial?)")
    if np.any(d < 0):
        raise InvalidInputError("d is a norm and must be non-negative")
    duration = float(t[-1] - t[0])
    unorm = np.linalg.norm(u, axis=1)
    return TrialMetrics(
        total_d=float(np.sqrt(trapezoid(d * d, t))),
        mean_d=float(trapezoid(d, t) / duration),
        max_d=float(np.max(d)),
        total_u=float(np.sqrt(trapezoid(unorm * unorm, t))),
        mean_u=float(trapezoid(unorm, t) / duration),
        max_u=float(np.max(unorm)),
    )


def _event_counts(meta: Mapping) -> dict[str, float]:
    events = meta.get("events")
    safety = meta.get("safety") if isinstance(meta.get("safety"), Mapping) else {}
    out = {}
    for name, fallback in (
        ("saturated_steps", meta.get("saturated_steps", safety.get("saturated_steps"))),
        ("overspeed_steps", safety.get("overspeed_steps", meta.get("overspeed_steps"))),
        ("joint_limit_steps", safety.get("limit_steps", meta.get("joint_limit_steps"))),
    ):
        v = events.get(name) if isinstance(events, Mapping) and name in events else fallback
        try:
            out[name] = float(v) if v is not None else float("nan")
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"trial meta: event count {name} = {v!r} is not a number") from exc
    return out


def added_metrics(log: Any, *, transient: float = TRANSIENT_S) -> dict[str, float]:
    """The added metrics of one trial (:data:`ADDED_METRICS`; module docstring).

    Args:
        log: a trial log (``t``, ``tau_cmd``, optionally ``diag_cond_M`` / ``diag_cond_MD``
            and ``meta``).
        transient: seconds after ``t[0]`` left out of ``max_u_late`` / ``total_u_late``.

    Returns:
        ``{name: value}``; NaN where the log lacks the data (an event count missing from the
        meta, or the conditioning arrays of a controller other than TAC) or the trial is too
        short for a window (:func:`long_horizon_metrics`).

    Raises:
        InvalidInputError: bad arrays (as :func:`trial_metrics`), ``transient`` not finite and
            >= 0, or a ``cond(M)`` that is not finite and >= 1 (``cond(M + D̄)`` may be +inf:
            M + D̄ not positive definite, counted in ``md_indefinite_steps``).  A trial with
            fewer than 2 samples after the transient gets NaN for ``max_u_late`` /
            ``total_u_late``.
    """
    try:
        transient = float(transient)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"transient must be a number of seconds, got {transient!r}") from exc
    if not (np.isfinite(transient) and transient >= 0):
        raise InvalidInputError(f"transient must be finite and >= 0, got {transient!r}")
    require_full_rate(log)
    t = _check_time(get_array(log, "t"))
    u = get_array(log, "tau_cmd")
    if u.ndim == 1:
        u = u[:, None]
    if u.ndim != 2 or u.shape[0] != t.size:
        raise InvalidInputError(f"tau_cmd must have shape ({t.size}, n), got {u.shape}")
    late = (t - t[0]) > transient
    nan = float("nan")
    if int(late.sum()) >= 2:
        ul = np.linalg.norm(u[late], axis=1)
        if not np.all(np.isfinite(ul)):
            raise InvalidInputError("tau_cmd contains non-finite values (diverged trial?)")
        max_late, total_late = float(np.max(ul)), float(np.sqrt(trapezoid(ul * ul, t[late])))
    else:  # a trial no longer than the transient has no post-transient control signal
        max_late = total_late = nan
    meta = get_meta(log)
    out = {
        "max_u_late": max_late,
        "total_u_late": total_late,
        **_event_counts(meta),
        "cond_frac_improved": float("nan"),
        "cond_ratio_median": float("nan"),
        "md_indefinite_steps": float("nan"),
    }
    if has_array(log, "diag_cond_MD") and has_array(log, "diag_cond_M"):
        cmd = get_array(log, "diag_cond_MD").reshape(-1)
        cm = get_array(log, "diag_cond_M").reshape(-1)
        if cmd.shape != (t.size,) or cm.shape != (t.size,):
            raise InvalidInputError(f"diag_cond_MD / diag_cond_M must have shape ({t.size},), got {cmd.shape} / {cm.shape}")
        if not (np.all(np.isfinite(cm)) and np.all(cm >= 1)):
            raise InvalidInputError("cond(M) must be finite and >= 1")
        indefinite = md_indefinite(cmd)
        out["cond_frac_improved"] = float(np.mean(cond_improved(cmd, cm)))
        out["cond_ratio_median"] = float(np.median(np.where(indefinite, np.inf, cmd) / cm))
        events = meta.get("events")
        if isinstance(events, Mapping) and "md_indefinite_steps" in events:
            out["md_indefinite_steps"] = float(events["md_indefinite_steps"])
        elif has_array(log, "diag_md_indefinite"):
            out["md_indefinite_steps"] = float(np.count_nonzero(get_array(log, "diag_md_indefinite")))
        else:
            out["md_indefinite_steps"] = float(np.count_nonzero(indefinite))
    if has_array(log, "d"):
        out.update(long_horizon_metrics(log))
    else:  # a log without the error signal: no long-horizon error
        out.update({k: nan for k in LONG_HORIZON_METRICS})
    return out


def _window_error(t: np.ndarray, d: np.ndarray) -> tuple[float, float, float]:
    """``(sqrt(∫ d² dt), time mean of d, max d)`` over the samples given (NaN with < 2)."""
    nan = float("nan")
    if t.size < 2:
        return nan, nan, nan
    return float(np.sqrt(trapezoid(d * d, t))), float(trapezoid(d, t) / (t[-1] - t[0])), float(np.max(d))


def long_horizon_metrics(
    log: Any, *, after: float = LONG_HORIZON_S, window: float = FINAL_WINDOW_S
) -> dict[str, float]:
    """The long-horizon error of one trial (:data:`LONG_HORIZON_METRICS`; module docstring):
    ``total_d_after_20s``, ``mean_d_after_20s`` over ``t − t_0 > after``; ``total_d_last_10s``,
    ``mean_d_last_10s``, ``max_d_last_10s`` over ``t ≥ t_end − window``.  NaN where the trial
    is too short (fewer than 2 samples after ``after``; shorter than ``window``).  The names
    keep the default 20 s / 10 s; other values are for exploration only.

    Raises:
        InvalidInputError: bad ``t`` / ``d`` (as :func:`trial_metrics`).
    """
    require_full_rate(log)
    t = _check_time(get_array(log, "t"))
    d = get_array(log, "d")
    if d.shape != t.shape:
        raise InvalidInputError(f"d must have shape ({t.size},) like t, got {d.shape}")
    if not np.all(np.isfinite(d)):
        raise InvalidInputError("d contains non-finite values (diverged trial?)")
    late = (t - t[0]) > after
    total_after, mean_after, _ = _window_error(t[late], d[late])
    nan = float("nan")
    if t[-1] - t[0] >= window - 1e-9:
        last = t >= t[-1] - window - 1e-9  # (the 1e-9: a window start that falls on a sample time)
        total_last, mean_last, max_last = _window_error(t[last], d[last])
    else:  # a trial shorter than the window has no "last 10 s"
        total_last = mean_last = max_last = nan
    return {"total_d_after_20s": total_after, "mean_d_after_20s": mean_after, "total_d_last_10s": total_last,
            "mean_d_last_10s": mean_last, "max_d_last_10s": max_last}


def campaign_metrics(log: Any, *, transient: float = TRANSIENT_S) -> dict[str, float]:
    """The paper's six metrics and the added ones of one trial, as one dict."""
    return {**trial_metrics(log).as_dict(), **added_metrics(log, transient=transient)}


def metrics_frame(entries: Iterable[tuple[str, int, Any]]):
    """A tidy DataFrame, one row per trial, for :mod:`dqadmittance.analysis.tables`.

    Args:
        entries: ``(controller, pair, log)`` triples; ``controller`` in {"tidfl","tpid","tac"},
            ``pair`` the index of the initial/desired pose pair (the same for all controllers).

    Returns:
        DataFrame with columns ``controller, pair, status, duration`` and :data:`METRIC_NAMES`
        (``status`` from ``meta["status"]`` if present, else ``"ok"``).
    """
    import pandas as pd

    rows = []
    for controller, pair, log in entries:
        m = trial_metrics(log)
        t = get_array(log, "t")
        rows.append(
            {
                "controller": str(controller).lower(),
                "pair": int(pair),
                "status": str(get_meta(log).get("status", "ok")),
                "duration": float(t[-1] - t[0]),
                **m.as_dict(),
            }
        )
    cols = ["controller", "pair", "status", "duration", *METRIC_NAMES]
    return pd.DataFrame(rows, columns=cols)

