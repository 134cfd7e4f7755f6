"""The inner loops on four arms, the paper's gains against the gains designed for the arm
(dqadmittance.inner_gains.design_gains): the effector's yield to a push against the admittance's,
the tracking of a min-jerk move, and torque saturation. The table of docs/GAINS.md.

    .venv/bin/python benchmarks/inner_gains_table.py [--quick] [--robots lwr4 panda fr3 xarm7]
        [--controllers tidfl tpid tac] [--plant mujoco|ideal] [--force 10] [--write]

Each arm runs on the MuJoCo testbed with its own preset and control period (LWR4+ ``lwr4`` at
5 ms, Panda ``panda`` at 1 ms, the FR3 with its Franka Hand and the xArm7 as URDF arms,
``tests/robots/data``, preset ``urdf`` at 1 ms), from its hold pose
(``robot_choice.hold_q0``). The admittance is SI: 500 N/m and 50 N m/rad, the paper's mass
and damping (0.375, 75: its −3 dB bandwidth 6.9 rad/s).

* push: 10 N along the base x axis from 0.5 s for ``PUSH`` s, then ``SETTLE`` s free. The yield
  of x and of x_c is the displacement along the push from the push's start, averaged over its
  last 0.1 s; ``|x − x_c|`` (positions) at the end of the push and of the trial, and its maximum.
  Target (issue 19): x's yield within 10 % of x_c's and ``|x − x_c| ≤ 2 mm`` at the end of the
  push, saturation in < 5 % of the steps.
* move: a min-jerk move (``tasks.trajectory.MinJerk``) to ``q0 + δ``, ``δ_i = ±0.3 rad``
  (the sign away from the nearer limit), in ``MOVE`` s from 0.5 s, then 0.5 s held; the largest
  ``‖p − p_d‖`` during it and at its end (x_d the move; no force but the sensor's noise).
* saturation: the share of control periods in which a joint torque was clipped to τ_max;
  overspeed: the control periods in which a joint exceeded its speed limit (the testbed's speed
  reflex is off by default: counted, not stopped).

``--quick`` (the test): push 1.5 s, settle 1 s, move 1 s. Default: push 3 s, settle 2 s, move 2 s.
``--plant ideal`` runs the ideal plant (the exact model, ``run_trial(plant="ideal")``), ``--force F``
pushes with F newtons.
``--write`` replaces the table between the markers in docs/GAINS.md.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "robots" / "data"
DOC = ROOT / "docs" / "GAINS.md"
BEGIN, END = "<!-- inner-gains-table: begin -->", "<!-- inner-gains-table: end -->"

#: name → (robot, effector, preset, Ts)
ROBOTS = {
    "lwr4": ("lwr4", None, "lwr4", 0.005),
    "panda": ("panda", None, "panda", 0.001),
    "fr3": (str(DATA / "fr3.urdf"), "fr3_hand_tcp", "urdf", 0.001),
    "xarm7": (str(DATA / "xarm7.urdf"), "link_eef", "urdf", 0.001),
}
LABELS = {"lwr4": "LWR4+", "panda": "Panda", "fr3": "FR3 + hand (URDF)", "xarm7": "xArm7 (URDF)"}
CONTROLLERS = ("tidfl", "tpid", "tac")
FORCE = (10.0, 0.0, 0.0)  # N, base frame
T_START = 0.5  # s
STIFFNESS = {"translation": 500.0, "rotation": 50.0}  # SI
MOVE_OFFSET = 0.3  # rad
#: the targets of issue 19 (the test asserts them)
YIELD_TOLERANCE = 0.10
STEADY_DISTANCE = 2e-3  # m
SATURATION_SHARE = 0.05
HORIZONS = {"quick": {"push": 1.5, "settle": 1.0, "move": 1.0}, "full": {"push": 3.0, "settle": 2.0, "move": 2.0}}


@dataclass
class PushResult:
    status: str
    yield_x: float  # m
    yield_c: float  # m
    end_push: float  # |x − x_c| at the end of the push [m]
    max_distance: float  # m
    end_settle: float  # m
    saturation: float  # share of steps
    wall: float  # s
    overspeed: int = 0  # control periods with a joint beyond its speed limit (the reflex is off)


@dataclass
class MoveResult:
    status: str
    max_error: float  # m
    final_error: float  # m
    saturation: float
    wall: float


def _admittance():
    from dqadmittance.gains import AdmittanceGains

    return AdmittanceGains.from_si(stiffness=STIFFNESS)


def hold_pose(name: str) -> tuple[float, ...]:
    from dqadmittance.sim import robot_choice

    robot, effector, _, _ = ROBOTS[name]
    return tuple(robot_choice.hold_q0(robot, effector))


def gains_options(name: str, controller: str, gains: str) -> dict:
    """The controller options of ``gains``: ``"paper"`` (none: the controllers' defaults) or
    ``"designed"`` (every joint gain ``"auto"``, resolved as a trial resolves it)."""
    if gains == "paper":
        return {}
    from dqadmittance.inner_gains import AUTO, resolve_auto

    robot, effector, preset, Ts = ROBOTS[name]
    return resolve_auto({"K_Pq": AUTO, "K_Dq": AUTO, "K_Iq": AUTO}, controller=controller, robot=robot, effector=effector,
                        Ts=Ts, q0=hold_pose(name), testbed=preset)


def _spec(name: str, controller: str, gains: str, duration: float, **task):
    from dqadmittance.sim.trial import TrialSpec

    robot, effector, preset, Ts = ROBOTS[name]
    M_d, B_d, K_d = _admittance()
    return TrialSpec(controller=controller, controller_options=gains_options(name, controller, gains), q0=hold_pose(name),
                     duration=duration, Ts=Ts, testbed=preset, robot=robot, robot_effector=effector,
                     M_d=np.diag(M_d).tolist(), B_d=np.diag(B_d).tolist(), K_d=np.diag(K_d).tolist(), **task)


def _positions(x: np.ndarray) -> np.ndarray:
    from dqadmittance.tasks.trajectory import position_of

    return np.array([position_of(r) for r in x])


def push_trial(name: str, controller: str, gains: str = "designed", push: float = 1.5, settle: float = 1.0,
               plant: str = "mujoco", force=FORCE) -> PushResult:
    """A push (default 10 N along base x) from 0.5 s for ``push`` s, then ``settle`` s free (module doc)."""
    from dqadmittance.sim.trial import run_trial
    from dqadmittance.tasks.wrench_profile import WrenchProfile

    Ts = ROBOTS[name][3]
    profile = WrenchProfile(kind="step", t=T_START, f=tuple(force), t_off=T_START + push)
    spec = _spec(name, controller, gains, T_START + push + settle, push=(profile,))
    t0 = time.perf_counter()
    log = run_trial(spec, plant=plant, on_divergence="return")
    wall = time.perf_counter() - t0
    steps = int(round(spec.duration / Ts))
    if log.meta["status"] != "ok" or len(log) < steps:
        nan = float("nan")
        return PushResult(log.meta["status"], nan, nan, nan, nan, nan, log.meta["saturated_steps"] / max(1, len(log)), wall,
                          int(log.meta["events"]["overspeed_steps"]))
    px, pc = _positions(log.x), _positions(log.x_c)
    u = np.asarray(force, dtype=float) / np.linalg.norm(force)
    k0 = int(round(T_START / Ts))  # the first period with the push
    k1 = int(round((T_START + push) / Ts)) - 1  # its last
    window = slice(k1 + 1 - int(round(0.1 / Ts)), k1 + 1)
    dist = np.linalg.norm(px - pc, axis=1)
    return PushResult(
        status="ok",
        yield_x=float(((px[window] - px[k0]) @ u).mean()),
        yield_c=float(((pc[window] - pc[k0]) @ u).mean()),
        end_push=float(dist[k1]),
        max_distance=float(dist.max()),
        end_settle=float(dist[-1]),
        saturation=log.meta["saturated_steps"] / len(log),
        wall=wall,
        overspeed=int(log.meta["events"]["overspeed_steps"]),
    )


def move_goal(name: str) -> tuple[float, ...]:
    """``q0 + δ``, ``δ_i = ±MOVE_OFFSET`` away from the nearer joint limit."""
    from dqadmittance.sim import robot_choice

    robot, effector, _, _ = ROBOTS[name]
    lo, hi = robot_choice.joint_limits(robot, effector)
    q0 = np.asarray(hold_pose(name))
    sign = np.where(hi - q0 >= q0 - lo, 1.0, -1.0)
    return tuple(float(v) for v in q0 + sign * MOVE_OFFSET)


def move_trial(name: str, controller: str, gains: str = "designed", move: float = 1.0, plant: str = "mujoco") -> MoveResult:
    """A min-jerk move to :func:`move_goal` in ``move`` s from 0.5 s, then 0.5 s held."""
    from dqadmittance.sim.trial import run_trial
    from dqadmittance.tasks.trajectory import MinJerk

    traj = MinJerk({"q": list(move_goal(name))}, move, T_START)
    spec = _spec(name, controller, gains, T_START + move + 0.5, trajectory=traj)
    t0 = time.perf_counter()
    log = run_trial(spec, plant=plant, on_divergence="return")
    wall = time.perf_counter() - t0
    if log.meta["status"] != "ok" or len(log) < spec.steps:
        return MoveResult(log.meta["status"], float("nan"), float("nan"), log.meta["saturated_steps"] / max(1, len(log)), wall)
    err = np.linalg.norm(_positions(log.x) - _positions(log.x_d), axis=1)
    return MoveResult("ok", float(err.max()), float(err[-1]), log.meta["saturated_steps"] / len(log), wall)


def meets_target(r: PushResult) -> bool:
    """Issue 19's target on a push: yield within 10 %, |x − x_c| ≤ 2 mm at the push's end, < 5 % saturated."""
    return (r.status == "ok" and abs(r.yield_x - r.yield_c) <= YIELD_TOLERANCE * abs(r.yield_c)
            and r.end_push <= STEADY_DISTANCE and r.saturation < SATURATION_SHARE)


def _mm(v: float) -> str:
    return "—" if not math.isfinite(v) else f"{1e3 * v:.2f}"


def _pct(v: float) -> str:
    return f"{100 * v:.1f} %"


def table(robots, controllers, horizon: dict, out=sys.stdout, plant: str = "mujoco", force=FORCE) -> list[str]:
    """Run every row; print and return the Markdown table lines."""
    lines = [
        f"| arm | law | gains | ω [rad/s] | push: x_c yield [mm] | x yield [mm] | \\|x − x_c\\| end of push [mm] | max [mm] | "
        f"after {horizon['settle']:g} s [mm] | saturated | overspeed [steps] | target | move: max ‖p − p_d‖ [mm] | end [mm] | saturated |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for line in lines:
        print(line, file=out, flush=True)
    for name in robots:
        for controller in controllers:
            for gains in ("paper", "designed"):
                w = "paper" if gains == "paper" else _bandwidth(name, controller)
                p = push_trial(name, controller, gains, horizon["push"], horizon["settle"], plant, force)
                m = move_trial(name, controller, gains, horizon["move"], plant)
                status = "" if p.status == "ok" else f" ({p.status})"
                row = (f"| {LABELS[name]} | {controller.upper()} | {gains} | {w} | {_mm(p.yield_c)} | {_mm(p.yield_x)}{status} | "
                       f"{_mm(p.end_push)} | {_mm(p.max_distance)} | {_mm(p.end_settle)} | {_pct(p.saturation)} | {p.overspeed} | "
                       f"{'met' if meets_target(p) else 'not met'} | {_mm(m.max_error)}{'' if m.status == 'ok' else f' ({m.status})'} | "
                       f"{_mm(m.final_error)} | {_pct(m.saturation)} |")
                lines.append(row)
                print(row, file=out, flush=True)
    return lines


def _bandwidth(name: str, controller: str) -> str:
    from dqadmittance.inner_gains import design_gains
    from dqadmittance.sim import robot_choice
    from dqadmittance.sim.testbed import get_preset

    robot, effector, preset, Ts = ROBOTS[name]
    cfg = get_preset(preset)
    model = robot_choice.robot_model(robot, effector, armature=cfg.controller_armature_vector(robot_choice.rotor_inertia(robot, effector)),
                                     link_scale=cfg.link_scale)
    r = design_gains(model, Ts, controller, q=hold_pose(name), admittance=tuple(_admittance())).report
    return f"{r.bandwidth:.1f} ({r.limits})"


def write_doc(lines: list[str], horizon: dict) -> None:
    text = DOC.read_text()
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{DOC} has no {BEGIN} ... {END} markers")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    note = (f"Measured with `benchmarks/inner_gains_table.py` (push {horizon['push']:g} s, settle {horizon['settle']:g} s, "
            f"move {horizon['move']:g} s).\n\n")
    DOC.write_text(head + BEGIN + "\n" + note + "\n".join(lines) + "\n" + END + tail)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="the short horizon (push 1.5 s, settle 1 s, move 1 s)")
    parser.add_argument("--robots", nargs="+", choices=list(ROBOTS), default=list(ROBOTS))
    parser.add_argument("--controllers", nargs="+", choices=CONTROLLERS, default=list(CONTROLLERS))
    parser.add_argument("--plant", choices=("mujoco", "ideal"), default="mujoco",
                        help="the testbed (default) or the ideal plant (the exact model; the table is MuJoCo's)")
    parser.add_argument("--force", type=float, default=FORCE[0], help="the push along base x [N] (default 10)")
    parser.add_argument("--write", action="store_true", help="replace the table in docs/GAINS.md (MuJoCo, 10 N only)")
    args = parser.parse_args(argv)
    if args.write and (args.plant != "mujoco" or args.force != FORCE[0]):
        parser.error("--write is for the documented table: the mujoco plant and a 10 N push")
    horizon = HORIZONS["quick" if args.quick else "full"]
    lines = table(args.robots, args.controllers, horizon, plant=args.plant, force=(args.force, 0.0, 0.0))
    if args.write:
        write_doc(lines, horizon)
    return 0


if __name__ == "__main__":
    sys.exit(main())
