"""Real-time factor of one trial (simulated s per wall s), per controller, and the MuJoCo plant alone.

    .venv/bin/python benchmarks/bench_trial.py [--duration 10] [--preset lwr4] [--no-write]

Each controller runs the CLI's example trial (payload 0.44 kg attached at 1 s, removed at 6 s)
on the MuJoCo testbed; "plant alone" is ``measure()`` + ``apply(g)`` for the same number of
steps. Prints a Markdown table and writes it, with machine and date, to docs/BENCHMARKS.md
under the heading "Trial real-time factor" (other sections are kept).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from _report import write_section  # noqa: E402


def bench(duration: float, preset: str, repeats: int = 1) -> list[tuple[str, float, float, str]]:
    from dqadmittance.errors import DivergenceError
    from dqadmittance.sim.mujoco_plant import MujocoPlant
    from dqadmittance.sim.testbed import Payload
    from dqadmittance.sim.trial import Q_PAPER, TrialSpec, run_trial

    rows = []
    payload = Payload(0.44, 0.06, t_on=1.0, t_off=min(6.0, 0.6 * duration)) if duration > 1.2 else None
    for ctrl in ("tidfl", "tpid", "tac"):
        spec = TrialSpec(controller=ctrl, duration=duration, testbed=preset, payload=payload)
        best, status = np.inf, "ok"
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                log = run_trial(spec)
            except DivergenceError as err:
                log, status = err.log, "diverged"
            wall = time.perf_counter() - t0
            best = min(best, wall)
        sim = len(log) * spec.Ts
        rows.append((ctrl, sim / best, 1e6 * best / len(log), status))
    plant = MujocoPlant(preset, payload=payload)
    q0 = np.asarray(Q_PAPER)
    plant.reset(q0)
    g = plant.robot.gravity(q0)
    steps = int(round(duration / plant.Ts))
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.measure()
        plant.apply(g)
    wall = time.perf_counter() - t0
    rows.append(("MuJoCo plant alone", steps * plant.Ts / wall, 1e6 * wall / steps, "-"))
    return rows


def table(rows, duration: float, preset: str) -> str:
    from dqadmittance.sim.testbed import get_preset

    cfg = get_preset(preset)
    lines = [
        f"Trial of {duration:g} s simulated, preset `{preset}`, Ts = 5 ms, {cfg.integrator} at "
        f"{cfg.timestep * 1e3:g} ms, payload 0.44 kg (1 s → 6 s):",
        "",
        "| loop | real-time factor (sim s / wall s) | wall µs per control step | status |",
        "|---|---:|---:|---|",
    ]
    lines += [f"| {name} | {rtf:.1f}× | {us:.0f} | {status} |" for name, rtf, us, status in rows]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--preset", default="lwr4")
    ap.add_argument("--repeats", type=int, default=1, help="best of N runs (default 1)")
    ap.add_argument("--no-write", action="store_true", help="print only; do not touch docs/BENCHMARKS.md")
    args = ap.parse_args(argv)
    rows = bench(args.duration, args.preset, args.repeats)
    text = table(rows, args.duration, args.preset)
    print(text)
    if not args.no_write:
        text += "\n\nTarget: ≥ 30× real time per core with TAC."
        print(f"\nwritten to {write_section('Trial real-time factor', text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
