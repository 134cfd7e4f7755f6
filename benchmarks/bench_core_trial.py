"""Real-time factor of a 10 s TAC trial (preset lwr4, payload 0.44 kg from 1 s to 6 s), one run
each, in one process (ratios are what counts on a shared machine):

* the Python fused loop (``run_trial(..., core=False)``: one compiled control call per step,
  the plant, estimator, guard and monitor driven from Python);
* the core loop (``run_trial``'s default where it applies: the whole trial in C++);
* the MuJoCo-only floor: the same plant's measure() + apply() (payload schedule, forward pass
  with the sensors, 5 sub-steps) in C++ with a constant torque (``MujocoPlant.hold``);
* the Python plant alone (``MujocoPlant.measure()`` + ``apply()`` from Python).

    .venv/bin/python benchmarks/bench_core_trial.py [--duration 10] [--rounds 5] [--no-write]

Rounds interleave every row; medians over the rounds. Writes the table to docs/BENCHMARKS.md
under "Trial loop in the core" (target: the core loop ≥ 100× real time per core).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # as the campaign's workers
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _report import write_section
    from dqadmittance.sim.mujoco_plant import MujocoPlant
    from dqadmittance.sim.testbed import Payload
    from dqadmittance.sim import trial as trial_mod
    from dqadmittance.sim.trial import Q_PAPER, TrialSpec, run_trial

    payload = Payload(0.44, 0.06, t_on=1.0, t_off=6.0)
    spec = TrialSpec(controller="tac", duration=args.duration, testbed="lwr4", payload=payload)
    T, Ts = spec.steps, spec.Ts
    rows = []
    loop_wall = {}
    for cls in (trial_mod._FusedLoop, trial_mod._CoreLoop):  # the loop alone, without the trial's set-up
        def timed(self, *a, _run=cls.__dict__["run"], _name=cls.__name__, **k):
            t0 = time.perf_counter()
            try:
                return _run(self, *a, **k)
            finally:
                loop_wall[_name] = time.perf_counter() - t0
        setattr(cls, "run", timed)
    run_trial(spec.replace(duration=0.1, payload=None))  # warm-up: imports
    walls: dict[str, list[float]] = {}
    counts: dict[str, int] = {}
    order: list[str] = []

    def add(name, wall, n):
        if name not in walls:
            order.append(name)
        walls.setdefault(name, []).append(wall)
        counts[name] = n

    for _ in range(args.rounds):
        for name, core, cls in (("Python fused loop", False, "_FusedLoop"), ("core loop (C++)", True, "_CoreLoop")):
            t0 = time.perf_counter()
            log = run_trial(spec, core=core)
            wall = time.perf_counter() - t0
            add(name + ", whole run_trial", wall, len(log))
            add(name + ", the loop alone", loop_wall[cls], len(log))
        plant = MujocoPlant("lwr4", payload=payload)
        plant.reset(np.asarray(Q_PAPER))
        g = plant.robot.gravity(np.asarray(Q_PAPER))
        core = plant.core_plant()
        t0 = time.perf_counter()
        done = core.hold(g, T)
        add("MuJoCo-only floor (C++ measure + apply, constant τ)", time.perf_counter() - t0, done)
        plant = MujocoPlant("lwr4", payload=payload)
        plant.reset(np.asarray(Q_PAPER))
        t0 = time.perf_counter()
        for _ in range(T):
            plant.measure()
            plant.apply(g)
        add("Python MujocoPlant alone", time.perf_counter() - t0, T)
    med = {name: statistics.median(walls[name]) for name in order}
    base = med[order[0]] / counts[order[0]]
    lines = [f"{args.duration:g} s TAC trial, preset `lwr4`, payload 0.44 kg (1 s → 6 s), {args.rounds} rounds "
             "interleaved, medians; OpenBLAS threads pinned to 1 (as in the campaign's workers).", "",
             "| loop | real-time factor | µs per control step | speed vs Python fused loop |", "|---|---:|---:|---:|"]
    for name in order:
        wall, n = med[name], counts[name]
        us = 1e6 * wall / n
        lines.append(f"| {name} | {n * Ts / wall:.1f}× | {us:.1f} | {base * 1e6 / us:.2f}× |")
    core_rtf = counts[order[2]] * Ts / med[order[2]]
    floor_rtf = counts[order[4]] * Ts / med[order[4]]
    lines += ["", f"Whole `run_trial` with the core loop: **{core_rtf:.1f}× real time** (target ≥ 100× — "
              + ("met" if core_rtf >= 100 else "NOT met") + f"); the MuJoCo-only floor in this run {floor_rtf:.1f}×, "
              f"so the trial costs {floor_rtf / core_rtf:.2f}× the plant alone."]
    body = "\n".join(lines)
    print(body)
    if not args.no_write:
        write_section("Trial loop in the core", body)
    _ = trial_mod
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
