"""Experiment configuration: TOML in, validated frozen dataclasses out, the paper's values as defaults.

Resolution order (later wins)::

    defaults (the paper, Section 5)  →  TOML file  →  quick preset (``quick=True``)  →  overrides

Every key is checked: an unknown key, a value of the wrong type or out of range raises
:class:`~dqadmittance.errors.ConfigError` whose message names the dotted key (``campaign.sigma``)
and what is allowed.  ``ExperimentConfig.to_dict()`` is the full resolved configuration
(JSON-able, stored in every results manifest) and ``to_toml()`` writes a file that
:func:`load_config` reads back to an equal configuration.

Readings and choices that the paper leaves open (each also documented on its field):

* ``tac.Lambda`` (Λ of eq. 26) is not given in the paper; default ``10 I₇``: with ``L = 0.1``
  an estimate outside its sub-interval moves towards it at ``L λ = 1 kg m²/s``, i.e. it reaches
  intervals spread over the ~0.3–2.3 kg m² eigenvalue range of the LWR4+ M within ~2 s, and
  the chattering step at the boundary is ``L λ Ts = 0.005 kg m²``.
* ``campaign.sigma``: ``N(q0, 0.5)`` is read as a standard deviation of 0.5 rad per joint,
  independent joints; draws outside the joint limits are rejected and redrawn (whole vector).
* ``campaign.q0``: the paper does not list its three initial configurations.  Ours are chosen
  reachable (effector 0.45–0.48 m above the base plane), well separated (base angle 0, +1.2,
  −1.3 rad; effector positions ~0.9 m apart) and away from the LWR4+ singularities
  (q2 = 0, q4 = 0, q6 = 0: every one of q2, q4, q6 is at least 0.6 rad from 0) and at least
  0.79 rad (1.6 σ) inside the joint limits (±2.09 rad for joints 2, 4, 6), so that fewer than ~6 % of the
  N(q0, 0.5²) draws are rejected.
* ``sim.testbed``: a table of overrides applied on top of the testbed preset ``sim.preset``
  (``get_preset(preset).replace(**testbed)``); every ``TestbedConfig`` field except ``name`` may
  appear (``[sim.testbed]`` / ``friction_coulomb_fraction = 0.2``, or
  ``--set sim.testbed.friction_coulomb_fraction=0.2``).  Empty (the default): the preset as is.
* ``gains.pinv = "dls"`` (not in the paper; default ``"paper"``): a damped least-squares inverse
  in place of J⁺ in every inner loop, ``σ_k/(σ_k² + λ²)`` with ``λ² = (1 − (σ₆/ε)²) λ_max²``
  below ``σ₆ = ε`` and no damping above (Nakamura & Hanafusa 1986; Chiaverini 1997).
  ``gains.dls_epsilon = gains.dls_lambda_max = 0.03`` by default (docs/CONTROLLERS.md).
* ``gains.K_Pq``, ``gains.K_Dq``, ``gains.K_Iq``: a number (× I₇), 7 values (one per joint) or
  ``"auto"``: the gains designed for the arm by :func:`dqadmittance.inner_gains.design_gains`
  (from its model at the trial's Ts and start configuration q0, per controller; docs/GAINS.md),
  resolved when a trial's controller options are made
  (:meth:`~dqadmittance.experiments.trials.TrialRequest.controller_options`). Default: the
  paper's 25, 10, 10 for the LWR4+ (unchanged), ``"auto"`` for every other robot
  (:data:`DESIGNED_GAINS`, in the robot's defaults below); a value given wins, key by key.
* ``[admittance.si]`` (not in the paper): the admittance gains in SI units instead of the DQ-log
  ``M_d``, ``B_d``, ``K_d``: ``mass`` [kg ×3, kg m² ×3], ``stiffness`` [N/m ×3, N m/rad ×3] and
  ``damping`` [N s/m ×3, N m s/rad ×3] *or* ``damping_ratio`` (ζ, ``b = 2 ζ √(k m)``), each 6
  values translation first ``[x, y, z, rx, ry, rz]`` (ros2_controllers' and libfranka's order);
  omitted ones take the paper's value.  Resolved at load time to ``M_d = 4 × mass`` etc. in the
  DQ-log order (docs/GAINS.md), so the resolved configuration (manifests, trial requests, ``to_toml``)
  holds the DQ-log values only.  Refused together with a non-default ``M_d``/``B_d``/``K_d``.
* ``robot`` (not in the paper: its arm is the LWR4+): ``"lwr4"`` (default), ``"panda"`` or the
  path of a 7-joint URDF arm with ``robot_effector`` (its effector link). Where not set, the
  robot chooses ``sim.Ts`` (LWR4+ 5 ms, Panda 1 ms as its FCI, URDF 1 ms), ``sim.preset``
  (``lwr4`` / ``panda`` / ``urdf``, :mod:`dqadmittance.sim.robot_choice`), ``wrench.q0`` and
  ``campaign.q0`` (and ``contact.q0``); the joint limits that bound q0 and the q_d draws are the
  robot's. A URDF arm's q0 defaults are chosen inside its limits, away from singular
  configurations, by the rule of :mod:`dqadmittance.sim.robot_choice` ("start poses": the middle
  of each joint's range, nudged where the pose Jacobian's σ₆ is below 0.08).
* Panda q0 (our choice, as for the LWR4+): ``wrench.q0`` = Franka's "ready" pose
  (0, −π/4, 0, −3π/4, 0, π/2, π/4); ``campaign.q0`` = (0, −0.3, 0, −2.2, 0, 2.6, 0.8),
  (1.2, −0.1, 0.2, −2.0, −0.2, 2.2, −0.4), (−1.3, 0, −0.3, −2.2, 0.3, 2.7, 0.4): reachable
  (effector 0.44–0.59 m above the base plane, 0.51–0.57 m from the base axis), well separated
  (base angle 0, +1.2, −1.3 rad; effector positions 0.7–1.1 m apart), away from singularities
  (σ₆ of the 8×7 pose Jacobian 0.105, 0.094, 0.083, like the LWR4+'s 0.086–0.090; the Panda's
  elbow singularity q4 = 0 lies outside its range) and at least 0.87 rad (1.7 σ) inside the
  joint limits (joint 4's range [−3.07, −0.07] rad is the tight one), so that ~5 % of the
  N(q0, 0.5²) draws are rejected.
* ``[task]`` (not in the paper): the moving target and pushes of ``dqadmittance simulate``
  (:mod:`dqadmittance.tasks`, docs/TASKS.md), the same settings as its ``--trajectory``,
  ``--target-q``, ..., ``--push`` options (which win over the file).  Default: no task (the
  constant target x_d = x(0)).  Not part of any store's configuration key; reproduce, wrench,
  campaign, contact and sweep define their own targets and refuse a non-default ``[task]``
  (:func:`check_no_task`).
* ``wrench.duration``: the paper's Figs. 5–8 show the payload removed at 35 s and the return to
  x_d afterwards; 50 s leaves 15 s for the return.
* ``campaign.sensor_faults`` / ``wrench.sensor_faults`` (not in the paper; default empty: no
  fault): sensor faults (:class:`~dqadmittance.sim.safety.SensorFault`) the bench injects into
  every trial of the experiment, a table of named faults, as ``sim.testbed`` a table of
  overrides: ``[campaign.sensor_faults]`` / ``bias = {kind = "ft_bias_step", time = 0.5,
  channel = 2, magnitude = 20.0}`` in TOML, or ``--set campaign.sensor_faults.bias.kind=ft_bias_step
  --set campaign.sensor_faults.bias.time=0.5 ...`` (one key each) or ``--set
  'campaign.sensor_faults.bias={kind = "ft_bias_step", time = 0.5, channel = 2, magnitude = 20.0}'``.
  Such a trial is labelled ``fault_injected`` in its record and log and never enters the
  controller comparison (:mod:`dqadmittance.analysis.claims`).  The empty table adds nothing to
  a store's key, so the stores made before the key existed reopen as they were.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from ..errors import ConfigError

#: the paper's three inner loops: every experiment's default
CONTROLLERS = ("tidfl", "tpid", "tac")
#: what an experiment's ``controllers`` may name: the paper's three and the ablation
#: ``"tac_nodbar"`` (TAC without D̄, not in the paper; docs/CONTROLLERS.md)
CONTROLLER_CHOICES = CONTROLLERS + ("tac_nodbar",)
PLANTS = ("mujoco", "ideal")
N_JOINTS = 7

# --------------------------------------------------------------------------------------------
# field specification helpers


def _spec(default=None, *, default_factory=None, kind: str, doc: str, **checks):
    """A dataclass field with its validation spec in the metadata.

    kind: ``float`` | ``int`` | ``bool`` | ``str`` | ``vec`` (floats; ``length``) |
    ``vecs`` (list of float vectors; ``length`` each, ``min_items``) | ``names`` (list of str,
    ``choices``, unique, non-empty) | ``table`` (a TOML table of named values, held as a
    read-only :class:`Table`; ``entries``).
    checks: ``lo``/``hi`` (inclusive), ``gt``/``lt`` (exclusive), ``choices``, ``length``,
    ``min_items``, ``max_items``, ``entries`` (``table``: a function ``entries(key, table) ->
    Table`` that checks every entry, naming ``key.<entry>``, and returns canonical values).
    """
    meta = {"kind": kind, "doc": doc, **checks}
    if default_factory is not None:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


class Table(dict):
    """A read-only, hashable ``dict`` (values: scalars, strings, tuples): the value of a
    ``table``-kind key, so that the frozen sections stay immutable and hashable."""

    __slots__ = ()

    def _read_only(self, *args, **kwargs):
        raise TypeError("configuration tables are read-only; build a new configuration instead")

    __setitem__ = __delitem__ = clear = pop = popitem = setdefault = update = __ior__ = _read_only

    def __hash__(self) -> int:  # type: ignore[override]
        return hash(tuple(sorted(self.items())))

    def __reduce__(self):
        return (type(self), (dict(self),))

    def __copy__(self) -> "Table":
        return self

    def __deepcopy__(self, memo) -> "Table":
        return self

    def __repr__(self) -> str:
        return f"Table({dict.__repr__(self)})"


def _testbed_entries(key: str, table: Mapping[str, Any]) -> Table:
    """Check ``sim.testbed``: each entry is a ``TestbedConfig`` field (not ``name``) and a value
    that ``TestbedConfig.replace`` accepts; returns the canonical values (floats, tuples)."""
    from ..errors import InvalidInputError
    from ..sim.testbed import TestbedConfig

    base = TestbedConfig()
    allowed = [f.name for f in fields(TestbedConfig) if f.name != "name"]
    out = {}
    for name, value in table.items():
        if name not in allowed:
            raise ConfigError(f"unknown key {key}.{name}; allowed keys in [{key}]: {', '.join(allowed)}")
        flag_field = isinstance(getattr(base, name), bool)
        if isinstance(value, Mapping) or (isinstance(value, bool) and not flag_field):
            raise ConfigError(f"{key}.{name} has the wrong type ({type(value).__name__}: {value!r}); "
                              "allowed: a number, a list of numbers or a string (see TestbedConfig)")
        try:
            out[name] = getattr(base.replace(**{name: value}), name)
        except InvalidInputError as err:
            raise ConfigError(f"{key}.{name} = {value!r} is not allowed: {err}") from None
    return Table(sorted(out.items()))


#: the keys of one scheduled sensor fault (``campaign.sensor_faults.<name>``): SensorFault's fields
FAULT_KEYS = ("kind", "time", "duration", "channel", "magnitude")
MAX_FAULTS = 100
_FAULT_EXAMPLE = 'bias = {kind = "ft_bias_step", time = 0.5, channel = 2, magnitude = 20.0}'

FAULTS_DOC = (
    "sensor faults the bench injects into every trial (not in the paper), by name: each a table of kind "
    "(ft_spike, ft_bias_step, ft_dropout, encoder_glitch, encoder_freeze; dqadmittance.sim.safety), time [s] "
    "(>= 0, within the trial), duration [s] (> 0; omitted: to the end), channel (F/T 0-5 = fx fy fz mx my mz, "
    "or joint 0-6; omitted: all) and magnitude [N, N m or rad] (0 for ft_dropout, encoder_freeze), e.g. "
    f"{_FAULT_EXAMPLE}; such trials are labelled fault_injected and left out of the controller comparison. "
    "Empty (the default, as in the paper): no fault"
)


def _fault_entries(key: str, table: Mapping[str, Any]) -> Table:
    """Check ``<section>.sensor_faults``: each entry a named sensor fault that
    :class:`~dqadmittance.sim.safety.SensorFault` accepts; returns the canonical faults
    (every key present, ``None`` for an omitted duration or channel), in name order."""
    if len(table) > MAX_FAULTS:
        raise ConfigError(f"{key} has {len(table)} faults; allowed: at most {MAX_FAULTS}")
    if not table:
        return Table()
    from ..errors import InvalidInputError
    from ..sim.safety import SensorFault

    out = {}
    for name, item in table.items():
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_-]*", str(name)):
            raise ConfigError(f"{key}: fault name {name!r} is not allowed; allowed: a bare key (letters, digits, _ and -), "
                              f"e.g. {key}.bias")
        if not isinstance(item, Mapping):
            raise ConfigError(f"{key}.{name} has the wrong type ({type(item).__name__}: {item!r}); allowed: a table with keys "
                              f"{', '.join(FAULT_KEYS)}, e.g. {_FAULT_EXAMPLE}")
        for field_name in item:
            if field_name not in FAULT_KEYS:
                raise ConfigError(f"unknown key {key}.{name}.{field_name}; allowed keys of a sensor fault: {', '.join(FAULT_KEYS)}")
        for field_name in ("kind", "time"):
            if field_name not in item:
                raise ConfigError(f"{key}.{name} has no {field_name}; allowed: a table with at least kind and time, "
                                  f"e.g. {_FAULT_EXAMPLE}")
        try:
            fault = SensorFault(**dict(item))
        except InvalidInputError as err:
            raise ConfigError(f"{key}.{name} = {dict(item)!r} is not allowed: {err}") from None
        out[str(name)] = Table(fault.to_dict())
    return Table(sorted(out.items()))


def _bound(v: Any) -> str:
    """A range bound as text: 1e12 rather than 1000000000000.0."""
    return f"{v:g}" if isinstance(v, float) and v != 0 and not 1e-4 <= abs(v) < 1e6 else str(v)


def _range_text(meta: Mapping[str, Any]) -> str:
    parts = []
    if "gt" in meta:
        parts.append(f"> {_bound(meta['gt'])}")
    if "lo" in meta:
        parts.append(f">= {_bound(meta['lo'])}")
    if "lt" in meta:
        parts.append(f"< {_bound(meta['lt'])}")
    if "hi" in meta:
        parts.append(f"<= {_bound(meta['hi'])}")
    return " and ".join(parts)


def _check_number(key: str, value: float, meta: Mapping[str, Any]) -> None:
    ok = math.isfinite(value)
    if "gt" in meta and not value > meta["gt"]:
        ok = False
    if "lo" in meta and not value >= meta["lo"]:
        ok = False
    if "lt" in meta and not value < meta["lt"]:
        ok = False
    if "hi" in meta and not value <= meta["hi"]:
        ok = False
    if not ok:
        allowed = _range_text(meta) or "finite"
        raise ConfigError(f"{key} = {value!r} is out of range; allowed: a finite number {allowed}")


def _as_float(key: str, value: Any, meta: Mapping[str, Any], what: str = "a number") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} has the wrong type ({type(value).__name__}: {value!r}); allowed: {what}")
    try:
        value = float(value)
    except OverflowError:  # a TOML integer beyond float range
        allowed = _range_text(meta) or "finite"
        raise ConfigError(f"{key} = {value!r} is out of range; allowed: a finite number {allowed}") from None
    _check_number(key, value, meta)
    return value


def _coerce(key: str, value: Any, meta: Mapping[str, Any]) -> Any:
    kind = meta["kind"]
    if kind == "float":
        return _as_float(key, value, meta)
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{key} has the wrong type ({type(value).__name__}: {value!r}); allowed: an integer")
        try:
            _check_number(key, float(value), meta)
        except OverflowError:  # beyond float range
            raise ConfigError(f"{key} = {value!r} is out of range; allowed: an integer {_range_text(meta)}") from None
        return int(value)
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{key} has the wrong type ({type(value).__name__}: {value!r}); allowed: true or false")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{key} has the wrong type ({type(value).__name__}: {value!r}); allowed: a string")
        if "choices" in meta and value not in meta["choices"]:
            raise ConfigError(f"{key} = {value!r} is not allowed; allowed: {', '.join(map(repr, meta['choices']))}")
        if not value and not meta.get("allow_empty"):
            raise ConfigError(f"{key} is empty; allowed: a non-empty string")
        return value
    if kind == "vec":
        return _coerce_vec(key, value, meta)
    if kind == "optvec":  # exactly ``length`` numbers, or an empty list (not set)
        if isinstance(value, (list, tuple)) and len(value) == 0:
            return ()
        if isinstance(value, (list, tuple)) and len(value) != meta["length"]:
            raise ConfigError(f"{key} has {len(value)} entries; allowed: a list of exactly {meta['length']} numbers, or [] (not set)")
        return _coerce_vec(key, value, meta)
    if kind == "auto_float":  # a number, or the string "auto" (the default that depends on other values)
        if value == "auto":
            return "auto"
        return _as_float(key, value, meta, what='a number or "auto"')
    if kind == "pushes":  # a list of --push strings, each parsed (and checked) by parse_push
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{key} has the wrong type ({value!r}); allowed: a list of strings in the --push syntax, "
                              'e.g. ["step:t=2,f=0,0,-10,frame=base"]')
        from ..errors import InvalidInputError
        from ..tasks.wrench_profile import parse_push

        for i, text in enumerate(value):
            try:
                parse_push(text)
            except InvalidInputError as err:
                raise ConfigError(f"{key}[{i}] = {text!r} is not allowed: {err}") from None
        return tuple(value)
    if kind == "joint_gain":  # "auto" (designed for the arm: dqadmittance.inner_gains), a number (x I7) or one per joint
        if isinstance(value, str) and value == "auto":
            return "auto"
        if isinstance(value, (list, tuple)):
            return _coerce_vec(key, value, meta)
        return _as_float(key, value, meta, what=f'"auto", a number or a list of {meta["length"]} numbers')
    if kind == "gain":  # a number (x identity) or one value per axis
        if isinstance(value, (list, tuple)):
            return _coerce_vec(key, value, meta)
        return _as_float(key, value, meta, what=f"a number or a list of {meta['length']} numbers")
    if kind == "floats":  # a list of numbers, distinct, increasing not required
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} has the wrong type ({type(value).__name__}: {value!r}); allowed: a list of numbers")
        lo_n, hi_n = meta.get("min_items", 1), meta.get("max_items", 10**6)
        if not lo_n <= len(value) <= hi_n:
            raise ConfigError(f"{key} has {len(value)} entries; allowed: {lo_n} to {hi_n} numbers")
        out = tuple(_as_float(f"{key}[{i}]", v, meta) for i, v in enumerate(value))
        if len(set(out)) != len(out):
            raise ConfigError(f"{key} = {list(out)!r} repeats a value; allowed: distinct numbers")
        return out
    if kind == "vecs":
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{key} has the wrong type ({type(value).__name__}); allowed: a list of {meta['length']}-vectors")
        lo_n, hi_n = meta.get("min_items", 1), meta.get("max_items", 10**6)
        if not lo_n <= len(value) <= hi_n:
            raise ConfigError(f"{key} has {len(value)} entries; allowed: {lo_n} to {hi_n} {meta['length']}-vectors")
        return tuple(_coerce_vec(f"{key}[{i}]", v, meta) for i, v in enumerate(value))
    if kind == "names":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            raise ConfigError(f"{key} has the wrong type ({value!r}); allowed: a list of names from {', '.join(meta['choices'])}")
        bad = [v for v in value if v not in meta["choices"]]
        if bad or not value or len(set(value)) != len(value):
            raise ConfigError(
                f"{key} = {list(value)!r} is not allowed; allowed: a non-empty list of distinct names from "
                f"{', '.join(meta['choices'])}"
            )
        return tuple(value)
    if kind == "table":
        if not isinstance(value, Mapping):
            raise ConfigError(f"{key} has the wrong type ({type(value).__name__}: {value!r}); allowed: a table of keys")
        return meta["entries"](key, value)
    raise AssertionError(kind)  # internal: unknown spec kind


def _coerce_vec(key: str, value: Any, meta: Mapping[str, Any]) -> tuple[float, ...]:
    n = meta["length"]
    if not isinstance(value, (list, tuple)):
        raise ConfigError(f"{key} has the wrong type ({type(value).__name__}: {value!r}); allowed: a list of {n} numbers")
    if len(value) != n:
        raise ConfigError(f"{key} has {len(value)} entries; allowed: a list of exactly {n} numbers")
    return tuple(_as_float(f"{key}[{i}]", v, meta, what="a number") for i, v in enumerate(value))


# --------------------------------------------------------------------------------------------
# the sections


@dataclass(frozen=True)
class SimConfig:
    """The testbed shared by both experiments."""

    Ts: float = _spec(0.005, kind="float", gt=0.0, hi=0.1, doc="control period [s] (paper: 5 ms); at most 1000 physics steps (sim.testbed.timestep >= 1e-5 s)")
    plant: str = _spec("mujoco", kind="str", choices=PLANTS, doc="plant: mujoco (the testbed) or ideal (exact model)")
    preset: str = _spec("lwr4", kind="str", doc="testbed preset name (dqadmittance.sim.testbed)")
    testbed: Mapping[str, Any] = _spec(
        default_factory=Table, kind="table", entries=_testbed_entries,
        doc="overrides of the preset's TestbedConfig fields (any field but name), e.g. "
        "friction_coulomb_fraction = 0.2; empty: the preset as is",
    )

    def testbed_config(self):
        """The resolved testbed: ``get_preset(preset).replace(**testbed)``."""
        from ..sim.testbed import get_preset

        return get_preset(self.preset).replace(**self.testbed)


#: the order of a per-axis admittance gain (the admittance's log coordinates y = [rotation; translation])
AXIS_ORDER = "[rot_x, rot_y, rot_z, trans_x, trans_y, trans_z] (rotation first, unlike a wrench [f; m])"


#: the keys of the ``[admittance.si]`` table (SI gains per axis, translation first) and their units
SI_KEYS = {
    "mass": "[kg, kg, kg, kg m^2, kg m^2, kg m^2]",
    "stiffness": "[N/m, N/m, N/m, N m/rad, N m/rad, N m/rad]",
    "damping": "[N s/m, N s/m, N s/m, N m s/rad, N m s/rad, N m s/rad]",
    "damping_ratio": "zeta per axis (b = 2 zeta sqrt(k m)); instead of damping",
}


@dataclass(frozen=True)
class AdmittanceConfig:
    """Outer loop (eq. 18); each gain is a number (value * I6) or 6 diagonal values, rotation first.

    Alternatively ``[admittance.si]`` gives them in SI units, translation first (:data:`SI_KEYS`;
    resolved at load time to these fields: ``M_d = 4 * mass`` etc., docs/GAINS.md).
    """

    M_d: float | tuple[float, ...] = _spec(
        1.5, kind="gain", length=6, lo=1e-12, hi=1e12,
        doc=f"apparent inertia: M_d = value * I6, or 6 values {AXIS_ORDER}",
    )
    B_d: float | tuple[float, ...] = _spec(
        300.0, kind="gain", length=6, lo=1e-12, hi=1e12,
        doc=f"apparent damping: B_d = value * I6, or 6 values {AXIS_ORDER}",
    )
    K_d: float | tuple[float, ...] = _spec(
        100.0, kind="gain", length=6, lo=1e-12, hi=1e12,
        doc=f"apparent stiffness: K_d = value * I6, or 6 values {AXIS_ORDER}; "
        "with M_d and B_d the fastest pole must satisfy |s| * sim.Ts <= 1e4",
    )


#: the "auto" of the inner loops' joint gains (gains.K_Pq, K_Dq, K_Iq)
_AUTO_DOC = (
    'or "auto": designed for the arm at the trial\'s Ts and q0 (dqadmittance.inner_gains.design_gains, '
    'docs/GAINS.md); default the paper\'s for lwr4, "auto" for every other robot'
)


@dataclass(frozen=True)
class GainsConfig:
    """Joint-space gains of the inner loops (Section 5.1), mapped to task space every step."""

    K_Pq: Any = _spec(25.0, kind="joint_gain", length=N_JOINTS, gt=0.0, hi=1e12, doc="K_Pq = value * I7, 7 values (one per joint) " + _AUTO_DOC)
    K_Dq: Any = _spec(10.0, kind="joint_gain", length=N_JOINTS, gt=0.0, hi=1e12, doc="K_Dq = value * I7, 7 values " + _AUTO_DOC)
    K_Iq: Any = _spec(10.0, kind="joint_gain", length=N_JOINTS, lo=0.0, hi=1e12, doc="K_Iq = value * I7, 7 values " + _AUTO_DOC)
    integral_limit: tuple[float, ...] = _spec(
        default_factory=lambda: (1.0, 1.0, 1.0, 1.0, 0.06, 0.06, 0.06, 0.06),
        kind="vec", length=8, gt=0.0, hi=1e12,
        doc="saturation of the integral of vec8(x - x_c), per coefficient: [-limit, +limit]",
    )
    null_space_damping: float = _spec(
        0.0, kind="float", lo=0.0, hi=1e12, doc="optional joint damping projected on the null space of J [N m s/rad]; 0 = the paper"
    )
    pinv: str = _spec(
        "paper", kind="str", choices=("paper", "dls"),
        doc="pseudoinverse of every inner loop: paper (Moore-Penrose, default) or dls (damped least squares "
        "near a singularity, not in the paper; see docs/CONTROLLERS.md)",
    )
    dls_epsilon: float = _spec(
        0.03, kind="float", gt=0.0, hi=1.0,
        doc="pinv = dls: damping starts where the 6th singular value of the 8x7 pose Jacobian falls below this "
        "(our choice: 1.5x the campaign screen's 0.02; a swept parameter)",
    )
    dls_lambda_max: float = _spec(
        0.03, kind="float", gt=0.0, hi=1.0,
        doc="pinv = dls: damping lambda at sigma_6 = 0, lambda^2 = (1 - (sigma_6/eps)^2) lambda_max^2 "
        "(our choice: = dls_epsilon, the gain of the weakest direction is then sigma/eps^2 <= 1/eps)",
    )


@dataclass(frozen=True)
class TacConfig:
    """TAC parameters (eqs. 24-26)."""

    alpha: float = _spec(0.5, kind="float", gt=0.0, hi=1e12, doc="reference-velocity gain alpha")
    L: float = _spec(0.1, kind="float", gt=0.0, hi=1e12, doc="adaptation gain L = value * I7")
    a_hat0: tuple[float, ...] = _spec(
        default_factory=lambda: (0.1, 0.05, 0.04, 0.03, 0.02, 0.02, 0.02),
        kind="vec", length=N_JOINTS, lo=0.0, hi=1e12, doc="initial estimates a_hat(0) [kg m^2]",
    )
    Lambda: tuple[float, ...] = _spec(
        default_factory=lambda: (10.0,) * N_JOINTS,
        kind="vec", length=N_JOINTS, gt=0.0, hi=1e12,
        doc="diagonal of Lambda (eq. 26; not given in the paper, our choice: 10 I7)",
    )
    projection: str = _spec(
        "fig3", kind="str", choices=("fig3", "eq26"),
        doc="projection flag of eq. 26: fig3 (Fig. 3's reading, default) or eq26 (the text as printed)",
    )
    rate_limit: float = _spec(
        0.0, kind="float", lo=0.0, hi=1e12,
        doc="not in the paper: bound on |d a_hat_i/dt| [kg m^2/s] (a bounded update); 0 = no bound (the paper, default)",
    )
    clip_to_region: bool = _spec(
        False, kind="bool",
        doc="not in the paper: clip each a_hat_i into its sub-interval of Omega after every update (a discrete-time "
        "projection); false = the paper (default)",
    )


@dataclass(frozen=True)
class WrenchConfig:
    """Experiment with an external wrench (Section 5.2)."""

    q0: tuple[float, ...] = _spec(
        default_factory=lambda: (0.0, 0.5, math.pi / 2, -math.pi / 2, 0.0, 0.0, 0.0),
        kind="vec", length=N_JOINTS, doc="initial configuration q(0) [rad]; x_c(0) = x_d(0) = x(0)",
    )
    payload_mass: float = _spec(0.44, kind="float", lo=0.0, hi=20.0, doc="mass of the object on the effector [kg]")
    attach_time: float = _spec(0.0, kind="float", lo=0.0, doc="time the object is placed [s] (paper: at the start)")
    remove_time: float = _spec(35.0, kind="float", gt=0.0, doc="time the object is removed [s]")
    duration: float = _spec(50.0, kind="float", gt=0.0, hi=3600.0, doc="trial length [s]")
    controllers: tuple[str, ...] = _spec(default_factory=lambda: CONTROLLERS, kind="names", choices=CONTROLLER_CHOICES, doc="inner loops to run (default: the paper's three; tac_nodbar: TAC without D̄, the ablation)")
    sensor_faults: Mapping[str, Any] = _spec(default_factory=Table, kind="table", entries=_fault_entries, doc=FAULTS_DOC)


@dataclass(frozen=True)
class CampaignConfig:
    """Free-motion campaign (Section 5.3)."""

    q0: tuple[tuple[float, ...], ...] = _spec(
        default_factory=lambda: (
            (0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0),
            (1.2, -0.6, 0.6, 1.3, -0.6, -1.0, 0.6),
            (-1.3, -0.7, -0.5, 1.2, 0.6, -1.1, -0.5),
        ),
        kind="vecs", length=N_JOINTS, min_items=1, max_items=100,
        doc="initial configurations q0 [rad] (not listed in the paper: our choice, see module doc)",
    )
    trials_per_start: int = _spec(10, kind="int", lo=1, hi=10000, doc="desired configurations drawn per q0")
    sigma: float = _spec(0.5, kind="float", gt=0.0, hi=3.0, doc="standard deviation per joint of q_d ~ N(q0, sigma^2) [rad]")
    max_redraws: int = _spec(10000, kind="int", lo=1, hi=10**9, doc="draws allowed per q_d before giving up (joint-limit rejection)")
    screen: bool = _spec(False, kind="bool", doc="optional, off by default (the paper's Section 5.3 draws every pair): also reject draws whose reference path meets a kinematic singularity (see experiments/screening.py); on, it removes the draws where controllers differ most in failing")
    screen_sigma_min: float = _spec(0.02, kind="float", gt=0.0, hi=1.0, doc="kinematic screen: smallest allowed 6th singular value of the pose Jacobian")
    duration: float = _spec(75.0, kind="float", gt=0.0, hi=3600.0, doc="trial length T [s]")
    controllers: tuple[str, ...] = _spec(default_factory=lambda: CONTROLLERS, kind="names", choices=CONTROLLER_CHOICES, doc="inner loops to compare (default: the paper's three; tac_nodbar: TAC without D̄, the ablation, judged against TAC by the D̄ claims)")
    sensor_faults: Mapping[str, Any] = _spec(default_factory=Table, kind="table", entries=_fault_entries, doc=FAULTS_DOC)


@dataclass(frozen=True)
class ContactConfig:
    """Contact experiment (not in the paper): pressing against a stiff surface."""

    q0: tuple[float, ...] = _spec(
        default_factory=lambda: (0.0, 0.5, math.pi / 2, -math.pi / 2, 0.0, 0.0, 0.0),
        kind="vec", length=N_JOINTS,
        doc="initial configuration q(0) [rad] (default: the wrench experiment's; the tool axis is horizontal, "
        "the surface is a wall in front of it, its face normal to the tool axis)",
    )
    stiffnesses: tuple[float, ...] = _spec(
        default_factory=lambda: (1e3, 1e4, 1e5), kind="floats", gt=0.0, hi=1e9, min_items=1, max_items=100,
        doc="surface contact stiffnesses K [N/m], one trial per controller each (soft rubber 1e3 to stiff 1e5)",
    )
    damping: float = _spec(
        10.0, kind="float", lo=0.0, hi=1e9,
        doc="surface contact damping B [N s/m] (light: damping ratio ~0.01-0.1 with the arm's few-kg tip mass)",
    )
    friction: float = _spec(0.5, kind="float", lo=0.0, hi=10.0, doc="Coulomb friction coefficient tool tip / surface")
    impedance: float = _spec(
        0.01, kind="float", lo=1e-4, lt=1.0,
        doc="MuJoCo constraint impedance d of the contact (solimp); smaller: less added mass (sim/contact.py)",
    )
    approach: float = _spec(0.05, kind="float", gt=0.0, hi=1.0, doc="gap between the tool tip and the surface at t = 0 [m]")
    depth: float = _spec(
        0.2, kind="float", gt=0.0, hi=1.0,
        doc="x_d lies this far beyond the surface along the tool axis [m]; predicted steady force "
        "depth / (1/K_t + 1/K) with K_t = K_d/4 (25 N/m at K_d = 100): 4.99 N at K = 1e4",
    )
    duration: float = _spec(10.0, kind="float", gt=0.0, hi=3600.0, doc="trial length [s]")
    settle_band: float = _spec(0.05, kind="float", gt=0.0, lt=1.0, doc="settled: within +-band x the steady force (0.05: +-5 %)")
    steady_window: float = _spec(1.0, kind="float", gt=0.0, hi=3600.0, doc="the steady force is the mean over the last window [s]")
    contact_threshold: float = _spec(
        0.01, kind="float", gt=0.0, hi=1e3, doc="in contact: normal force above this [N] (bounces = contact-off intervals)"
    )
    controllers: tuple[str, ...] = _spec(default_factory=lambda: CONTROLLERS, kind="names", choices=CONTROLLER_CHOICES, doc="inner loops to run (default: the paper's three; tac_nodbar: TAC without D̄, the ablation)")


LOG_KINDS = ("compact", "full")


@dataclass(frozen=True)
class OutputConfig:
    """What a run stores and draws.  Not part of a results store's key: changing it never
    reruns a finished trial (each stored log says how it was stored).  The metrics are always
    computed from the full-rate float64 log, in the worker, before the log is stored."""

    logs: str = _spec(
        "compact", kind="str", choices=LOG_KINDS,
        doc="trial logs as stored: compact (float32, compressed; the campaign's and a sweep's logs keep every "
        "log_every-th step, the wrench and contact logs every step: ~0.3 MB per 75 s campaign trial) or full "
        "(float64, every step, compressed: ~6 MB per 75 s trial)",
    )
    log_every: int = _spec(
        10, kind="int", lo=1, hi=1000000,
        doc="compact logs of the campaign and of sweeps: keep every k-th control step and the last (10: every 50 ms at Ts = 5 ms)",
    )
    pdf: bool = _spec(False, kind="bool", doc="figures also as PDF beside the PNG (the HTML report embeds the PNGs)")

    def log_format(self, experiment: str) -> dict[str, Any]:
        """Keyword options of :meth:`dqadmittance.sim.trial.TrialLog.save` for a trial of
        ``experiment`` (the wrench and contact logs, which the figures plot, keep every step)."""
        if self.logs == "full":
            return {"precision": "float64", "every": 1, "compress": True}
        return {"precision": "float32", "every": 1 if experiment in ("wrench", "contact") else int(self.log_every), "compress": True}


TRAJECTORIES = ("none", "minjerk", "circle", "waypoints")

#: the keys of ``[task]`` that belong to one trajectory kind (a non-default value with another kind is refused)
TASK_TRAJECTORY_KEYS = {
    "minjerk": ("duration_move", "move_start"),
    "circle": ("circle_radius", "circle_period", "circle_normal", "circle_ramp", "move_start"),
    "waypoints": ("waypoints",),
}


@dataclass(frozen=True)
class TaskConfig:
    """The task of `dqadmittance simulate` (docs/TASKS.md): a moving target and pushes; default none (x_d = x(0)).

    The same settings as simulate's options (--trajectory, --target-q, ..., --push), which win over
    these keys. Only simulate reads this section: reproduce, wrench, campaign, contact and sweep
    define their own targets and refuse a non-default [task].
    """

    trajectory: str = _spec(
        "none", kind="str", choices=TRAJECTORIES,
        doc="none (a fixed target: x(0), or fkm(target_q)), minjerk (x(0) to fkm(target_q) or fkm(q0 + target_offset)), "
        "circle (through x(0)) or waypoints (the file of key waypoints)",
    )
    target_q: tuple[float, ...] = _spec(
        default_factory=tuple, kind="optvec", length=N_JOINTS,
        doc="goal configuration q_d [rad], 7 values, or [] (not set); trajectory none or minjerk (simulate --target-q)",
    )
    target_offset: tuple[float, ...] = _spec(
        default_factory=tuple, kind="optvec", length=N_JOINTS,
        doc="goal q_d = q0 + offset [rad], 7 values, or [] (not set); instead of target_q (simulate --target-offset)",
    )
    duration_move: float | str = _spec(
        "auto", kind="auto_float", gt=0.0, hi=3600.0,
        doc='minjerk: time of the move [s], or "auto" (half the trial duration) (simulate --duration-move)',
    )
    move_start: float = _spec(0.0, kind="float", lo=0.0, hi=3600.0, doc="minjerk, circle: when the motion starts [s] (simulate --move-start)")
    circle_radius: float = _spec(0.05, kind="float", gt=0.0, hi=10.0, doc="circle: radius [m] (simulate --circle-radius)")
    circle_period: float = _spec(5.0, kind="float", gt=0.0, hi=3600.0, doc="circle: time of one turn [s] (simulate --circle-period)")
    circle_normal: tuple[float, ...] = _spec(
        default_factory=lambda: (0.0, 0.0, 1.0), kind="vec", length=3,
        doc="circle: normal of its plane, base frame, 3 values not all 0 (simulate --circle-normal)",
    )
    circle_ramp: float | str = _spec(
        "auto", kind="auto_float", lo=0.0, hi=3600.0,
        doc='circle: time over which the speed rises from 0 [s], 0: at full speed at once, "auto": one period (simulate --circle-ramp)',
    )
    waypoints: str = _spec(
        "", kind="str", allow_empty=True,
        doc="waypoints: TOML file of [[waypoint]] tables (t and q, x or p + r), read and checked at load time; "
        "empty: not set (simulate --waypoints)",
    )
    push: tuple[str, ...] = _spec(
        default_factory=tuple, kind="pushes",
        doc='pushes on the effector, each in the --push syntax KIND:key=value,... e.g. ["step:t=2,f=0,0,-10,frame=base"] '
        "(kinds step, ramp, sine, impulse; keys t, f, m, frame, t_off, rise, freq, width) (simulate --push)",
    )


@dataclass(frozen=True)
class ExperimentConfig:
    """The whole resolved configuration of a reproduction."""

    seed: int = _spec(2023, kind="int", lo=0, hi=2**63 - 1, doc="root seed: q_d draws and every trial's noise seed")
    robot: str = _spec(
        "lwr4", kind="str",
        doc="the arm: lwr4 (the paper's), panda, or the path of a 7-joint URDF (with robot_effector); "
        "where unset it chooses sim.Ts, sim.preset, wrench.q0 and campaign.q0 (see the module doc)",
    )
    robot_effector: str = _spec("", kind="str", allow_empty=True, doc="the effector link of a URDF robot; empty for lwr4 and panda")
    quick: bool = _spec(False, kind="bool", doc="informational: true when made by the quick preset (few short trials)")
    sim: SimConfig = field(default_factory=SimConfig)
    admittance: AdmittanceConfig = field(default_factory=AdmittanceConfig)
    gains: GainsConfig = field(default_factory=GainsConfig)
    tac: TacConfig = field(default_factory=TacConfig)
    wrench: WrenchConfig = field(default_factory=WrenchConfig)
    campaign: CampaignConfig = field(default_factory=CampaignConfig)
    contact: ContactConfig = field(default_factory=ContactConfig)
    task: TaskConfig = field(default_factory=TaskConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def to_dict(self) -> dict[str, Any]:
        """The full resolved configuration as plain JSON-able data (tuples become lists)."""
        return _plain(dataclasses.asdict(self))

    def to_toml(self) -> str:
        """TOML text that :func:`load_config` reads back to an equal configuration."""
        return to_toml(self)

    def section(self, *names: str) -> dict[str, Any]:
        """``to_dict()`` restricted to the top-level keys ``names`` (for store comparisons)."""
        full = self.to_dict()
        return {k: full[k] for k in names}

    def store_key(self, *names: str) -> dict[str, Any]:
        """The results store's configuration key: :meth:`section` of ``names`` plus the robot
        (``robot``; a URDF arm also ``robot_effector`` and ``robot_urdf_sha256``, the file's
        content), so that a store made for another robot is refused. The LWR4+ (the paper's
        arm) adds nothing, so the stores made before the robot was a key reopen as they were."""
        key = self.section(*names)
        if self.robot != "lwr4":
            from ..sim.robot_choice import fingerprint

            key.update(fingerprint(self.robot, self.robot_effector or None))
        return key


# --------------------------------------------------------------------------------------------
# building and checking


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


_SECTIONS: dict[str, type] = {
    "sim": SimConfig,
    "admittance": AdmittanceConfig,
    "gains": GainsConfig,
    "tac": TacConfig,
    "wrench": WrenchConfig,
    "campaign": CampaignConfig,
    "contact": ContactConfig,
    "task": TaskConfig,
    "output": OutputConfig,
}


def _build(cls: type, data: Mapping[str, Any], prefix: str) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{prefix.rstrip('.') or 'configuration'} must be a table of keys, not {type(data).__name__}")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            raise ConfigError(f"unknown key {prefix}{key}; allowed keys{' in [' + prefix.rstrip('.') + ']' if prefix else ''}: {', '.join(known)}")
    kwargs = {}
    for name, f in known.items():
        if name not in data:
            continue
        if cls is ExperimentConfig and name in _SECTIONS:
            kwargs[name] = _build(_SECTIONS[name], data[name], f"{prefix}{name}.")
        else:
            kwargs[name] = _coerce(f"{prefix}{name}", data[name], f.metadata)
    return cls(**kwargs)


def _joint_limits(robot: str = "lwr4", effector: str = ""):
    """``(q_min, q_max)`` of the configuration's robot (``robot``, ``robot_effector``)."""
    from ..sim.robot_choice import joint_limits

    return joint_limits(robot, effector or None)


#: per-robot defaults (dotted key → value) applied where the configuration leaves the key unset
#: the inner-loop joint gains of every robot but the LWR4+ (whose default is the paper's
#: 25, 10, 10): designed for the arm (dqadmittance.inner_gains, docs/GAINS.md)
DESIGNED_GAINS: dict[str, str] = {"gains.K_Pq": "auto", "gains.K_Dq": "auto", "gains.K_Iq": "auto"}

ROBOT_DEFAULTS: dict[str, dict[str, Any]] = {
    "panda": {
        **DESIGNED_GAINS,
        "sim.Ts": 0.001,
        "sim.preset": "panda",
        "wrench.q0": [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4],
        "contact.q0": [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4],
        "campaign.q0": [
            [0.0, -0.3, 0.0, -2.2, 0.0, 2.6, 0.8],
            [1.2, -0.1, 0.2, -2.0, -0.2, 2.2, -0.4],
            [-1.3, 0.0, -0.3, -2.2, 0.3, 2.7, 0.4],
        ],
    },
}


def _robot_defaults(robot: Any, effector: Any = "") -> dict[str, Any]:
    from ..sim.robot_choice import URDF_PRESET, URDF_TS, is_urdf

    if is_urdf(robot):
        return {"sim.Ts": URDF_TS, "sim.preset": URDF_PRESET, **DESIGNED_GAINS, **_urdf_q0_defaults(robot, effector)}
    return ROBOT_DEFAULTS.get(robot, {}) if isinstance(robot, str) else {}


def _urdf_q0_defaults(robot: str, effector: Any) -> dict[str, Any]:
    """A 7-joint URDF arm's ``wrench.q0``, ``contact.q0`` (its hold pose) and ``campaign.q0``,
    chosen inside its limits (:mod:`dqadmittance.sim.robot_choice`, "start poses"); none where
    the arm cannot be read (``robot`` then names what is wrong) or has n != 7 joints."""
    from ..errors import DQAdmittanceError
    from ..sim.robot_choice import campaign_q0s

    if not isinstance(effector, str) or not effector:
        return {}
    try:
        q0s = campaign_q0s(robot, effector)
    except DQAdmittanceError:
        return {}
    return {"wrench.q0": list(q0s[0]), "contact.q0": list(q0s[0]), "campaign.q0": [list(q) for q in q0s]}


def _apply_robot_defaults(data: Mapping[str, Any]) -> dict[str, Any]:
    """``data`` with the robot's defaults filled in where a key is not set."""
    data = dict(data)
    for dotted, value in _robot_defaults(data.get("robot", "lwr4"), data.get("robot_effector", "")).items():
        section, key = dotted.split(".")
        table = data.get(section, {})
        if not isinstance(table, Mapping) or key in table:
            continue
        data[section] = {**table, key: value}
    return data


def _check_robot(cfg: ExperimentConfig) -> ExperimentConfig:
    """Check ``robot`` / ``robot_effector`` (naming the key); the URDF path made absolute."""
    from ..errors import DQAdmittanceError
    from ..sim.robot_choice import check_robot, is_urdf

    key = "robot_effector" if (cfg.robot_effector and not is_urdf(cfg.robot)) or (is_urdf(cfg.robot) and not cfg.robot_effector) else "robot"
    try:
        robot, effector = check_robot(cfg.robot, cfg.robot_effector or None)
    except DQAdmittanceError as err:  # InvalidInputError, UnknownNameError, URDFError
        raise ConfigError(f"{key} = {getattr(cfg, key)!r} is not allowed: {err}") from None
    return dataclasses.replace(cfg, robot=robot, robot_effector=effector or "")


def _check_cross(cfg: ExperimentConfig) -> None:
    """Checks that involve more than one key or the robot's joint limits."""
    q_min, q_max = _joint_limits(cfg.robot, cfg.robot_effector)

    def within(key: str, q) -> None:
        for i, (v, lo, hi) in enumerate(zip(q, q_min, q_max)):
            if not lo <= v <= hi:
                raise ConfigError(f"{key}[{i}] = {v!r} is outside the joint limits; allowed: [{lo:.4f}, {hi:.4f}] rad")

    try:
        from ..sim.testbed import PRESETS
    except ImportError:  # the simulation layer is optional here; the trial checks the name then
        PRESETS = None
    if PRESETS is not None and cfg.sim.preset not in PRESETS:
        raise ConfigError(f"sim.preset = {cfg.sim.preset!r} is not a testbed preset; allowed: {', '.join(map(repr, PRESETS))}")
    if PRESETS is not None:
        from ..errors import InvalidInputError

        try:
            testbed = cfg.sim.testbed_config()
        except InvalidInputError as err:
            raise ConfigError(f"sim.testbed (on preset {cfg.sim.preset!r}) is not allowed: {err}") from None
        if testbed.robot is not None and testbed.robot != cfg.robot:
            raise ConfigError(
                f"sim.preset = {cfg.sim.preset!r} is made for robot {testbed.robot!r}, but robot = {cfg.robot!r}; "
                f"allowed: robot = {testbed.robot!r}, or a preset for {cfg.robot!r}"
            )
        from ..sim.trial import MAX_SUBSTEPS

        if cfg.sim.Ts / testbed.timestep > MAX_SUBSTEPS + 1e-9:
            raise ConfigError(
                f"sim.Ts = {cfg.sim.Ts!r} is {cfg.sim.Ts / testbed.timestep:.4g} physics steps of timestep "
                f"{testbed.timestep!r} s; allowed: at most {MAX_SUBSTEPS} (raise sim.testbed.timestep or lower sim.Ts)"
            )
        if cfg.sim.plant == "mujoco":
            substeps = round(cfg.sim.Ts / testbed.timestep)
            if substeps < 1 or abs(substeps * testbed.timestep - cfg.sim.Ts) > 1e-9 * cfg.sim.Ts:
                where = "sim.testbed.timestep" if "timestep" in cfg.sim.testbed else f"the timestep of preset {cfg.sim.preset!r}"
                raise ConfigError(
                    f"sim.Ts = {cfg.sim.Ts!r} is not a whole multiple of {where} = {testbed.timestep!r}; "
                    "allowed: Ts = n * timestep"
                )
    from ..admittance import check_gains
    from ..errors import InvalidInputError

    a = cfg.admittance
    try:
        check_gains(a.M_d, a.B_d, a.K_d, cfg.sim.Ts)
    except InvalidInputError as err:
        raise ConfigError(
            f"admittance.M_d = {a.M_d!r}, admittance.B_d = {a.B_d!r}, admittance.K_d = {a.K_d!r} with "
            f"sim.Ts = {cfg.sim.Ts!r} are not allowed: {err}"
        ) from None
    within("wrench.q0", cfg.wrench.q0)
    for k, q in enumerate(cfg.campaign.q0):
        within(f"campaign.q0[{k}]", q)
    w = cfg.wrench
    if not w.remove_time > w.attach_time:
        raise ConfigError(f"wrench.remove_time = {w.remove_time!r} must be after wrench.attach_time = {w.attach_time!r}")
    if w.attach_time >= w.duration:
        raise ConfigError(f"wrench.attach_time = {w.attach_time!r} must be before wrench.duration = {w.duration!r}")
    c = cfg.contact
    within("contact.q0", c.q0)
    if not c.steady_window < c.duration:
        raise ConfigError(f"contact.steady_window = {c.steady_window!r} must be shorter than contact.duration = {c.duration!r}")
    _check_task(cfg.task)
    for section, duration in (("wrench", w.duration), ("campaign", cfg.campaign.duration)):
        _check_faults_in_trial(section, getattr(cfg, section).sensor_faults, duration, cfg.sim.Ts)
    for key, value in (("wrench.duration", w.duration), ("campaign.duration", cfg.campaign.duration),
                       ("contact.duration", c.duration)):
        if value < cfg.sim.Ts:
            raise ConfigError(f"{key} = {value!r} is shorter than one control period; allowed: >= sim.Ts = {cfg.sim.Ts!r}")


def _check_faults_in_trial(section: str, faults: Mapping[str, Any], duration: float, Ts: float) -> None:
    """Every scheduled fault of ``<section>.sensor_faults`` starts at or before the trial's last reading."""
    if not faults:
        return
    from ..sim.safety import first_step_at

    steps = int(round(duration / Ts))
    for name, f in faults.items():
        if first_step_at(f["time"], Ts) >= steps:
            raise ConfigError(
                f"{section}.sensor_faults.{name}.time = {f['time']!r} s is after the trial's last reading "
                f"(t = {(steps - 1) * Ts:g} s with {section}.duration = {duration!r} and sim.Ts = {Ts!r}); "
                "allowed: a start time within the trial"
            )


def _check_task(task: TaskConfig) -> None:
    """``[task]``: the keys of another trajectory kind stay at their defaults, a goal where one is needed."""
    defaults = TaskConfig()
    kind = task.trajectory
    mine = TASK_TRAJECTORY_KEYS.get(kind, ())
    for key in sorted({k for keys in TASK_TRAJECTORY_KEYS.values() for k in keys} - set(mine)):
        if getattr(task, key) != getattr(defaults, key):
            owners = [k for k, keys in TASK_TRAJECTORY_KEYS.items() if key in keys]
            raise ConfigError(f"task.{key} = {_plain(getattr(task, key))!r} is set with task.trajectory = {kind!r}; "
                              f"allowed: task.{key} only with task.trajectory = {' or '.join(map(repr, owners))}")
    if task.target_q and task.target_offset:
        raise ConfigError("task.target_q and task.target_offset are both set; allowed: one of them (the other [])")
    if (task.target_q or task.target_offset) and kind not in ("none", "minjerk"):
        which = "task.target_q" if task.target_q else "task.target_offset"
        raise ConfigError(f"{which} is set with task.trajectory = {kind!r}; allowed: a goal only with "
                          "task.trajectory = 'minjerk' (or 'none': a fixed target)")
    if kind == "minjerk" and not (task.target_q or task.target_offset):
        raise ConfigError("task.trajectory = 'minjerk' needs a goal: task.target_q or task.target_offset (7 values)")
    if kind == "waypoints" and not task.waypoints:
        raise ConfigError("task.trajectory = 'waypoints' needs task.waypoints (a TOML file of [[waypoint]] tables)")
    if not any(task.circle_normal):
        raise ConfigError(f"task.circle_normal = {list(task.circle_normal)!r} is the zero vector; allowed: 3 values not all 0")
    if task.waypoints:
        from ..errors import DQAdmittanceError
        from ..tasks.trajectory import read_waypoints

        try:
            read_waypoints(task.waypoints)
        except DQAdmittanceError as err:
            raise ConfigError(f"task.waypoints = {task.waypoints!r} is not allowed: {err}") from None


def check_no_task(cfg: ExperimentConfig, command: str) -> None:
    """Refuse a non-default ``[task]`` for an experiment that defines its own targets."""
    if cfg.task != TaskConfig():
        changed = [f.name for f in fields(TaskConfig) if getattr(cfg.task, f.name) != getattr(TaskConfig(), f.name)]
        raise ConfigError(
            f"{command} defines its own targets and does not read the [task] section, but it is set "
            f"({', '.join('task.' + k for k in changed)}); allowed: [task] only for `dqadmittance simulate` "
            "(remove it, or leave its keys at their defaults)"
        )


def _resolve_si(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """``[admittance.si]`` (SI gains, translation first) → ``admittance.M_d``, ``B_d``, ``K_d``
    (DQ-log, rotation first); the data unchanged when there is no ``si`` table."""
    adm = data.get("admittance") if isinstance(data, Mapping) else None
    if not isinstance(adm, Mapping) or "si" not in adm:
        return data
    si = adm["si"]
    if not isinstance(si, Mapping):
        raise ConfigError(f"admittance.si has the wrong type ({type(si).__name__}: {si!r}); allowed: a table with keys {', '.join(SI_KEYS)}")
    for key in si:
        if key not in SI_KEYS:
            raise ConfigError(f"unknown key admittance.si.{key}; allowed keys in [admittance.si]: {', '.join(SI_KEYS)}")
    defaults = {f.name: f.default for f in fields(AdmittanceConfig)}
    for name in ("M_d", "B_d", "K_d"):
        if name not in adm:
            continue
        value = adm[name]
        values = value if isinstance(value, (list, tuple)) else [value]
        if not all(not isinstance(v, bool) and isinstance(v, (int, float)) and v == defaults[name] for v in values):
            raise ConfigError(
                f"admittance.{name} = {value!r} and [admittance.si] are mutually exclusive: give the gains either as "
                "M_d, B_d, K_d (DQ-log, rotation first) or in SI units in [admittance.si] (translation first; simulate: --mass, --stiffness, --damping, --damping-ratio), not both"
            )
    from ..errors import InvalidInputError
    from ..gains import AdmittanceGains

    try:
        gains = AdmittanceGains.from_si(
            si.get("mass"), si.get("damping"), si.get("stiffness"), damping_ratio=si.get("damping_ratio"),
            names={k: f"admittance.si.{k}" for k in SI_KEYS},
        )
    except InvalidInputError as err:
        raise ConfigError(str(err)) from None
    out = dict(data)
    out["admittance"] = {k: v for k, v in adm.items() if k != "si"} | gains.diagonals()
    return out


def from_dict(data: Mapping[str, Any]) -> ExperimentConfig:
    """Validate a nested mapping (as read from TOML) into an :class:`ExperimentConfig`
    (an ``[admittance.si]`` table is resolved to ``admittance.M_d``, ``B_d``, ``K_d`` first)."""
    cfg = _check_robot(_build(ExperimentConfig, _resolve_si(_apply_robot_defaults(data)), ""))
    _check_cross(cfg)
    return cfg


QUICK_PRESET: dict[str, Any] = {
    "quick": True,
    "wrench.duration": 2.0,
    "wrench.remove_time": 1.0,
    "campaign.trials_per_start": 2,
    "campaign.duration": 2.0,
    "contact.duration": 2.0,
    "contact.steady_window": 0.5,
}
"""What ``quick=True`` changes: a few short trials, for CI (3 wrench + 18 campaign trials; 2 s contact trials)."""


def _set_dotted(data: dict, key: str, value: Any) -> None:
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"override {key!r}: {'.'.join(parts[: i + 1])} is a value, not a table")
        node = child
    node[parts[-1]] = value


def _merge(data: dict, overrides: Mapping[str, Any], prefix: str = "") -> None:
    for key, value in overrides.items():
        if isinstance(value, Mapping):
            _merge(data, value, f"{prefix}{key}.")
        else:
            _set_dotted(data, f"{prefix}{key}", value)


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; syntax errors become :class:`ConfigError` naming the file."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as err:
        raise ConfigError(f"configuration file {str(path)!r} does not exist") from err
    except IsADirectoryError as err:
        raise ConfigError(f"configuration file {str(path)!r} is a directory; allowed: a TOML file") from err
    except UnicodeDecodeError as err:
        raise ConfigError(f"configuration file {str(path)!r} is not UTF-8 text (TOML must be UTF-8): {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"configuration file {str(path)!r} is not valid TOML: {err}") from err
    except OSError as err:
        raise ConfigError(f"configuration file {str(path)!r} cannot be read: {err.strerror or err}") from err


def load_config(
    path: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
    *,
    quick: bool = False,
) -> ExperimentConfig:
    """Resolve the configuration: defaults → TOML file ``path`` → quick preset → ``overrides``.

    Args:
        path: a TOML file, or ``None`` for the paper's defaults.
        overrides: values that win over the file, as dotted keys (``{"campaign.duration": 5.0}``)
            and/or nested tables (``{"campaign": {"duration": 5.0}}``).
        quick: apply :data:`QUICK_PRESET` (few short trials) before the overrides.

    Raises:
        ConfigError: unknown key, wrong type, out-of-range value (the message names the dotted
            key and what is allowed), or an unreadable file.
    """
    data: dict[str, Any] = {}
    if path is not None:
        _merge(data, read_toml(path))
    if quick:
        _merge(data, QUICK_PRESET)
    if overrides:
        _merge(data, overrides)
    return from_dict(data)


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"campaign.duration=10"`` → ``("campaign.duration", 10)``; the value is read as TOML
    (numbers, booleans, lists, quoted strings) and otherwise taken as a bare string."""
    if "=" not in text:
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. campaign.duration=10")
    key, raw = (s.strip() for s in text.split("=", 1))
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", key):
        raise ConfigError(f"--set {text!r}: {key!r} is not a dotted key such as campaign.duration")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


# --------------------------------------------------------------------------------------------
# a tiny TOML writer (enough for this configuration: scalars, strings, nested lists, tables)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".eE") else text + ".0"
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON escapes are valid TOML escapes
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):  # an inline table (a sensor fault); a None value is left out (omitted)
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items() if v is not None) + "}"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _dumps_table(obj: Any, name: str | None, out: list[str]) -> None:
    scalars = [f for f in fields(obj) if f.metadata.get("kind") != "table" and not dataclasses.is_dataclass(getattr(obj, f.name))]
    maps = [f for f in fields(obj) if f.metadata.get("kind") == "table"]
    tables = [f for f in fields(obj) if dataclasses.is_dataclass(getattr(obj, f.name))]
    if name is not None:
        out.append("")
        doc = (type(obj).__doc__ or "").strip().splitlines()[0]
        out.append(f"# {doc}")
        out.append(f"[{name}]")
    for f in scalars:
        doc = f.metadata.get("doc")
        if doc:
            out.append(f"# {doc}")
        out.append(f"{f.name} = {_toml_value(getattr(obj, f.name))}")
    if isinstance(obj, AdmittanceConfig):
        out.extend(_si_comment(obj))
    for f in maps:
        out.append("")
        out.append(f"# {f.metadata['doc']}")
        out.append(f"[{f.name if name is None else f'{name}.{f.name}'}]")
        for key, value in getattr(obj, f.name).items():
            out.append(f"{key} = {_toml_value(value)}")
    for f in tables:
        _dumps_table(getattr(obj, f.name), f.name if name is None else f"{name}.{f.name}", out)


def _si_comment(a: AdmittanceConfig) -> list[str]:
    """Comment lines: the gains above in SI units, and how to give them so instead."""
    from ..gains import AdmittanceGains

    si = AdmittanceGains.from_dq(a.M_d, a.B_d, a.K_d).to_si()
    show = lambda v: "[" + ", ".join(f"{x:.6g}" for x in v) + "]"  # noqa: E731
    return [
        "# the same gains in SI units, translation first [x, y, z, rx, ry, rz] (each SI gain = DQ-log gain / 4,",
        "# docs/GAINS.md): mass " + show(si.mass) + " kg | kg m^2, damping " + show(si.damping) + " N s/m | N m s/rad,",
        "# stiffness " + show(si.stiffness) + " N/m | N m/rad, damping ratio " + show(si.damping_ratio) + ".",
        "# To give them in SI units instead, remove M_d, B_d, K_d and add a table [admittance.si] with keys",
        "# mass, stiffness and damping or damping_ratio (6 values each, translation first; omitted: the paper's).",
    ]


def to_toml(cfg: ExperimentConfig) -> str:
    """Write ``cfg`` as TOML, one commented key per line."""
    out = [
        "# dqadmittance experiment configuration (resolved).  Use it with the --config FILE option of",
        "#   dqadmittance reproduce | wrench | campaign   (every section), or",
        "#   dqadmittance contact   (its sim, admittance, gains, tac and contact sections), or",
        "#   dqadmittance simulate   (its sim, admittance, gains, tac and task sections).",
        "# ([task] is read by simulate only; the experiments refuse a non-default [task].)",
        "# (dqadmittance sweep --config takes a study file instead: docs/STUDIES.md.)",
    ]
    _dumps_table(cfg, None, out)
    return "\n".join(out) + "\n"


def describe_keys() -> list[tuple[str, Any, str]]:
    """``(dotted key, default, doc)`` for every key (for help texts)."""
    rows = []

    def walk(obj, prefix):
        for f in fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                walk(value, f"{prefix}{f.name}.")
            else:
                rows.append((f"{prefix}{f.name}", _plain(value), f.metadata.get("doc", "")))

    walk(ExperimentConfig(), "")
    return rows


__all__ = [
    "AdmittanceConfig",
    "CONTROLLERS",
    "CONTROLLER_CHOICES",
    "CampaignConfig",
    "ContactConfig",
    "ExperimentConfig",
    "GainsConfig",
    "OutputConfig",
    "QUICK_PRESET",
    "SI_KEYS",
    "DESIGNED_GAINS",
    "ROBOT_DEFAULTS",
    "SimConfig",
    "Table",
    "TacConfig",
    "TaskConfig",
    "WrenchConfig",
    "check_no_task",
    "describe_keys",
    "from_dict",
    "load_config",
    "parse_assignment",
    "read_toml",
    "to_toml",
]
