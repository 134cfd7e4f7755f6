"""Real-time factor of one trial (simulated s per wall s), per controller, and the MuJoCo plant alone.

    .venv/bin/python benchmarks/bench_trial.py [--duration 10] [--preset lwr4] [--rounds 5] [--no-write]

Each controller runs the CLI's example trial (payload 0.44 kg attached at 1 s, removed at 6 s)
on the MuJoCo testbed with the default loop (the whole trial in the C++ core), TAC also with ``backend="numpy"``
(the reference path); "plant alone" is ``measure()`` + ``apply(g)`` for the same number of
steps. Every loop runs once per round, rounds interleaved, and the medians over the rounds are
reported (the machine is shared and noisy). Prints a Markdown table and writes it, with machine
and date, to docs/BENCHMARKS.md under the heading "Trial real-time factor" (other sections are
kept).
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


def _trial_wall(spec, **kwargs) -> tuple[float, int, str]:
    from dqadmittance.errors import DivergenceError
    from dqadmittance.sim.trial import run_trial

    t0 = time.perf_counter()
    try:
        log, status = run_trial(spec, **kwargs), "ok"
    except DivergenceError as err:
        log, status = err.log, "diverged"
    return time.perf_counter() - t0, len(log), status


def _plant_wall(preset: str, payload, steps: int) -> float:
    from dqadmittance.sim.mujoco_plant import MujocoPlant
    from dqadmittance.sim.trial import Q_PAPER

    plant = MujocoPlant(preset, payload=payload)
    q0 = np.asarray(Q_PAPER)
    plant.reset(q0)
    g = plant.robot.gravity(q0)
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.measure()
        plant.apply(g)
    return time.perf_counter() - t0


def bench(duration: float, preset: str, rounds: int = 5):
    """Rows (name, RTFs over the rounds, µs per step over the rounds, status) and the one-time
    warm-up cost [s]. The rounds interleave every loop, so machine noise hits all alike."""
    from dqadmittance.sim.testbed import Payload
    from dqadmittance.sim.trial import TrialSpec

    payload = Payload(0.44, 0.06, t_on=1.0, t_off=min(6.0, 0.6 * duration)) if duration > 1.2 else None
    loops = [(c, {"backend": "compiled"}) for c in ("tidfl", "tpid", "tac")] + [("tac", {"backend": "numpy"})]
    specs = {c: TrialSpec(controller=c, duration=duration, testbed=preset, payload=payload) for c in ("tidfl", "tpid", "tac")}
    t0 = time.perf_counter()
    for c, kw in loops:  # import everything, touch every code path once
        _trial_wall(specs[c].replace(duration=0.05, payload=None), **kw)
    warmup = time.perf_counter() - t0
    walls: dict[str, list] = {}
    status: dict[str, str] = {}
    steps = specs["tac"].steps
    for _ in range(rounds):
        for c, kw in loops:
            name = c if kw["backend"] == "compiled" else f"{c} (backend numpy)"
            wall, rows, st = _trial_wall(specs[c], **kw)
            walls.setdefault(name, []).append((wall, rows))
            status[name] = st if status.get(name, "ok") == "ok" else status[name]
        walls.setdefault("MuJoCo plant alone", []).append((_plant_wall(preset, payload, steps), steps))
        status["MuJoCo plant alone"] = "-"
    Ts = specs["tac"].Ts
    out = []
    for name, runs in walls.items():
        rtf = np.array([rows * Ts / wall for wall, rows in runs])
        us = np.array([1e6 * wall / rows for wall, rows in runs])
        out.append((name, rtf, us, status[name]))
    return out, warmup


def table(rows, duration: float, preset: str, warmup: float, rounds: int) -> str:
    from dqadmittance.sim.testbed import get_preset

    cfg = get_preset(preset)
    lines = [
        f"Trial of {duration:g} s simulated, preset `{preset}`, Ts = 5 ms, {cfg.integrator} at "
        f"{cfg.timestep * 1e3:g} ms, payload 0.44 kg (1 s → 6 s); {rounds} rounds, every loop once per "
        f"round (interleaved), after a warm-up of {warmup:.1f} s (imports; the core is compiled at install):",
        "",
        "| loop | real-time factor, median (min–max) | wall µs per control step, median | status |",
        "|---|---:|---:|---|",
    ]
    for name, rtf, us, status in rows:
        lines.append(
            f"| {name} | {np.median(rtf):.1f}× ({rtf.min():.1f}–{rtf.max():.1f}) | {np.median(us):.0f} | {status} |"
        )
    plant = next(us for name, _, us, _ in rows if name == "MuJoCo plant alone")
    tac = next(us for name, _, us, _ in rows if name == "tac")
    tac_np = next(us for name, _, us, _ in rows if name == "tac (backend numpy)")
    lines += [
        "",
        f"Per control step, in this run: the TAC trial costs {np.median(tac / plant):.1f}× the MuJoCo plant "
        f"alone (median of the per-round ratios; the plant is 5 sub-steps and a forward pass for the "
        f"sensors), and the NumPy reference path {np.median(tac_np / tac):.1f}× the compiled loop. The "
        f"machine is shared and its speed comes in phases (the plant alone ranged "
        f"{plant.min():.0f}–{plant.max():.0f} µs per step here), hence the spread of the rows.",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--preset", default="lwr4")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5); medians are reported")
    ap.add_argument("--no-write", action="store_true", help="print only; do not touch docs/BENCHMARKS.md")
    args = ap.parse_args(argv)
    rows, warmup = bench(args.duration, args.preset, args.rounds)
    text = table(rows, args.duration, args.preset, warmup, args.rounds)
    tac = next(rtf for name, rtf, _, _ in rows if name == "tac")
    verdict = "met" if np.median(tac) >= 30 else "**not met**"
    text += (
        f"\n\nTarget: ≥ 30× real time per core with TAC — {verdict} in this run "
        f"(median {np.median(tac):.1f}×; {int(np.sum(tac >= 30))} of {len(tac)} rounds at or above 30×)."
    )
    print(text)
    if not args.no_write:
        print(f"\nwritten to {write_section('Trial real-time factor', text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
