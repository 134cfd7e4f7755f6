"""One trial: one plant, one control loop, seeded (``docs/INTERFACES.md``, "One control step").

:class:`TrialSpec` says what to run, :func:`run_trial` runs it and returns a :class:`TrialLog`
(one row per control step, the fields of ``docs/INTERFACES.md``), bit-identical for the same
spec. Each step k (t = k Ts):

1. ``meas = guard.read(plant.measure(), k)`` (scheduled sensor faults injected, implausible
   channels held: :class:`~.safety.SensorGuard`); 2. ``q, q̇, q̈ = estimator.update(meas.q)``;
3. ``terms = controller_model.terms(q, q̇)`` (the controller's model, see
   :class:`~.testbed.TestbedConfig`); 4. ``ref = admittance.step(x_d, ẋ_d, ẍ_d, ς, P(x))``
   (ẋ_d = ẍ_d = 0 for a constant target; a ``trajectory``'s x_d(t_k), ẋ_d, ẍ_d are computed
   for every step before the loop);
5. ``cmd = controller.step(q, q̇, ref, terms, k)``; 6. ``τ = safety.filter(cmd.tau)``,
   ``plant.apply(τ)``, then the safety monitor checks the new true state; 7. log row k
   (``q_true`` of row k is the true state at t_k, before the step).

For the built-in controllers (compiled backend, 7 joints) the whole trial runs by default in
one call of the C++ core (:class:`_CoreLoop`, ``dqa::Trial`` of
``cpp/include/dqadmittance/trial.hpp``: every step above, MuJoCo's C API on the plant's own
MjModel/MjData, the GIL released), bit-identical to the Python fused loop, in which steps 4–6
up to the saturation and the log row run as one call per step into the C++ core
(``dqa::ClosedLoop<N>``, ``cpp/include/dqadmittance/closed_loop.hpp``; bit-identical to the
object-by-object loop). ``run_trial(..., core=False)`` runs the Python fused loop; the cases the
core does not take (and why) are listed under ``core`` in :func:`run_trial`;
``run_trial(..., backend="numpy")`` runs the NumPy reference path.

A diverging trial (non-finite values, MuJoCo instability, speed beyond the bound) stops with
:class:`~dqadmittance.errors.DivergenceError` whose ``log`` is the partial :class:`TrialLog`
(``meta["status"] == "diverged"``), or returns it with ``on_divergence="return"``. Two other
stops return the partial log (never raise): ``"safety_stop"`` (the optional speed reflex,
``TestbedConfig.speed_reflex``) and ``"sensor_fault"`` (a reading implausible beyond the
hold-last-good limit — a sensor failure, not the controller's). ``meta["events"]`` counts
``saturated_steps``, ``overspeed_steps``, ``joint_limit_steps``, ``sensor_events`` (held
readings) and, for TAC, ``md_indefinite_steps`` (logged steps where M + D̄ was not positive
definite: ``diag_md_indefinite``); ``meta["sensor"]`` has the guard's bounds and its first held
readings.
``meta["outcome"]`` and ``meta["limits"]`` judge the trial against the testbed's stated limits
(:mod:`.outcome`: ``"ok"``, ``"limits_violated"`` with each exceeded limit as ``"value > limit"``,
or the status of a trial that stopped); the status itself is unchanged.
"""

from __future__ import annotations

import functools
import math

import dataclasses
import json
import os
import uuid
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from dqrobotics import DQ, P, vec8

from ..tasks.trajectory import Trajectory
from ..tasks.wrench_profile import WrenchProfile
from ..validation import flag, integer, positive_number, real_array, show
from ..errors import DivergenceError, InvalidInputError, NonFiniteError, SafetyStopError, SensorFaultError, UnknownNameError
from .estimator import BackwardDifference
from .plant import Plant
from .outcome import judge as judge_outcome
from .safety import _WHY as _GUARD_WHY
from .safety import DEFAULT_SPEED_BOUND_FACTOR, Safety, SensorFault, SensorGuard, as_sensor_faults
from . import robot_choice
from .testbed import Payload, TestbedConfig, check_robot_name, get_preset, published_rotor_inertia, robot_model, robot_params

#: the inner loops a trial runs (``"tac_nodbar"``: TAC without D̄, the ablation; not in the paper)
CONTROLLER_NAMES = ("tidfl", "tpid", "tac", "tac_nodbar")
INITIAL_CONDITIONS = ("x0", "xd")
PLANTS = ("mujoco", "ideal")
Q_PAPER = (0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0)
#: the longest trial [s] (the experiment configuration's cap too): the log is allocated up front
MAX_DURATION = 3600.0
#: the longest control period [s] (as ``sim.Ts`` of the configuration)
MAX_TS = 0.1
#: at most this many physics sub-steps per control period (``Ts / testbed.timestep``)
MAX_SUBSTEPS = 1000

#: the SI admittance-gain settings of a TrialSpec (translation first), resolved to M_d, B_d, K_d
SI_GAIN_FIELDS = ("mass", "stiffness", "damping", "damping_ratio")

#: arrays of every log, in this order (plus ``diag_<key>`` per diagnostics key)
LOG_FIELDS = ("t", "q", "dq", "q_true", "tau_cmd", "tau_applied", "x", "x_c", "x_d", "wrench_eff", "wrench_c", "d")
_META_KEY = "__meta__"


def _jsonable(value: Any) -> Any:
    """Canonical JSON-able form (numpy → lists/floats, tuples → lists)."""
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (TestbedConfig, Payload, SensorFault, Trajectory, WrenchProfile)):
        return _jsonable(value.to_dict())
    return value


def _vector(value: Any, n: int, name: str) -> tuple[float, ...]:
    arr = real_array(value, name, f"{n} numbers")
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} must be {n} finite numbers, got {show(value)}")
    return tuple(float(v) for v in arr)


def _joint_angles(value: Any, name: str, robot: str = "lwr4", effector: str | None = None) -> tuple[float, ...]:
    """7 finite joint angles within the robot's joint limits [rad] (default the LWR4+'s)."""
    q = _vector(value, 7, name)
    q_min, q_max = robot_choice.joint_limits(robot, effector)
    for i, (v, lo, hi) in enumerate(zip(q, q_min, q_max)):
        if not lo <= v <= hi:
            raise InvalidInputError(f"{name}[{i}] = {v!r} is outside the joint limits; allowed: [{lo:.4f}, {hi:.4f}] rad")
    return q


def _gain(value: Any, name: str):
    from ..admittance import spd_matrix

    spd_matrix(value, 6, name)  # validates (raises InvalidInputError)
    arr = np.asarray(value, dtype=float)
    return float(arr) if arr.ndim == 0 else _jsonable(arr)


def _positive(value: Any, name: str) -> float:
    return positive_number(value, name)


@dataclass(frozen=True)
class TrialSpec:
    """What one trial runs. Validated on construction; SI units.

    Attributes:
        controller: ``"tidfl" | "tpid" | "tac" | "tac_nodbar"`` (TAC without D̄, the ablation).
        controller_options: keyword options of the controller (JSON-able), e.g. ``{"K_Pq": 25}``.
        q0: initial joint angles [rad] (7); default (``None``) the robot's hold pose
            (:func:`~.robot_choice.hold_q0`): the LWR4+'s is the paper's [0, 0.5, π/2, −π/2, 0, 0, 0],
            the Panda's Franka's ready pose, a URDF arm's chosen inside its limits away from
            singular configurations.
        q_d: desired joint angles [rad] (x_d = FK(q_d)), or ``None``.
        x_d: desired pose as vec8 (unit DQ), or ``None``. With neither, x_d = x(0) (hold the
            initial pose: the wrench experiment).
        duration: simulated time [s]; the trial has round(duration / Ts) steps.
        Ts: control period [s]; default (``None``) the robot's: LWR4+ 5 ms (the paper), Panda
            and a URDF arm 1 ms (:func:`~.robot_choice.default_Ts`).
        initial_condition: ``"x0"`` → x_c(0) = x(0) (free motion), ``"xd"`` → x_c(0) = x_d.
        payload: a :class:`Payload` (or its dict), or ``None``.
        testbed: a preset name or a :class:`TestbedConfig`; default (``None``) the robot's preset:
            ``"lwr4"``, ``"panda"``, or ``"urdf"`` for a URDF arm.
        M_d, B_d, K_d: admittance gains in the DQ-log coordinates, rotation first (scalar × I₆,
            6 diagonal values, or 6×6); paper 1.5/300/100 (the default).
        shortest_path: admittance option (default False, the paper).
        seed: seed of the sensor noise.
        velocity_filter_hz: optional low-pass cut-off of the estimator [Hz] (default none).
        speed_bound_factor: divergence bound as a multiple of the speed limits (default 5).
        sensor_faults: scheduled sensor faults (:class:`~.safety.SensorFault` or their dicts),
            each affecting at least one reading of the trial; default none.
        trajectory: a desired trajectory x_d(t) (:class:`~dqadmittance.tasks.trajectory.Trajectory`
            or its dict), or ``None`` (default: the constant target of q_d / x_d); not with q_d
            or x_d. Its start, where not given, is the trial's initial pose x(0).
        push: external wrenches at the effector (:class:`~dqadmittance.tasks.wrench_profile.WrenchProfile`
            or their dicts), default none; logged per step as ``push_wrench``.
        robot: ``"lwr4"`` (default) | ``"panda"``: the robot of the controller's model and of the
            plant; q0 and q_d are checked against its joint limits, and a testbed configuration
            made for another robot (``TestbedConfig.robot``) is refused. The Panda presets are
            ``"panda"`` and ``"panda-ideal"``; the real Panda runs at Ts = 1 ms. Or the path of
            a 7-joint URDF arm (``*.urdf``, with ``robot_effector``; preset ``"urdf"``, see
            :mod:`dqadmittance.sim.robot_choice`). Or a :class:`~dqadmittance.model.RobotModel`
            with no armature: one of :func:`~dqadmittance.robots.from_urdf` is held as its URDF
            text and effector (``robot_effector`` then comes from the model), one of
            ``dqa.robot("lwr4" | "panda")`` as its name; the trial builds its models from it
            with the testbed's armature.
        robot_effector: the effector link of a URDF robot; ``None`` for a built-in robot.
        mass, stiffness, damping, damping_ratio: the admittance gains in SI units instead of
            ``M_d``, ``B_d``, ``K_d``: 6 values each, translation first ``[x, y, z, rx, ry, rz]``
            (or ``dict(translation=..., rotation=...)``): mass [kg ×3, kg m² ×3], stiffness
            [N/m ×3, N m/rad ×3], damping [N s/m ×3, N m s/rad ×3] *or* damping_ratio ζ
            (``b = 2 ζ √(k m)``); an omitted one takes the paper's value (0.375, 75, 25;
            docs/GAINS.md). Resolved on construction to ``M_d = 4 × mass`` etc. (rotation first;
            these four are then ``None``, and ``si_gains`` gives them back); refused together with
            a ``M_d``/``B_d``/``K_d`` other than the paper's.
    """

    controller: str = "tac"
    controller_options: dict = field(default_factory=dict)
    q0: Any = None
    q_d: Any = None
    x_d: Any = None
    duration: float = 10.0
    Ts: float | None = None
    initial_condition: str = "x0"
    payload: Any = None
    testbed: Any = None
    M_d: Any = 1.5
    B_d: Any = 300.0
    K_d: Any = 100.0
    shortest_path: bool = False
    seed: int = 0
    velocity_filter_hz: float | None = None
    speed_bound_factor: float = DEFAULT_SPEED_BOUND_FACTOR
    sensor_faults: tuple = ()
    trajectory: Any = None
    push: tuple = ()
    robot: Any = "lwr4"
    robot_effector: str | None = None
    mass: Any = None
    stiffness: Any = None
    damping: Any = None
    damping_ratio: Any = None

    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        robot, effector = robot_choice.check_robot(self.robot, self.robot_effector)
        put("robot", robot)
        put("robot_effector", effector)
        if self.q0 is None:
            put("q0", robot_choice.hold_q0(robot, effector))
        if self.Ts is None:
            put("Ts", robot_choice.default_Ts(robot))
        if self.testbed is None:
            put("testbed", robot_choice.default_preset(robot))
        self._resolve_si_gains()
        if not isinstance(self.controller, str) or self.controller not in CONTROLLER_NAMES:
            raise UnknownNameError("controller", show(self.controller) if not isinstance(self.controller, str) else self.controller, CONTROLLER_NAMES)
        if not isinstance(self.controller_options, dict):
            raise InvalidInputError(f"controller_options must be a dict, got {type(self.controller_options).__name__}")
        for key in ("backend", "n", "Ts"):
            if key in self.controller_options:
                where = "run_trial(..., backend=...)" if key == "backend" else "the trial (the robot's joints and TrialSpec.Ts)"
                raise InvalidInputError(f"controller_options may not set {key!r}: it is set by {where}")
        opts = _jsonable(dict(self.controller_options))
        try:
            json.dumps(opts)
        except (TypeError, ValueError) as err:
            raise InvalidInputError(f"controller_options must be JSON-able: {err}") from None
        put("controller_options", opts)
        put("q0", _joint_angles(self.q0, "q0", self.robot, self.robot_effector))
        if self.q_d is not None and self.x_d is not None:
            raise InvalidInputError("give q_d or x_d, not both")
        if self.q_d is not None:
            put("q_d", _joint_angles(self.q_d, "q_d", self.robot, self.robot_effector))
        if self.x_d is not None:
            xd = _vector(self.x_d, 8, "x_d")
            r, dpart = np.array(xd[:4]), np.array(xd[4:])
            if abs(np.linalg.norm(r) - 1.0) > 1e-6 or abs(float(r @ dpart)) > 1e-6:
                raise InvalidInputError(f"x_d must be a unit dual quaternion (|P| = 1, P·D = 0 within 1e-6), got {xd}")
            from dqrobotics import is_unit, normalize

            if not is_unit(DQ(xd)):  # within 1e-6 but not to dqrobotics' tolerance (its log needs it)
                xd = tuple(float(v) for v in vec8(normalize(DQ(xd))))
            put("x_d", xd)
        put("duration", _positive(self.duration, "duration"))
        if self.duration > MAX_DURATION:
            raise InvalidInputError(f"duration must be <= {MAX_DURATION:g} s, got {self.duration!r}")
        put("Ts", _positive(self.Ts, "Ts"))
        if self.Ts > MAX_TS:
            raise InvalidInputError(f"Ts must be <= {MAX_TS:g} s, got {self.Ts!r}")
        if round(self.duration / self.Ts) < 1:
            raise InvalidInputError(f"duration {self.duration} s is shorter than one period; allowed: duration >= Ts = {self.Ts} s")
        if not isinstance(self.initial_condition, str) or self.initial_condition not in INITIAL_CONDITIONS:
            raise InvalidInputError(f"initial_condition must be one of {INITIAL_CONDITIONS}, got {self.initial_condition!r}")
        if isinstance(self.payload, dict):
            try:
                put("payload", Payload(**self.payload))
            except TypeError as err:
                allowed = ", ".join(f.name for f in dataclasses.fields(Payload))
                raise InvalidInputError(f"bad payload {show(self.payload)}: {err}; allowed keys: {allowed}") from None
        elif self.payload is not None and not isinstance(self.payload, Payload):
            raise InvalidInputError(f"payload must be a Payload, a dict or None, got {type(self.payload).__name__}")
        if self.payload is not None and self.payload.t_on >= self.duration:
            raise InvalidInputError(
                f"payload t_on = {self.payload.t_on:g} s is not before the end of the trial (duration "
                f"{self.duration:g} s): it would never be attached; allowed: t_on < duration"
            )
        if isinstance(self.testbed, dict):
            try:
                put("testbed", TestbedConfig(**self.testbed))
            except TypeError as err:
                allowed = ", ".join(f.name for f in dataclasses.fields(TestbedConfig))
                raise InvalidInputError(f"bad testbed config {show(self.testbed)}: {err}; allowed keys: {allowed}") from None
        elif isinstance(self.testbed, str):
            get_preset(self.testbed)  # UnknownNameError on a bad name
        elif not isinstance(self.testbed, TestbedConfig):
            raise InvalidInputError(f"testbed must be a preset name or a TestbedConfig, got {type(self.testbed).__name__}")
        made_for = self.testbed_config.robot
        mine = "a URDF arm" if self.robot_effector is not None else repr(self.robot)
        fix = f"testbed={robot_choice.default_preset(self.robot)!r} (the default for {mine})"
        if made_for is not None and made_for != self.robot:
            raise InvalidInputError(
                f"testbed {self.testbed_config.name!r} is made for robot {made_for!r}, but the trial's robot is "
                f"{mine}; allowed: robot={made_for!r}, or a testbed for {mine}: {fix}"
            )
        scale = np.asarray(self.testbed_config.link_scale, dtype=float)
        if self.robot_effector is not None and not np.all(scale == 1.0):
            raise InvalidInputError(
                f"testbed {self.testbed_config.name!r} scales the controller model's links (link_scale = "
                f"{self.testbed_config.link_scale!r}), which a URDF arm does not support; allowed: {fix}, or a "
                f"TestbedConfig with link_scale=1 (edit the URDF's inertials for a model error)"
            )
        substeps = self.Ts / self.testbed_config.timestep
        if substeps > MAX_SUBSTEPS + 1e-9:
            raise InvalidInputError(
                f"Ts = {self.Ts:g} s is {substeps:.4g} physics steps of the testbed timestep "
                f"{self.testbed_config.timestep:g} s; allowed: at most {MAX_SUBSTEPS} per control period"
            )
        for key in ("M_d", "B_d", "K_d"):
            put(key, _gain(getattr(self, key), key))
        put("shortest_path", flag(self.shortest_path, "shortest_path"))
        put("seed", integer(self.seed, "seed", lo=0, hi=2**63 - 1))
        if self.velocity_filter_hz is not None:
            put("velocity_filter_hz", _positive(self.velocity_filter_hz, "velocity_filter_hz"))
            if self.velocity_filter_hz > 0.5 / self.Ts:
                raise InvalidInputError(
                    f"velocity_filter_hz = {self.velocity_filter_hz:g} Hz is above the Nyquist frequency; "
                    f"allowed: <= 1/(2 Ts) = {0.5 / self.Ts:g} Hz (or None: no filter)"
                )
        put("speed_bound_factor", _positive(self.speed_bound_factor, "speed_bound_factor"))
        faults = as_sensor_faults(self.sensor_faults)
        for f in faults:
            if f.window(self.Ts)[0] >= self.steps:
                raise InvalidInputError(f"sensor fault {f} starts after the trial's last reading (t = {(self.steps - 1) * self.Ts:g} s)")
        put("sensor_faults", faults)
        self._check_task()

        self._check_controller_and_admittance()

    def _resolve_si_gains(self) -> None:
        """``mass``, ``stiffness``, ``damping`` | ``damping_ratio`` (SI, translation first) →
        ``M_d``, ``B_d``, ``K_d`` (DQ-log, rotation first: 4 × the SI value; docs/GAINS.md)."""
        si = {key: getattr(self, key) for key in SI_GAIN_FIELDS}
        if all(value is None for value in si.values()):
            return
        given = [key for key, value in si.items() if value is not None]
        for key, paper in (("M_d", 1.5), ("B_d", 300.0), ("K_d", 100.0)):
            value = getattr(self, key)
            try:
                is_paper = bool(np.all(np.asarray(value, dtype=float) == paper))
            except (TypeError, ValueError):
                is_paper = False
            if not is_paper:
                raise InvalidInputError(
                    f"{key} = {show(value)} and the SI gains ({', '.join(given)}) are mutually exclusive: give the gains "
                    f"either as M_d, B_d, K_d (DQ-log, rotation first) or as mass, stiffness, damping | damping_ratio "
                    f"(SI, translation first; docs/GAINS.md), not both"
                )
        from ..gains import AdmittanceGains

        gains = AdmittanceGains.from_si(si["mass"], si["damping"], si["stiffness"], damping_ratio=si["damping_ratio"])
        for key, value in gains.diagonals().items():
            object.__setattr__(self, key, value)
        for key in SI_GAIN_FIELDS:
            object.__setattr__(self, key, None)

    @property
    def si_gains(self):
        """The admittance gains in SI units (:class:`~dqadmittance.gains.SIGains`: mass, damping,
        stiffness, ζ, ω₀ per axis, translation first), from ``M_d``, ``B_d``, ``K_d``."""
        from ..gains import AdmittanceGains

        return AdmittanceGains.from_dq(self.M_d, self.B_d, self.K_d).to_si()

    def _check_task(self) -> None:
        """The trajectory and the pushes (``dqadmittance.tasks``), each a validated object."""
        from ..tasks.trajectory import trajectory_from_dict
        from ..tasks.wrench_profile import as_pushes

        if self.trajectory is not None:
            if self.q_d is not None or self.x_d is not None:
                raise InvalidInputError("give a trajectory or a constant target (q_d / x_d), not both")
            traj = trajectory_from_dict(self.trajectory)
            start = getattr(traj, "t_start", None)
            if start is not None and start >= self.duration:
                raise InvalidInputError(
                    f"{traj.kind} trajectory starting at t_start = {start:g} s is not before the end of the trial "
                    f"(duration {self.duration:g} s): it would never move; allowed: t_start < duration"
                )
            late = [t for t, _ in getattr(traj, "points", ()) if t > self.duration]
            if late:
                raise InvalidInputError(
                    f"waypoint at t = {late[0]:g} s is after the end of the trial (duration {self.duration:g} s): "
                    "it would never be reached; allowed: waypoint times <= duration"
                )
            object.__setattr__(self, "trajectory", traj)
        pushes = as_pushes(self.push)
        for p in pushes:
            if p.t >= self.duration:
                raise InvalidInputError(f"push starting at t = {p.t:g} s is not before the end of the trial (duration {self.duration:g} s)")
        object.__setattr__(self, "push", pushes)

    def _check_controller_and_admittance(self) -> None:
        """Build the controller once (cheap: no kernel runs) and check the admittance gains
        against Ts, so that a bad option value or too stiff gains are refused here, not mid-run."""
        from ..admittance import check_gains
        from ..controllers import check_controller_options, make_controller

        check_controller_options(self.controller, self.controller_options)
        make_controller(self.controller, n=7, Ts=self.Ts, backend="numpy", **self.controller_options)
        check_gains(self.M_d, self.B_d, self.K_d, self.Ts)

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.Ts))

    @property
    def testbed_config(self) -> TestbedConfig:
        return get_preset(self.testbed) if isinstance(self.testbed, str) else self.testbed

    def replace(self, **changes) -> "TrialSpec":
        """A validated copy with ``changes``. SI gains among them (``stiffness=...``) replace the
        resolved ``M_d``, ``B_d``, ``K_d`` (the SI ones not given take the paper's values)."""
        known = {f.name for f in dataclasses.fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise InvalidInputError(f"unknown trial setting(s) {bad}; known: {sorted(known)}")
        if any(changes.get(k) is not None for k in SI_GAIN_FIELDS) and not {"M_d", "B_d", "K_d"} & set(changes):
            changes = {"M_d": 1.5, "B_d": 300.0, "K_d": 100.0, **changes}  # new SI gains replace the resolved ones
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON-able, fully resolved (the testbed preset expanded); ``TrialSpec.from_dict`` inverts it."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["testbed"] = self.testbed_config.to_dict()
        d["payload"] = None if self.payload is None else self.payload.to_dict()
        return _jsonable(d)

    @classmethod
    def from_dict(cls, d: dict) -> "TrialSpec":
        known = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise InvalidInputError(f"unknown trial setting(s) {bad}; known: {sorted(known)}")
        return cls(**d)


LOG_FORMAT = 2
"""Version of the trial-log file written by :meth:`TrialLog.save` (1: plain ``np.savez`` of
float64 arrays and ``__meta__``, before the compact logs; 2: adds ``__format__``)."""
_FORMAT_KEY = "__format__"
LOG_PRECISIONS = ("float64", "float32")
#: arrays a float32 log keeps in float64: the times, and the poses (unit dual quaternions,
#: which dqrobotics' log refuses once rounded to float32: not unit to its tolerance)
_KEPT_FLOAT64 = ("t", "x", "x_c", "x_d")
#: zlib level of a compressed log: level 1 is within 3 % of level 6's size on trial logs at half its time
_DEFLATE_LEVEL = 1


def _rows_kept(n: int, every: int) -> np.ndarray:
    """Indices of the rows a log keeps when it stores every ``every``-th step: 0, k, 2k, ...
    and always the last row (where a diverged trial stopped)."""
    idx = np.arange(0, n, every)
    if n and idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    return idx


class TrialLog:
    """Per-step arrays of one trial (``LOG_FIELDS`` + ``diag_<key>``) and its ``meta`` dict.

    Arrays are attributes (``log.q``, ``log.diag_cond_M``) and items (``log["d"]``).

    ``storage`` says how the arrays were stored (``None`` for a log made in memory by a
    trial): ``{"format", "precision", "every", "steps", "rows", "compressed"}``; a log
    loaded from a file with ``every > 1`` holds every ``every``-th control step (and the last)
    of a trial of ``steps`` steps — enough for figures, not for metrics (which are computed
    from the full-rate float64 log before it is stored: :mod:`dqadmittance.analysis.metrics`
    refuses a decimated log).
    """

    def __init__(self, arrays: dict[str, np.ndarray], meta: dict, storage: dict | None = None):
        object.__setattr__(self, "arrays", dict(arrays))
        object.__setattr__(self, "meta", dict(meta))
        object.__setattr__(self, "storage", None if storage is None else dict(storage))

    def __getattr__(self, name: str):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"TrialLog has no field {name!r}; fields: {sorted(arrays)}")

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def __len__(self) -> int:
        return int(self.arrays["t"].shape[0])

    def __repr__(self) -> str:
        return f"TrialLog({len(self)} steps, controller={self.meta.get('controller')!r}, status={self.meta.get('status')!r})"

    @property
    def fields(self) -> list[str]:
        return list(self.arrays)

    @property
    def full_rate(self) -> bool:
        """Whether the log holds every control step (not a decimated stored log)."""
        return self.storage is None or int(self.storage.get("every", 1)) == 1

    def equals(self, other: "TrialLog") -> bool:
        """Bit-identical arrays (NaN == NaN) and equal meta."""
        if self.arrays.keys() != other.arrays.keys() or self.meta != other.meta:
            return False
        return all(
            a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()
            for a, b in ((self.arrays[k], other.arrays[k]) for k in self.arrays)
        )

    def stored_arrays(self, *, precision: str = "float64", every: int = 1) -> dict[str, np.ndarray]:
        """The arrays as :meth:`save` stores them: every ``every``-th row (and the last), the
        float64 arrays cast to ``precision`` but the times and the poses (``t``, ``x``, ``x_c``,
        ``x_d`` stay float64: a pose rounded to float32 is no longer a unit dual quaternion for
        dqrobotics); boolean and integer arrays are kept as they are."""
        if precision not in LOG_PRECISIONS:
            raise InvalidInputError(f"log precision must be one of {LOG_PRECISIONS}, got {precision!r}")
        every = integer(every, "every", lo=1)
        n = len(self) if "t" in self.arrays else 0
        idx = None if every == 1 else _rows_kept(n, every)
        out = {}
        for k, a in self.arrays.items():
            a = np.asarray(a)
            if idx is not None and a.ndim >= 1 and a.shape[0] == n:
                a = a[idx]
            if k not in _KEPT_FLOAT64 and precision != "float64" and a.dtype == np.float64:
                a = a.astype(precision)
            out[k] = a
        return out

    def save(self, path, *, precision: str = "float64", every: int = 1, compress: bool = True) -> Path:
        """Write one ``.npz`` atomically (temp file in the same folder + ``os.replace``).

        Args:
            precision: ``"float64"`` (exact, the default) or ``"float32"`` (the float64 arrays
                but the times and poses; about 7 significant digits, enough for figures).
            every: keep every ``every``-th control step and the last (1: all; the metrics must
                be computed before: see the class doc).
            compress: deflate the archive members (zlib level 1; ``np.load`` reads it as any
                ``.npz``).

        The file holds the arrays, ``__meta__`` (JSON) and ``__format__`` (JSON: this log
        format's version, precision, every, steps, rows, compressed); :meth:`load` reads it and
        the files of format 1 (no ``__format__``).
        """
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays = self.stored_arrays(precision=precision, every=every)
        fmt = {
            "format": LOG_FORMAT,
            "precision": precision,
            "every": int(every),
            "steps": len(self) if "t" in self.arrays else 0,
            "rows": int(arrays["t"].shape[0]) if "t" in arrays else 0,
            "compressed": bool(compress),
        }
        members = {**arrays, _META_KEY: np.array(json.dumps(self.meta, sort_keys=True)),
                   _FORMAT_KEY: np.array(json.dumps(fmt, sort_keys=True))}
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
        try:
            with open(tmp, "xb") as fh:
                _write_npz(fh, members, compress)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise
        return path

    @classmethod
    def load(cls, path) -> "TrialLog":
        """Read a log written by :meth:`save` (any format up to :data:`LOG_FORMAT`; a file of a
        newer format is refused with :class:`~dqadmittance.errors.InvalidInputError`)."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                names = set(z.files)
                fmt = json.loads(str(z[_FORMAT_KEY])) if _FORMAT_KEY in names else None
                if fmt is not None and (not isinstance(fmt, dict) or not isinstance(fmt.get("format"), int)):
                    raise ValueError(f"its {_FORMAT_KEY} is not a format description")
                if fmt is not None and fmt["format"] > LOG_FORMAT:
                    raise InvalidInputError(
                        f"cannot read trial log {path}: it is of log format {fmt['format']}, written by a newer "
                        f"dqadmittance (this one reads formats 1 to {LOG_FORMAT}); upgrade to read it"
                    )
                arrays = {k: z[k] for k in z.files if k not in (_META_KEY, _FORMAT_KEY)}
                meta = json.loads(str(z[_META_KEY])) if _META_KEY in names else {}
        except InvalidInputError:
            raise
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as err:
            raise InvalidInputError(f"cannot read trial log {path}: {err}") from None
        if fmt is None:  # format 1: every step, float64, uncompressed
            n = int(arrays["t"].shape[0]) if "t" in arrays else 0
            fmt = {"format": 1, "precision": "float64", "every": 1, "steps": n, "rows": n, "compressed": False}
        return cls(arrays, meta, storage=fmt)


def _write_npz(fh, members: dict[str, np.ndarray], compress: bool) -> None:
    """``np.savez`` / ``np.savez_compressed`` into an open file, deflating at :data:`_DEFLATE_LEVEL`."""
    mode = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(fh, "w", compression=mode, compresslevel=_DEFLATE_LEVEL if compress else None, allowZip64=True) as zf:
        for name, value in members.items():
            with zf.open(name + ".npy", "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)


@functools.lru_cache(maxsize=1)
def _version_table() -> tuple:
    import importlib.metadata as md

    out = {}
    for pkg in ("dqadmittance", "mujoco", "pin", "dqrobotics", "numpy"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:  # pragma: no cover
            out[pkg] = None
    return tuple(out.items())


def _versions() -> dict:
    """Versions of the packages a log depends on (read once per process)."""
    return dict(_version_table())


def make_plant(spec: TrialSpec, plant: str | Plant = "mujoco") -> Plant:
    """The plant of a trial: ``"mujoco"`` (:class:`MujocoPlant` with the spec's testbed, payload
    and seed) or ``"ideal"`` (:class:`IdealPlant` with the plant's armature only — no friction,
    noise, tool or payload). A :class:`Plant` instance is used as is."""
    cfg = spec.testbed_config
    if isinstance(plant, Plant):
        if spec.push:
            raise InvalidInputError(
                "spec.push needs plant='mujoco' or 'ideal' (run_trial builds the plant with the pushes); "
                "a plant instance takes its own pushes (MujocoPlant(..., pushes=...), IdealPlant(..., pushes=...))"
            )
        return plant
    if plant == "mujoco":
        from .mujoco_plant import MujocoPlant

        if spec.robot_effector is None:
            return MujocoPlant(cfg, Ts=spec.Ts, payload=spec.payload, seed=spec.seed, robot=spec.robot, pushes=spec.push)
        arm = cfg.plant_armature(robot_choice.rotor_inertia(spec.robot, spec.robot_effector))
        urdf_arm = robot_choice.robot_model(spec.robot, spec.robot_effector, armature=arm)
        return MujocoPlant(cfg, Ts=spec.Ts, payload=spec.payload, seed=spec.seed, robot=urdf_arm, pushes=spec.push)
    if plant == "ideal":
        from .ideal import IdealPlant

        if spec.payload is not None:
            raise InvalidInputError("the ideal plant has no payload; allowed: payload=None, or plant='mujoco'")
        substeps = int(round(spec.Ts / cfg.timestep))
        arm = cfg.plant_armature(robot_choice.rotor_inertia(spec.robot, spec.robot_effector))
        model = robot_choice.robot_model(spec.robot, spec.robot_effector, armature=arm)
        return IdealPlant(model, Ts=spec.Ts, substeps=max(substeps, 1), pushes=spec.push)
    raise UnknownNameError("plant", str(plant), PLANTS)


_PROGRESS_CHUNK = 200


def _unit_dq(x_vec: np.ndarray) -> DQ:
    """A DQ of vec8 x_vec, normalised where dqrobotics would not take it as unit (round-off)."""
    from dqrobotics import is_unit, normalize

    x = DQ(np.asarray(x_vec, dtype=float))
    return x if is_unit(x) else normalize(x)


def _checked_fkm(model) -> Callable[[np.ndarray], DQ]:
    """``model.fkm`` refusing joint angles outside the robot's limits (a trajectory's q poses)."""

    def fkm(q):
        q = np.asarray(q, dtype=float)
        if q.shape != (model.n,):
            raise InvalidInputError(f"a trajectory's joint-space pose must have {model.n} angles, got {q.tolist()}")
        bad = [i for i in range(model.n) if not model.q_min[i] <= q[i] <= model.q_max[i]]
        if bad:
            i = bad[0]
            raise InvalidInputError(
                f"a trajectory's joint-space pose has q[{i}] = {q[i]!r} outside the joint limits "
                f"[{model.q_min[i]:.4f}, {model.q_max[i]:.4f}] rad"
            )
        return model.fkm(q)

    return fkm


class _Loop:
    """What both trial loops share: their objects, the row count and the end of a step."""

    def __init__(self, T: int, n: int, controller, admittance, safety):
        self.T, self.n = T, n
        self.controller, self.admittance, self.safety = controller, admittance, safety
        self.rows = 0
        self.read = None  # the sensor guard's read(meas, k), set by run_trial
        self.reference = None  # a trajectory's (X_d, Ẋ_d, Ẍ_d), each (T, 8), set by run_trial; None: x_d fixed
        self.guard = None  # the SensorGuard (the core loop runs its C++ part), set by run_trial
        self.push_log = None  # (T, 6) the applied pushes, row 0 set by run_trial (the core loop fills the rest)

    def _end_step(self, k: int, tau: np.ndarray, plant, bar) -> np.ndarray:
        """Row k is logged: apply τ, check the new true state; returns its q (row k + 1's q_true)."""
        self.rows = k + 1
        plant.apply(tau)
        q_true, dq_true = plant.true_state()
        self.safety.check(q_true, dq_true, k + 1)
        if bar is not None and self.rows % _PROGRESS_CHUNK == 0:
            bar.update(_PROGRESS_CHUNK)
        return q_true


class _ObjectLoop(_Loop):
    """The loop of the module docstring, object by object (any controller, any backend)."""

    def __init__(self, T: int, n: int, controller, admittance, safety):
        super().__init__(T, n, controller, admittance, safety)
        self.log = {name: np.empty((T, size)) for name, size in
                    (("q", n), ("dq", n), ("q_true", n), ("tau_cmd", n), ("tau_applied", n), ("x", 8), ("x_c", 8),
                     ("wrench_eff", 6), ("wrench_c", 6))}
        self.diag: dict[str, np.ndarray] = {}

    def run(self, plant, estimator, model, x_d, meas, bar) -> None:
        controller, admittance, safety, T = self.controller, self.admittance, self.safety, self.T
        L = self.log
        log_q, log_dq, log_qt, log_tc, log_ta = L["q"], L["dq"], L["q_true"], L["tau_cmd"], L["tau_applied"]
        log_x, log_xc, log_w, log_wc = L["x"], L["x_c"], L["wrench_eff"], L["wrench_c"]
        zero8 = np.zeros(8)
        diag_rows: list[tuple[str, np.ndarray]] = []  # (controller's key, log array)
        q_true = plant.true_state()[0]
        read = self.read
        reference = self.reference
        for k in range(T):
            if k:
                meas = read(plant.measure(), k)
            q, dq, _ = estimator.update(meas.q)
            if not math.isfinite(float(q @ q)):  # a diverged plant; as the compiled loop words it
                raise NonFiniteError("q", q, k)
            terms = model.terms(q, dq)
            try:
                if reference is None:
                    ref = admittance.step(x_d, zero8, zero8, meas.wrench, P(terms.x))
                else:
                    ref = admittance.step(DQ(reference[0][k]), reference[1][k], reference[2][k], meas.wrench, P(terms.x))
            except NonFiniteError as err:  # name the step, as the compiled loop does
                raise NonFiniteError(err.what, err.values, k) from None
            cmd = controller.step(q, dq, ref, terms, k)
            tau = safety.filter(cmd.tau, k)
            if not diag_rows:
                for key, value in cmd.diagnostics.items():
                    v = np.asarray(value)
                    arr = np.zeros((T,) + v.shape, dtype=bool if v.dtype == bool else float)
                    self.diag["diag_" + key] = arr
                    diag_rows.append((key, arr))
            values = cmd.diagnostics
            for key, arr in diag_rows:
                arr[k] = values[key]
            log_q[k] = meas.q
            log_dq[k] = dq
            log_qt[k] = q_true
            log_tc[k] = cmd.tau
            log_ta[k] = tau
            log_x[k] = terms.x_vec
            log_xc[k] = ref.x_c_vec
            log_w[k] = meas.wrench
            log_wc[k] = ref.wrench_c
            q_true = self._end_step(k, tau, plant, bar)

    def arrays(self) -> dict[str, np.ndarray]:
        out = {key: value[: self.rows] for key, value in self.log.items()}
        out.update({key: value[: self.rows] for key, value in self.diag.items()})
        return out


class _FusedLoop(_Loop):
    """The same loop with steps 4–6 up to the saturation and the log row in one call into the C++
    core per step (``_core.ClosedLoop7`` / ``ClosedLoopX``, ``dqa::ClosedLoop<N>``, built on the
    controller's and the admittance's own C++ objects, so their state is the loop's;
    ``plant.apply`` and the safety monitor stay in Python); for the built-in controllers with
    the compiled backend. Tested bit-identical to :class:`_ObjectLoop`."""

    @staticmethod
    def handles(controller, admittance) -> bool:
        from ..controllers import CONTROLLERS

        return (
            type(controller) in CONTROLLERS.values()
            and controller.backend == "compiled"
            and admittance.backend == "compiled"
        )

    def __init__(self, T: int, n: int, controller, admittance, safety):
        from ..compiled import native

        self._init_rows(T, n, controller, admittance, safety)
        core = native()
        cls = core.ClosedLoop7 if n == 7 else core.ClosedLoopX
        self.core = cls(admittance._core, controller._core, safety.tau_max, safety.saturated_per_joint)
        assert self.core.width == self.buffer.shape[1]
        self.core.bind_log(self.buffer)

    def _init_rows(self, T: int, n: int, controller, admittance, safety) -> None:
        """The parts, the row layout of the controller's kind and the (T, width) log rows."""
        from ..compiled import KINDS, row_layout

        _Loop.__init__(self, T, n, controller, admittance, safety)
        self.kind = KINDS[controller.name]
        self.layout = row_layout(n, self.kind)
        self.buffer = np.empty((T, max(stop for _, stop, _ in self.layout.values())))

    def run(self, plant, estimator, model, x_d, meas, bar) -> None:
        from ..compiled import BAD_INPUT, BAD_TORQUE, BAD_WRENCH

        a, safety, core = self.admittance, self.safety, self.core
        zero8 = np.zeros(8)
        core.set_target(np.array(vec8(x_d), dtype=float), zero8, zero8)
        step, set_target, tau = core.step, core.set_target, core.tau
        record = safety.record_saturation
        raw_terms = model._raw_terms
        q_true = plant.true_state()[0]
        read = self.read
        reference = self.reference
        if reference is not None:  # per-step rows of the precomputed x_d, ẋ_d, ẍ_d
            X, Xd, Xdd = reference
        for k in range(self.T):
            if k:
                meas = read(plant.measure(), k)
            q, dq, _ = estimator.update(meas.q)
            if reference is not None:
                set_target(X[k], Xd[k], Xdd[k])
            x_vec, J, J_dot, M, C, g, _ = raw_terms(q, dq)
            code = step(k, q, dq, q_true, meas.wrench, x_vec, J, J_dot, M, C, g)
            if code:
                if code == BAD_WRENCH:
                    raise NonFiniteError("wrench", meas.wrench, k)
                if code == BAD_INPUT:
                    for what, value in (("q", q), ("x", x_vec), ("dq", dq), ("x_c", a._x_c_vec)):
                        if not np.isfinite(value).all():
                            raise NonFiniteError(what, value, k)
                    raise NonFiniteError("x_c_dot or x_c_ddot", a._x_c_vec, k)
                if code == BAD_TORQUE:  # worded as InnerController.step
                    if np.isfinite(tau).all():
                        raise NonFiniteError("torque (overflow)", tau.copy(), k)
                    raise NonFiniteError("torque", tau.copy(), k)
            record(core.clipped)
            q_true = self._end_step(k, tau, plant, bar)

    def arrays(self) -> dict[str, np.ndarray]:
        rows = self.buffer[: self.rows]
        out = {}
        for name, (start, stop, is_bool) in self.layout.items():
            block = rows[:, start:stop]
            if stop - start == 1 and name.startswith("diag_"):
                block = block[:, 0]
            out[name] = block.astype(bool) if is_bool else block.copy()
        return out


#: steps per call into the core loop between progress updates and Ctrl-C checks (~10 ms)
_CORE_CHUNK = 400
#: TrialStop codes of cpp/include/dqadmittance/trial.hpp
(_STOP_NONE, _STOP_SENSOR, _STOP_BAD_INPUT, _STOP_BAD_WRENCH, _STOP_BAD_TORQUE, _STOP_PLANT_TORQUE,
 _STOP_UNSTABLE, _STOP_STATE, _STOP_SPEED, _STOP_REFLEX) = range(10)


def _raise_control_error(code: int, k: int, q, dq, x_vec, x_c, tau, wrench) -> None:
    """The NonFiniteError of a refused control step, worded as the object-by-object loop."""
    from ..compiled import BAD_INPUT, BAD_TORQUE, BAD_WRENCH

    if code == BAD_WRENCH:
        raise NonFiniteError("wrench", wrench, k)
    if code == BAD_INPUT:
        for what, value in (("q", q), ("x", x_vec), ("dq", dq), ("x_c", x_c)):
            if not np.isfinite(value).all():
                raise NonFiniteError(what, value, k)
        raise NonFiniteError("x_c_dot or x_c_ddot", x_c, k)
    if code == BAD_TORQUE:  # worded as InnerController.step
        if np.isfinite(tau).all():
            raise NonFiniteError("torque (overflow)", tau, k)
        raise NonFiniteError("torque", tau, k)


class _CoreLoop(_FusedLoop):
    """The whole trial in one call of the compiled core (``cpp/include/dqadmittance/trial.hpp``):
    plant (MuJoCo's C API on the plant's own MjModel/MjData, or the ideal plant's RK4), sensor
    model with the plant's own seeded noise draws, guard, estimator, model terms, control step,
    saturation, log rows and the safety monitor, with the GIL released; progress and Ctrl-C are
    served every ``_CORE_CHUNK`` steps. The same log rows as :class:`_FusedLoop` (bit-identical,
    tests/sim/test_core_trial.py); afterwards every Python object (plant, guard, safety,
    estimator, admittance, controller) holds the state the Python loop would have left.

    Taken by ``run_trial`` for the built-in controllers with the compiled backend, unless
    :meth:`refusal` gives a reason to run the Python fused loop instead. A Ctrl-C
    (KeyboardInterrupt, raised at the next chunk boundary) abandons the trial as in the Python
    loop, but the Python objects are then not brought up to the interrupted state."""

    def __init__(self, T: int, n: int, controller, admittance, safety):
        self._init_rows(T, n, controller, admittance, safety)  # the core builds its own control step

    @staticmethod
    def refusal(controller, admittance, plant, on_step, model) -> str | None:
        """Why this trial cannot run in the core (None: it can)."""
        from .ideal import IdealPlant
        from .mujoco_plant import MujocoPlant

        if on_step is not None:
            return "on_step is called from Python after every step"
        if not _FusedLoop.handles(controller, admittance):
            return "a custom controller or the NumPy backend (the object-by-object loop)"
        if getattr(controller, "n", 7) != 7 or model.n != 7:
            return "the core loop is instantiated for 7 joints"
        if model.dq_backend != "pinocchio":
            return "the dqrobotics DQ backend of the model terms (the core computes them through Pinocchio)"
        if type(plant) is MujocoPlant:
            if plant.surface is not None:
                return "a contact surface (its contact force is read in Python)"
            return None
        if type(plant) is IdealPlant:
            if plant.pushes or plant._wrench is not None:
                return "pushes or an external wrench on the ideal plant (mapped through NumPy's BLAS)"
            return None
        return f"a plant of type {type(plant).__name__}"

    def run(self, plant, estimator, model, x_d, meas, bar) -> None:
        from ..compiled import KIND_TAC, native
        from ..robots.core_model import model_spec
        from .ideal import IdealPlant

        c, a, safety, guard, T = self.controller, self.admittance, self.safety, self.guard, self.T
        _core = native()
        ideal = type(plant) is IdealPlant
        if ideal:
            core_plant = _core.IdealPlant(model_spec(plant.robot.pin_model, plant.robot.effector_frame_id), plant.Ts,
                                          plant.substeps)
            q, dq = plant.true_state()
            core_plant.set_state(plant._steps, q, dq)
            sensor, normals = None, np.zeros((T, 0))
        else:
            core_plant = plant.core_plant()
            sensor = plant._sensor
            normals = plant.core_normals(T - 1)
        tac = self.kind == KIND_TAC  # TAC and TAC without D̄ (its conditioning off)
        inner = dict(
            kind=self.kind, Ts=c.Ts, kp=c._kp, kd=c._kd, ki=c._ki, integral_limit=c.integral_limit,
            rcond=c._pinv_args[0], dls_epsilon=c._pinv_args[1], dls_lambda_max=c._pinv_args[2],
            null_space_damping=c.null_space_damping, alpha=c.alpha if tac else 0.5,
            L=c.L if tac else np.full(7, 0.1), Lambda=c.Lambda if tac else np.full(7, 10.0),
            fig3=c._fig3 if tac else True, conditioning=c.conditioning if tac else True,
            rate_limit=c.rate_limit if tac else math.inf, clip_to_region=c.clip_to_region if tac else False,
        )
        a_hat = c.a_hat if tac else np.zeros(7)
        adm = dict(ad=a._ad, bd=a._bd, a_low=a._a_low, m_inv=a._m_inv, state=a._state, x_c=a._x_c_vec, sign=a._sign)
        ref = self.reference
        progress = None
        if bar is not None:
            def progress(rows):
                bar.update(rows - bar.n)
        f = np.ascontiguousarray
        res = _core.run_trial_loop(
            core_plant, sensor, guard._core, estimator._core, model_spec(model.pin_model, model.effector_frame_id), adm,
            inner, f(c.integral), f(a_hat), f(safety.tau_max), safety.saturated_per_joint, safety._monitor,
            self.buffer, self.push_log, normals,
            None if ref is None else f(ref[0]), None if ref is None else f(ref[1]), None if ref is None else f(ref[2]),
            np.array(vec8(x_d), dtype=float), f(meas.q, dtype=float), f(meas.wrench, dtype=float), progress, _CORE_CHUNK,
        )
        # hand the state back: the Python objects as the Python loop would leave them
        self.rows = int(res["rows"])
        if ideal:
            plant._q, plant._dq = core_plant.q, core_plant.dq
            plant._steps = int(core_plant.steps)
            plant._t = plant._steps * plant.Ts
        else:
            plant.adopt_core_state(core_plant)
            plant.adopt_core_normals(int(res["measures"]))
        a._state[:] = res["adm_state"]
        a._x_c_vec[:] = res["adm_x_c"]
        c.integral = np.array(res["integral"])
        if tac:
            c.a_hat = np.array(res["a_hat"])
        safety.saturated_steps += int(res["saturated_steps"])
        if self.rows:
            safety.last_saturated = bool(res["last_saturated"])
        guard.events += int(res["sensor_events"])
        guard.encoder_held += int(res["encoder_held"])
        guard.ft_held += int(res["ft_held"])
        for step, sensor_id, ch, value, why in res["first_events"]:
            if len(guard.first_events) < guard.MAX_LISTED:
                shown = value if math.isfinite(value) else repr(value)
                guard.first_events.append({"step": int(step), "sensor": ("encoder", "ft")[sensor_id], "channel": int(ch),
                                           "value": shown, "why": _GUARD_WHY[why]})
        stop, k = int(res["stop"]), int(res["stop_step"])
        if stop == _STOP_NONE:
            return
        if stop == _STOP_SENSOR:  # the guard still holds the failing reading's event
            _tb = _core.testbed
            guard._handle(_tb.ENC_FAULT if res["stop_sensor"] == 0 else _tb.FT_FAULT, meas, k)
        if stop in (_STOP_BAD_INPUT, _STOP_BAD_WRENCH, _STOP_BAD_TORQUE):
            from ..compiled import BAD_INPUT, BAD_TORQUE, BAD_WRENCH

            code = {_STOP_BAD_INPUT: BAD_INPUT, _STOP_BAD_WRENCH: BAD_WRENCH, _STOP_BAD_TORQUE: BAD_TORQUE}[stop]
            _raise_control_error(code, k, res["stop_q"], res["stop_dq"], res["stop_x"], a._x_c_vec, res["stop_tau"],
                                 res["stop_wrench"])
        if stop == _STOP_PLANT_TORQUE:
            raise DivergenceError(f"non-finite torque {np.asarray(res['stop_tau'])}", k)
        if stop == _STOP_UNSTABLE:
            raise DivergenceError(plant.unstable_reason(core_plant.unstable_warnings), k)
        if stop == _STOP_STATE:
            raise DivergenceError("non-finite joint state", k)
        j = safety._monitor.joint
        dq_true = res["dq_true"]
        if stop == _STOP_SPEED:  # worded as Safety.check
            raise DivergenceError(
                f"joint {j + 1} speed {dq_true[j]:.3g} rad/s beyond the bound {safety.speed_bound[j]:.3g} rad/s "
                f"({safety.speed_bound_factor:g} x the limit)",
                k,
            )
        raise SafetyStopError(
            f"speed reflex: joint {j + 1} speed {dq_true[j]:.3g} rad/s beyond its limit {safety.qd_max[j]:.3g} rad/s", k
        )


def _md_events(arrays: dict) -> dict:
    """TAC's count of logged steps with M + D̄ not positive definite (``diag_md_indefinite``):
    ``{"md_indefinite_steps": k}``; ``{}`` for the other controllers."""
    flags = arrays.get("diag_md_indefinite")
    return {} if flags is None else {"md_indefinite_steps": int(np.count_nonzero(flags))}


def run_trial(
    spec: TrialSpec,
    plant: str | Plant = "mujoco",
    progress: bool = False,
    *,
    controller: Any = None,
    on_divergence: str = "raise",
    backend: str = "compiled",
    on_step: Callable[[int, Plant], Any] | None = None,
    core: bool | None = None,
) -> TrialLog:
    """Run one trial (see the module docstring) and return its :class:`TrialLog`.

    Args:
        spec: the trial.
        plant: ``"mujoco"`` (default) | ``"ideal"`` | a :class:`Plant` instance (tests).
        progress: show a tqdm progress bar.
        controller: an ``InnerController`` instance to use instead of
            ``make_controller(spec.controller, ...)`` (tests, custom loops).
        on_divergence: ``"raise"`` (default: :class:`DivergenceError` with ``.log``) or
            ``"return"`` (return the partial log, ``meta["status"] == "diverged"``). A
            ``"safety_stop"`` or ``"sensor_fault"`` is always returned.
        backend: ``"compiled"`` (default: steps 4–6 up to the saturation and the log row of
            each step in one compiled call, for the built-in controllers) or ``"numpy"`` (the readable reference
            path of the admittance and the controller, object by object). The two give the same
            log to round-off (tested).
        on_step: optional ``on_step(k, plant)``, called after step k's torque is applied and
            the new state checked (a live view, e.g. :mod:`dqadmittance.sim.viewer`); it must not
            change the plant's state. None (default): the loop is untouched.
        core: where the loop runs for the built-in controllers with the compiled backend.
            ``None`` (default): the whole trial in one call of the compiled C++ core
            (``cpp/include/dqadmittance/trial.hpp``; bit-identical to the Python fused loop,
            tested) wherever it applies, else the Python loop; ``False``: the Python fused loop;
            ``True``: the core, or :class:`InvalidInputError` saying why it does not apply.
            The core does not apply, and the Python loop runs (same results, slower), with
            ``on_step`` (called from Python every step), a custom controller or
            ``backend="numpy"``, a plant instance other than a plain :class:`MujocoPlant` or
            :class:`IdealPlant`, a contact surface (its contact force is read in Python every
            step), or pushes on the ideal plant (mapped to joint torques through NumPy's BLAS,
            whose last bits a C++ loop cannot reproduce).
    """
    from ..admittance import Admittance
    from ..compiled import BACKENDS

    if not isinstance(spec, TrialSpec):
        raise InvalidInputError(f"spec must be a TrialSpec, got {type(spec).__name__}")
    if on_divergence not in ("raise", "return"):
        raise InvalidInputError(f"on_divergence must be 'raise' or 'return', got {on_divergence!r}")
    if backend not in BACKENDS:
        raise InvalidInputError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if core not in (None, True, False):
        raise InvalidInputError(f"core must be None, True or False, got {core!r}")
    if on_step is not None and not callable(on_step):
        raise InvalidInputError(f"on_step must be callable as on_step(k, plant), or None; got {type(on_step).__name__}")
    if controller is not None:
        # the documented interface (reset, step -> Command); an InnerController's n and Ts must be the trial's
        if not (callable(getattr(controller, "step", None)) and callable(getattr(controller, "reset", None))):
            raise InvalidInputError(
                f"controller must have the InnerController interface (reset(), step(q, dq, ref, terms, k)), "
                f"got {type(controller).__name__}"
            )
        n_c, ts_c = getattr(controller, "n", 7), getattr(controller, "Ts", spec.Ts)
        if n_c != 7 or ts_c != spec.Ts:
            raise InvalidInputError(
                f"controller has n = {n_c}, Ts = {ts_c:g} s; allowed: the trial's n = 7, Ts = {spec.Ts:g} s"
            )
    plant_name = plant if isinstance(plant, str) else type(plant).__name__
    if isinstance(plant, str) and plant not in PLANTS:
        raise UnknownNameError("plant", plant, PLANTS)
    cfg = spec.testbed_config
    ctrl_armature = cfg.controller_armature_vector(robot_choice.rotor_inertia(spec.robot, spec.robot_effector))
    model = robot_choice.robot_model(spec.robot, spec.robot_effector, armature=ctrl_armature, link_scale=cfg.link_scale)
    the_plant = make_plant(spec, plant)
    n, Ts, T = model.n, spec.Ts, spec.steps
    if abs(the_plant.Ts - Ts) > 1e-12:
        raise InvalidInputError(f"the plant's Ts {the_plant.Ts} differs from the spec's {Ts}")
    if controller is None:
        from ..controllers import make_controller

        controller = make_controller(spec.controller, n=n, Ts=Ts, backend=backend, **spec.controller_options)
    admittance = Admittance(
        M_d=spec.M_d, B_d=spec.B_d, K_d=spec.K_d, Ts=Ts, shortest_path=spec.shortest_path, backend=backend
    )
    estimator = BackwardDifference(n, Ts, spec.velocity_filter_hz)
    safety = Safety.for_robot(model, spec.speed_bound_factor, cfg.speed_reflex)
    guard = SensorGuard(model, Ts, cfg, spec.sensor_faults, spec.speed_bound_factor)

    the_plant.reset(np.asarray(spec.q0))
    meas, first_fault = the_plant.measure(), None
    try:
        meas = guard.read(meas, 0)
    except SensorFaultError as err:  # no plausible first reading: nothing to start from
        first_fault = err
        meas = type(meas)(meas.t, np.asarray(spec.q0, dtype=float), np.zeros(6))
    x0 = model.fkm(estimator.update(meas.q)[0])
    estimator.reset()
    reference = bound_trajectory = None
    if spec.trajectory is not None:
        bound_trajectory = spec.trajectory.bind(vec8(x0), _checked_fkm(model))
        reference = bound_trajectory.table(Ts * np.arange(T, dtype=float))
        x_d = _unit_dq(reference[0][0])
    elif spec.q_d is not None:
        x_d = model.fkm(np.asarray(spec.q_d))
    elif spec.x_d is not None:
        x_d = DQ(np.asarray(spec.x_d))
    else:
        x_d = x0
    x_c0 = x0 if spec.initial_condition == "x0" else x_d
    admittance.reset(x_d, x_c0)
    controller.reset()

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=T, unit="step", desc=f"{spec.controller} {plant_name}", mininterval=0.5, leave=False)
    loop = _FusedLoop if _FusedLoop.handles(controller, admittance) else _ObjectLoop
    refused = _CoreLoop.refusal(controller, admittance, the_plant, on_step, model)
    if refused is None and cfg.wrench_source == "observer":
        refused = "the momentum observer's wrench (sim.testbed.wrench_source = 'observer') is computed in the Python loop"
    if core and refused is not None:
        raise InvalidInputError(f"core=True, but the compiled core loop does not apply: {refused}; allowed: core=None or False")
    if core is not False and refused is None:
        loop = _CoreLoop
    runner = loop(T, n, controller, admittance, safety)
    runner.read = guard.read
    runner.guard = guard
    runner.reference = reference
    runner.push_log = push_log = None
    if spec.push:  # the applied push of each step (the plant's, at its measure())
        push_log = np.zeros((T, 6))
        push_log[0] = the_plant.push_wrench
        runner.push_log = push_log  # the core loop logs the rest itself
        guard_read = guard.read

        def _read_and_log_push(meas, k):
            push_log[k] = the_plant.push_wrench
            return guard_read(meas, k)

        runner.read = _read_and_log_push
    observer = None
    if cfg.wrench_source == "observer":  # the admittance gets the observer's estimate (issue 21)
        from .momentum_observer import ObserverWrench

        observer = ObserverWrench(model, the_plant, cfg, Ts, T, spec.velocity_filter_hz, spec.seed)
        meas = observer.replace(meas, 0)
        read_ft = runner.read

        def _read_observer(meas, k):
            return observer.replace(read_ft(meas, k), k)

        runner.read = _read_observer
        end_step_ft = runner._end_step

        def _end_step_applied(k, tau, plant, bar):
            observer.applied(tau)  # the drive's torque over the period that starts now
            return end_step_ft(k, tau, plant, bar)

        runner._end_step = _end_step_applied
    if on_step is not None:
        end_step = runner._end_step

        def _end_step_then_hook(k, tau, plant, bar):
            q_true = end_step(k, tau, plant, bar)
            on_step(k, plant)
            return q_true

        runner._end_step = _end_step_then_hook  # both loops call self._end_step once per step
    status, reason, stop_step = "ok", "", None
    try:
        if first_fault is not None:
            raise first_fault
        runner.run(the_plant, estimator, model, x_d, meas, bar)
    except SensorFaultError as err:
        status, reason, stop_step = "sensor_fault", err.reason, err.step
    except SafetyStopError as err:
        status, reason, stop_step = "safety_stop", err.reason, err.step
    except (DivergenceError, NonFiniteError) as err:
        status = "diverged"
        reason = err.reason if isinstance(err, DivergenceError) else str(err)
        stop_step = err.step if err.step is not None else runner.rows
        if isinstance(err, DivergenceError) and err.step is not None and err.step < 0:
            stop_step = runner.rows
    finally:
        if bar is not None:
            bar.update(runner.rows - bar.n)
            bar.close()
    rows = runner.rows
    arrays = {"t": Ts * np.arange(rows, dtype=float)}
    arrays.update(runner.arrays())
    arrays["x_d"] = np.tile(vec8(x_d), (rows, 1)) if reference is None else reference[0][:rows].copy()
    # d(t) = ‖vec8(x − x_c)‖, for all logged steps at once
    arrays["d"] = np.linalg.norm(arrays["x"] - arrays["x_c"], axis=1)
    arrays = {key: arrays[key] for key in LOG_FIELDS} | {k: v for k, v in arrays.items() if k.startswith("diag_")}
    if push_log is not None:
        arrays["push_wrench"] = push_log[:rows].copy()
    if observer is not None:  # the F/T reading beside the estimate the admittance got (wrench_eff)
        arrays.update(observer.arrays(rows))
    meta = {
        "controller": spec.controller,
        "seed": spec.seed,
        "preset": cfg.name,
        "plant": plant_name,
        "backend": getattr(controller, "backend", backend),
        "status": status,
        "reason": reason,
        "stop_step": stop_step,
        "steps": rows,
        "saturated_steps": int(safety.saturated_steps),
        "events": {**safety.events(), "sensor_events": int(guard.events), **_md_events(arrays)},
        "safety": safety.summary(),
        "sensor": guard.summary(),
        "duration": spec.duration,
        "Ts": Ts,
        "plant_armature": _jsonable(getattr(the_plant, "armature", None)),
        "controller_armature": _jsonable(ctrl_armature),
        "spec": spec.to_dict(),
        "versions": _versions(),
    }
    meta.update(judge_outcome(meta, cfg))  # outcome / limits beside the status (.outcome)
    if bound_trajectory is not None:  # its poses resolved (start = x(0), joint-space poses through fkm)
        meta["trajectory"] = bound_trajectory.to_dict()
    log = TrialLog(arrays, meta)
    if status == "diverged" and on_divergence == "raise":
        raise DivergenceError(reason, stop_step, log)
    return log


__all__ = ["CONTROLLER_NAMES", "LOG_FIELDS", "LOG_FORMAT", "LOG_PRECISIONS", "Q_PAPER", "TrialLog", "TrialSpec", "make_plant", "run_trial"]
