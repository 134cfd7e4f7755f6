"""Safety layer between the controller and the plant: torque saturation and state monitoring.

* :meth:`Safety.filter` clips the command to ±τ_max (the LWR4+ limits) and counts the steps in
  which any joint was clipped (and how often each joint was).
* :meth:`Safety.check` watches the true joint state after each period: it counts steps at a
  joint limit and steps over the published speed limits (the real robot would stop there; the
  simulation goes on and records it) and stops the trial with
  :class:`~dqadmittance.errors.DivergenceError` on a non-finite state or a speed beyond
  ``speed_bound_factor × q̇_max`` — far beyond what a working controller reaches, so it detects
  divergence rather than enforcing the speed limit. With ``speed_reflex`` on, a speed beyond
  ``q̇_max`` itself stops the trial with :class:`~dqadmittance.errors.SafetyStopError`
  (status ``"safety_stop"``), as the real arm's joint-speed monitoring does.

:class:`SensorGuard` sits between the sensors and the controller: it injects the scheduled
:class:`SensorFault` s of a trial into each reading, checks every encoder and F/T channel for
plausibility (bounds derived from the robot's limits, the sensor's range and Ts; see
:mod:`dqadmittance.sim.testbed`), replaces an implausible channel by its last good value for a
bounded number of periods, and stops the trial with
:class:`~dqadmittance.errors.SensorFaultError` (status ``"sensor_fault"``) beyond that. The
injection and the checks are one call per step of the C++ core (``SensorGuard`` of
``cpp/include/dqadmittance/safety.hpp``, as is the monitor of :meth:`Safety.check`), the same
in both trial loops.

Faults corrupt the reading as delivered to the controller (after the F/T sensor's own
low-pass): ``ft_spike`` and ``ft_bias_step`` add ``magnitude`` [N or N m] to one channel (or all),
``ft_dropout`` makes the reading NaN (a lost sample), ``encoder_glitch`` adds ``magnitude``
[rad] to one joint's reading (or all), ``encoder_freeze`` holds the reading at its value at the
fault's start. What the checks can and cannot see (tested in ``tests/faults``): a spike or a
glitch beyond the bounds, and a dropout, are held (and a long one ends the trial); a bias
step or a spike within the bounds is a plausible force and is passed on — the admittance
responds to it as to a real one; a frozen encoder is plausible reading by reading and is not
detected while frozen — the jump back to the true angle when it thaws is (held, then
``"sensor_fault"`` if the joint moved further than it could in the hold time). On a robot such
readings cannot be told from real ones; in the bench they are injected (``TrialSpec.sensor_faults``,
``campaign.sensor_faults``), so such a trial is labelled ``fault_injected`` and never counted as
a controller's outcome (:mod:`dqadmittance.analysis.claims`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._core import testbed as _core
from ..compiled import testbed as _kernel  # saturate (the control step's; moves with it)
from ..validation import positive_number
from ..errors import DivergenceError, InvalidInputError, SafetyStopError, SensorFaultError

DEFAULT_SPEED_BOUND_FACTOR = 5.0
LIMIT_MARGIN = 1e-3  # [rad]: "at a joint limit" means within this of it


class Safety:
    """Torque saturation and joint-limit / speed monitoring.

    Args:
        tau_max: torque limits [N m], shape (n,).
        q_min, q_max: joint limits [rad], shape (n,).
        qd_max: published speed limits [rad/s], shape (n,).
        speed_bound_factor: divergence bound as a multiple of ``qd_max`` (default 5).
        speed_reflex: stop (:class:`~dqadmittance.errors.SafetyStopError`) at a speed beyond
            ``qd_max`` (default False: count it and go on).

    Attributes (counters since :meth:`reset`): saturated_steps, saturated_per_joint (n,),
    limit_steps, overspeed_steps, max_speed_ratio (max |q̇|/q̇_max seen).
    """

    def __init__(self, tau_max, q_min, q_max, qd_max, speed_bound_factor: float = DEFAULT_SPEED_BOUND_FACTOR,
                 speed_reflex: bool = False):
        self.tau_max = np.asarray(tau_max, dtype=float).copy()
        n = self.tau_max.shape[0]
        self.q_min = np.asarray(q_min, dtype=float).copy()
        self.q_max = np.asarray(q_max, dtype=float).copy()
        self.qd_max = np.asarray(qd_max, dtype=float).copy()
        for name, v in (("tau_max", self.tau_max), ("qd_max", self.qd_max)):
            if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise InvalidInputError(f"{name} must be {n} positive finite numbers, got {v}")
        if self.q_min.shape != (n,) or self.q_max.shape != (n,) or np.any(self.q_min >= self.q_max):
            raise InvalidInputError(f"q_min < q_max required, shape ({n},), got {self.q_min}, {self.q_max}")
        f = positive_number(speed_bound_factor, "speed_bound_factor")
        self.n = n
        self.speed_bound_factor = f
        self.speed_bound = f * self.qd_max
        if not isinstance(speed_reflex, (bool, np.bool_)):
            raise InvalidInputError(f"speed_reflex must be True or False, got {speed_reflex!r}")
        self.speed_reflex = bool(speed_reflex)
        # the state monitor and its counters (C++: JointMonitor of dqadmittance/safety.hpp)
        self._monitor = _core.JointMonitor(self.q_min, self.q_max, self.qd_max, f, self.speed_reflex, LIMIT_MARGIN)
        self.reset()

    @classmethod
    def for_robot(cls, robot, speed_bound_factor: float = DEFAULT_SPEED_BOUND_FACTOR, speed_reflex: bool = False) -> "Safety":
        """From a :class:`~dqadmittance.model.RobotModel`'s limits."""
        return cls(robot.tau_max, robot.q_min, robot.q_max, robot.qd_max, speed_bound_factor, speed_reflex)

    def reset(self) -> None:
        self.saturated_steps = 0
        self.saturated_per_joint = np.zeros(self.n, dtype=np.int64)
        self._monitor.reset()
        self.last_saturated = False

    @property
    def limit_steps(self) -> int:
        """Checked states with a joint within LIMIT_MARGIN of a limit."""
        return self._monitor.limit_steps

    @property
    def overspeed_steps(self) -> int:
        """Checked states with some |q̇ᵢ| > q̇_max,i."""
        return self._monitor.overspeed_steps

    @property
    def max_speed_ratio(self) -> float:
        """max |q̇ᵢ|/q̇_max,i over the checked finite states."""
        return self._monitor.max_speed_ratio

    def filter(self, tau, step: int = -1) -> np.ndarray:
        """The torque actually sent: ``tau`` clipped to ±τ_max (a new array).

        Raises:
            DivergenceError: if ``tau`` is not finite (the controller's state has diverged).
        """
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n,):
            raise InvalidInputError(f"tau must have shape ({self.n},), got {tau.shape}")
        out, clipped, finite = _kernel.saturate(tau, self.tau_max, self.saturated_per_joint)
        if not finite:
            raise DivergenceError(f"non-finite torque command {tau}", step)
        self.record_saturation(clipped)
        return out

    def record_saturation(self, clipped: bool) -> None:
        """Count a step whose command was (or was not) clipped; the per-joint counts are kept
        by the clipping itself (:func:`dqadmittance.compiled.testbed.saturate`)."""
        self.last_saturated = clipped
        if clipped:
            self.saturated_steps += 1

    def check(self, q, dq, step: int = -1) -> None:
        """Monitor the (true) state; raise :class:`DivergenceError` if it is non-finite or too fast."""
        q = np.ascontiguousarray(q, dtype=float)
        dq = np.ascontiguousarray(dq, dtype=float)
        if q.shape != (self.n,) or dq.shape != (self.n,):
            raise InvalidInputError(f"q and dq must have shape ({self.n},), got {q.shape} and {dq.shape}")
        code = self._monitor.check(q, dq)  # counts over-speed and joint-limit steps, max ratio
        if not code:
            return
        if code == _core.MONITOR_NON_FINITE:
            raise DivergenceError("non-finite joint state", step)
        j = self._monitor.joint
        if code == _core.MONITOR_SPEED_BOUND:
            raise DivergenceError(
                f"joint {j + 1} speed {dq[j]:.3g} rad/s beyond the bound {self.speed_bound[j]:.3g} rad/s "
                f"({self.speed_bound_factor:g} x the limit)",
                step,
            )
        raise SafetyStopError(  # MONITOR_SPEED_REFLEX
            f"speed reflex: joint {j + 1} speed {dq[j]:.3g} rad/s beyond its limit {self.qd_max[j]:.3g} rad/s",
            step,
        )

    def summary(self) -> dict:
        """JSON-able counters."""
        return {
            "saturated_steps": int(self.saturated_steps),
            "saturated_per_joint": [int(v) for v in self.saturated_per_joint],
            "limit_steps": int(self.limit_steps),
            "overspeed_steps": int(self.overspeed_steps),
            "max_speed_ratio": float(self.max_speed_ratio),
            "speed_bound_factor": self.speed_bound_factor,
            "speed_reflex": self.speed_reflex,
        }

    def events(self) -> dict:
        """The counts of ``log.meta["events"]`` kept here (the sensor events are the guard's)."""
        return {
            "saturated_steps": int(self.saturated_steps),
            "overspeed_steps": int(self.overspeed_steps),
            "joint_limit_steps": int(self.limit_steps),
        }


# -- sensor faults and the plausibility guard -----------------------------------------------

FT_FAULTS = ("ft_spike", "ft_dropout", "ft_bias_step")
ENCODER_FAULTS = ("encoder_glitch", "encoder_freeze")
FAULT_KINDS = FT_FAULTS + ENCODER_FAULTS
_KIND_CODE = {
    "ft_spike": _core.FAULT_FT_SPIKE,
    "ft_dropout": _core.FAULT_FT_DROPOUT,
    "ft_bias_step": _core.FAULT_FT_BIAS_STEP,
    "encoder_glitch": _core.FAULT_ENCODER_GLITCH,
    "encoder_freeze": _core.FAULT_ENCODER_FREEZE,
}
FT_CHANNELS = ("fx", "fy", "fz", "mx", "my", "mz")
N_JOINTS = 7
_WHY = {_core.WHY_NONFINITE: "non-finite", _core.WHY_RANGE: "out of range", _core.WHY_JUMP: "jump"}


def _finite_float(value: Any, name: str) -> float:
    if isinstance(value, bool):
        raise InvalidInputError(f"{name} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InvalidInputError(f"{name} must be finite, got {value!r}")
    return v


@dataclass(frozen=True)
class SensorFault:
    """One scheduled sensor fault of a trial (``TrialSpec.sensor_faults``); JSON-able.

    Attributes:
        kind: ``"ft_spike" | "ft_dropout" | "ft_bias_step" | "encoder_glitch" | "encoder_freeze"``
            (see the module docstring).
        time: start [s] (≥ 0); from the first reading at ``t ≥ time``.
        duration: [s] (> 0; the readings with ``time ≤ t < time + duration``), or ``None``: to
            the end of the trial. One reading: ``duration = Ts``.
        channel: F/T channel 0–5 (fx, fy, fz, mx, my, mz) or joint index 0–6, or ``None``: all.
        magnitude: added value [N, N m or rad] for spikes, bias steps and glitches; must be 0
            for ``ft_dropout`` and ``encoder_freeze``.
    """

    kind: str
    time: float
    duration: float | None = None
    channel: int | None = None
    magnitude: float = 0.0

    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if self.kind not in FAULT_KINDS:
            raise InvalidInputError(f"sensor fault kind must be one of {FAULT_KINDS}, got {self.kind!r}")
        t = _finite_float(self.time, "sensor fault time")
        if t < 0:
            raise InvalidInputError(f"sensor fault time must be >= 0 s, got {self.time!r}")
        put("time", t)
        if self.duration is not None:
            d = _finite_float(self.duration, "sensor fault duration")
            if d <= 0:
                raise InvalidInputError(f"sensor fault duration must be > 0 s (or None: to the end), got {self.duration!r}")
            put("duration", d)
        size = 6 if self.kind in FT_FAULTS else N_JOINTS
        if self.channel is not None:
            ch = self.channel
            if isinstance(ch, bool) or not isinstance(ch, (int, np.integer)) or not 0 <= ch < size:
                what = "F/T channel 0-5 (fx, fy, fz, mx, my, mz)" if size == 6 else "joint index 0-6"
                raise InvalidInputError(f"channel of a {self.kind} fault must be a {what} or None (all), got {ch!r}")
            put("channel", int(ch))
        m = _finite_float(self.magnitude, "sensor fault magnitude")
        if self.kind in ("ft_dropout", "encoder_freeze") and m != 0.0:
            raise InvalidInputError(f"a {self.kind} fault has no magnitude (must be 0), got {self.magnitude!r}")
        put("magnitude", m)

    def window(self, Ts: float) -> tuple[int, int]:
        """The steps ``[k_start, k_end)`` it affects (``k_end`` huge for ``duration=None``)."""
        k0 = first_step_at(self.time, Ts)
        k1 = 2**62 if self.duration is None else first_step_at(self.time + self.duration, Ts)
        return k0, k1

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def first_step_at(t: float, Ts: float) -> int:
    """The first step k ≥ 0 with ``k Ts ≥ t − 1e-9``."""
    k = max(int(math.floor(t / Ts)) - 2, 0)
    while k * Ts < t - 1e-9:
        k += 1
    return k


def as_sensor_faults(value: Any) -> tuple[SensorFault, ...]:
    """A validated tuple of :class:`SensorFault` from faults or their dicts."""
    if value is None:
        return ()
    if isinstance(value, (SensorFault, dict, str)) or not hasattr(value, "__iter__"):
        raise InvalidInputError(f"sensor_faults must be a list of SensorFault (or dicts), got {value!r}")
    out = []
    for item in value:
        if isinstance(item, SensorFault):
            out.append(item)
        elif isinstance(item, dict):
            try:
                out.append(SensorFault(**item))
            except TypeError as err:
                raise InvalidInputError(f"bad sensor fault {item!r}: {err}") from None
        else:
            raise InvalidInputError(f"sensor_faults entries must be SensorFault or dicts, got {item!r}")
    return tuple(out)


class SensorGuard:
    """Fault injection and plausibility checks of the encoder and F/T readings (module docstring).

    Args:
        robot: a :class:`~dqadmittance.model.RobotModel` (joint range, q̇_max).
        Ts: control period [s].
        config: the :class:`~dqadmittance.sim.testbed.TestbedConfig` (thresholds, noise levels,
            F/T filter).
        faults: the scheduled :class:`SensorFault` s.
        speed_bound_factor: the trial's divergence bound (``encoder_jump_factor`` must exceed it).

    Attributes:
        hold_max: readings a channel may be held for (``floor(sensor_hold_time / Ts)``).
        events: held readings so far (one per sensor and reading with a held channel);
        encoder_held, ft_held: the same per sensor; first_events: up to 20
        ``{"step", "sensor", "channel", "value", "why"}``.
    """

    MAX_LISTED = 20

    def __init__(self, robot, Ts: float, config, faults=(), speed_bound_factor: float = DEFAULT_SPEED_BOUND_FACTOR):
        n = robot.n
        self.n, self.Ts, self.config = n, float(Ts), config
        self.faults = as_sensor_faults(faults)
        if config.sensor_checks and config.encoder_jump_factor <= speed_bound_factor:
            raise InvalidInputError(
                f"encoder_jump_factor ({config.encoder_jump_factor:g}) must exceed speed_bound_factor "
                f"({speed_bound_factor:g}): a joint the divergence check lets run would read as a sensor fault"
            )
        inf = np.inf
        self._lim = np.empty((4, n + 6))  # per channel: lower, upper, change per period, margin
        self.lim_q, self.lim_w = self._lim[:, :n], self._lim[:, n:]  # views
        if config.sensor_checks:
            margin = float(config.encoder_range_margin)
            self.lim_q[0] = np.asarray(robot.q_min, dtype=float) - margin
            self.lim_q[1] = np.asarray(robot.q_max, dtype=float) + margin
            self.lim_q[2] = config.encoder_jump_factor * np.asarray(robot.qd_max, dtype=float) * Ts
            self.lim_q[3] = config.encoder_resolution + 10.0 * config.encoder_noise
            rng = np.asarray(config.ft_range, dtype=float)
            self.lim_w[0], self.lim_w[1] = -rng, rng
            if config.ft_rate_limit == "auto":
                if config.ft_filter_hz > 0:
                    a = math.exp(-2.0 * math.pi * config.ft_filter_hz * Ts)
                    self.lim_w[2] = (1.0 - a) * 2.0 * rng
                else:
                    self.lim_w[2] = inf  # no filter: any in-range value may follow any other
            else:
                self.lim_w[2] = np.asarray(config.ft_rate_limit, dtype=float) * Ts
            std = np.array([config.ft_force_noise] * 3 + [config.ft_torque_noise] * 3)
            self.lim_w[3] = 10.0 * std
            self.hold_max = int(math.floor(config.sensor_hold_time / Ts + 1e-9))
        else:  # finiteness only, no hold
            self.lim_q[0], self.lim_q[1], self.lim_q[2], self.lim_q[3] = -inf, inf, inf, 0.0
            self.lim_w[0], self.lim_w[1], self.lim_w[2], self.lim_w[3] = -inf, inf, inf, 0.0
            self.hold_max = 0
        table = np.zeros((len(self.faults), 5))
        for i, f in enumerate(self.faults):
            k0, k1 = f.window(Ts)
            table[i] = (_KIND_CODE[f.kind], k0, k1, -1 if f.channel is None else f.channel, f.magnitude)
        self._faults = table
        # injection, checks, good values, hold counts: C++ (SensorGuard of dqadmittance/safety.hpp)
        self._core = _core.SensorGuard(n, self._lim, self.hold_max, table)
        self.reset()

    def reset(self) -> None:
        self._core.reset()
        self.events = 0
        self.encoder_held = 0
        self.ft_held = 0
        self.first_events: list[dict] = []

    def read(self, meas, k: int):
        """The reading ``meas`` of step k as the controller gets it: faults injected, implausible
        channels held (a new Measurement where anything changed, else ``meas`` itself).

        Raises:
            SensorFaultError: a channel stayed implausible beyond the hold limit (or the first
                reading is implausible: there is no good value to hold).
        """
        # (the readings themselves where they are float64 and contiguous, as the plants' are)
        code = self._core.read(np.ascontiguousarray(meas.q, dtype=float), np.ascontiguousarray(meas.wrench, dtype=float), k)
        if not code:
            return meas
        return self._handle(code, meas, k)

    def _handle(self, code: int, meas, k: int):
        guard = self._core
        for sensor, held_bit, fault_bit, io in (("encoder", _core.ENC_HELD, _core.ENC_FAULT, 0), ("ft", _core.FT_HELD, _core.FT_FAULT, 1)):
            if not code & (held_bit | fault_bit):
                continue
            ch, value, why, held = guard.event(io)
            why = _WHY[why]
            if code & fault_bit:
                raise SensorFaultError(self._reason(sensor, ch, value, why, held, k), k, sensor, ch, value)
            self.events += 1
            if sensor == "encoder":
                self.encoder_held += 1
            else:
                self.ft_held += 1
            if len(self.first_events) < self.MAX_LISTED:
                # a non-finite value as its text ("nan", "inf"): meta stays valid, comparable JSON
                shown = value if math.isfinite(value) else repr(value)
                self.first_events.append({"step": int(k), "sensor": sensor, "channel": ch, "value": shown, "why": why})
        return type(meas)(meas.t, guard.q_out, guard.w_out)

    def _reason(self, sensor: str, ch: int, value: float, why: str, held: int, k: int) -> str:
        if sensor == "encoder":
            name = f"encoder of joint {ch + 1} (q[{ch}])"
            unit, lo, hi, step, margin = "rad", self.lim_q[0, ch], self.lim_q[1, ch], self.lim_q[2, ch], self.lim_q[3, ch]
            good = self._core.good[ch]
        else:
            name = f"F/T channel {FT_CHANNELS[ch]} (w[{ch}])"
            unit = "N" if ch < 3 else "N m"
            lo, hi, step, margin = self.lim_w[0, ch], self.lim_w[1, ch], self.lim_w[2, ch], self.lim_w[3, ch]
            good = self._core.good[self.n + ch]
        if why == "non-finite":
            detail = "non-finite"
        elif why == "out of range":
            detail = f"outside [{lo:.6g}, {hi:.6g}] {unit}"
        else:
            detail = (f"{abs(value - good):.6g} {unit} from the last good value {good:.6g}, "
                      f"more than {(held + 1) * step + margin:.6g} {unit} in {held + 1} period(s)")
        if held == 0 and k == 0:
            when = "at the first reading (no good value to hold)"
        elif self.hold_max == 0:
            when = "with no hold allowed" + ("" if self.config.sensor_checks else " (sensor checks off)")
        else:
            when = f"after {held} held readings (hold limit {self.hold_max} = {self.config.sensor_hold_time:g} s)"
        return f"{name} implausible {when}: value {value:.6g} {unit}, {detail}"

    def summary(self) -> dict:
        """JSON-able: the thresholds in force and what was held."""
        return {
            "checks": bool(self.config.sensor_checks),
            "hold_max": int(self.hold_max),
            "encoder_held": int(self.encoder_held),
            "ft_held": int(self.ft_held),
            "first_events": list(self.first_events),
            # None: no bound
            "encoder_bounds": {key: _finite_list(row) for key, row in zip(("lower", "upper", "jump_per_period", "margin"), self.lim_q)},
            "ft_bounds": {key: _finite_list(row) for key, row in zip(("lower", "upper", "change_per_period", "margin"), self.lim_w)},
        }


def _finite_list(row) -> list:
    return [float(v) if math.isfinite(v) else None for v in row]


__all__ = ["DEFAULT_SPEED_BOUND_FACTOR", "FAULT_KINDS", "Safety", "SensorFault", "SensorGuard", "as_sensor_faults"]
