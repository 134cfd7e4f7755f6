"""Your arm: from a URDF to a tuned, checked admittance on that arm in simulation.

The steps docs/YOUR_ARM.md walks through, on the Franka FR3 with its Franka Hand by default
(``tests/robots/data/fr3.urdf``, effector link ``fr3_hand_tcp``; no network):

1. load the URDF (``dqadmittance.robots.from_urdf``): joints off the chain from the base to the
   effector — the hand's fingers — are dropped (held fixed, their mass kept) with a note;
2. the model card's essentials: the number of joints, the link masses, cond(M) at the start
   pose q0 (the arm's hold pose, ``robot_choice.hold_q0``) of the link-side model and of the
   controller's model (with the testbed's armature);
3. the inner-loop gains designed for the arm (``dqadmittance.inner_gains.design_gains``) at the
   control period, and the design report's checks (sampling, torque, admittance bandwidth);
4. a 10 N push along the base x axis against an SI admittance of 500 N/m (50 N m/rad; the
   paper's mass and damping): the effector's yield x against the admittance's x_c, and their
   distance |x − x_c| at its largest (the push's start and release), at the end of the push and
   after it [mm];
5. a min-jerk move of every joint by 0.3 rad (away from its nearer limit): the largest and the
   final tracking error ‖p − p_d‖ [mm];
6. the share of control periods with a joint torque clipped to its limit in each trial.

Every trial runs on the MuJoCo testbed (preset ``urdf``, Ts = 1 ms) with ``TrialSpec(robot=model)``;
the logs are saved in ``--out``.

    python examples/your_arm.py [--urdf PATH] [--effector LINK] [--controller tac] [--quick] [--out DIR]

``--quick`` (CI): push 1 s, 0.5 s free after it, move 1 s. Default: push 3 s, 2 s free, move 2 s.
"""

import argparse
import warnings
from pathlib import Path

import numpy as np

from dqadmittance.gains import AdmittanceGains
from dqadmittance.inner_gains import design_gains
from dqadmittance.robots import from_urdf
from dqadmittance.sim import robot_choice
from dqadmittance.sim.testbed import get_preset
from dqadmittance.sim.trial import TrialSpec, run_trial
from dqadmittance.tasks.trajectory import MinJerk, position_of
from dqadmittance.tasks.wrench_profile import WrenchProfile

ROOT = Path(__file__).resolve().parents[1]
FR3 = ROOT / "tests" / "robots" / "data" / "fr3.urdf"

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--urdf", default=str(FR3), help="the arm's URDF (default: the FR3 with its hand, tests/robots/data)")
parser.add_argument("--effector", default="fr3_hand_tcp", help="the effector link (default fr3_hand_tcp)")
parser.add_argument("--controller", default="tac", choices=("tidfl", "tpid", "tac"), help="the inner loop (default tac)")
parser.add_argument("--quick", action="store_true", help="short horizons (CI): push 1 s, free 0.5 s, move 1 s")
parser.add_argument("--out", default="results/examples/your_arm", help="folder of the saved logs (.npz)")
args = parser.parse_args()
PUSH, FREE, MOVE = (1.0, 0.5, 1.0) if args.quick else (3.0, 2.0, 2.0)
T0 = 0.5  # s: the push and the move start here
FORCE = np.array([10.0, 0.0, 0.0])  # N, base frame
STIFFNESS = [500.0, 500.0, 500.0, 50.0, 50.0, 50.0]  # SI, translation first: N/m, N m/rad
TESTBED, TS = "urdf", 0.001  # a URDF arm's defaults

# 1. load (every reading of the file warns of the dropped joints: the note is printed once)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    robot = from_urdf(args.urdf, args.effector)
    q0 = np.array(robot_choice.hold_q0(args.urdf, args.effector))
    cfg = get_preset(TESTBED)
    armature = cfg.controller_armature_vector(robot_choice.rotor_inertia(args.urdf, args.effector))
    controller_model = from_urdf(args.urdf, args.effector, armature=armature)  # the model the controller uses
for message in dict.fromkeys(str(w.message) for w in caught):
    print(f"note: {message}")
dropped = ", ".join(robot.dropped_joints) or "none"
print(f"1. {robot.name}: {robot.n} joints from the base to {args.effector!r}; dropped (held fixed): {dropped}")

# 2. the model card's essentials
pin = robot.pin_model
masses = [pin.inertias[i].mass for i in range(1, pin.njoints)]
print(f"2. link masses [kg]: {' '.join(f'{m:.3f}' for m in masses)} (total {sum(masses):.3f})")
print(f"   q0 (hold pose) [rad]: {' '.join(f'{v:+.3f}' for v in q0)}")
print(f"   cond(M(q0)): link side {np.linalg.cond(robot.mass_matrix(q0)):.1f}, "
      f"controller's model (armature {armature[0]:g} kg m^2) {np.linalg.cond(controller_model.mass_matrix(q0)):.1f}")

# 3. the inner gains designed for the arm, and their checks
admittance = AdmittanceGains.from_si(stiffness=STIFFNESS)  # the paper's mass and damping in SI
designed = design_gains(controller_model, TS, args.controller, q=q0, admittance=tuple(admittance))
report = designed.report
print(f"3. {args.controller} gains designed at Ts = {TS * 1e3:g} ms: K_Pq = {' '.join(f'{v:.4g}' for v in designed.K_Pq)}")
print(report.table())
print("   checks: " + ", ".join(f"{k} {'passed' if v else 'FAILED'}" for k, v in report.passed.items() if v is not None))

out = Path(args.out)
out.mkdir(parents=True, exist_ok=True)


def trial(name: str, duration: float, **task):
    spec = TrialSpec(robot=robot, controller=args.controller, controller_options=designed.options(), q0=q0.tolist(),
                     Ts=TS, testbed=TESTBED, duration=duration, stiffness=STIFFNESS, **task)
    log = run_trial(spec, on_divergence="return")
    path = log.save(out / f"trial-{name}.npz")  # trial-*.npz: dqadmittance report reads the folder
    return log, path, log.meta["saturated_steps"] / len(log)


def positions(rows: np.ndarray) -> np.ndarray:
    return np.array([position_of(r) for r in rows])


# 4. a push
push = WrenchProfile(kind="step", t=T0, f=tuple(FORCE), t_off=T0 + PUSH)
log, path, saturated = trial("push", T0 + PUSH + FREE, push=(push,))
k0, k1 = round(T0 / TS), round((T0 + PUSH) / TS) - 1  # the push's first and last period
last = slice(k1 + 1 - round(0.1 / TS), k1 + 1)  # its last 0.1 s
px, pc = positions(log.x), positions(log.x_c)
u = FORCE / np.linalg.norm(FORCE)
yield_x, yield_c = ((px[last] - px[k0]) @ u).mean(), ((pc[last] - pc[k0]) @ u).mean()
gap = np.linalg.norm(px - pc, axis=1)
print(f"4. push {FORCE[0]:g} N along x for {PUSH:g} s ({log.meta['status']}): x_c yields {1e3 * yield_c:.2f} mm "
      f"(f/k = {1e3 * FORCE[0] / STIFFNESS[0]:.2f} mm), x yields {1e3 * yield_x:.2f} mm; "
      f"|x - x_c| max {1e3 * gap.max():.2f} mm, {1e3 * gap[k1]:.2f} mm at the push's end, {1e3 * gap[-1]:.2f} mm {FREE:g} s after; "
      f"saturated {100 * saturated:.1f} % -> {path}")

# 5. a min-jerk move
lo, hi = robot.q_min, robot.q_max
goal = q0 + np.where(hi - q0 >= q0 - lo, 0.3, -0.3)  # each joint 0.3 rad away from its nearer limit
log, path, saturated = trial("move", T0 + MOVE + 0.5, trajectory=MinJerk({"q": goal.tolist()}, MOVE, T0))
err = np.linalg.norm(positions(log.x) - positions(log.x_d), axis=1)
print(f"5. min-jerk move of 0.3 rad per joint in {MOVE:g} s ({log.meta['status']}): |p - p_d| max {1e3 * err.max():.2f} mm, "
      f"{1e3 * err[-1]:.2f} mm at the end; saturated {100 * saturated:.1f} % -> {path}")
