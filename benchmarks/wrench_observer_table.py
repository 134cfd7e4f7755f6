"""The momentum observer's estimate against MuJoCo's ground truth (issue 21, docs/WRENCH.md).

Per arm and testbed preset (the LWR4+ at 5 ms, the Panda at 1 ms, the designed gains, from the
hold pose; benchmarks/inner_gains_table.py's trials), three trials run with the F/T sensor in
the loop — at rest (2 s, no push), a free motion (a min-jerk joint move of 0.3 rad per joint in
1 s from 0.5 s) and a push (10 N along base x from 0.5 s for 1.5 s) — and the observer is run on
each trial's logged encoder readings and applied torques exactly as a trial with
``sim.testbed.wrench_source = "observer"`` runs it (sim.momentum_observer.ObserverWrench,
K_O = 50 1/s, midpoint pairing), so that its errors do not change the motion they are measured
on. The truth is the wrench MuJoCo applied (the trial's ``push_wrench``, zero without a push).

Columns: the bias at rest (mean |f̂|, |m̂| over 0.5–2 s, no bias taken); the error during the
free motion and at the end of the push (max |f̂ − f|, |m̂ − m|; the bias taken at 0.3 s); the
bandwidth fitted to the push's rise (f̂'s projection on the push, 1 − e^{−K (t − t₀)}).

    python benchmarks/wrench_observer_table.py            # print the table
    python benchmarks/wrench_observer_table.py --write    # and put it into docs/WRENCH.md
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
CASES = [  # (arm, preset, observer_friction)
    ("lwr4", "ideal", "none"), ("lwr4", "lwr4", "none"), ("lwr4", "lwr4", "plant"),
    ("panda", "panda-ideal", "none"), ("panda", "panda", "none"), ("panda", "panda", "plant"),
]
NAMES = {"lwr4": "LWR4+", "panda": "Panda"}
BIAS_TIME = 0.3
GAIN = 50.0
START_TABLE, END_TABLE = "<!-- wrench_observer_table: begin -->", "<!-- wrench_observer_table: end -->"


def _igt():
    import inner_gains_table  # beside this script (its folder is on sys.path)

    return inner_gains_table


def _trial(igt, name, preset, kind):
    from dqadmittance.sim.testbed import get_preset
    from dqadmittance.sim.trial import run_trial
    from dqadmittance.tasks.trajectory import MinJerk
    from dqadmittance.tasks.wrench_profile import WrenchProfile

    if kind == "rest":
        spec = igt._spec(name, "tidfl", "designed", 2.0)
    elif kind == "move":
        spec = igt._spec(name, "tidfl", "designed", 2.0, trajectory=MinJerk({"q": list(igt.move_goal(name))}, 1.0, 0.5))
    else:
        push = WrenchProfile(kind="step", t=0.5, f=(10.0, 0.0, 0.0), t_off=2.0)
        spec = igt._spec(name, "tidfl", "designed", 2.2, push=(push,))
    spec = spec.replace(testbed=get_preset(preset))
    log = run_trial(spec, on_divergence="return")
    if log.meta["status"] != "ok":
        raise RuntimeError(f"{name} {preset} {kind}: {log.meta['status']} {log.meta['reason']}")
    return spec, log


def replay(spec, log, friction: str, bias_time: float, gain: float = GAIN) -> np.ndarray:
    """The estimate (T, 6) the trial's observer would have given on this log's readings."""
    from dqadmittance.sim import robot_choice
    from dqadmittance.sim.momentum_observer import ObserverWrench
    from dqadmittance.sim.plant import Measurement
    from dqadmittance.sim.trial import make_plant

    cfg = dataclasses.replace(spec.testbed_config, wrench_source="observer", observer_friction=friction,
                              observer_bias_time=bias_time, observer_gain=gain)
    arm = robot_choice.rotor_inertia(spec.robot, spec.robot_effector)
    model = robot_choice.robot_model(spec.robot, spec.robot_effector, armature=cfg.controller_armature_vector(arm),
                                     link_scale=cfg.link_scale)
    plant = make_plant(spec.replace(testbed=cfg))
    plant.reset(np.asarray(spec.q0))
    obs = ObserverWrench(model, plant, cfg, spec.Ts, len(log), spec.velocity_filter_hz, spec.seed)
    out = np.zeros((len(log), 6))
    for k in range(len(log)):
        out[k] = obs.replace(Measurement(k * spec.Ts, np.asarray(log.q[k]), np.zeros(6)), k).wrench
        obs.applied(log.tau_applied[k])
    return out


def _fit_bandwidth(t, s, t0):
    from scipy.optimize import curve_fit

    (K, _), _ = curve_fit(lambda tt, K, tt0: 1.0 - np.exp(-K * (tt - tt0)), t, s, p0=(30.0, t0))
    return float(K)


def measure(igt, name, preset, friction, trials):
    rest_spec, rest = trials["rest"]
    w = replay(rest_spec, rest, friction, 0.0)
    Ts = rest_spec.Ts
    win = slice(int(round(0.5 / Ts)), None)
    bias_f = float(np.linalg.norm(w[win, :3], axis=1).mean())
    bias_m = float(np.linalg.norm(w[win, 3:], axis=1).mean())
    move_spec, move = trials["move"]
    w = replay(move_spec, move, friction, BIAS_TIME)
    win = slice(int(round(0.5 / Ts)), None)
    move_f = float(np.linalg.norm(w[win, :3], axis=1).max())
    move_m = float(np.linalg.norm(w[win, 3:], axis=1).max())
    push_spec, push = trials["push"]
    w = replay(push_spec, push, friction, BIAS_TIME)
    truth = push["push_wrench"]
    k1 = int(round(2.0 / Ts)) - 1
    end = slice(k1 + 1 - int(round(0.1 / Ts)), k1 + 1)
    push_f = float(np.linalg.norm(w[end, :3] - truth[end, :3], axis=1).max())
    push_m = float(np.linalg.norm(w[end, 3:] - truth[end, 3:], axis=1).max())
    t = Ts * np.arange(len(push))
    on = (t > 0.5) & (t < 0.5 + 6.0 / GAIN)
    s = np.einsum("ij,ij->i", w[on, :3], truth[on, :3]) / np.einsum("ij,ij->i", truth[on, :3], truth[on, :3])
    try:
        K = _fit_bandwidth(t[on], s, 0.5)
    except RuntimeError:
        K = float("nan")
    return dict(bias_f=bias_f, bias_m=bias_m, move_f=move_f, move_m=move_m, push_f=push_f, push_m=push_m, K=K)


def table(cases=CASES, out=sys.stdout) -> list[str]:
    igt = _igt()
    lines = [
        "| arm | preset (Ts) | friction model | bias at rest: f̂ [N] | m̂ [N m] | free motion: max error f [N] | m [N m] "
        "| push, end: error f [N] | m [N m] | fitted bandwidth [1/s] (K_O = 50) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for line in lines:
        print(line, file=out, flush=True)
    cache = {}
    for name, preset, friction in cases:
        if (name, preset) not in cache:
            cache[(name, preset)] = {kind: _trial(igt, name, preset, kind) for kind in ("rest", "move", "push")}
        r = measure(igt, name, preset, friction, cache[(name, preset)])
        Ts = igt.ROBOTS[name][3]
        K = "—" if not math.isfinite(r["K"]) else f"{r['K']:.1f}"
        line = (f"| {NAMES[name]} | {preset} ({1e3 * Ts:g} ms) | {friction} | {r['bias_f']:.3f} | {r['bias_m']:.3f} | "
                f"{r['move_f']:.3f} | {r['move_m']:.3f} | {r['push_f']:.3f} | {r['push_m']:.3f} | {K} |")
        print(line, file=out, flush=True)
        lines.append(line)
    return lines


def write(lines, path=ROOT / "docs" / "WRENCH.md") -> None:
    text = path.read_text()
    a, b = text.index(START_TABLE) + len(START_TABLE), text.index(END_TABLE)
    path.write_text(text[:a] + "\n" + "\n".join(lines) + "\n" + text[b:])


if __name__ == "__main__":
    lines = table()
    if "--write" in sys.argv[1:]:
        write(lines)
