"""F/T sensor calibration: the tool's mass, centre of mass and the sensor's offsets by least squares.

The method is the static case of the linear inertial-parameter formulation of Kubus, Kröger
and Wahl ("On-line estimation of inertial parameters using a recursive total least-squares
approach", IROS 2008, eq. 5 with zero velocity and acceleration), extended by the sensor's
constant offsets as unknowns (as in their F/T bias handling). At rest, with ``g_s = Rᵀ g`` the
gravity vector in the sensor frame (``R``: sensor → world, ``g = (0, 0, −9.81)``), the reading
in this package's sign (the wrench the *environment* applies to the effector, MuJoCo's sensor
negated; see :mod:`.mujoco_plant`) is

    f = m g_s + f₀,      τ = c × (m g_s) + τ₀ = −[g_s]× (m c) + τ₀

(the issue's ``f = −m Rᵀg + f₀`` is the same with the sensor's own sign). It is linear in
``θ = (m, m c, f₀, τ₀)`` (10 unknowns): per pose the 6 × 10 block

    [ g_s   0       I   0 ]
    [ 0    −[g_s]×  0   I ]

stacked over N poses and solved by ``numpy.linalg.lstsq``; ``c = (m c)/m``.

Identifiability. The mass and force offset need two different sensor-frame gravity directions;
the torque rows give ``(g_i − g_j) × (m c)``, blind to ``m c`` along ``g_i − g_j``, so the CoM
needs at least three different directions (two differences that are not parallel: any three
distinct points of the gravity sphere; e.g. a tilt about one axis to three angles). Repeating
two directions leaves rank 9, turning about the vertical only (one direction) rank 6.
:func:`identify` refuses a pose set whose column-scaled
regressor (each column divided by its 2-norm, so units do not matter) has rank < 10
(singular values below ``1e-10 σ_max``) or a condition number above :data:`COND_LIMIT` = 20:
the parameters' error grows with the condition number times the reading noise, and the
shipped pose set (8 poses) has a condition number of 1.14 at the reached poses.

Reported: the parameters, the RMS residual of the force and torque channels, the condition
number and the pose count. :func:`write_tool_file` / :func:`read_tool_file` keep them in a
TOML file (``[tool]``: ``mass``, ``com``, ``force_offset``, ``torque_offset``; ``[fit]``: the
report), which ``sim.testbed.tool_compensation = "FILE.toml"`` reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidInputError

#: the largest condition number of the column-scaled regressor a pose set may have
COND_LIMIT = 20.0
#: singular values below this fraction of the largest count as zero (rank)
RANK_TOL = 1e-10
#: parameters identified: mass, m c (3), f0 (3), tau0 (3)
N_PARAMS = 10


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@dataclass(frozen=True)
class ToolModel:
    """A tool's gravity model and the sensor's offsets (SI, sensor frame).

    Attributes: mass [kg] (>= 0), com (3) [m], force_offset (3) [N], torque_offset (3) [N m].
    """

    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    force_offset: tuple = (0.0, 0.0, 0.0)
    torque_offset: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        put = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        try:
            mass = float(self.mass)
        except (TypeError, ValueError):
            raise InvalidInputError(f"tool mass must be a finite number >= 0 [kg], got {self.mass!r}") from None
        if not math.isfinite(mass) or mass < 0:
            raise InvalidInputError(f"tool mass must be a finite number >= 0 [kg], got {self.mass!r}")
        put("mass", mass)
        for key, unit in (("com", "m"), ("force_offset", "N"), ("torque_offset", "N m")):
            value = getattr(self, key)
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                arr = np.zeros(0)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"tool {key} must be 3 finite numbers [{unit}], got {value!r}")
            put(key, tuple(float(v) for v in arr))

    def as_tuple(self) -> tuple[float, ...]:
        """``(mass, com, force_offset, torque_offset)``: 10 numbers."""
        return (self.mass, *self.com, *self.force_offset, *self.torque_offset)

    @classmethod
    def from_tuple(cls, values: Any) -> "ToolModel":
        arr = np.asarray(values, dtype=float) if not isinstance(values, str) else np.zeros(0)
        if arr.shape != (N_PARAMS,):
            raise InvalidInputError(f"a tool model is 10 numbers (mass, com x3, force offset x3, torque offset x3), got {values!r}")
        return cls(arr[0], arr[1:4], arr[4:7], arr[7:10])

    def reading(self, g_s: np.ndarray) -> np.ndarray:
        """The static reading ``[f; τ]`` (N, 6) of this tool and offsets at sensor-frame gravities ``g_s`` (N, 3)."""
        g_s = np.atleast_2d(np.asarray(g_s, dtype=float))
        f = self.mass * g_s
        tau = np.cross(np.asarray(self.com), f)
        return np.hstack([f + np.asarray(self.force_offset), tau + np.asarray(self.torque_offset)])


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`: the model, the RMS residuals [N], [N m], the condition
    number of the column-scaled regressor, its rank and the number of poses."""

    tool: ToolModel
    force_rms: float
    torque_rms: float
    condition: float
    rank: int
    poses: int

    def report(self) -> str:
        t = self.tool
        return (
            f"mass {t.mass:.6g} kg, com ({', '.join(f'{1e3 * v:.4f}' for v in t.com)}) mm, "
            f"force offset ({', '.join(f'{v:.5f}' for v in t.force_offset)}) N, "
            f"torque offset ({', '.join(f'{v:.6f}' for v in t.torque_offset)}) N m; "
            f"residual RMS {self.force_rms:.3g} N, {self.torque_rms:.3g} N m; "
            f"condition {self.condition:.3g} (limit {COND_LIMIT:g}), {self.poses} poses"
        )


def regressor(g_s: np.ndarray) -> np.ndarray:
    """The stacked (6N, 10) regressor of the static model (module docstring) at gravities ``g_s`` (N, 3)."""
    g_s = np.asarray(g_s, dtype=float)
    rows = []
    eye = np.eye(3)
    zero = np.zeros((3, 3))
    for g in g_s:
        rows.append(np.hstack([g[:, None], zero, eye, zero]))
        rows.append(np.hstack([np.zeros((3, 1)), -_skew(g), zero, eye]))
    return np.vstack(rows)


def pose_set_condition(g_s: np.ndarray) -> tuple[float, int]:
    """``(condition number, rank)`` of the column-scaled regressor at gravities ``g_s``."""
    A = regressor(g_s)
    norms = np.linalg.norm(A, axis=0)
    if np.any(norms == 0):
        return math.inf, int(np.count_nonzero(norms))
    s = np.linalg.svd(A / norms, compute_uv=False)
    rank = int(np.sum(s > RANK_TOL * s[0]))
    return (float(s[0] / s[-1]) if rank == N_PARAMS else math.inf), rank


def _checked_gravities(g_s: Any, name: str = "g_s") -> np.ndarray:
    try:
        g = np.asarray(g_s, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be an (N, 3) array of gravity vectors [m/s^2]") from None
    if g.ndim != 2 or g.shape[1] != 3 or not np.all(np.isfinite(g)):
        raise InvalidInputError(f"{name} must be a finite (N, 3) array of gravity vectors [m/s^2], got shape {g.shape}")
    return g


def check_pose_set(g_s: Any) -> float:
    """The condition number of a pose set (sensor-frame gravities (N, 3)); :class:`InvalidInputError`
    if it cannot identify all 10 parameters (rank < 10) or its condition exceeds :data:`COND_LIMIT`."""
    g = _checked_gravities(g_s)
    if len(g) < 3:
        raise InvalidInputError(f"a pose set must have at least 3 orientations to identify the tool, got {len(g)}")
    cond, rank = pose_set_condition(g)
    if rank < N_PARAMS:
        raise InvalidInputError(
            f"the pose set cannot identify the tool: its regressor has rank {rank} < {N_PARAMS} (the gravity direction "
            "in the sensor frame must take at least 3 different values: add orientations that tilt the flange "
            "differently, not only turns about the vertical)"
        )
    if cond > COND_LIMIT:
        raise InvalidInputError(
            f"the pose set is ill-conditioned: condition number {cond:.3g} > {COND_LIMIT:g} (column-scaled regressor); "
            "spread the flange's orientations further"
        )
    return cond


def identify(g_s: Any, readings: Any) -> Identification:
    """Least-squares tool model from static readings ``[f; τ]`` (N, 6) at sensor-frame gravities
    ``g_s`` (N, 3) (module docstring); the pose set is checked first (:func:`check_pose_set`)."""
    g = _checked_gravities(g_s)
    try:
        w = np.asarray(readings, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError("readings must be an (N, 6) array [f; tau] [N, N m]") from None
    if w.shape != (len(g), 6) or not np.all(np.isfinite(w)):
        raise InvalidInputError(f"readings must be a finite ({len(g)}, 6) array [f; tau], got shape {w.shape}")
    cond = check_pose_set(g)
    A = regressor(g)
    b = w.reshape(-1)
    theta, *_ = np.linalg.lstsq(A, b, rcond=None)
    m = float(theta[0])
    if m <= 0:
        raise InvalidInputError(f"the identified tool mass is {m:.3g} kg <= 0: the readings are not of a tool at rest under gravity")
    res = (b - A @ theta).reshape(-1, 6)
    tool = ToolModel(m, theta[1:4] / m, theta[4:7], theta[7:10])
    return Identification(
        tool, float(np.sqrt(np.mean(res[:, :3] ** 2))), float(np.sqrt(np.mean(res[:, 3:] ** 2))), cond, N_PARAMS, len(g)
    )


# -- the file ---------------------------------------------------------------------------
def _fmt(v: float) -> str:
    return repr(float(v))


def write_tool_file(path: str | Path, ident: Identification, *, source: str = "") -> None:
    """Write ``ident`` as TOML (``[tool]`` read by :func:`read_tool_file`; ``[fit]`` the report)."""
    t = ident.tool
    vec = lambda v: "[" + ", ".join(_fmt(x) for x in v) + "]"  # noqa: E731
    text = (
        "# F/T calibration: tool mass, centre of mass and sensor offsets identified by least squares\n"
        "# (dqadmittance.sim.ft_calibration; sensor frame, SI). Use: sim.testbed.tool_compensation = \"THIS.toml\"\n"
        "[tool]\n"
        f"mass = {_fmt(t.mass)}  # kg\n"
        f"com = {vec(t.com)}  # m\n"
        f"force_offset = {vec(t.force_offset)}  # N\n"
        f"torque_offset = {vec(t.torque_offset)}  # N m\n\n"
        "[fit]\n"
        f"force_rms = {_fmt(ident.force_rms)}  # N\n"
        f"torque_rms = {_fmt(ident.torque_rms)}  # N m\n"
        f"condition = {_fmt(ident.condition)}  # column-scaled regressor (limit {COND_LIMIT:g})\n"
        f"poses = {ident.poses}\n"
        f"source = {_quote(source)}\n"
    )
    Path(path).write_text(text, encoding="utf-8")


def _quote(s: str) -> str:
    import json

    return json.dumps(str(s))


def _read_toml(p: Path, what: str, missing_hint: str = "") -> dict[str, Any]:
    """The parsed TOML file ``p``; a missing or unreadable one is an InvalidInputError naming it."""
    import tomllib

    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidInputError(f"{what} {str(p)!r} does not exist{missing_hint}") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise InvalidInputError(f"{what} {str(p)!r} cannot be read: {err}") from None


def read_tool_file(path: str | Path) -> ToolModel:
    """The ``[tool]`` table of a calibration file as a :class:`ToolModel` (errors name the file)."""
    p = Path(path)
    data = _read_toml(p, "tool calibration file", " (write one with: dqadmittance calibrate --out FILE.toml)")
    tool = data.get("tool")
    keys = {"mass", "com", "force_offset", "torque_offset"}
    if not isinstance(tool, dict) or set(tool) != keys:
        got = sorted(tool) if isinstance(tool, dict) else "none"
        raise InvalidInputError(f"tool calibration file {str(p)!r} needs a [tool] table with exactly {sorted(keys)}, got {got}")
    try:
        return ToolModel(tool["mass"], tool["com"], tool["force_offset"], tool["torque_offset"])
    except InvalidInputError as err:
        raise InvalidInputError(f"tool calibration file {str(p)!r}: {err}") from None


#: the shipped calibration of the presets' tool plate and F/T sensor (written by ``dqadmittance calibrate``)
SHIPPED_TOOL_FILE = Path(__file__).with_name("calibration") / "lwr4_tool.toml"
#: the shipped pose set (LWR4+ joint angles)
SHIPPED_POSES = Path(__file__).with_name("calibration") / "lwr4_poses.toml"


def read_pose_file(path: str | Path, n: int = 7) -> np.ndarray:
    """The ``poses`` (a list of joint-angle lists [rad]) of a pose-set TOML file, shape (N, n)."""
    p = Path(path)
    data = _read_toml(p, "pose set")
    poses = data.get("poses")
    try:
        arr = np.asarray(poses, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.ndim != 2 or arr.shape[1] != n or len(arr) < 1 or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"pose set {str(p)!r} needs poses = a list of lists of {n} finite joint angles [rad]")
    return arr


__all__ = [
    "COND_LIMIT", "Identification", "RANK_TOL", "SHIPPED_POSES", "SHIPPED_TOOL_FILE", "ToolModel", "check_pose_set",
    "identify", "pose_set_condition", "read_pose_file", "read_tool_file", "regressor", "write_tool_file",
]
