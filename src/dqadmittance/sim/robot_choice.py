"""Which arm a trial runs: a built-in robot by name, or a serial arm read from a URDF.

A robot is named by two strings, JSON-able so that they travel in trial requests, specs and
results stores:

* ``robot``: ``"lwr4"`` (default), ``"panda"``, or the path of a URDF file (a name ending in
  ``.urdf``; kept as an absolute path);
* ``effector``: for a URDF, the link whose frame is the effector (the F/T sensor frame);
  ``None`` for a built-in robot (it has its own flange).

A :class:`~dqadmittance.model.RobotModel` is taken too (:func:`check_robot`): one of
:func:`~dqadmittance.robots.from_urdf` becomes its URDF *text* (the file as read, limits in
force, dropped joints fixed; a string starting with ``<``) and its effector, so that it travels
as the file would; one of ``dqa.robot("lwr4" | "panda")`` becomes its name.

The experiment layer supports 7-joint arms only (its configuration holds 7-vectors: q0,
``tac.a_hat0``, ``tac.Lambda``, and the testbed's armature rules are per 7 joints); a URDF arm
with another number of joints is refused with :class:`~dqadmittance.errors.InvalidInputError`
naming the count. (``dqadmittance model`` and :func:`dqadmittance.robots.from_urdf` take any n.)

Per-robot defaults (:func:`default_preset`, :func:`default_Ts`), used by the experiment
configuration where the key is not set:

* testbed preset: ``lwr4`` → ``"lwr4"``, ``panda`` → ``"panda"``, a URDF arm → ``"urdf"``, the
  rigid-body model of the file, an "ideal"-like testbed: no friction, sensor noise or bias, no
  tool, RK4 at 1 ms, the controller's model = the plant's; a URDF has no rotor inertia, so the
  joints get an armature of 0.01 kg m² (10 % of an assumed nominal 0.1 kg m², as the Panda
  table assumes: with none, TPID and TAC diverge within 3 steps on the LWR4+ URDF, measured);
* control period: LWR4+ 5 ms (the paper), Panda 1 ms (its FCI runs at 1 kHz), a URDF arm 1 ms
  (nothing is known of its drives; the shorter period is the safe one);
* start poses (:func:`hold_q0`, :func:`campaign_q0s`): the LWR4+'s and the Panda's are chosen by
  hand (``dqadmittance.robots.card``, the experiment configuration). A URDF arm's are chosen by
  a fixed rule inside its limits, away from singular configurations, measured by σ₆, the 6th
  singular value of the 8×n pose Jacobian (the campaign screen's measure; the LWR4+'s and
  Panda's chosen q0 have 0.083–0.105): the *hold pose* (simulate's and TrialSpec's default q0,
  ``wrench.q0``, ``contact.q0``, ``campaign.q0[0]``) is the middle of each joint's range if σ₆
  there is at least :data:`Q0_SIGMA6` (0.08); otherwise the grid of the middle plus
  {0, +s_i, −s_i} on every joint, s_i = min(:data:`Q0_STEP_MAX` = 1 rad, range_i / 4), is
  searched, and of the points whose σ₆ is within :data:`Q0_NEAR_BEST` (90 %) of the grid's best,
  the one that moves the fewest joints off the middle (then the largest σ₆) is taken.
  ``campaign.q0[1]`` and ``[2]`` are the same rule started at the middle ± Δ, Δ_i = (−1)^i
  range_i / 8 (joint 1 +, joint 2 −, ...), with s_i = min(1 rad, range_i / 8): every q0 stays at
  least a quarter of each range inside the limits. Measured (tests/robots/data): FR3 σ₆ = 0.107,
  0.108, 0.075; Panda (example-robot-data) 0.106, 0.080, 0.074; xArm7 0.100, 0.095, 0.057.
"""

from __future__ import annotations

import functools
import hashlib
import os
from typing import Any

import numpy as np

from ..errors import InvalidInputError, UnknownNameError

#: the number of joints the experiment layer supports
N_JOINTS = 7

_LABELS = {"lwr4": "KUKA LWR4+", "panda": "Franka Emika Panda"}
_PRESETS = {"lwr4": "lwr4", "panda": "panda"}
_TS = {"lwr4": 0.005, "panda": 0.001}
URDF_PRESET = "urdf"
URDF_TS = 0.001
#: the assumed nominal rotor inertia of a URDF arm's joints [kg m²] (a URDF has none)
URDF_ROTOR_INERTIA = 0.1
#: a URDF arm's hold pose is the middle of its joint ranges where σ₆ (the 6th singular value of
#: the 8×n pose Jacobian) is at least this (the Panda's campaign q0 test bound); else it is nudged
Q0_SIGMA6 = 0.08
#: the nudge takes, of the grid points within this fraction of the best σ₆, the one moving the fewest joints
Q0_NEAR_BEST = 0.9
#: the largest nudge of one joint off the middle of its range [rad]
Q0_STEP_MAX = 1.0


def is_urdf_text(robot: Any) -> bool:
    """True if ``robot`` is the text of a URDF (a string starting with ``<``): a robot given as a
    :class:`~dqadmittance.model.RobotModel` of :func:`~dqadmittance.robots.from_urdf`."""
    return isinstance(robot, str) and robot.lstrip().startswith("<")


def is_urdf(robot: Any) -> bool:
    """True if ``robot`` names a URDF file (a string ending in ``.urdf``, any case) or is a
    URDF's text (:func:`is_urdf_text`)."""
    return isinstance(robot, str) and (robot.lower().endswith(".urdf") or is_urdf_text(robot))


def check_robot(robot: Any = "lwr4", effector: Any = None) -> tuple[str, str | None]:
    """The canonical ``(robot, effector)``: a built-in name with ``None``, or the absolute path
    of a readable 7-joint URDF arm with its effector link.

    Raises:
        UnknownNameError: an unknown robot name.
        InvalidInputError: a URDF without an effector (or a built-in robot with one), a missing
            file, an unknown effector link, a URDF that is no serial arm, or n ≠ 7 joints.
    """
    from ..model import RobotModel

    if isinstance(robot, RobotModel):
        robot, effector = _from_model(robot, effector)
    if not isinstance(robot, str) or not robot:
        raise InvalidInputError(
            f"robot must be 'lwr4', 'panda', the path of a URDF file or a RobotModel (robots.from_urdf, dqa.robot), "
            f"got {robot!r}"
        )
    if effector is not None and (not isinstance(effector, str) or not effector):
        raise InvalidInputError(f"effector must be the name of a URDF link, got {effector!r}")
    if not is_urdf(robot):
        from ..robots import ROBOTS

        if robot not in ROBOTS:
            raise UnknownNameError("robot", robot, [*ROBOTS, "PATH.urdf"])
        if effector is not None:
            raise InvalidInputError(
                f"an effector frame ({effector!r}) is only for a URDF robot; robot {robot!r} has its own flange"
            )
        return robot, None
    if effector is None:
        raise InvalidInputError(f"robot {robot!r} is a URDF: give its effector link (--effector FRAME, or robot_effector)")
    if is_urdf_text(robot):
        path, n = robot, _urdf_text_info(robot, effector)[0]
    else:
        path = os.path.abspath(os.path.expanduser(robot))
        if not os.path.isfile(path):
            raise InvalidInputError(f"URDF file {robot!r} does not exist (or is not a file)")
        n = _urdf_info(path, effector, os.stat(path).st_mtime_ns)[0]
    if n != N_JOINTS:
        raise InvalidInputError(
            f"URDF robot {_short(robot)} has {n} joints; every trial — simulate, wrench, campaign, contact, reproduce, "
            f"sweep and TrialSpec — takes {N_JOINTS}-joint arms only (the configuration's q0, tac.a_hat0, tac.Lambda "
            f"and the testbed's per-joint settings are {N_JOINTS}-vectors); `dqadmittance model` and robots.from_urdf "
            f"take any n, and such an arm runs in a control loop of your own (ControlLoop with "
            f"MujocoPlant(config, robot=from_urdf(...)), docs/URDF.md)"
        )
    return path, effector


def _short(robot: str) -> str:
    """How a message names the robot: its path, or for a URDF's text its robot name."""
    if not is_urdf_text(robot):
        return repr(robot)
    import re

    found = re.search(r"<robot\s[^>]*name\s*=\s*[\"']([^\"']*)", robot)
    return f"{found.group(1) if found else 'robot'!r} (a RobotModel's URDF)"


def _from_model(model, effector: str | None) -> tuple[str, str | None]:
    """``(robot, effector)`` of a :class:`~dqadmittance.model.RobotModel`: its URDF text and
    effector link (``from_urdf``), or its name (``dqa.robot("lwr4" | "panda")``)."""
    arm = np.asarray(model.armature, dtype=float)
    if np.any(arm != 0):
        raise InvalidInputError(
            f"robot: the RobotModel has armature {arm.tolist()} kg m^2, which a trial does not use: the testbed sets "
            f"the plant's and the controller's armature (TestbedConfig.rotor_inertia_fraction of the arm's rotor "
            f"inertia; a URDF arm's is an assumed {URDF_ROTOR_INERTIA:g} kg m^2). Build the model with armature=0 "
            f"(from_urdf(path, effector) or dqa.robot(name)) and set the testbed for another armature"
        )
    if model.params is None:
        text, own = getattr(model, "urdf", None), getattr(model, "effector", None)
        if not isinstance(text, str) or not isinstance(own, str):
            raise InvalidInputError(
                "robot: this RobotModel has no URDF text (robot.urdf) and effector link (robot.effector); allowed: a "
                "model of robots.from_urdf or dqa.robot, or the path of its URDF file with robot_effector"
            )
        if effector is not None and effector != own:
            raise InvalidInputError(
                f"robot_effector = {effector!r}, but the RobotModel's effector link is {own!r}; allowed: leave "
                f"robot_effector out (the model has its own), or build the model with from_urdf(path, {effector!r})"
            )
        return text, own
    from ..robots import ROBOTS

    name = model.params.name
    names = {r: r for r in ROBOTS} | {_table_name(r): r for r in ROBOTS}
    if name not in names:
        raise InvalidInputError(f"robot: a RobotModel of the table {name!r}, which is not a built-in robot; allowed: {', '.join(ROBOTS)}")
    name = names[name]
    from .testbed import robot_model as _named

    q = 0.5 * (model.q_min + model.q_max) + 0.1
    shipped = _named(name)
    if not (np.array_equal(model.mass_matrix(q), shipped.mass_matrix(q)) and np.array_equal(model.terms(q, np.zeros(model.n)).x_vec, shipped.terms(q, np.zeros(model.n)).x_vec)):
        raise InvalidInputError(
            f"robot: this {name} RobotModel differs from the shipped table (link_scale or dynamics); a trial builds its "
            f"models from the table: give robot={name!r} and set the model error with the testbed (TestbedConfig.link_scale)"
        )
    if effector is not None:
        raise InvalidInputError(f"an effector frame ({effector!r}) is only for a URDF robot; robot {name!r} has its own flange")
    return name, None


def _table_name(robot: str) -> str:
    from .testbed import robot_params

    return robot_params(robot).name


@functools.lru_cache(maxsize=16)
def _urdf_text_info(text: str, effector: str) -> tuple[int, np.ndarray, np.ndarray, str]:
    """:func:`_urdf_info` of a URDF's text (a RobotModel's)."""
    from ..robots.urdf import from_urdf

    model = from_urdf(text, effector)
    return model.n, model.q_min.copy(), model.q_max.copy(), hashlib.sha256(text.encode()).hexdigest()


def _info(robot: str, effector: str) -> tuple[int, np.ndarray, np.ndarray, str]:
    """``(n, q_min, q_max, sha256)`` of a checked URDF robot (a path or a text)."""
    if is_urdf_text(robot):
        return _urdf_text_info(robot, effector)
    return _urdf_info(robot, effector, os.stat(robot).st_mtime_ns)


@functools.lru_cache(maxsize=16)
def _urdf_info(path: str, effector: str, mtime_ns: int) -> tuple[int, np.ndarray, np.ndarray, str]:
    """``(n, q_min, q_max, sha256 of the file)`` of a URDF arm (read once per file version)."""
    from ..robots.urdf import from_urdf

    model = from_urdf(path, effector)
    with open(path, "rb") as fh:
        digest = hashlib.sha256(fh.read()).hexdigest()
    return model.n, model.q_min.copy(), model.q_max.copy(), digest


def joint_limits(robot: str = "lwr4", effector: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(q_min, q_max)`` [rad] of the robot (copies)."""
    robot, effector = check_robot(robot, effector)
    if effector is None:
        from .testbed import robot_params

        p = robot_params(robot)
        return p.q_min.copy(), p.q_max.copy()
    _, lo, hi, _ = _info(robot, effector)
    return lo.copy(), hi.copy()


def _sigma6(model, q: np.ndarray) -> float:
    return float(np.linalg.svd(model.terms(q, np.zeros(model.n)).J, compute_uv=False)[5])


def _nudged(model, centre: np.ndarray, step: np.ndarray) -> np.ndarray:
    """``centre`` if its σ₆ is at least :data:`Q0_SIGMA6`; else the point of the grid
    ``centre + {0, +step, -step}`` per joint (every point) whose σ₆ is within
    :data:`Q0_NEAR_BEST` of the grid's best and which moves the fewest joints (then the
    largest σ₆; the grid's order breaks a tie)."""
    import itertools

    if _sigma6(model, centre) >= Q0_SIGMA6:
        return centre
    points = []
    for offsets in itertools.product((0, 1, -1), repeat=model.n):
        d = np.array(offsets, dtype=float)
        q = centre + step * d
        points.append((_sigma6(model, q), int(np.count_nonzero(d)), q))
    best = max(p[0] for p in points)
    return min((p for p in points if p[0] >= Q0_NEAR_BEST * best), key=lambda p: (p[1], -p[0]))[2]


def _urdf_q0s(robot: str, effector: str) -> tuple[tuple[float, ...], ...]:
    """The URDF arm's hold pose and its two other campaign q0 (the rule of the module doc)."""
    key = (robot, effector, None if is_urdf_text(robot) else os.stat(robot).st_mtime_ns)
    return _q0s_cached(*key)


@functools.lru_cache(maxsize=16)
def _q0s_cached(robot: str, effector: str, mtime_ns) -> tuple[tuple[float, ...], ...]:
    from ..robots.urdf import from_urdf

    model = from_urdf(robot, effector)  # (its warnings were given when the arm was checked: not repeated)
    lo, hi = model.q_min, model.q_max
    middle, width = 0.5 * (lo + hi), hi - lo
    hold = _nudged(model, middle, np.minimum(Q0_STEP_MAX, width / 4))
    sign = np.array([(-1.0) ** i for i in range(model.n)])
    step = np.minimum(Q0_STEP_MAX, width / 8)
    others = [_nudged(model, middle + k * sign * width / 8, step) for k in (1, -1)]
    return tuple(tuple(round(float(v), 6) for v in q) for q in (hold, *others))  # 1 µrad: readable, inside the limits


def hold_q0(robot: Any = "lwr4", effector: str | None = None) -> tuple[float, ...]:
    """The robot's default start pose [rad]: the LWR4+'s is the paper's wrench q(0), the Panda's
    Franka's "ready" pose (``dqadmittance.robots.card``); a URDF arm's is chosen inside its limits
    by the rule of the module doc."""
    robot, effector = check_robot(robot, effector)
    if effector is None:
        from ..robots.card import CARD_ROBOTS

        return tuple(float(v) for v in CARD_ROBOTS[robot][1])
    return _urdf_q0s(robot, effector)[0]


def campaign_q0s(robot: Any, effector: str | None = None) -> tuple[tuple[float, ...], ...] | None:
    """A URDF arm's three campaign q0 (the hold pose first; the rule of the module doc); ``None``
    for a built-in robot (the configuration holds its hand-chosen ones)."""
    robot, effector = check_robot(robot, effector)
    return None if effector is None else _urdf_q0s(robot, effector)


def rotor_inertia(robot: str = "lwr4", effector: str | None = None) -> np.ndarray:
    """The published rotor inertia the testbed's armature rules start from [kg m²], shape (7,):
    the table's for a built-in robot; for a URDF arm (a URDF has none) an assumed nominal
    0.1 kg m² per joint, as the Panda's table assumes (preset ``"urdf"`` keeps 10 % of it)."""
    robot, effector = check_robot(robot, effector)
    if effector is None:
        from .testbed import published_rotor_inertia

        return published_rotor_inertia(robot)
    return np.full(N_JOINTS, URDF_ROTOR_INERTIA)


def robot_model(robot: str = "lwr4", effector: str | None = None, *, armature=0.0, link_scale=1.0):
    """The :class:`~dqadmittance.model.RobotModel` of the robot (a new one on each call: a model
    holds Pinocchio work data, so the controller's and the plant's are never shared)."""
    robot, effector = check_robot(robot, effector)
    if effector is None:
        from .testbed import robot_model as _named

        return _named(robot, armature=armature, link_scale=link_scale)
    scale = np.asarray(link_scale, dtype=float)
    if not np.all(scale == 1.0):
        raise InvalidInputError(
            f"link_scale = {link_scale!r} is not supported for a URDF robot ({_short(robot)}); allowed: 1 — the testbed "
            f"'urdf' (TrialSpec(..., testbed='urdf'), --preset urdf, the default for a URDF arm), or a TestbedConfig "
            f"with link_scale=1 (edit the URDF's inertials for a model error)"
        )
    from ..robots.urdf import from_urdf

    return from_urdf(robot, effector, armature=armature)


def default_preset(robot: str = "lwr4") -> str:
    """The testbed preset of the robot (see the module docstring)."""
    return URDF_PRESET if is_urdf(robot) else _PRESETS[robot]


def default_Ts(robot: str = "lwr4") -> float:
    """The default control period of the robot [s] (see the module docstring)."""
    return URDF_TS if is_urdf(robot) else _TS[robot]


def label(robot: str = "lwr4", effector: str | None = None) -> str:
    """A human name: ``"KUKA LWR4+"``, ``"Franka Emika Panda"``, ``"the URDF arm arm.urdf
    (effector link 'tool0')"``."""
    if is_urdf_text(robot):
        return f"the URDF arm {_short(robot)} (effector link {effector!r})"
    if is_urdf(robot):
        return f"the URDF arm {os.path.basename(robot)} (effector link {effector!r})"
    return _LABELS.get(robot, robot)


def fingerprint(robot: str = "lwr4", effector: str | None = None) -> dict[str, Any]:
    """What identifies the arm in a results store's configuration key: ``{"robot", and for a
    URDF "robot_effector", "robot_urdf_sha256"}`` (the file's content, so an edited URDF is
    another robot)."""
    robot, effector = check_robot(robot, effector)
    if effector is None:
        return {"robot": robot}
    digest = _info(robot, effector)[3]
    return {"robot": "(URDF text)" if is_urdf_text(robot) else robot, "robot_effector": effector, "robot_urdf_sha256": digest}


__all__ = [
    "N_JOINTS", "Q0_NEAR_BEST", "Q0_SIGMA6", "Q0_STEP_MAX", "URDF_PRESET", "URDF_ROTOR_INERTIA", "URDF_TS", "campaign_q0s",
    "check_robot", "default_Ts", "default_preset", "fingerprint", "hold_q0", "is_urdf", "is_urdf_text", "joint_limits", "label",
    "robot_model", "rotor_inertia",
]
