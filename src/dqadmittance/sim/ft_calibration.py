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


def read_tool_file(path: str | Path) -> ToolModel:
    """The ``[tool]`` table of a calibration file as a :class:`ToolModel` (errors name the file)."""
    import tomllib

    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidInputError(f"tool calibration file {str(p)!r} does not exist (write one with: dqadmittance calibrate --out FILE.toml)") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise InvalidInputError(f"tool calibration file {str(p)!r} cannot be read: {err}") from None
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

__all__ = [
    "COND_LIMIT", "Identification", "RANK_TOL", "SHIPPED_POSES", "SHIPPED_TOOL_FILE", "ToolModel", "check_pose_set",
    "identify", "pose_set_condition", "read_tool_file", "regressor", "write_tool_file",
]


# -- the procedure on the simulated arm ---------------------------------------------------
def read_pose_file(path: str | Path, n: int = 7) -> np.ndarray:
    """The ``poses`` (a list of joint-angle lists [rad]) of a pose-set TOML file, shape (N, n)."""
    import tomllib

    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InvalidInputError(f"pose set {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise InvalidInputError(f"pose set {str(p)!r} cannot be read: {err}") from None
    poses = data.get("poses")
    try:
        arr = np.asarray(poses, dtype=float)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.ndim != 2 or arr.shape[1] != n or len(arr) < 1 or not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"pose set {str(p)!r} needs poses = a list of lists of {n} finite joint angles [rad]")
    return arr


@dataclass(frozen=True)
class Calibration:
    """:func:`calibrate_testbed`'s result: the identification, the reached joint angles (N, 7),
    the sensor-frame gravities (N, 3) and the averaged raw readings (N, 6)."""

    identification: Identification
    q: np.ndarray
    g_s: np.ndarray
    readings: np.ndarray


#: joint-space hold of the calibration moves: natural frequency [rad/s] and damping ratio
HOLD_OMEGA, HOLD_ZETA = 20.0, 1.0
#: at rest: no joint reading spans more than this while averaging [rad]; the orientation is then
#: known to ~1e-3 rad, 0.1 % of the tool's weight across the axes (below the averaged noise)
REST_TOL = 1e-3


def calibrate_testbed(
    config: Any = "lwr4", poses: Any = None, *, Ts: float | None = None, settle: float = 1.0, average: float = 2.0,
    seed: int = 0, robot: str | None = None, payload: Any = None,
) -> Calibration:
    """Calibrate the tool on the simulated arm: the testbed ``config`` with its raw sensor
    (``tool_compensation = "none"``), moved by a joint-space computed-torque hold (the plant's link
    model, no tool; ω = 20 rad/s, ζ = 1) along a minimum-jerk path to each pose of ``poses`` ((N, 7)
    joint angles, or a pose-set file; default :data:`SHIPPED_POSES`), held ``settle`` s, checked at
    rest (no joint reading spans more than :data:`REST_TOL` = 1e-3 rad over the next ``average`` s), and its F/T readings
    averaged over those ``average`` s; ``R`` from the encoders through the MJCF's kinematics. The
    pose set is checked (:func:`check_pose_set`) before the arm moves. ``payload``: a
    :class:`~.testbed.Payload` held from the start, calibrated as part of the tool (the arm then
    carries it: docs/CALIBRATION.md, "Payloads")."""
    import mujoco

    from .mujoco_plant import SENSOR_SITE, MujocoPlant
    from .testbed import get_preset

    cfg = get_preset(config) if isinstance(config, str) else config
    cfg = cfg.replace(tool_compensation="none")
    if Ts is None:  # the robot's control period (LWR4+ 5 ms, Panda 1 ms)
        from .robot_choice import default_Ts

        Ts = default_Ts(robot if isinstance(robot, str) else (cfg.robot or "lwr4"))
    if payload is not None and (payload.t_on > 0 or payload.t_off is not None):
        raise InvalidInputError("a payload calibrated as part of the tool must be held throughout (t_on = 0, t_off = None)")
    plant = MujocoPlant(cfg, Ts=Ts, seed=seed, robot=robot, payload=payload)
    if poses is None:
        poses = SHIPPED_POSES
    Q = read_pose_file(poses, plant.n) if isinstance(poses, (str, Path)) else np.asarray(poses, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != plant.n or not np.all(np.isfinite(Q)):
        raise InvalidInputError(f"poses must be an (N, {plant.n}) array of joint angles [rad]")
    rob = plant.robot
    if np.any(Q < rob.q_min) or np.any(Q > rob.q_max):
        raise InvalidInputError("a calibration pose is outside the joint limits")
    for name, v in (("settle", settle), ("average", average)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= Ts):
            raise InvalidInputError(f"{name} must be a time >= Ts = {Ts} s, got {v!r}")
    # the FK used for R: a scratch MjData of the plant's model at the encoder angles
    scratch = mujoco.MjData(plant.model)
    site = plant.model.site(SENSOR_SITE).id
    g = plant.model.opt.gravity.copy()

    def gravity_in_sensor(q):
        scratch.qpos[: plant.n] = q
        mujoco.mj_kinematics(plant.model, scratch)
        return scratch.site_xmat[site].reshape(3, 3).T @ g

    check_pose_set([gravity_in_sensor(q) for q in Q])
    kp, kd = HOLD_OMEGA**2, 2 * HOLD_ZETA * HOLD_OMEGA
    plant.reset(Q[0])
    meas = plant.measure()
    q_prev = meas.q.copy()
    q_here = Q[0].copy()
    readings, reached, gs = [], [], []
    for q_goal in Q:
        T_move = max(1.0, 2.0 * float(np.max(np.abs(q_goal - q_here))))
        n_move, n_settle, n_avg = (int(round(t / Ts)) for t in (T_move, settle, average))
        acc, q_start = [], q_here.copy()
        for k in range(n_move + n_settle + n_avg):
            s = min((k + 1) / n_move, 1.0)
            blend = 10 * s**3 - 15 * s**4 + 6 * s**5
            dblend = (30 * s**2 - 60 * s**3 + 30 * s**4) / T_move if s < 1 else 0.0
            qd = q_start + blend * (q_goal - q_start)
            dqd = dblend * (q_goal - q_start)
            q = meas.q
            dq = (q - q_prev) / Ts
            tau = rob.mass_matrix(q) @ (kp * (qd - q) + kd * (dqd - dq)) + rob.gravity(q)
            plant.apply(tau)
            q_prev = q.copy()
            meas = plant.measure()
            if k >= n_move + n_settle:
                acc.append((meas.q.copy(), meas.wrench.copy()))
        qs = np.array([a[0] for a in acc])
        if np.max(np.ptp(qs, axis=0)) > REST_TOL:
            raise InvalidInputError(
                f"the arm did not come to rest at pose {len(reached) + 1} (joints moved {np.max(np.ptp(qs, axis=0)):.3g} rad "
                "while averaging): lengthen settle"
            )
        q_mean = qs.mean(axis=0)
        reached.append(q_mean)
        gs.append(gravity_in_sensor(q_mean))
        readings.append(np.mean([a[1] for a in acc], axis=0))
        q_here = q_goal
    G, W = np.array(gs), np.array(readings)
    return Calibration(identify(G, W), np.array(reached), G, W)


# -- the command ------------------------------------------------------------------------
def _cmd_calibrate(args) -> int:
    from ..outputs import output_file
    from .testbed import PRESETS, get_preset

    out = output_file(args.out, "--out", args.force)
    if args.preset not in PRESETS:
        get_preset(args.preset)  # the package's error, listing the presets
    cfg = get_preset(args.preset)
    if cfg.tool_mass == 0:
        raise InvalidInputError(f"preset {args.preset!r} has no tool (tool_mass = 0): nothing to calibrate")
    poses = args.poses or SHIPPED_POSES
    payload = None
    if args.payload is not None:
        from .testbed import Payload

        payload = Payload(mass=args.payload)
    cal = calibrate_testbed(cfg, poses, settle=args.settle, average=args.average, seed=args.seed, payload=payload)
    ident = cal.identification
    write_tool_file(out, ident, source=f"dqadmittance calibrate --preset {args.preset} --poses {Path(poses).name} "
                    f"--settle {args.settle:g} --average {args.average:g} --seed {args.seed}"
                    + (f" --payload {args.payload:g}" if payload is not None else ""))
    print(f"identified on the {args.preset} testbed from {ident.poses} poses: {ident.report()}")
    print(f"written to {out}; use it with --set sim.testbed.tool_compensation={str(out)!r}")
    return 0


def register_calibrate(subparsers) -> None:
    """Add ``calibrate`` to the CLI."""
    p = subparsers.add_parser(
        "calibrate", help="identify the tool's mass, CoM and the F/T offsets on the simulated arm (least squares)",
        description="Move the simulated arm through a pose set, wait for rest, average the raw F/T readings at each pose "
        "and identify the tool's mass, centre of mass and the sensor's force/torque offsets by least squares (the static "
        "case of Kubus, Kroger, Wahl 2008). Refuses a pose set whose regressor has rank < 10 or condition > "
        f"{COND_LIMIT:g}. Writes a TOML file that sim.testbed.tool_compensation reads.",
        epilog="example:\n  dqadmittance calibrate --out tool.toml\n"
        "  dqadmittance simulate --payload 0.44 --set sim.testbed.tool_compensation=tool.toml --out sim-out\n",
        formatter_class=__import__("argparse").RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", required=True, metavar="FILE.toml", help="the calibration file to write")
    p.add_argument("--preset", default="lwr4", help="testbed preset (default lwr4; its sensor is read raw)")
    p.add_argument("--poses", metavar="FILE.toml", help="pose set (poses = [[7 joint angles], ...]; default: the shipped LWR4+ set)")
    p.add_argument("--settle", type=float, default=1.0, help="hold at each pose before averaging [s] (default 1)")
    p.add_argument("--average", type=float, default=2.0, help="averaging time at each pose [s] (default 2)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--payload", type=float, metavar="KG",
                   help="calibrate with a payload of this mass on the plate (a 6 cm cube, centred) as part of the tool")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out file")
    p.set_defaults(func=_cmd_calibrate)
