"""The core's fused control step against the physical floor, measured in the same run (issue 12).

    .venv/bin/python benchmarks/bench_floor.py [--duration 10] [--rounds 5] [--no-write]

Records a TAC trial on the MuJoCo testbed (default preset ``lwr4``, payload 0.44 kg from 1 s to
6 s), then times on its states:

* in C++ (``bench_floor``, built and installed with the core; cpp/benchmarks/bench_floor.cpp):
  the floor's primitives — ``computeAllTerms``, the frame Jacobian and its time variation,
  ``computeCoriolisMatrix``, the DQ maps, ``JacobiSVD`` 8×7, ``SelfAdjointEigenSolver`` 7×7 and the
  admittance step — and the core's fused step ``RobotModel<7>::terms`` + ``ClosedLoop<7>::step``
  (TAC), every call timed, rounds interleaved;
* from Python, the same fused step as the trial's fused loop makes it: ``RobotModel._raw_terms``
  (one call into the core) + ``_core.ClosedLoop7.step`` (one call).

The floor is the sum of the primitives' medians. Prints a Markdown table and writes it to
docs/BENCHMARKS.md under "Control step against the floor".
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import write_section  # noqa: E402

TARGET_RATIO = 1.5  # the issue's: fused TAC step ≤ 1.5× the floor, p99 ≤ 3× median


def record(duration: float):
    from dqadmittance.sim.testbed import Payload
    from dqadmittance.sim.trial import TrialSpec, run_trial

    payload = Payload(0.44, 0.06, t_on=1.0, t_off=min(6.0, 0.6 * duration)) if duration > 1.7 else None
    spec = TrialSpec(controller="tac", duration=duration, payload=payload)
    return spec, run_trial(spec)


def parts(spec, log):
    """The model, admittance and TAC objects of the trial (as run_trial builds them)."""
    from dqadmittance.admittance import Admittance
    from dqadmittance.controllers import make_controller
    from dqadmittance.sim import robot_choice
    from dqadmittance.sim.safety import Safety
    from dqrobotics import DQ

    cfg = spec.testbed_config
    arm = cfg.controller_armature_vector(robot_choice.rotor_inertia(spec.robot, spec.robot_effector))
    model = robot_choice.robot_model(spec.robot, spec.robot_effector, armature=arm, link_scale=cfg.link_scale)
    adm = Admittance(M_d=spec.M_d, B_d=spec.B_d, K_d=spec.K_d, Ts=spec.Ts, shortest_path=spec.shortest_path)
    ctrl = make_controller("tac", n=model.n, Ts=spec.Ts, **spec.controller_options)
    adm.reset(DQ(log.x_d[0]), model.fkm(log.q[0]))
    ctrl.reset()
    safety = Safety.for_robot(model, spec.speed_bound_factor, cfg.speed_reflex)
    return model, adm, ctrl, safety


def write_inputs(path: Path, log, adm, ctrl, safety) -> None:
    f = lambda a: np.asarray(a, dtype=float).ravel(order="F")  # noqa: E731 (column-major)
    head = [f(adm._ad), f(adm._bd), f(adm._a_low), f(adm._m_inv), f(adm._state), f(adm._x_c_vec), [adm._sign],
            f(safety.tau_max), [ctrl.Ts], f(ctrl._kp), f(ctrl._kd), f(ctrl._ki), f(ctrl.integral_limit),
            list(ctrl._pinv_args), [ctrl.null_space_damping], [ctrl.alpha], f(ctrl.L), f(ctrl.Lambda),
            [1.0 if ctrl._fig3 else 0.0]]
    steps = np.hstack([log.q, log.dq, log.q_true, log.wrench_eff, log.x_d])
    np.concatenate([np.concatenate([np.asarray(h, dtype=float) for h in head]), steps.ravel()]).tofile(path)


def native_rows(spec_file: Path, inputs: Path, rounds: int) -> dict[str, tuple[float, float]]:
    from dqadmittance.core import native_binary

    out = subprocess.run([str(native_binary("bench_floor")), str(spec_file), str(inputs), str(rounds)],
                         check=True, capture_output=True, text=True).stdout
    rows = {}
    for line in out.splitlines():
        name, *vals = line.split()
        if name in ("steps",):
            continue
        rows[name] = tuple(float(v) for v in vals)
    return rows


def python_fused(log, model, adm, ctrl, safety, rounds: int) -> np.ndarray:
    """µs per step of the trial's fused loop's two calls (terms + closed-loop step), per call."""
    from dqadmittance.compiled import native
    from dqrobotics import DQ

    core = native()
    T = len(log)
    loop = core.ClosedLoop7(adm._core, ctrl._core, safety.tau_max, safety.saturated_per_joint)
    buf = np.empty((T, loop.width))
    loop.bind_log(buf)
    zero8 = np.zeros(8)
    loop.set_target(np.ascontiguousarray(log.x_d[0]), zero8, zero8)
    raw, step = model._raw_terms, loop.step
    Q, DQ_, QT, W = (np.ascontiguousarray(a) for a in (log.q, log.dq, log.q_true, log.wrench_eff))
    times = np.empty(rounds * T)
    clock = time.perf_counter_ns
    i = 0
    for _ in range(rounds):
        adm.reset(DQ(log.x_d[0]), model.fkm(log.q[0]))
        ctrl.reset()
        for k in range(T):
            q, dq = Q[k], DQ_[k]
            t0 = clock()
            x_vec, J, J_dot, M, C, g, _ = raw(q, dq)
            step(k, q, dq, QT[k], W[k], x_vec, J, J_dot, M, C, g)
            times[i] = (clock() - t0) / 1e3
            i += 1
    return times


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(argv)
    from dqadmittance.robots.core_model import model_spec, write_spec

    spec, log = record(args.duration)
    model, adm, ctrl, safety = parts(spec, log)
    with tempfile.TemporaryDirectory() as tmp:
        spec_file, inputs = Path(tmp) / "spec.txt", Path(tmp) / "inputs.bin"
        write_spec(spec_file, model_spec(model.pin_model, model.effector_frame_id))
        write_inputs(inputs, log, adm, ctrl, safety)
        py = python_fused(log, model, adm, ctrl, safety, 1)  # warm-up
        cpp = native_rows(spec_file, inputs, args.rounds)
        py = python_fused(log, model, adm, ctrl, safety, args.rounds)
    floor = cpp["floor"][0]
    py_med, py_p99 = float(np.median(py)), float(np.percentile(py, 99))
    names = [("computeAllTerms", "`computeAllTerms`"), ("jdot_and_frame_jacobians", "joint Jacobians' time variation + frame J, J̇"),
             ("coriolis", "`computeCoriolisMatrix`"), ("dq_maps", "DQ pose, pose Jacobian and its derivative (the 8×n maps)"),
             ("jacobi_svd_8x7", "`JacobiSVD` 8×7, full U/V"), ("eigensolver_7x7", "`SelfAdjointEigenSolver` 7×7"),
             ("admittance_step", "admittance step (`dqa::Admittance::step`)")]
    lines = ["| part | median [µs] | p99 [µs] |", "|---|---:|---:|"]
    lines += [f"| {label} | {cpp[key][0]:.2f} | {cpp[key][1]:.2f} |" for key, label in names]
    lines.append(f"| **floor** (sum of the medians) | **{floor:.2f}** | |")
    fused, fused_p99 = cpp["fused_step"]
    lines.append(f"| core's fused TAC step in C++ (`RobotModel<7>::terms` + `ClosedLoop<7>::step`) | {fused:.2f} | {fused_p99:.2f} |")
    lines.append(f"| the same from Python (`_raw_terms` + `ClosedLoop7.step`, the trial's fused loop) | {py_med:.2f} | {py_p99:.2f} |")
    body = "\n".join([
        f"States of a {args.duration:g} s TAC trial on the MuJoCo testbed (preset `lwr4`, payload 0.44 kg), "
        f"{len(log)} steps × {args.rounds} interleaved rounds, every call timed; generic `-O3` build (the wheel's).",
        "", *lines, "",
        f"Ratios in this run: fused step in C++ / floor = **{fused / floor:.2f}**; from Python / floor = "
        f"**{py_med / floor:.2f}**; p99 / median = {fused_p99 / fused:.2f} (C++), {py_p99 / py_med:.2f} (Python). "
        f"Target: ≤ {TARGET_RATIO}× the floor with p99 ≤ 3× the median — "
        + ("met" if py_med / floor <= TARGET_RATIO and py_p99 <= 3 * py_med else "NOT met") + " from Python"
        + (", met" if fused / floor <= TARGET_RATIO and fused_p99 <= 3 * fused else ", NOT met") + " in C++.",
        "The floor leaves out the inner law's own arithmetic (~0.3 µs in the floor measured before the core existed), so the ratios are conservative.",
    ])
    print(body)
    if not args.no_write:
        write_section("Control step against the floor", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
