"""What the simulated testbed has that the controller does not know: :class:`TestbedConfig`.

Four presets (:func:`get_preset`): ``ideal`` and ``lwr4`` for the KUKA LWR4+ (below), ``panda``
and ``panda-ideal`` for the Franka Emika Panda (see *Panda presets* further down).

``ideal``
    Every imperfection off: no friction, no sensor noise or bias, no tool, the controller's
    model equals the plant (same link parameters, same armature). The plant still has the
    reflected rotor inertia of ``lwr4`` (10 % of the published values): with the link-side
    model alone the paper's gains are unstable at Ts = 5 ms (``K_Dq Ts / M₇₇ ≈ 400``, see
    ``robots/lwr4/SOURCES.md``), so armature is part of the arm, not an imperfection —
    here the controller knows it exactly.

``lwr4``
    A realistic LWR4+ behind its joint-torque loop. Values and reasons:

    * **Friction** — 10 % of the motor-side values identified by Jubien et al. 2014
      (``RobotParams.viscous``/``.coulomb``: 14.4…1.6 N m s/rad, 11.9…4.72 N m) is kept, i.e.
      1.44…0.16 N m s/rad and 1.19…0.47 N m. The LWR4+ commands joint torque through an inner
      torque loop on the link-side torque sensors; with torque-feedback gain K_T the motor-side
      friction and rotor inertia seen from a torque command shrink by about 1/(1 + K_T)
      (Albu-Schäffer, Ott, Hirzinger, IJRR 2007, the LWR's own controller). K_T is not
      published; K_T ≈ 9 (a factor 10) is our assumption, exposed for sweeps.
    * **Reflected rotor inertia** — the same 10 % of Jubien's values for joints 3–7
      (2.01, 1.92, 0.776, 0.391, 0.399 kg m²). Joints 1–2 are not separable in that
      identification; we use joint 3's value (2.01 kg m²) for them (they carry drives at least
      as large), so the plant has 0.201, 0.201, 0.201, 0.192, 0.0776, 0.0391, 0.0399 kg m².
    * **Controller armature** — the controller's model knows a round nominal 0.1 kg m² on every
      joint (the value the project's stability sketch used): it underestimates joints 1–4 by
      about half and overestimates the wrist (joints 5–7) by 1.3–2.6×.
    * **Link parameters** — the controller's link masses and inertias are 10 % too large
      (``link_scale = 1.1``; published LWR4 inertial models differ by more than that).
    * **Encoders** — quantisation 1e-5 rad (assumed: motor-side encoder behind the 160:1
      harmonic drive; no public LWR4+ figure) plus white noise of 2e-6 rad std.
    * **F/T sensor** — white noise 0.06 N / 0.0015 N m std (about one count of an ATI Mini45,
      1/16 N and 1/752 N m) and an offset (``ft_bias``: 0.05, −0.03, 0.08 N; 1e-3, −1e-3,
      5e-4 N m), identified and removed with the tool by the calibration (below; left in the
      reading with ``tool_compensation = "exact"``, as before the calibration).
    * **F/T low-pass** — 5 Hz first-order (F/T sensors filter in their DSP; ATI's Net F/T
      offers low-pass settings down to a few Hz). Needed: the sensor also measures the inertial
      forces of everything beyond it (tool, payload), and the admittance's ẍ_c responds to the
      wrench without delay. Its apparent translational mass is M_d/4 = 0.375 kg (y holds half
      the translation and Γ_t = 2 f), less than the 0.44 kg payload, and TPID/TAC amplify ẍ_c
      in low-inertia directions; with the one-period sampling delay that loop is unstable
      unfiltered (measured: TPID and TAC diverge within 1–2 s of attaching the payload; at
      10 Hz TAC still diverges at ~6 s; at 5 Hz all three run a 12 s trial).
    * **Tool plate** — a 0.1 kg aluminium disc (r = 4 cm, h = 1 cm) at the flange, part of the
      plant; the controller's model does not include it (its integral term absorbs the 1 N
      weight). The F/T reading removes its weight and the sensor's offsets with the model
      *identified* by ``dqadmittance calibrate`` on this testbed (:mod:`.ft_calibration`; shipped
      ``sim/calibration/lwr4_tool.toml``: 0.09984 kg, CoM 5.002 mm, offsets within 0.001 N and
      5e-5 N m of ``ft_bias``), not its true one: the residual is the identification's error.
      ``tool_compensation = "exact"`` (the ideal presets' option) removes the true weight and
      leaves ``ft_bias`` in, as before the calibration.

    * **Integrator** — ``implicitfast`` at 1 ms (MuJoCo's recommended integrator for damped,
      frictional joints; one dynamics evaluation per sub-step instead of RK4's four: measured
      1.2–1.5× faster trials, final d equal to 2 digits). ``ideal`` keeps RK4, which matches
      the exact-model plant to ~1e-14 rad.

Sensor plausibility checks and the speed reflex (both presets; what the *controller* does with
its readings — :class:`~dqadmittance.sim.safety.SensorGuard`, :class:`~dqadmittance.sim.safety.Safety`):

* **Encoder** — a reading is implausible if non-finite, more than ``encoder_range_margin``
  (1 rad) outside the joint range, or if it moved from the last good reading by more than
  ``(h + 1) × encoder_jump_factor × q̇_max,i × Ts + (resolution + 10 σ)`` (h: readings held
  since). ``encoder_jump_factor = 10`` is twice the divergence bound (5 × q̇_max): a joint that
  the divergence check still lets run is never called a sensor fault (enforced: the factor must
  exceed the trial's ``speed_bound_factor``). The range margin is wide because the simulated
  joint limits are soft (MuJoCo limit constraint): measured, a joint driven into its limit at
  full torque penetrates it by up to 0.73 rad (joint 5, full travel), 0.08–0.19 rad from 0.3 rad
  away; for a real arm (hard stops a few degrees past the limits) ~0.05 rad would do.
* **F/T** — implausible if non-finite, beyond ``ft_range`` (the calibrated range of an ATI Mini45
  SI-145-5, the sensor whose resolution the noise above uses: ±145 N Fx/Fy, ±290 N Fz, ±5 N m;
  ati-ia.com, Mini45 "Ranges and Resolutions"), or if it changed from its last good value by more
  than ``(h + 1) × rate × Ts + 10 σ``. ``ft_rate_limit = "auto"`` derives the rate from the
  sensor's own low-pass: an in-range reading through ``a = exp(−2π f_c Ts)`` changes by at most
  ``(1 − a) × 2 × range`` per period (42 N, 84 N and 1.45 N m at 5 Hz, 5 ms); with no filter the
  range check alone applies. A bias or a spike within these bounds is indistinguishable from a
  real force and is passed on.
* **Hold** — an implausible channel is replaced by its last good value for at most
  ``sensor_hold_time`` (20 ms, 4 periods at 5 ms); the next implausible reading of that channel
  stops the trial with status ``"sensor_fault"``. Every held reading is counted
  (``log.meta["events"]["sensor_events"]``). ``sensor_checks = False`` passes every finite
  reading on unchecked (a non-finite one still stops the trial as ``"sensor_fault"``: no NaN is
  passed to the controller).
* **Speed reflex** — ``speed_reflex = True`` stops the trial with status ``"safety_stop"`` when a
  joint exceeds its published speed limit, as the LWR4+ does; off by default (the paper's
  comparison runs on; the overspeed steps are counted either way).

Panda presets (``robot = "panda"``: only a Panda trial takes them; control at Ts = 1 ms as the
real arm's FCI, physics step 1 ms). Values and reasons:

* **Friction** — Gaz et al. (RA-L 2019) identify a sigmoidal friction
  ``φ1/(1+exp(−φ2(q̇+φ3))) − φ1/(1+exp(−φ2 φ3))`` (``robots/panda/params.yaml``). The testbed's
  friction model is Coulomb (``frictionloss``, with stiction) + viscous: the plant gets its
  Coulomb-equivalent ``RobotParams.coulomb = φ1/2`` (0.27, 0.44, 0.32, 0.64, 0.42, 0.15, 0.28 N m:
  the sigmoid's step φ1 split evenly between its two levels) and no viscous term (the model has
  none). Gaz et al. identified it from the arm's link-side joint torques, i.e. it is the friction
  that is left *behind* Franka's joint-torque loop, so ``panda`` keeps all of it
  (``friction_coulomb_fraction = 1``; sweepable). Not modelled: its asymmetry (≤ 0.15 N m) and
  its smooth transition (~1/φ2 ≈ 0.06–0.2 rad/s).
* **Rotor inertia** — not published for the Panda (Gaz et al. identify a link-side model). The
  table's nominal 0.1 kg m² per joint is an assumption (the armature of MuJoCo Menagerie's Panda);
  like the LWR4+'s, the torque loop hides most of it from a torque command: the plant keeps 10 %
  (0.01 kg m²), and the controller's model knows the same nominal fraction
  (``controller_armature = 0.01``).
* **Link parameters** — the controller's link masses and inertias are 10 % too large.
* **F/T sensor** — the Panda has no wrist F/T sensor (its external wrench is *estimated* from the
  joint torques and the model, ``O_F_ext_hat_K``, as wrong as the model and the friction are: the
  Coulomb-equivalent alone is 0.15–0.64 N m per joint, newtons at the flange — too coarse for an
  admittance on a 0.44 kg payload). ``panda`` models an external ATI Mini45 on the flange, the same
  noise, bias, 5 Hz low-pass and range as ``lwr4``, with its 0.1 kg adapter/tool plate, compensated
  with the same shipped calibration (the tool model and offsets belong to the sensor and plate,
  not to the arm; ``dqadmittance calibrate --preset panda --poses FILE`` identifies them on the Panda).
* **Encoders** — quantisation 1e-5 rad and 2e-6 rad noise (assumed, as ``lwr4``: Franka publishes
  no encoder resolution).
* **Integrator** — ``implicitfast`` at 1 ms (``panda-ideal``: RK4, every imperfection off,
  controller model = plant).

Overrides: ``get_preset("lwr4").replace(friction_coulomb_fraction=0.2)`` (validated).
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InvalidInputError, UnknownNameError

N_JOINTS = 7
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")


#: the smallest physics step [s]: below, a trial takes hours for no accuracy gained
MIN_TIMESTEP = 1e-5


def _nonneg(value: Any, name: str) -> float:
    from ..validation import real_number

    v = real_number(value, name, "a finite number >= 0")
    if v < 0:
        raise InvalidInputError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def _scalar_or_vector(value: Any, n: int, name: str, positive: bool) -> float | tuple[float, ...]:
    """A non-negative (or positive) scalar, or a tuple of n of them (canonical, JSON-able)."""
    from ..validation import real_array

    arr = real_array(value, name, f"a number or {n} numbers")
    if not (arr.ndim == 0 or arr.shape == (n,)):
        raise InvalidInputError(f"{name} must be a scalar or a sequence of {n} numbers, got {value!r}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or (positive and np.any(arr == 0)):
        raise InvalidInputError(f"{name} must be finite and {'> 0' if positive else '>= 0'}, got {value!r}")
    return float(arr) if arr.ndim == 0 else tuple(float(v) for v in arr)


def _flag(value: Any, name: str) -> bool:
    """A boolean (True/False, or 1/0: configuration tables take numbers)."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, float, np.integer, np.floating)) and value in (0, 1):
        return bool(value)
    raise InvalidInputError(f"{name} must be True/False (or 1/0), got {value!r}")


def _positive_six(value: Any, name: str, what: str) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float) if not isinstance(value, (str, bool)) else np.zeros(0)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InvalidInputError(f"{name} must be 6 positive finite numbers {what}, got {value!r}")
    return tuple(float(v) for v in arr)


#: the largest lateral (flange x-y) centre of mass an identified tool model may have [m]: the
#: sensor model (C++ ``SensorParams``) carries the tool's CoM on the flange z axis, so the lateral
#: part is not applied; below 1 mm (the issue's accuracy) its torque is < 1e-3 N m per kg
LATERAL_COM_LIMIT = 1e-3


def _tool_compensation(value: Any) -> Any:
    """``"exact"``, ``"none"``, or an identified tool model as 10 numbers (mass, com x3, force
    offset x3, torque offset x3): from a ``ToolModel``, 10 numbers, or a calibration file (a path
    ending in ``.toml``, read now: the configuration holds the values)."""
    from pathlib import Path

    from .ft_calibration import ToolModel, read_tool_file

    if isinstance(value, str) and value in ("exact", "none"):
        return value
    if isinstance(value, Path) or (isinstance(value, str) and value.lower().endswith(".toml")):
        tool = read_tool_file(value)
    elif isinstance(value, ToolModel):
        tool = value
    elif isinstance(value, str):
        raise InvalidInputError(
            f"tool_compensation must be 'exact', 'none', a calibration file (.toml) or 10 numbers, got {value!r}"
        )
    else:
        tool = ToolModel.from_tuple(value)
    lateral = float(np.hypot(tool.com[0], tool.com[1]))
    if lateral > LATERAL_COM_LIMIT:
        raise InvalidInputError(
            f"tool_compensation: the tool's centre of mass is {1e3 * lateral:.3g} mm off the flange z axis; the "
            f"testbed's sensor model applies at most {1e3 * LATERAL_COM_LIMIT:g} mm (it carries the CoM on that axis)"
        )
    return tool.as_tuple()


def check_robot_name(name: Any) -> str:
    """``name`` if it is a known robot (``dqadmittance.robots.ROBOTS``), else :class:`UnknownNameError`."""
    from ..robots import ROBOTS

    if not isinstance(name, str) or name not in ROBOTS:
        raise UnknownNameError("robot", str(name), ROBOTS)
    return name


#: the wrench inputs of a trial (TestbedConfig.wrench_source) and the observer's friction models
WRENCH_SOURCES = ("ft", "observer")
OBSERVER_FRICTION = ("none", "plant")


@dataclass(frozen=True)
class TestbedConfig:
    """The simulated testbed's imperfections (what the controller does not know). SI units.

    Attributes:
        name: preset name (``"custom"`` after an override that changes values).
        friction_viscous_fraction: fraction of ``RobotParams.viscous`` (motor side, Jubien 2014)
            the plant keeps as joint damping [-].
        friction_coulomb_fraction: fraction of ``RobotParams.coulomb`` kept as Coulomb friction
            (MuJoCo ``frictionloss``, with stiction) [-].
        rotor_inertia_fraction: fraction of ``RobotParams.rotor_inertia`` kept as armature [-].
        rotor_inertia_j12: value used for joints 1–2, which have no published rotor inertia
            [kg m²] (multiplied by the fraction like the others).
        controller_armature: the armature the controller's model has [kg m²]: a scalar, one per
            joint, or ``"plant"`` for exactly the plant's.
        link_scale: factor on the controller model's link masses and inertias (scalar or per
            link) — its relative link-parameter error.
        encoder_resolution: encoder quantisation step [rad] (0: none).
        encoder_noise: encoder white-noise standard deviation [rad], added before quantisation.
        ft_force_noise, ft_torque_noise: F/T white-noise std [N], [N m].
        ft_bias: F/T bias (the sensor's offset) ``[f; m]`` [N, N m] (sensor frame), 6 numbers;
            an identified ``tool_compensation`` removes its estimate (``residual_ft_bias``).
        ft_filter_hz: cut-off of the F/T sensor's first-order low-pass [Hz] (0: none), applied
            to the reading once per control period (``a = exp(−2π f_c Ts)``).
        tool_mass: mass of the tool plate at the flange [kg] (0: no tool).
        tool_radius, tool_height: the plate's size (a cylinder along the flange z axis) [m].
        timestep: physics step [s], in [1e-5, 1e-3] (``MIN_TIMESTEP``); the control period must be
            a multiple of it, at most 1000 of them (``trial.MAX_SUBSTEPS``).
        integrator: MuJoCo integrator (default ``"RK4"``).
        sensor_checks: check the encoder and F/T readings for plausibility (default True; see
            the module docstring). Booleans; 1/0 are accepted (the ``sim.testbed`` table of a
            configuration takes numbers and strings).
        sensor_hold_time: longest run of consecutive implausible readings of one channel that is
            bridged by its last good value [s] (≥ 0; ``floor(t / Ts)`` readings).
        encoder_range_margin: how far beyond the joint range a reading may be [rad] (≥ 0).
        encoder_jump_factor: an encoder reading may move per period by this many times
            ``q̇_max Ts`` (> the trial's ``speed_bound_factor``) [-].
        ft_range: the F/T sensor's range ``[f; m]`` [N, N m], 6 positive numbers.
        ft_rate_limit: the F/T reading's largest rate of change ``[N/s ×3, N m/s ×3]`` (6
            positive numbers), or ``"auto"``: derived from ``ft_range`` and ``ft_filter_hz``.
        speed_reflex: stop the trial (``"safety_stop"``) when a joint exceeds its speed limit
            (default False). Booleans; 1/0 are accepted.
        limit_saturation_share, limit_joint_limit_steps, limit_overspeed_steps: the stated limits
            a finished trial is judged against (:mod:`.outcome`; they change no simulated value):
            the largest share of control periods with a joint torque clipped to τ_max (default
            0.05), the most periods with a joint within the limit margin of its range (default 0)
            and beyond its speed limit (default 0). A trial that exceeds one is
            ``outcome = "limits_violated"`` beside its status.
        limit_contact_bounces: the most contact-off intervals after the first touch a contact
            trial may have (default 0; a trial that never touches, or is off the surface at its
            end, has lost contact whatever this is).
        wrench_source: the wrench the admittance gets (issue 21): ``"ft"`` (default: the wrist
            F/T sensor, as the paper's testbed) or ``"observer"`` (no F/T sensor: the
            generalized-momentum observer's estimate from the measured joint torques,
            :mod:`.momentum_observer`, docs/WRENCH.md; the trial log keeps the F/T reading as
            ``wrench_ft`` and the estimate as ``wrench_observer``).
        observer_gain: the observer's gain K_O, its bandwidth [1/s] (> 0, default 50).
        observer_friction: the friction model the observer subtracts from the measured torques:
            ``"none"`` (default) or ``"plant"`` (the testbed's own viscous and Coulomb values:
            a perfectly identified friction; Coulomb as F_c tanh(q̇ / 0.01 rad/s)).
        observer_bias_time: the observer's bias is taken at the first control period at or after
            this time [s], with the arm at rest and no push yet; until then the admittance gets
            no wrench (≥ 0; 0: no bias taken, the estimate used from the start).
        joint_torque_noise: white-noise standard deviation of the measured joint torques [N m]
            (≥ 0, default 0). The measured torque is the torque the drive applied over the last
            period (the commanded torque after the motor's limit; docs/WRENCH.md says why).
        tool_compensation: the tool model removed from the F/T reading: ``"exact"`` (the plate's
            true mass and CoM, the sensor's offset left in: the ideal presets' option), ``"none"``
            (the raw sensor: what :mod:`.ft_calibration` reads), or an identified model — a
            calibration file (``.toml``, read when the config is made) or 10 numbers (mass, com,
            force offset, torque offset; sensor frame, SI). ``lwr4``/``panda``: the shipped
            calibration ``sim/calibration/lwr4_tool.toml``.
        robot: the robot this configuration is for (``"lwr4"``, ``"panda"``), or ``None``
            (default: any robot; its fractions apply to the robot's own table). A trial refuses a
            configuration made for another robot.
    """

    name: str = "custom"
    friction_viscous_fraction: float = 0.0
    friction_coulomb_fraction: float = 0.0
    rotor_inertia_fraction: float = 0.1
    rotor_inertia_j12: float = 2.01
    controller_armature: Any = "plant"
    link_scale: Any = 1.0
    encoder_resolution: float = 0.0
    encoder_noise: float = 0.0
    ft_force_noise: float = 0.0
    ft_torque_noise: float = 0.0
    ft_bias: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    ft_filter_hz: float = 0.0
    tool_mass: float = 0.0
    tool_radius: float = 0.04
    tool_height: float = 0.01
    timestep: float = 1e-3
    integrator: str = "RK4"
    sensor_checks: bool = True
    sensor_hold_time: float = 0.02
    encoder_range_margin: float = 1.0
    encoder_jump_factor: float = 10.0
    ft_range: tuple = (145.0, 145.0, 290.0, 5.0, 5.0, 5.0)
    ft_rate_limit: Any = "auto"
    speed_reflex: bool = False
    limit_saturation_share: float = 0.05
    limit_joint_limit_steps: int = 0
    limit_overspeed_steps: int = 0
    limit_contact_bounces: int = 0
    robot: Any = None
    tool_compensation: Any = "exact"
    wrench_source: str = "ft"
    observer_gain: float = 50.0
    observer_friction: str = "none"
    observer_bias_time: float = 0.0
    joint_torque_noise: float = 0.0

    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        if not isinstance(self.name, str) or not self.name:
            raise InvalidInputError(f"name must be a non-empty string, got {self.name!r}")
        if self.robot is not None:
            check_robot_name(self.robot)
        for key in (
            "friction_viscous_fraction",
            "friction_coulomb_fraction",
            "rotor_inertia_fraction",
            "rotor_inertia_j12",
            "encoder_resolution",
            "encoder_noise",
            "ft_force_noise",
            "ft_torque_noise",
            "ft_filter_hz",
            "tool_mass",
        ):
            put(key, _nonneg(getattr(self, key), key))
        for key in ("tool_radius", "tool_height"):
            v = _nonneg(getattr(self, key), key)
            if v == 0:
                raise InvalidInputError(f"{key} must be > 0, got {v}")
            put(key, v)
        ts = _nonneg(self.timestep, "timestep")
        if not MIN_TIMESTEP <= ts <= 1e-3:
            raise InvalidInputError(f"timestep must be in [{MIN_TIMESTEP:g}, 1e-3] s (sub-steps of 10 us to 1 ms), got {ts}")
        put("timestep", ts)
        if not isinstance(self.integrator, str) or self.integrator not in INTEGRATORS:
            raise InvalidInputError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")
        if isinstance(self.controller_armature, str):
            if self.controller_armature != "plant":
                raise InvalidInputError(
                    f"controller_armature must be 'plant', a number or {N_JOINTS} numbers [kg m^2], "
                    f"got {self.controller_armature!r}"
                )
        else:
            put("controller_armature", _scalar_or_vector(self.controller_armature, N_JOINTS, "controller_armature", False))
        put("link_scale", _scalar_or_vector(self.link_scale, N_JOINTS, "link_scale", True))
        from ..validation import real_array

        bias = real_array(self.ft_bias, "ft_bias", "6 finite numbers [f; m]")
        if bias.shape != (6,) or not np.all(np.isfinite(bias)):
            raise InvalidInputError(f"ft_bias must be 6 finite numbers [f; m], got {self.ft_bias!r}")
        put("ft_bias", tuple(float(v) for v in bias))
        for key in ("sensor_checks", "speed_reflex"):
            put(key, _flag(getattr(self, key), key))
        put("sensor_hold_time", _nonneg(self.sensor_hold_time, "sensor_hold_time"))
        put("encoder_range_margin", _nonneg(self.encoder_range_margin, "encoder_range_margin"))
        factor = _nonneg(self.encoder_jump_factor, "encoder_jump_factor")
        if factor == 0:
            raise InvalidInputError(f"encoder_jump_factor must be > 0, got {self.encoder_jump_factor!r}")
        put("encoder_jump_factor", factor)
        put("ft_range", _positive_six(self.ft_range, "ft_range", "[f; m] [N, N m]"))
        if isinstance(self.ft_rate_limit, str):
            if self.ft_rate_limit != "auto":
                raise InvalidInputError(f"ft_rate_limit must be 'auto' or 6 positive numbers [N/s, N m/s], got {self.ft_rate_limit!r}")
        else:
            put("ft_rate_limit", _positive_six(self.ft_rate_limit, "ft_rate_limit", "[N/s, N m/s] (or 'auto')"))
        put("tool_compensation", _tool_compensation(self.tool_compensation))
        if not isinstance(self.wrench_source, str) or self.wrench_source not in WRENCH_SOURCES:
            raise InvalidInputError(f"wrench_source must be one of {WRENCH_SOURCES}, got {self.wrench_source!r}")
        if not isinstance(self.observer_friction, str) or self.observer_friction not in OBSERVER_FRICTION:
            raise InvalidInputError(f"observer_friction must be one of {OBSERVER_FRICTION}, got {self.observer_friction!r}")
        gain = _nonneg(self.observer_gain, "observer_gain")
        if gain == 0:
            raise InvalidInputError(f"observer_gain must be > 0 [1/s], got {self.observer_gain!r}")
        put("observer_gain", gain)
        put("observer_bias_time", _nonneg(self.observer_bias_time, "observer_bias_time"))
        put("joint_torque_noise", _nonneg(self.joint_torque_noise, "joint_torque_noise"))
        share = _nonneg(self.limit_saturation_share, "limit_saturation_share")
        if share > 1:
            raise InvalidInputError(f"limit_saturation_share must be a share in [0, 1], got {self.limit_saturation_share!r}")
        put("limit_saturation_share", share)
        for key in ("limit_joint_limit_steps", "limit_overspeed_steps", "limit_contact_bounces"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer, float)) or not float(v).is_integer() or v < 0:
                raise InvalidInputError(f"{key} must be a whole number of control periods >= 0, got {v!r}")
            put(key, int(v))

    # -- derived --------------------------------------------------------------------------
    def plant_armature(self, rotor_inertia: np.ndarray) -> np.ndarray:
        """The plant's armature [kg m²], shape (7,), from the published ``rotor_inertia``
        (joints with no value — zeros — get ``rotor_inertia_j12``)."""
        ri = np.asarray(rotor_inertia, dtype=float).copy()
        ri[:2] = np.where(ri[:2] > 0, ri[:2], self.rotor_inertia_j12)
        return self.rotor_inertia_fraction * ri

    def controller_armature_vector(self, rotor_inertia: np.ndarray) -> np.ndarray:
        """The controller model's armature [kg m²], shape (7,)."""
        if isinstance(self.controller_armature, str):
            return self.plant_armature(rotor_inertia)
        return np.broadcast_to(np.asarray(self.controller_armature, dtype=float), (N_JOINTS,)).copy()

    def tool_model(self):
        """The tool model the F/T reading is compensated with (:class:`~.ft_calibration.ToolModel`):
        ``"exact"``: the plate's true mass and centre of mass, no offset removed; ``"none"``: nothing
        removed (the raw sensor, as the calibration reads it); else the identified values."""
        from .ft_calibration import ToolModel

        if self.tool_compensation == "exact":
            return ToolModel(self.tool_mass, (0.0, 0.0, 0.5 * self.tool_height))
        if self.tool_compensation == "none":
            return ToolModel(0.0)
        return ToolModel.from_tuple(self.tool_compensation)

    def residual_ft_bias(self) -> np.ndarray:
        """The bias left in the compensated F/T reading ``[f; m]`` (6,): ``ft_bias`` minus the
        identified offsets of ``tool_compensation`` (``ft_bias`` itself for ``"exact"``/``"none"``)."""
        tool = self.tool_model()
        return np.asarray(self.ft_bias, dtype=float) - np.array(tool.force_offset + tool.torque_offset)

    def replace(self, **changes) -> "TestbedConfig":
        """A validated copy with ``changes``; unknown keys raise :class:`InvalidInputError`."""
        known = {f.name for f in dataclasses.fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise InvalidInputError(f"unknown testbed setting(s) {bad}; known: {sorted(known)}")
        new = dataclasses.replace(self, **changes)  # validated; compared on the canonical values
        if "name" not in changes and any(getattr(new, k) != getattr(self, k) for k in changes):
            new = dataclasses.replace(new, name="custom" if self.name == "custom" else f"{self.name}+custom")
        return new

    def to_dict(self) -> dict:
        """JSON-able dict (round-trips through ``TestbedConfig(**d)``)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def _shipped_tool_file():
    from .ft_calibration import SHIPPED_TOOL_FILE

    return SHIPPED_TOOL_FILE


_LWR4 = TestbedConfig(
    name="lwr4",
    friction_viscous_fraction=0.1,
    friction_coulomb_fraction=0.1,
    rotor_inertia_fraction=0.1,
    rotor_inertia_j12=2.01,
    controller_armature=0.1,
    link_scale=1.1,
    encoder_resolution=1e-5,
    encoder_noise=2e-6,
    ft_force_noise=0.06,
    ft_torque_noise=0.0015,
    ft_bias=(0.05, -0.03, 0.08, 1e-3, -1e-3, 5e-4),
    ft_filter_hz=5.0,
    tool_mass=0.1,
    integrator="implicitfast",
    # the plate and the sensor's offsets as identified by `dqadmittance calibrate` on this testbed
    tool_compensation=_shipped_tool_file(),
)

PRESETS: dict[str, TestbedConfig] = {
    "ideal": TestbedConfig(name="ideal"),
    "lwr4": _LWR4,
    # the Panda: the LWR4+ preset's sensors, encoders and tool, with Gaz et al.'s friction kept
    # whole (no viscous term in its Coulomb equivalent) and a 0.01 kg m^2 armature
    "panda": dataclasses.replace(
        _LWR4,
        name="panda",
        friction_viscous_fraction=1.0,  # of a zero viscous-equivalent: no viscous term
        friction_coulomb_fraction=1.0,
        rotor_inertia_j12=0.1,
        controller_armature=0.01,
        robot="panda",
    ),
    "panda-ideal": TestbedConfig(name="panda-ideal", rotor_inertia_j12=0.1, robot="panda"),
    # a URDF arm (dqadmittance.sim.robot_choice): the rigid-body model of the file plus an
    # armature of 0.01 kg m^2 per joint (10 % of an assumed nominal 0.1, as for the Panda: a URDF
    # has no rotor inertia, and without one TPID/TAC diverge at once), the controller's model =
    # the plant's; no friction, noise or tool; any robot may take it
    "urdf": TestbedConfig(name="urdf", rotor_inertia_fraction=0.1, rotor_inertia_j12=0.1),
}


def get_preset(name: str) -> TestbedConfig:
    """The testbed preset ``name`` (``"ideal"`` | ``"lwr4"`` | ``"panda"`` | ``"panda-ideal"`` | ``"urdf"``);
    unknown names list the known."""
    if isinstance(name, TestbedConfig):
        return name
    try:
        return PRESETS[name]
    except (KeyError, TypeError):
        raise UnknownNameError("testbed preset", str(name), list(PRESETS)) from None


@dataclass(frozen=True)
class Payload:
    """An object put on the tool plate at ``t_on`` and taken off at ``t_off`` (paper: 0.44 kg).

    It is a solid box of uniform density resting centred on the plate (its CoM on the flange z
    axis at ``tool_height + size_z/2``, shifted by ``offset`` in the flange x-y plane), rigidly
    held while attached.

    Attributes:
        mass: [kg] (> 0).
        size: box edge lengths (x, y, z) [m]; a scalar means a cube. Default 6 cm cube.
        t_on: attach time [s] (≥ 0); applied at the first control instant ≥ t_on.
        t_off: detach time [s] (> t_on) or ``None`` (never).
        offset: lateral CoM offset (x, y) in the flange frame [m].
    """

    mass: float = 0.44
    size: Any = 0.06
    t_on: float = 0.0
    t_off: float | None = None
    offset: tuple = (0.0, 0.0)

    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        m = _nonneg(self.mass, "payload mass")
        if m == 0:
            raise InvalidInputError("payload mass must be > 0 (use no payload instead)")
        put("mass", m)
        from ..validation import real_array

        size = real_array(self.size, "payload size", "a positive number or 3 positive numbers [m]")
        if size.ndim == 0:
            size = np.full(3, float(size))
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size <= 0):
            raise InvalidInputError(f"payload size must be a positive number or 3 positive numbers [m], got {self.size!r}")
        put("size", tuple(float(v) for v in size))
        put("t_on", _nonneg(self.t_on, "payload t_on"))
        if self.t_off is not None:
            t_off = _nonneg(self.t_off, "payload t_off")
            if t_off <= self.t_on:
                raise InvalidInputError(f"payload t_off must be > t_on, got t_on={self.t_on}, t_off={t_off}")
            put("t_off", t_off)
        off = real_array(self.offset, "payload offset", "2 finite numbers (x, y) [m]")
        if off.shape != (2,) or not np.all(np.isfinite(off)):
            raise InvalidInputError(f"payload offset must be 2 finite numbers (x, y) [m], got {self.offset!r}")
        put("offset", tuple(float(v) for v in off))

    @property
    def inertia_diag(self) -> np.ndarray:
        """Principal inertia about the CoM [kg m²] (uniform box)."""
        a, b, c = self.size
        return self.mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])

    def com(self, tool_height: float) -> np.ndarray:
        """CoM in the flange frame [m]."""
        return np.array([self.offset[0], self.offset[1], tool_height + 0.5 * self.size[2]])

    def attached_at(self, t: float) -> bool:
        return t >= self.t_on - 1e-9 and (self.t_off is None or t < self.t_off - 1e-9)

    def to_dict(self) -> dict:
        return {"mass": self.mass, "size": list(self.size), "t_on": self.t_on, "t_off": self.t_off, "offset": list(self.offset)}




@functools.lru_cache(maxsize=4)
def robot_params(name: str = "lwr4"):
    """The parameter table of robot ``name``, parsed once per process."""
    from ..robots.params import LOADERS

    return LOADERS[check_robot_name(name)]()


def _lwr4_params():
    return robot_params("lwr4")


def robot_model(name: str = "lwr4", armature=0.0, link_scale=1.0):
    """``dqadmittance.robot(name, armature=..., link_scale=...)`` without re-reading the YAML
    table (each table is parsed once per process; the result is identical)."""
    from ..model import RobotModel

    from ..robots.params import _positive_vector

    params = robot_params(name)
    scale = _positive_vector(link_scale, params.n, "link_scale")
    if not np.all(scale == 1.0):
        params = params.scaled(scale)
    return RobotModel(params, armature=armature)


def lwr4_model(armature=0.0, link_scale=1.0):
    """``dqadmittance.lwr4(armature=..., link_scale=...)``: :func:`robot_model` of ``"lwr4"``."""
    return robot_model("lwr4", armature, link_scale)


def published_rotor_inertia(robot: str = "lwr4") -> np.ndarray:
    """``RobotParams.rotor_inertia`` of the robot's table [kg m²] (LWR4+: zeros for joints 1–2;
    Panda: the assumed nominal 0.1, none is published)."""
    return robot_params(robot).rotor_inertia.copy()


__all__ = [
    "INTEGRATORS", "PRESETS", "Payload", "TestbedConfig", "check_robot_name", "get_preset", "lwr4_model",
    "published_rotor_inertia", "robot_model", "robot_params",
]
