"""Benchmark: the fused control step (admittance + inner loop + saturation + log row) of the C++
core called from Python (``_core.ClosedLoop7.step``, one call per step, as the trial's fused
loop calls it), beside the same step in C++ alone (benchmarks/native/bench_closed_loop.cpp, if
built) and, optionally, the former Numba kernel ``closed_loop_step`` on the same inputs.

Inputs: the model terms of a recorded closed-loop trajectory (ideal plant, LWR4+ with armature,
TAC of the NumPy reference), so that only the step is timed. Rounds are interleaved; medians and
p99 per step [µs].

    python benchmarks/bench_core_step.py [--steps 2000] [--numba-src DIR]

``--numba-src``: a folder holding the pre-C++ package renamed ``dqaold`` (``git archive 5227b51
src/dqadmittance``, the package renamed), to time its Numba ``closed_loop_step`` in the same run.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from dqrobotics import vec8

import dqadmittance
from dqadmittance.admittance import Admittance
from dqadmittance.compiled import KINDS, row_layout
from dqadmittance.controllers import make_controller
from dqadmittance.core import _core
from dqadmittance.sim.ideal import IdealPlant

Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])
Q_D = Q0 + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4])
WRENCH = np.array([0.0, 0.0, -4.3, 0.0, 0.0, 0.0])
ROOT = Path(__file__).resolve().parents[1]


def record(robot, steps):
    plant = IdealPlant(robot)
    plant.reset(Q0)
    adm, ctrl = Admittance(backend="numpy"), make_controller("tac", backend="numpy")
    x_d = robot.fkm(Q_D)
    adm.reset(x_d, robot.fkm(Q0))
    rows, q_prev = [], Q0.copy()
    for k in range(steps):
        m = plant.measure()
        dq = (m.q - q_prev) / plant.Ts
        q_prev = m.q.copy()
        raw = [np.array(a, copy=True, order="K") for a in robot._raw_terms(m.q, dq)[:6]]
        rows.append((m.q.copy(), dq, m.q.copy(), WRENCH.copy(), *raw))
        terms = robot.terms(m.q, dq)
        plant.apply(ctrl.step(m.q, dq, adm.step(x_d, WRENCH, terms.x), terms, k).tau)
    return rows, x_d


def time_core(rows, x_d, robot, name):
    adm, ctrl = Admittance(), make_controller(name)
    adm.reset(x_d, robot.fkm(Q0))
    loop = _core.ClosedLoop7(adm._core, ctrl._core, robot.tau_max, np.zeros(7, dtype=np.int64))
    log = np.empty((len(rows), loop.width))
    loop.bind_log(log)
    loop.set_target(np.array(vec8(x_d)), np.zeros(8), np.zeros(8))
    step, out, clock = loop.step, np.empty(len(rows)), time.perf_counter
    for k, r in enumerate(rows):
        t0 = clock()
        step(k, *r)
        out[k] = clock() - t0
    return out * 1e6


def time_numba(old, rows, x_d, robot, name):
    from dqaold.compiled import loop as fused  # noqa: F401  (the pre-C++ package)

    adm, ctrl = Admittance(), make_controller(name, backend="numpy")
    adm.reset(x_d, robot.fkm(Q0))
    state, x_c = adm._state.copy(), adm._x_c_vec.copy()
    kind = KINDS[name]
    a_hat = np.array(getattr(ctrl, "a_hat", np.zeros(7)), dtype=float)
    tac = (a_hat, ctrl.alpha, ctrl.L, ctrl.Lambda, True) if name == "tac" else (np.zeros(7), 0.0, np.ones(7), np.ones(7), True)
    inner = (kind, np.zeros(8), ctrl.integral_limit, ctrl.Ts, ctrl._kp, ctrl._kd, ctrl._ki, *ctrl._pinv_args, 0.0) + tac
    zero8 = np.zeros(8)
    outer = (state, 1.0, x_c, np.array(vec8(x_d)), zero8, zero8, adm._a_low, adm._m_inv, adm._ad, adm._bd)
    limits = (robot.tau_max, np.zeros(7, dtype=np.int64))
    width = max(stop for _, stop, _ in row_layout(7, kind).values())
    buf = np.empty((len(rows), width))
    f, out, clock = fused.closed_loop_step, np.empty(len(rows)), time.perf_counter
    for k, r in enumerate(rows):
        row = buf[k]
        t0 = clock()
        f(*r, *outer, *inner, *limits, row)
        out[k] = clock() - t0
    return out * 1e6


def write_inputs(path, rows, x_d, robot):
    adm = Admittance()
    adm.reset(x_d, robot.fkm(Q0))
    parts = [adm._ad.ravel(order="F"), adm._bd.ravel(order="F"), adm._a_low.ravel(order="F"),
             adm._m_inv.ravel(order="F"), adm._state.copy(), adm._x_c_vec.copy(), robot.tau_max]
    xd = np.array(vec8(x_d))
    for q, dq, qt, w, x, J, J_dot, M, C, g in rows:
        parts += [q, dq, qt, w, x, J.ravel(order="F"), J_dot.ravel(order="F"), M.ravel(order="F"), C.ravel(order="F"), g, xd]
    np.concatenate(parts).astype(np.float64).tofile(path)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--numba-src", type=Path, default=None)
    args = parser.parse_args()
    robot = dqadmittance.lwr4(armature=0.1)
    rows, x_d = record(robot, args.steps)
    if args.numba_src is not None:
        sys.path.insert(0, str(args.numba_src))
    results: dict[str, list[np.ndarray]] = {}
    for name in ("tidfl", "tpid", "tac"):
        time_core(rows[:200], x_d, robot, name)  # warm-up
        if args.numba_src is not None:
            time_numba(True, rows[:200], x_d, robot, name)  # warm-up (and the JIT load)
    for _ in range(3):  # interleaved rounds
        for name in ("tidfl", "tpid", "tac"):
            results.setdefault(f"{name} C++ from Python", []).append(time_core(rows, x_d, robot, name))
            if args.numba_src is not None:
                results.setdefault(f"{name} Numba closed_loop_step", []).append(time_numba(True, rows, x_d, robot, name))
    med = {k: float(np.median(np.concatenate(v))) for k, v in results.items()}
    print(f"{args.steps} steps x 3 interleaved rounds; per step [us]: median (p99)")
    for k, v in results.items():
        allv = np.concatenate(v)
        print(f"  {k:32s} {np.median(allv):7.2f} ({np.percentile(allv, 99):7.2f})")
    if args.numba_src is not None:
        for name in ("tidfl", "tpid", "tac"):
            print(f"  {name}: Numba / C++-from-Python = {med[f'{name} Numba closed_loop_step'] / med[f'{name} C++ from Python']:.2f}")
    native = ROOT / "build" / "dev" / "bench_closed_loop"
    if native.is_file():
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "inputs.bin"
            write_inputs(path, rows, x_d, robot)
            for name in ("tidfl", "tpid", "tac"):
                out = subprocess.run([str(native), str(path), str(KINDS[name])], capture_output=True, text=True, check=True)
                print("  " + out.stdout.strip())
                cpp = float(out.stdout.split("median ")[1].split(" us")[0])
                print(f"  {name}: C++-from-Python / C++ alone = {med[f'{name} C++ from Python'] / cpp:.2f}")


if __name__ == "__main__":
    main()
