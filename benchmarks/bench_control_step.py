"""Benchmark: one full control step (model terms + admittance + inner loop) per controller,
with the compiled backend (default) and the NumPy reference path, in the same run.

Median and p99 over N steps along a real closed-loop trajectory (ideal plant, states recorded
first, then replayed so only the control step is timed), beside ``pin.computeAllTerms`` for the
same robot in the same run. Writes the table to docs/BENCHMARKS.md.

    python benchmarks/bench_control_step.py [--steps 10000]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from dqrobotics import P

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dqadmittance  # noqa: E402
from _report import write_section  # noqa: E402
from dqadmittance.admittance import Admittance  # noqa: E402
from dqadmittance.controllers import make_controller  # noqa: E402
from dqadmittance.sim.ideal import IdealPlant  # noqa: E402

Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])
Q_D = Q0 + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4])


def record_states(robot, steps: int):
    plant = IdealPlant(robot)
    plant.reset(Q0)
    adm = Admittance()
    x_d = robot.fkm(Q_D)
    adm.reset(x_d, robot.fkm(Q0))
    ctrl = make_controller("tpid", null_space_damping=1.0)
    qs, dqs, q_prev = [], [], Q0.copy()
    for k in range(steps):
        m = plant.measure()
        dq = (m.q - q_prev) / plant.Ts
        q_prev = m.q
        qs.append(m.q)
        dqs.append(dq)
        terms = robot.terms(m.q, dq)
        plant.apply(ctrl.step(m.q, dq, adm.step(x_d, np.zeros(8), np.zeros(8), m.wrench, P(terms.x)), terms, k).tau)
    return np.array(qs), np.array(dqs), x_d


def time_controller(robot, name, qs, dqs, x_d, backend="compiled"):
    adm = Admittance(backend=backend)
    adm.reset(x_d, robot.fkm(qs[0]))
    ctrl = make_controller(name, backend=backend)
    zero8, wrench = np.zeros(8), np.array([0.0, 0.0, -4.3, 0.0, 0.0, 0.0])
    out = np.empty(len(qs))
    for k, (q, dq) in enumerate(zip(qs, dqs)):
        t0 = time.perf_counter()
        terms = robot.terms(q, dq)
        ref = adm.step(x_d, zero8, zero8, wrench, P(terms.x))
        ctrl.step(q, dq, ref, terms, k)
        out[k] = time.perf_counter() - t0
    return out * 1e6


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=10000)
    args = parser.parse_args()
    robot = dqadmittance.lwr4(armature=0.1)
    qs, dqs, x_d = record_states(robot, args.steps)
    rows = {}
    model, data = robot.pin_model, robot.pin_data
    cat = np.empty(len(qs))
    for k, (q, dq) in enumerate(zip(qs, dqs)):
        t0 = time.perf_counter()
        pin.computeAllTerms(model, data, q, dq)
        cat[k] = time.perf_counter() - t0
    cat *= 1e6
    for backend in ("compiled", "numpy"):
        for name in ("tidfl", "tpid", "tac"):
            time_controller(robot, name, qs[:500], dqs[:500], x_d, backend)  # warm-up (and JIT load)
            rows[name if backend == "compiled" else f"{name} (backend numpy)"] = time_controller(
                robot, name, qs, dqs, x_d, backend
            )
    terms_only = np.empty(len(qs))
    for k, (q, dq) in enumerate(zip(qs, dqs)):
        t0 = time.perf_counter()
        robot.terms(q, dq)
        terms_only[k] = time.perf_counter() - t0
    terms_only *= 1e6
    cat_med = np.median(cat)
    lines = [
        f"One control step (`robot.terms` + `Admittance.step` + `controller.step`, the public objects) along a "
        f"{args.steps * 0.005:.0f} s closed-loop trajectory ({args.steps} steps), LWR4+ with armature; compiled "
        "backend (default) and NumPy reference path in the same run.",
        "",
        "| what | median [µs] | p99 [µs] | median / computeAllTerms |",
        "|---|---:|---:|---:|",
    ]
    for name, arr in [*rows.items(), ("model terms only (x, J, J̇, M, C, g)", terms_only), ("pin.computeAllTerms", cat)]:
        lines.append(f"| {name} | {np.median(arr):.1f} | {np.percentile(arr, 99):.1f} | {np.median(arr) / cat_med:.1f} |")
    lines += ["", f"Target: TAC median ≤ 150 µs — {'met' if np.median(rows['tac']) <= 150 else 'NOT met'} in this run."]
    body = "\n".join(lines)
    print(body)
    print(f"written to {write_section('Control step', body)}")


if __name__ == "__main__":
    main()
