"""``dqadmittance simulate``: one trial on the simulated testbed, with a progress bar.

The task: without a target the arm holds its start pose (x_d = x(0) = fkm(q0)) and the
admittance complies with the wrench (e.g. a payload); with ``--target-q`` or
``--target-offset`` it moves from q0 to x_d = fkm(q_d) (free motion, x_c(0) = x(0)).  The
command prints this one-line description first, then the result with units.

A moving target (:mod:`dqadmittance.tasks.trajectory`): ``--trajectory minjerk`` goes from x(0)
to fkm(q_d) of ``--target-q`` / ``--target-offset`` on a minimum-jerk path in ``--duration-move``
seconds (default half of ``--duration``) from ``--move-start`` (default 0); ``--trajectory
circle`` runs a circle through x(0) at constant orientation (``--circle-radius``,
``--circle-period``, ``--circle-normal``, ``--circle-ramp``); ``--trajectory waypoints
--waypoints FILE.toml`` follows timed poses (``[[waypoint]]`` tables with ``t`` and ``q``, ``x``
or ``p`` + ``r``). ``--push KIND:key=value,...`` (repeatable) pushes the effector
(:mod:`dqadmittance.tasks.wrench_profile`), e.g. ``--push step:t=2,f=0,0,-10,frame=base``.

Writes ``DIR/trial-<controller>-seed<N>.npz`` (the :class:`~.trial.TrialLog`) and a PNG snapshot
of the final configuration.  Files of an earlier trial in DIR are not replaced unless
``--force`` is given.  The payload options need ``--payload KG`` (> 0), and ``--attach-time``
must be before ``--duration``.
``--view`` shows the run live in MuJoCo's passive viewer (real time, :mod:`.viewer`); where no
window can be opened (headless) it prints a note saying why and the trial runs without it.

Settings come from the experiment configuration (``--config FILE``, ``--set KEY=VALUE``; its
``sim``, ``admittance``, ``gains``, ``tac`` and ``task`` sections: ``dqadmittance config`` lists them), so
a simulated trial uses the same gains as ``reproduce``.  ``[task]`` (``task.trajectory``,
``task.target_q``, ..., ``task.push``) gives the trajectory and pushes; the command-line options
win over it (:func:`with_task`).  The testbed is the configuration's
(``sim.preset`` with ``sim.testbed``), then, in this order: ``--friction-fraction`` (both
friction fractions), ``--rotor-inertia-fraction``, every ``--set-testbed KEY=VALUE`` (the older
spelling of ``--set sim.testbed.KEY=VALUE``; VALUE read with ``ast.literal_eval``: ``0.2``,
``[0, 0, 1, 0, 0, 0]``; otherwise taken as a string, e.g. ``integrator=RK4``).  Unknown keys or
bad values exit with status 2.  ``--mass``, ``--stiffness``, ``--damping`` | ``--damping-ratio``
give the admittance gains in SI units, 6 values translation first (the configuration's
``[admittance.si]``, docs/GAINS.md), instead of ``--set admittance.K_d=...``.
"""

from __future__ import annotations

import argparse
import ast
import math
import sys
from pathlib import Path


def parse_testbed_assignment(text: str) -> tuple[str, object]:
    """``"friction_coulomb_fraction=0.2"`` → ``("friction_coulomb_fraction", 0.2)``; the value is
    read with :func:`ast.literal_eval` (numbers, lists, quoted strings), otherwise kept as the
    bare string."""
    from ..errors import InvalidInputError

    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise InvalidInputError(f"--set-testbed {text!r}: expected KEY=VALUE, e.g. friction_coulomb_fraction=0.2")
    try:
        value = ast.literal_eval(raw)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        value = raw
    return key, value


def testbed_overrides(args: argparse.Namespace) -> dict[str, object]:
    """The testbed overrides given on the command line (later ones win)."""
    changes: dict[str, object] = {}
    if args.friction_fraction is not None:
        changes["friction_viscous_fraction"] = args.friction_fraction
        changes["friction_coulomb_fraction"] = args.friction_fraction
    if args.rotor_inertia_fraction is not None:
        changes["rotor_inertia_fraction"] = args.rotor_inertia_fraction
    for text in args.set_testbed or ():
        key, value = parse_testbed_assignment(text)
        changes[key] = value
    return changes


def build_testbed(preset, changes: dict[str, object]):
    """``get_preset(preset).replace(**changes)`` (``preset``: a name or a ``TestbedConfig``), each
    change checked on its own so that the error names the key (``InvalidInputError``: unknown
    key, with the allowed ones, or bad value)."""
    import dataclasses

    from ..errors import InvalidInputError
    from .testbed import TestbedConfig, get_preset

    testbed = preset if isinstance(preset, TestbedConfig) else get_preset(preset)
    allowed = [f.name for f in dataclasses.fields(TestbedConfig) if f.name != "name"]
    for key, value in changes.items():
        if key not in allowed:
            raise InvalidInputError(f"--set-testbed: unknown testbed key {key!r}; allowed: {', '.join(allowed)}")
        try:
            testbed.replace(**{key: value})
        except InvalidInputError as err:
            raise InvalidInputError(f"testbed setting {key}={value!r} is not allowed: {err}") from None
    return testbed.replace(**changes) if changes else testbed


def _payload_from_args(args: argparse.Namespace):
    """The :class:`Payload` of ``--payload/--payload-size/--attach/--detach``, or None; the
    payload options without ``--payload``, a mass that is not > 0, or an attach time that is not
    before the end of the trial are refused (nothing is silently ignored)."""
    import math

    from ..errors import InvalidInputError
    from .testbed import Payload

    if args.payload is None:
        given = [name for name, value in (("--payload-size", args.payload_size), ("--attach-time (--attach)", args.attach), ("--remove-time (--detach)", args.detach)) if value is not None]
        if given:
            raise InvalidInputError(f"{', '.join(given)} given without --payload; allowed: only with --payload KG")
        return None
    if not (math.isfinite(args.payload) and args.payload > 0):
        raise InvalidInputError(f"--payload must be a mass > 0 [kg] (omit it for no payload), got {args.payload}")
    t_on = 1.0 if args.attach is None else args.attach
    if math.isfinite(t_on) and math.isfinite(args.duration) and t_on >= args.duration:
        raise InvalidInputError(
            f"--attach-time {t_on:g} s is not before the end of the trial (--duration {args.duration:g} s): the payload "
            "would never be attached; allowed: --attach-time < --duration"
        )
    size = 0.06 if args.payload_size is None else args.payload_size
    return Payload(mass=args.payload, size=size, t_on=t_on, t_off=args.detach)


#: the configuration sections that ``simulate`` reads (``--config``, ``--set``)
SIM_SECTIONS = ("sim", "admittance", "gains", "tac", "task")
#: keys of other sections that ``simulate`` reads: its default start pose is the robot's hold pose ``wrench.q0``
SIM_KEYS = ("wrench.q0",)

SATURATED_NOTE = "control periods in which at least one joint torque was clipped to tau_max"
D_NOTE = "d = |x - x_c|, the vec8 norm of effector pose minus compliant pose (dimensionless)"
GAP_NOTE = "the same two poses: distance between their origins, angle of the rotation between them"


def pose_gap(a, b) -> tuple[float, float]:
    """``(mm, deg)`` between two poses (vec8 unit DQ): the distance between their positions
    [mm] and the angle of the rotation from one to the other [deg] (sign-invariant: x and -x
    are the same pose)."""
    import numpy as np
    from dqrobotics import DQ, translation, vec3

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    dp = np.asarray(vec3(translation(DQ(a)))) - np.asarray(vec3(translation(DQ(b))))
    cos_half = min(1.0, abs(float(a[:4] @ b[:4])) / (np.linalg.norm(a[:4]) * np.linalg.norm(b[:4])))
    return float(np.linalg.norm(dp) * 1e3), float(np.degrees(2.0 * np.arccos(cos_half)))
E_NOTE = "|x - x_d|, vec8 norm, sign-invariant (dimensionless)"


def _config(args: argparse.Namespace):
    """The experiment configuration of ``--config`` / ``--set`` (only :data:`SIM_SECTIONS` keys
    may be set: a key simulate does not read is refused, not ignored)."""
    from ..errors import ConfigError
    from ..experiments.commands import robot_overrides
    from ..experiments.config import load_config, parse_assignment

    overrides = robot_overrides(args)
    for text in args.set:
        key, value = parse_assignment(text)
        if key.split(".")[0] not in SIM_SECTIONS and key not in SIM_KEYS:
            raise ConfigError(
                f"--set {text!r}: simulate reads only the {', '.join(SIM_SECTIONS)} sections of the configuration "
                f"and {', '.join(SIM_KEYS)} (its default start pose; or give --q0); {key.split('.')[0]!r} is for the "
                f"experiments (reproduce, wrench, campaign, contact)"
            )
        overrides[key] = value
    overrides.update(si_gain_overrides(args))
    return load_config(args.config, overrides)


from ..experiments.commands import SI_OPTIONS, si_gain_overrides  # noqa: E402  (every command's SI gain options)


def _target(args: argparse.Namespace, q0):
    """q_d of ``--target-q`` / ``--target-offset`` (rad), or None (hold x(0))."""
    import numpy as np

    if args.target_q is not None:
        return tuple(args.target_q)
    if args.target_offset is not None:
        return tuple(float(v) for v in np.asarray(q0) + np.asarray(args.target_offset))
    return None


#: the options of each trajectory kind (refused with another kind or none)
_TRAJECTORY_OPTIONS = {
    "minjerk": ("duration_move", "move_start"),
    "circle": ("circle_radius", "circle_period", "circle_normal", "circle_ramp", "move_start"),
    "waypoints": ("waypoints",),
}


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def _trajectory(args: argparse.Namespace, q_d):
    """The :class:`~dqadmittance.tasks.trajectory.Trajectory` of ``--trajectory`` and its
    options, or None; options of another kind (or without ``--trajectory``) are refused."""
    from ..errors import InvalidInputError
    from ..tasks.trajectory import Circle, MinJerk, read_waypoints

    kind = getattr(args, "trajectory", None)
    allowed = _TRAJECTORY_OPTIONS.get(kind, ())
    given = sorted({o for opts in _TRAJECTORY_OPTIONS.values() for o in opts if getattr(args, o, None) is not None} - set(allowed))
    if given:
        what = f"--trajectory {kind}" if kind else "no --trajectory"
        raise InvalidInputError(f"{', '.join(_option(o) for o in given)} given with {what}; "
                                f"allowed: " + "; ".join(f"--trajectory {k}: {', '.join(_option(o) for o in v)}" for k, v in _TRAJECTORY_OPTIONS.items()))
    if kind is None:
        return None
    start = 0.0 if args.move_start is None else args.move_start
    if math.isfinite(start) and math.isfinite(args.duration) and start >= args.duration:
        raise InvalidInputError(
            f"--move-start {start:g} s is not before the end of the trial (--duration {args.duration:g} s): the "
            f"{kind} motion would never start; allowed: --move-start < --duration"
        )
    if kind == "minjerk":
        if q_d is None:
            raise InvalidInputError("--trajectory minjerk needs a goal: --target-q or --target-offset")
        move = 0.5 * args.duration if args.duration_move is None else args.duration_move
        return MinJerk({"q": list(q_d)}, move, start)
    if q_d is not None:
        raise InvalidInputError(f"--target-q / --target-offset are the goal of --trajectory minjerk, not of --trajectory {kind}")
    if kind == "circle":
        return Circle(0.05 if args.circle_radius is None else args.circle_radius,
                      5.0 if args.circle_period is None else args.circle_period,
                      (0.0, 0.0, 1.0) if args.circle_normal is None else tuple(args.circle_normal),
                      ramp=args.circle_ramp, t_start=start)
    if args.waypoints is None:
        raise InvalidInputError("--trajectory waypoints needs --waypoints FILE.toml ([[waypoint]] tables with t and q, x or p + r)")
    return read_waypoints(args.waypoints)


def with_task(args: argparse.Namespace, task) -> argparse.Namespace:
    """``args`` with the task options the command line leaves unset taken from the configuration's
    ``[task]`` (:class:`~dqadmittance.experiments.config.TaskConfig`); the command line wins:

    * ``--trajectory`` of another kind than ``task.trajectory`` replaces the file's trajectory
      (its goal and kind options are not read); otherwise each option given wins over its key;
    * ``--target-q`` or ``--target-offset`` replaces the file's goal (both keys);
    * any ``--push`` replaces the file's ``task.push`` list.
    """
    out = argparse.Namespace(**vars(args))
    file_kind = None if task.trajectory == "none" else task.trajectory
    if getattr(args, "trajectory", None) is None or args.trajectory == file_kind:
        out.trajectory = file_kind
        if getattr(args, "target_q", None) is None and getattr(args, "target_offset", None) is None:
            out.target_q = list(task.target_q) if task.target_q else None
            out.target_offset = list(task.target_offset) if task.target_offset else None
        for key in _TRAJECTORY_OPTIONS.get(file_kind, ()):
            if getattr(args, key, None) is None:
                value = getattr(task, key)
                if value == "auto" or value == "":
                    value = None
                elif isinstance(value, tuple):
                    value = list(value)
                setattr(out, key, value)
    if not getattr(args, "push", None):
        out.push = list(task.push)
    return out


def _pushes(args: argparse.Namespace) -> tuple:
    from ..tasks.wrench_profile import parse_push

    return tuple(parse_push(text) for text in (getattr(args, "push", None) or ()))


def _vec(v) -> str:
    return "[" + ", ".join(f"{x:.3g}" for x in v) + "]"


def task_line(spec, plant: str) -> str:
    """One line saying what the trial does (printed before it runs)."""
    traj = getattr(spec, "trajectory", None)
    if traj is not None:
        what = {
            "minjerk": lambda: (f"min-jerk move from x(0) (q0 = {_vec(spec.q0)} rad) to x_d = fkm(q_d), q_d = "
                                f"{_vec(traj.goal.get('q', []))} rad, in {traj.duration:g} s from {traj.t_start:g} s"),
            "circle": lambda: (f"circle of radius {traj.radius:g} m, one turn per {traj.period:g} s about normal "
                               f"{_vec(traj.normal)} (base), through x(0), orientation held, speeding up over {traj.ramp:g} s"),
            "waypoints": lambda: f"{len(traj.points)} timed waypoints from x(0), at rest at each, the last at {traj.points[-1][0]:g} s",
        }[traj.kind]()
    elif spec.q_d is None:
        what = f"hold the start pose x_d = x(0) = fkm(q0), q0 = {_vec(spec.q0)} rad; the admittance yields to the wrench"
    else:
        what = (f"free motion from q0 = {_vec(spec.q0)} rad to x_d = fkm(q_d), q_d = {_vec(spec.q_d)} rad "
                "(x_c(0) = x(0); the admittance pulls x_c to x_d)")
    if spec.payload is not None:
        p = spec.payload
        off = "never removed" if p.t_off is None else f"removed at {p.t_off:g} s"
        size = " x ".join(f"{v:g}" for v in p.size) if isinstance(p.size, (tuple, list)) else f"{p.size:g}"
        what += f"; payload {p.mass:g} kg ({size} m box) placed at {p.t_on:g} s, {off}"
    if getattr(spec, "push", ()):
        from ..tasks.wrench_profile import describe

        what += "; push " + "; ".join(describe(p) for p in spec.push)
    tb = spec.testbed_config.name
    return (f"task: {what}. {spec.controller} on the {plant} plant (testbed {tb}), "
            f"{spec.duration:g} s at Ts = {spec.Ts * 1e3:g} ms")


def _cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from ..errors import DivergenceError, InvalidInputError
    from ..experiments.trials import TrialRequest, common_fields
    from ..outputs import output_dir, refuse_overwrite
    from .trial import Q_PAPER, TrialSpec, run_trial

    cfg = _config(args)
    args = with_task(args, cfg.task)  # the configuration's [task] where the command line leaves it unset
    plant = args.plant or cfg.sim.plant
    payload = _payload_from_args(args)
    if payload is not None and plant != "mujoco":
        raise InvalidInputError(f"--payload needs --plant mujoco (the ideal plant has no payload), got --plant {plant}")
    if args.video and plant != "mujoco":
        raise InvalidInputError(f"--video needs --plant mujoco, got --plant {plant}")
    base = cfg.sim.testbed_config() if args.preset is None else build_testbed(args.preset, dict(cfg.sim.testbed))
    testbed = build_testbed(base, testbed_overrides(args))
    q0 = tuple(args.q0) if args.q0 is not None else tuple(cfg.wrench.q0)  # the robot's hold pose (lwr4: the paper's)
    request = TrialRequest(id="simulate", experiment="simulate", controller=args.controller, q0=q0, q_d=None,
                           duration=args.duration, seed=args.seed, **common_fields(cfg))
    a = cfg.admittance
    q_d = _target(args, q0)
    trajectory = _trajectory(args, q_d)
    spec = TrialSpec(
        controller=args.controller, controller_options=request.controller_options(), q0=q0,
        q_d=q_d if trajectory is None else None,
        duration=args.duration, Ts=cfg.sim.Ts, payload=payload, testbed=testbed, seed=args.seed,
        M_d=a.M_d, B_d=a.B_d, K_d=a.K_d, trajectory=trajectory, push=_pushes(args),
        robot=cfg.robot, robot_effector=cfg.robot_effector or None,
    )
    out = output_dir(args.out)
    stem = f"trial-{args.controller}-seed{args.seed}"
    renders = (not args.no_snapshot or args.video) and plant == "mujoco"
    planned = [out / f"{stem}.npz"]
    if not args.no_snapshot and plant == "mujoco":
        planned.append(out / f"{stem}.png")
    if args.video:
        planned.append(out / f"{stem}.mp4")
    refuse_overwrite(planned, args.force, f"simulate --out {str(out)!r}")
    if renders:  # choose offscreen GL before the plant loads MuJoCo
        from .render import use_offscreen_gl

        use_offscreen_gl()
    print(task_line(spec, plant), flush=True)
    designed = [k for k in ("K_Pq", "K_Dq", "K_Iq") if getattr(cfg.gains, k) == "auto"]
    if designed:  # gains.* = "auto": say what the rule chose (dqadmittance.inner_gains, docs/GAINS.md)
        opts = spec.controller_options
        print(f"inner gains designed for the arm at q0, Ts = {spec.Ts * 1e3:g} ms (gains.* = \"auto\", docs/GAINS.md): "
              + "; ".join(f"{k} = {_vec(opts[k])}" for k in designed), flush=True)
    status = 0
    view = None
    if args.view:  # MuJoCo's passive viewer during the run; headless: a note, and no view (sim/viewer.py)
        from .viewer import view_for_simulate

        view = view_for_simulate(plant)
    try:
        log = run_trial(spec, plant=plant, progress=not args.no_progress, on_step=view)
    except DivergenceError as err:
        log = err.log
        status = 1
        print(f"dqadmittance: trial diverged at step {err.step}: {err.reason}", file=sys.stderr)
    finally:
        if view is not None:
            view.close()
    path = log.save(out / f"{stem}.npz")
    png = None
    if not args.no_snapshot and plant == "mujoco" and len(log):
        from .render import RenderError, snapshot_log

        try:
            png = snapshot_log(log, out / f"{stem}.png")
        except RenderError as err:
            print(f"dqadmittance: note: no snapshot: {err}", file=sys.stderr)
    mp4 = None
    if args.video and plant == "mujoco" and len(log):
        from .render import video_of_log

        mp4 = video_of_log(log, out / f"{stem}.mp4")  # a RenderError (no encoder/GL) says why
    if log.meta.get("status") in ("safety_stop", "sensor_fault"):
        status = 1
        print(f"dqadmittance: trial stopped ({log.meta['status']}): {log.meta.get('reason')}", file=sys.stderr)
    n = len(log)
    print(f"{args.controller} {log.meta['status']}: {n} steps ({n * spec.Ts:g} s of {spec.duration:g} s)")
    if n:
        d = log.d
        x, x_d = log.x[-1], log.x_d[-1]
        e = min(np.linalg.norm(x - x_d), np.linalg.norm(x + x_d))
        gap = np.array([pose_gap(a, b) for a, b in zip(log.x, log.x_c)])
        print(f"  final d {d[-1]:.4g}, max d {d.max():.4g}   ({D_NOTE})")
        print(f"  x - x_c: final {gap[-1, 0]:.4g} mm, {gap[-1, 1]:.4g} deg; max {gap[:, 0].max():.4g} mm, "
              f"{gap[:, 1].max():.4g} deg   ({GAP_NOTE})")
        print(f"  final |x - x_d| {e:.4g}   ({E_NOTE})")
        mm, deg = pose_gap(x, x_d)
        print(f"  x - x_d: final {mm:.4g} mm, {deg:.4g} deg   (the effector's distance and rotation angle from x_d)")
        if spec.trajectory is not None:
            from ..tasks.trajectory import position_of

            err = max(float(np.linalg.norm(position_of(a) - position_of(b))) for a, b in zip(log.x, log.x_d))
            print(f"  max |p - p_d| {err:.4g} m   (position tracking error of the trajectory)")
        if "push_wrench" in log.fields:
            print(f"  max push |f| {np.linalg.norm(log.push_wrench[:, :3], axis=1).max():.4g} N   (logged as push_wrench)")
    else:
        print("  no step logged")
    sat = log.meta["saturated_steps"]
    print(f"  saturated steps {sat} of {n}   ({SATURATED_NOTE})")
    print("  wrote " + ", ".join(str(p) for p in (path, png, mp4) if p) + f"   (figures: dqadmittance report {out})")
    return status


def _fill(text: str) -> str:
    import textwrap

    return textwrap.fill(text, width=88)


def _floats7(name: str):
    return dict(type=float, nargs=7, metavar=("Q1", "Q2", "Q3", "Q4", "Q5", "Q6", "Q7"), default=None)


def _add_task_options(p) -> None:
    """``--trajectory`` and its options, ``--push`` (dqadmittance.tasks)."""
    from ..tasks.trajectory import KINDS

    p.add_argument("--trajectory", choices=list(KINDS), default=None,
                   help="a moving target: minjerk (to --target-q/--target-offset), circle (through x(0)), "
                   "waypoints (--waypoints FILE); default none: a fixed target")
    p.add_argument("--duration-move", type=float, default=None, metavar="S", help="minjerk: time of the move [s] (default --duration / 2)")
    p.add_argument("--move-start", type=float, default=None, metavar="S", help="minjerk, circle: when the motion starts [s] (default 0)")
    p.add_argument("--circle-radius", type=float, default=None, metavar="M", help="circle: radius [m] (default 0.05)")
    p.add_argument("--circle-period", type=float, default=None, metavar="S", help="circle: time of one turn [s] (default 5)")
    p.add_argument("--circle-normal", type=float, nargs=3, default=None, metavar=("NX", "NY", "NZ"),
                   help="circle: normal of its plane, base frame (default 0 0 1)")
    p.add_argument("--circle-ramp", type=float, default=None, metavar="S",
                   help="circle: time over which the speed rises from 0 [s] (default one period; 0: start at full speed)")
    p.add_argument("--waypoints", default=None, metavar="FILE", help="waypoints: TOML file of [[waypoint]] tables (t and q, x or p + r)")
    p.add_argument("--push", action="append", default=[], metavar="KIND:KEY=VALUE,...",
                   help="push the effector (repeatable): step, ramp, sine or impulse, keys t, f, m, frame (base|effector), "
                   "t_off, rise, freq, width; e.g. step:t=2,f=0,0,-10,frame=base")


def register(subparsers) -> None:
    """Add ``simulate`` to the CLI."""
    from .testbed import PRESETS
    from .trial import CONTROLLER_NAMES, PLANTS

    p = subparsers.add_parser(
        "simulate", help="run one trial on the simulated LWR4+ testbed (hold a pose or move to a target)",
        description=_fill("Run one trial on the simulated LWR4+ and print what it does, the errors (with units) and "
        "the torque saturation. Without a target the arm holds its start pose x(0) (add --payload for a wrench); "
        "with --target-q / --target-offset it moves to x_d = fkm(q_d). Gains and testbed come from the "
        "experiment configuration (--config FILE, --set KEY=VALUE: its sim, admittance, gains, tac and task sections; the task options below win over [task])."),
        epilog="examples:\n"
        "  dqadmittance simulate --controller tac --duration 10 --payload 0.44 --attach-time 1 --remove-time 6 --out sim-out\n"
        "  dqadmittance simulate --target-offset 0.3 -0.2 0.2 0.3 -0.3 0.2 0.4 --duration 20 --out sim-out\n"
        "  dqadmittance simulate --set admittance.K_d=[50,50,50,200,200,200] --set sim.testbed.ft_filter_hz=10 --out sim-out\n"
        "  dqadmittance simulate --payload 0.44 --stiffness 500 500 500 50 50 50 --damping-ratio 1 1 1 1 1 1 --out sim-out\n"
        "  dqadmittance simulate --trajectory minjerk --target-offset 0.3 -0.2 0.2 0.3 -0.3 0.2 0.4 --duration-move 3 --push step:t=5,f=0,0,-10 --out sim-out\n"
        "  dqadmittance report sim-out        # figures of the trial",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--controller", choices=CONTROLLER_NAMES, default="tac",
                   help="inner loop (default tac; tac_nodbar: TAC without D̄, the ablation, not in the paper)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time [s] (default 10)")
    p.add_argument("--q0", help="start configuration [rad] (default wrench.q0, the robot's hold pose: lwr4 the paper's "
                   "0 0.5 1.5708 -1.5708 0 0 0; a URDF arm's chosen inside its limits, docs/ROBOTS.md)", **_floats7("q0"))
    target = p.add_mutually_exclusive_group()
    target.add_argument("--target-q", help="desired configuration q_d [rad]: x_d = fkm(q_d) (default: hold x(0))", **_floats7("q"))
    target.add_argument("--target-offset", help="q_d = q0 + these offsets [rad]", **_floats7("dq"))
    _add_task_options(p)
    p.add_argument("--payload", type=float, default=None, metavar="KG", help="payload mass [kg] (paper 0.44; default none)")
    p.add_argument("--payload-size", type=float, default=None, metavar="M", help="payload cube edge [m] (default 0.06)")
    p.add_argument("--attach-time", "--attach", dest="attach", type=float, default=None, metavar="S",
                   help="time the payload is placed [s], before --duration (default 1; config key wrench.attach_time)")
    p.add_argument("--remove-time", "--detach", dest="detach", type=float, default=None, metavar="S",
                   help="time the payload is removed [s] (default never; config key wrench.remove_time)")
    p.add_argument("--config", metavar="FILE", help="experiment configuration TOML (dqadmittance config --write FILE); "
                   "its sim, admittance, gains, tac and task sections are used; the command-line options win")
    from ..experiments.commands import add_si_gain_options

    add_si_gain_options(p)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a configuration key of those sections, e.g. admittance.K_d=50, gains.K_Pq=30, "
                   "sim.Ts=0.002, sim.testbed.ft_filter_hz=10 (repeatable)")
    from ..experiments.commands import add_robot_options

    add_robot_options(p)
    p.add_argument("--preset", choices=sorted(PRESETS), default=None, help="testbed preset (default sim.preset: the robot's, lwr4)")
    p.add_argument(
        "--friction-fraction", type=float, default=None, metavar="F",
        help="fraction of the identified friction the plant keeps: sets friction_viscous_fraction and "
        "friction_coulomb_fraction (lwr4: 0.1)",
    )
    p.add_argument(
        "--rotor-inertia-fraction", type=float, default=None, metavar="F",
        help="fraction of the published rotor inertia the plant keeps as armature (lwr4: 0.1)",
    )
    p.add_argument(
        "--set-testbed", action="append", default=[], metavar="KEY=VALUE",
        help="the same as --set sim.testbed.KEY=VALUE (applied last), e.g. ft_filter_hz=10, integrator=RK4",
    )
    p.add_argument("--plant", choices=PLANTS, default=None, help="plant (default sim.plant: mujoco)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (log .npz + snapshot .png)")
    p.add_argument("--no-snapshot", action="store_true", help="skip the PNG snapshot")
    p.add_argument("--video", action="store_true", help="also write an MP4 replay of the trial (30 fps; needs imageio-ffmpeg)")
    p.add_argument(
        "--view", action="store_true",
        help="watch the run in MuJoCo's viewer, in real time (needs a display; headless: a note, and the trial runs without it)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help=argparse.SUPPRESS)  # older name
    p.add_argument("--force", action="store_true", help="overwrite the log, snapshot and video of an earlier trial in --out")
    p.set_defaults(func=_cmd_simulate)
    from .calibrate import register_calibrate

    register_calibrate(subparsers)


__all__ = ["register"]
