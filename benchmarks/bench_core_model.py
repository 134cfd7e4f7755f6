"""Benchmark: the model terms from the compiled core (``dqa::RobotModel<7>``) on the LWR4+,
from Python through the bindings and in C++ against the Pinocchio primitives it is made of.

Python rows (one process, interleaved rounds over the same random states, every call timed,
medians over all calls): the public ``RobotModel.terms`` (input checks, new arrays, the DQ
object), the trial loop's ``_raw_terms`` (in place), the bare bindings ``terms`` / ``terms_into``,
the dqrobotics backend's ``terms`` (Pinocchio's Python calls + dqrobotics), and the Pinocchio
Python calls of the former Python route alone (without its DQ maps: a lower bound of it).
Then the C++ program ``bench_model`` (cpp/tests) on the same exported model. Prints only.

    python benchmarks/bench_core_model.py [--states 5000] [--rounds 5] [--cpp-calls 20000]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from dqadmittance.model import RobotModel
from dqadmittance.robots import load_lwr4_params
from dqadmittance.robots.core_model import model_spec, write_spec

ARMATURE = 0.1


def _time(fn, qs, dqs) -> np.ndarray:
    out = np.empty(len(qs))
    clock = time.perf_counter
    for k in range(len(qs)):
        q, dq = qs[k], dqs[k]
        t0 = clock()
        fn(q, dq)
        out[k] = clock() - t0
    return out * 1e6


def measure(variants: dict, qs, dqs, rounds: int) -> dict[str, tuple[float, float]]:
    """``{name: (median, p99)}`` [µs] per call, ``rounds`` interleaved rounds."""
    for fn in variants.values():  # warm-up
        _time(fn, qs[:200], dqs[:200])
    samples: dict[str, list[np.ndarray]] = {name: [] for name in variants}
    for _ in range(rounds):
        for name, fn in variants.items():
            samples[name].append(_time(fn, qs, dqs))
    return {name: (float(np.median(np.concatenate(s))), float(np.percentile(np.concatenate(s), 99))) for name, s in samples.items()}


def python_variants(robot: RobotModel, ref: RobotModel) -> dict:
    core, out = robot._core, robot._out
    model, data, fid = ref.pin_model, ref.pin_model.createData(), ref.effector_frame_id
    world = pin.ReferenceFrame.WORLD

    def former_pinocchio_calls(q, dq):
        pin.computeJointJacobiansTimeVariation(model, data, q, dq)
        pin.updateFramePlacement(model, data, fid)
        pin.getFrameJacobian(model, data, fid, world)
        pin.getFrameJacobianTimeVariation(model, data, fid, world)
        pin.crba(model, data, q)
        pin.computeCoriolisMatrix(model, data, q, dq)
        pin.computeGeneralizedGravity(model, data, q)

    return {
        "RobotModel.terms (public: checks, new arrays, DQ)": robot.terms,
        "RobotModel._raw_terms (trial loop: in place + DQ)": robot._raw_terms,
        "_core.RobotModel7.terms (new arrays)": core.terms,
        "_core.RobotModel7.terms_into (in place)": lambda q, dq: core.terms_into(q, dq, *out),
        "dqrobotics backend RobotModel.terms": ref.terms,
        "former route's Pinocchio Python calls only (no DQ maps)": former_pinocchio_calls,
    }


def report(res: dict[str, tuple[float, float]], base: str) -> str:
    lines = ["| what | median [µs] | p99 [µs] | / " + base + " |", "|---|---:|---:|---:|"]
    for name, (med, p99) in res.items():
        lines.append(f"| {name} | {med:.2f} | {p99:.2f} | {med / res[base][0]:.2f} |")
    return "\n".join(lines)


def run_cpp(robot: RobotModel, calls: int, rounds: int) -> str:
    from dqadmittance.core import native_binary

    exe = native_binary("bench_model")
    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.txt"
        write_spec(spec, model_spec(robot.pin_model, robot.effector_frame_id))
        return subprocess.run([str(exe), str(spec), str(calls), str(rounds)], capture_output=True, text=True, check=True).stdout


def main(extra: dict | None = None) -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--states", type=int, default=5000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--cpp-calls", type=int, default=20000)
    args = parser.parse_args()
    params = load_lwr4_params()
    robot = RobotModel(params, armature=ARMATURE)
    ref = RobotModel(params, armature=ARMATURE, dq_backend="dqrobotics")
    rng = np.random.default_rng(0)
    qs = rng.uniform(robot.q_min, robot.q_max, size=(args.states, 7))
    dqs = rng.uniform(-robot.qd_max, robot.qd_max, size=(args.states, 7))
    variants = python_variants(robot, ref)
    variants.update(extra or {})
    res = measure(variants, qs, dqs, args.rounds)
    print(f"LWR4+ (armature {ARMATURE}), {args.states} random states, {args.rounds} interleaved rounds, per call:")
    print(report(res, "RobotModel.terms (public: checks, new arrays, DQ)"))
    print()
    print(run_cpp(robot, args.cpp_calls, args.rounds))


if __name__ == "__main__":
    sys.exit(main())
