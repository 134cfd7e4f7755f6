"""The input files of the C++ example program ``closed_loop_mujoco`` (cpp/examples/closed_loop_mujoco.cpp),
which runs the closed loop against MuJoCo's C API with no Python:

    python -m dqadmittance.sim.core_inputs DIR [--controller tac] [--duration 2] [--payload] [--seed 0]

writes ``DIR/testbed.xml`` (the MuJoCo testbed's MJCF) and ``DIR/trial.txt`` (one named array
per line, ``name count v1 v2 …``, every number as ``%.17g``: exact): the plant's ids and limits,
the sensor model, the guard's bounds, the monitor's limits, the controller's model (the
exported Pinocchio model, as :mod:`dqadmittance.robots.core_model`), the admittance's
discretisation and initial state, the inner loop's gains and state, x_d, q(0), the step count
and the plant's own standard normal draws of the sensor noise for every reading. Everything is
set up as :func:`~dqadmittance.sim.trial.run_trial` sets up that trial (a constant target: the
initial pose), so the program's trial is the Python one, number for number.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from dqrobotics import vec8


def write_inputs(out, spec) -> Path:
    """Write the example's inputs for ``spec`` (a :class:`~.trial.TrialSpec` on the MuJoCo
    plant with a constant target, no pushes, trajectory or sensor faults) into folder ``out``."""
    from ..admittance import Admittance
    from ..controllers import make_controller
    from ..errors import InvalidInputError
    from ..robots.core_model import model_spec
    from . import robot_choice
    from .estimator import BackwardDifference
    from .safety import LIMIT_MARGIN, Safety, SensorGuard
    from .trial import make_plant

    if spec.push or spec.trajectory is not None or spec.sensor_faults or spec.robot_effector is not None:
        raise InvalidInputError("the example takes a built-in robot, a constant target, no pushes and no sensor faults")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cfg = spec.testbed_config
    arm = cfg.controller_armature_vector(robot_choice.rotor_inertia(spec.robot, spec.robot_effector))
    model = robot_choice.robot_model(spec.robot, spec.robot_effector, armature=arm, link_scale=cfg.link_scale)
    plant = make_plant(spec, "mujoco")
    n, Ts, T = model.n, spec.Ts, spec.steps
    controller = make_controller(spec.controller, n=n, Ts=Ts, **spec.controller_options)
    adm = Admittance(M_d=spec.M_d, B_d=spec.B_d, K_d=spec.K_d, Ts=Ts, shortest_path=spec.shortest_path)
    estimator = BackwardDifference(n, Ts, spec.velocity_filter_hz)
    safety = Safety.for_robot(model, spec.speed_bound_factor, cfg.speed_reflex)
    guard = SensorGuard(model, Ts, cfg, (), spec.speed_bound_factor)
    plant.reset(np.asarray(spec.q0))
    meas = guard.read(plant.measure(), 0)
    x0 = model.fkm(estimator.update(meas.q)[0])
    x_d = model.fkm(np.asarray(spec.q_d)) if spec.q_d is not None else x0
    if spec.x_d is not None:
        from dqrobotics import DQ

        x_d = DQ(np.asarray(spec.x_d))
    adm.reset(x_d, x0 if spec.initial_condition == "x0" else x_d)
    controller.reset()
    (out / "testbed.xml").write_text(plant.xml)

    lines = []

    def put(name, value):
        v = np.ravel(np.asarray(value, dtype=float))
        lines.append(f"{name} {v.size} " + " ".join(f"{x:.17g}" for x in v))

    put("steps", T)
    put("Ts", Ts)
    put("substeps", plant.substeps)
    put("tau_max", plant.tau_max)
    put("site", plant._site)
    put("tool", plant._tool)
    if plant.payload is not None:
        put("payload", [plant._pid, plant._pgeom, plant.payload.mass, *plant._payload_inertia, plant._k_on, plant._k_off])
    else:
        put("payload", [])
    put("encoder_noise", plant._enc_noise)
    put("encoder_resolution", plant._enc_res)
    put("tool_weight", plant._tool_weight)
    put("tool_com_z", plant._tool_com[2])
    put("ft_bias", plant._bias)
    put("ft_std", plant._ft_std)
    put("ft_alpha", plant._ft_alpha)
    put("force_adr", plant._fa)
    put("torque_adr", plant._ta)
    put("guard_limits", guard._lim)
    put("hold_max", guard.hold_max)
    put("estimator_alpha", estimator.alpha)
    put("q_min", safety.q_min)
    put("q_max", safety.q_max)
    put("qd_max", safety.qd_max)
    put("speed_bound_factor", safety.speed_bound_factor)
    put("speed_reflex", safety.speed_reflex)
    put("limit_margin", LIMIT_MARGIN)
    ms = model_spec(model.pin_model, model.effector_frame_id)
    put("joint_types", ms["joint_types"])
    for key in ("axes", "rotations", "translations", "masses", "levers", "inertias", "armature", "gravity",
                "effector_rotation", "effector_translation"):
        put(key, ms[key])
    put("ad", adm._ad)
    put("bd", adm._bd)
    put("a_low", adm._a_low)
    put("m_inv", adm._m_inv)
    put("adm_state", adm._state)
    put("adm_x_c", adm._x_c_vec)
    put("adm_sign", adm._sign)
    from ..compiled import KIND_TAC, KINDS

    c = controller
    tac = KINDS[c.name] == KIND_TAC  # TAC and TAC without D̄
    put("kind", KINDS[c.name])
    put("kp", c._kp)
    put("kd", c._kd)
    put("ki", c._ki)
    put("integral_limit", c.integral_limit)
    put("pinv", c._pinv_args)
    put("null_space_damping", c.null_space_damping)
    put("alpha", c.alpha if tac else 0.5)
    put("L", c.L if tac else np.full(n, 0.1))
    put("Lambda", c.Lambda if tac else np.full(n, 10.0))
    put("fig3", c._fig3 if tac else True)
    put("conditioning", c.conditioning if tac else True)
    put("rate_limit", c.rate_limit if tac else np.inf)
    put("clip_to_region", c.clip_to_region if tac else False)
    put("a_hat", c.a_hat if tac else np.zeros(n))
    put("x_d", vec8(x_d))
    put("q0", spec.q0)
    normals = plant.core_normals(T - 1)  # row k: the draws of reading k (row 0: the one just taken)
    put("normals_cols", normals.shape[1])
    put("normals", normals)
    (out / "trial.txt").write_text("\n".join(lines) + "\n")
    return out


def main(argv=None) -> int:
    from .testbed import Payload
    from .trial import TrialSpec

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--controller", default="tac", choices=("tidfl", "tpid", "tac", "tac_nodbar"))
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--testbed", default="lwr4")
    ap.add_argument("--payload", action="store_true", help="the example payload (0.44 kg, from 0.5 s)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    payload = Payload(0.44, 0.06, t_on=min(0.5, args.duration / 2)) if args.payload else None
    spec = TrialSpec(controller=args.controller, duration=args.duration, testbed=args.testbed, payload=payload,
                     seed=args.seed)
    print(write_inputs(args.out, spec))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
