"""``dqadmittance calibrate``: the F/T calibration run on the simulated arm — the arm moved through
a pose set, held at rest, its raw readings averaged and identified by :mod:`.ft_calibration`
(the method and its identifiability: docs/CALIBRATION.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InvalidInputError
from .ft_calibration import (
    COND_LIMIT,
    SHIPPED_POSES,
    Identification,
    check_pose_set,
    identify,
    read_pose_file,
    write_tool_file,
)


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
