"""Direction-wise responses: the paper's motivation for D̄, measured (issue 20, item 2).

The paper motivates TAC's D̄ by the disparate inertia of a serial arm: "if the
configuration-dependent inertia along a specific joint is very small ... the correction torque
applied on that joint will be still small" (Section 4.1). Its words are about M's singular
values, in joint space. Mapped to the task through J, M's extreme eigenvectors are no task
directions one can step along: at the paper's q(0) the smallest one (the wrist, 1e-4 kg m²)
moves the flange by 1.3 mm per rad, almost pure rotation. So the directions used here are the
task-space ones the same disparity produces: the eigenvectors of the translational block of the
task-space inertia Λ = (J M⁻¹ Jᵀ)⁻¹ (J the 6×7 geometric Jacobian at the flange, base frame,
translation first; M the *plant's* joint-space inertia at q(0), armature included) — the
directions in which a force meets the least and the most effective mass.

Two worlds (:data:`WORLDS`): ``link-side`` (the paper-like one: the testbed ``lwr4`` with no rotor
inertia in the plant and none in the controller's model, cond(M) ≈ 1.6e4 at q(0)) and
``armature`` (the default testbed ``lwr4``). Per world, controller and direction, two trials on
the MuJoCo testbed: a step of the desired pose of ``step`` m along the direction with x_c(0) =
x_d (so the inner loop sees the step at once: the response of the inner loop, not of the
admittance), and a step push of ``push`` N along the direction at ``push_time`` (the admittance
yields, the inner loop follows x_c). Measured (:func:`step_metrics`, :func:`push_metrics`):
rise time (10–90 %), overshoot, 2 % settling time, steady error u·(p_c − p) (last 0.5 s), the
peak deviation |p − p_c| under the push and ∫d (d = |x − x_c|, vec8 norm, times Ts). The
response is measured net of a hold trial (same world, controller and seed, neither step nor
push): the armature world's controller model is 10 % lighter than the plant, so the arm sags
from t = 0 and its integral takes seconds to remove it; that sag is the hold error, reported
beside the responses.

No command line: ``run_directions()`` returns the rows; ``analysis.directions.directions_table``
writes their table; docs/ABLATION.md shows both (``benchmarks``-free: rerun with
``python -m dqadmittance.experiments.directions OUT``).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

#: the four variants compared
CONTROLLERS = ("tidfl", "tpid", "tac", "tac_nodbar")
#: the paper's q(0)
Q0 = (0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0)
#: the step of the desired pose [m], the push [N], their timing [s]
STEP = 0.005
PUSH = 2.0
PUSH_TIME = 0.5
STEP_DURATION = 3.0
PUSH_DURATION = 4.0
#: settling band (fraction of the step) and the window of the steady error [s]
SETTLE_BAND = 0.02
STEADY_WINDOW = 0.5


def world_testbed(world: str):
    """The testbed configuration of a world: ``"armature"`` (the default preset ``lwr4``) or
    ``"link-side"`` (``lwr4`` with the plant's rotor inertia and the controller's armature 0)."""
    from ..sim.testbed import get_preset

    base = get_preset("lwr4")
    if world == "armature":
        return base
    if world == "link-side":
        return dataclasses.replace(base, name="lwr4-link-side", rotor_inertia_fraction=0.0, controller_armature=0.0)
    raise ValueError(f"unknown world {world!r}; known: armature, link-side")


WORLDS = ("link-side", "armature")


def plant_model(world: str):
    """The robot model with the plant's armature of ``world`` (the true inertia of the arm)."""
    from ..sim import robot_choice

    cfg = world_testbed(world)
    return robot_choice.robot_model("lwr4", armature=cfg.plant_armature(robot_choice.rotor_inertia("lwr4")))


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions along the last axis ([w, x, y, z])."""
    aw, av = a[..., :1], a[..., 1:]
    bw, bv = b[..., :1], b[..., 1:]
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    v = aw * bv + bw * av + np.cross(av, bv)
    return np.concatenate([w, v], axis=-1)


def _conj(a: np.ndarray) -> np.ndarray:
    return a * np.array([1.0, -1.0, -1.0, -1.0])


def positions(x_vec8) -> np.ndarray:
    """Translation p = 2 D P* of unit dual quaternions (vec8 rows) [m], shape (..., 3)."""
    x = np.asarray(x_vec8, dtype=float)
    return 2.0 * _qmul(x[..., 4:], _conj(x[..., :4]))[..., 1:]


def geometric_jacobian(model, q) -> np.ndarray:
    """The 6×n geometric Jacobian [v; ω] of the flange (base frame), from the model's pose
    Jacobian J (8×n, ẋ = J q̇): ω = 2 Ṗ P*, ṗ = 2 (Ḋ P* + D Ṗ*)."""
    terms = model.terms(np.asarray(q, float), np.zeros(model.n))
    x, J = np.asarray(terms.x_vec, float), np.asarray(terms.J, float)
    P, D = x[:4], x[4:]
    Jg = np.zeros((6, model.n))
    for i in range(model.n):
        dP, dD = J[:4, i], J[4:, i]
        Jg[3:, i] = 2.0 * _qmul(dP, _conj(P))[1:]
        Jg[:3, i] = 2.0 * (_qmul(dD, _conj(P)) + _qmul(D, _conj(dP)))[1:]
    return Jg


def task_inertia(model, q) -> np.ndarray:
    """Λ = (J M⁻¹ Jᵀ)⁻¹, 6×6, translation first [kg; kg m²]."""
    J = geometric_jacobian(model, q)
    M = model.mass_matrix(np.asarray(q, float))
    return np.linalg.inv(J @ np.linalg.solve(M, J.T))


def directions(model, q=Q0) -> dict:
    """The lowest- and highest-inertia translational directions: the eigenvectors of Λ's
    translational block (unit, base frame; sign: largest component positive) and their
    eigenvalues [kg]; also cond(M) at q."""
    lam = task_inertia(model, q)[:3, :3]
    w, V = np.linalg.eigh(lam)
    out = {"cond_M": float(np.linalg.cond(model.mass_matrix(np.asarray(q, float))))}
    for name, i in (("low", 0), ("high", 2)):
        v = V[:, i] * np.sign(V[np.argmax(np.abs(V[:, i])), i])
        out[name] = v
        out[f"{name}_inertia"] = float(w[i])
    return out


def _rise_settle(t, y, band=SETTLE_BAND):
    def first(level):
        idx = np.nonzero(y >= level)[0]
        return t[idx[0]] if idx.size else np.nan

    rise = first(0.9) - first(0.1)
    outside = np.nonzero(np.abs(1.0 - y) > band)[0]
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == len(y) - 1:
        settle = np.nan  # not settled within the trial
    else:
        settle = float(t[outside[-1] + 1])
    return float(rise), settle


def _offset(log, hold=None) -> np.ndarray:
    """p_c − p per step [m]; minus the hold trial's (same world, controller, seed, no step or
    push) where given: what the step or push itself causes, without the sag of the model error
    (a plant heavier than the controller's model droops from t = 0 and the integral removes it
    over seconds; the responses are small, so they superpose)."""
    e = positions(log.x_c) - positions(log.x)
    if hold is not None:
        n = min(len(e), len(hold.t))
        e = e[:n] - (positions(hold.x_c) - positions(hold.x))[:n]
    return e


def step_metrics(log, u, step=STEP, Ts=None, hold=None) -> dict:
    """Metrics of a step trial: y(t) = 1 − u·e/step with e = p_c − p (net of the hold trial's,
    :func:`_offset`), the fraction of the step done towards the compliant pose (y(0) = 0).
    Rise time 10–90 % [s], overshoot [% of the step], settling time to ±2 % [s] (NaN: not
    settled within the trial), steady error |u·e| over the last 0.5 s [mm] (along the
    direction: the sag across it differs between the step and the hold trial where Coulomb
    friction holds the arm, so |e| would mix it in), ∫d of the trial
    (vec8 norm × s, the campaign's metric, hold error included)."""
    t = np.asarray(log.t, float)
    Ts = float(t[1] - t[0]) if Ts is None else Ts
    e = _offset(log, hold)
    t = t[: len(e)]
    y = 1.0 - e @ np.asarray(u, float) / step
    rise, settle = _rise_settle(t, y)
    last = t >= t[-1] - STEADY_WINDOW
    return {
        "rise_s": rise,
        "overshoot_pct": float(max(0.0, y.max() - 1.0) * 100.0),
        "settle_s": settle,
        "steady_err_mm": float(np.mean(np.abs(e[last] @ np.asarray(u, float))) * 1e3),
        "int_d": float(np.sum(log.d) * Ts),
        "y": y,
    }


def push_metrics(log, push_time=PUSH_TIME, Ts=None, hold=None) -> dict:
    """Metrics of a push trial: the peak |e| after the push starts [mm] (e = p_c − p net of
    the hold trial's) and ∫d of the trial."""
    t = np.asarray(log.t, float)
    Ts = float(t[1] - t[0]) if Ts is None else Ts
    dev = np.linalg.norm(_offset(log, hold), axis=1) * 1e3
    on = t[: len(dev)] >= push_time
    return {"peak_dev_mm": float(dev[on].max()) if on.any() else np.nan, "int_d": float(np.sum(log.d) * Ts), "dev_mm": dev}


def step_target(u, step=STEP, q0=Q0) -> np.ndarray:
    """x_d (vec8): the start pose fkm(q0) moved by ``step`` m along ``u``, orientation kept."""
    import dqadmittance as dqa

    x0v = np.asarray(dqa.robot("lwr4").fkm(np.asarray(q0, float)).vec8(), float)
    p_d = positions(x0v) + step * np.asarray(u, float)
    P = x0v[:4]
    return np.concatenate([P, 0.5 * _qmul(np.concatenate([[0.0], p_d]), P)])


def _spec(world, controller, task, u=None, *, step=STEP, push=PUSH, duration=None, testbed=None):
    import dqadmittance as dqa

    from ..tasks.wrench_profile import WrenchProfile

    cfg = world_testbed(world) if testbed is None else testbed
    q0 = np.asarray(Q0)
    if task == "step":
        return dqa.TrialSpec(controller=controller, q0=q0, x_d=step_target(u, step, q0), initial_condition="xd", testbed=cfg,
                             duration=duration or STEP_DURATION)
    if task == "push":
        return dqa.TrialSpec(controller=controller, q0=q0, testbed=cfg, duration=duration or PUSH_DURATION,
                             push=[WrenchProfile(kind="step", t=PUSH_TIME, f=tuple(push * np.asarray(u, float)))])
    if task == "hold":
        return dqa.TrialSpec(controller=controller, q0=q0, testbed=cfg, duration=duration or max(STEP_DURATION, PUSH_DURATION))
    raise ValueError(f"task must be 'step', 'push' or 'hold', got {task!r}")


def hold_trial(world: str, controller: str, *, plant="mujoco", duration=None):
    """The baseline: hold x(0) with no step and no push (the same seed as the others)."""
    import dqadmittance as dqa

    return dqa.run_trial(_spec(world, controller, "hold", duration=duration), plant=plant, on_divergence="return")


def run_one(world: str, controller: str, direction: str, task: str, *, step=STEP, push=PUSH, plant="mujoco",
            duration=None, keep_series=False, dirs=None, hold=None) -> dict:
    """One trial of the experiment and its metrics (a row). ``task``: ``"step"`` | ``"push"``;
    ``hold``: the hold trial's log (run here when not given)."""
    import dqadmittance as dqa

    dirs = directions(plant_model(world)) if dirs is None else dirs
    u = np.asarray(dirs[direction], float)
    spec = _spec(world, controller, task, u, step=step, push=push, duration=duration)
    if hold is None:
        hold = hold_trial(world, controller, plant=plant, duration=spec.duration)
    log = dqa.run_trial(spec, plant=plant, on_divergence="return")
    status = log.meta.get("status", "ok")
    hold_status = hold.meta.get("status", "ok")
    row = {"world": world, "direction": direction, "task": task, "controller": controller, "status": status,
           "hold_status": hold_status, "inertia_kg": dirs[f"{direction}_inertia"], "steps": len(log.t),
           "hold_err_mm": float(np.linalg.norm(_offset(hold)[-1]) * 1e3) if hold_status == "ok" else np.nan}
    m = step_metrics(log, u, step, hold=hold) if task == "step" else push_metrics(log, hold=hold)
    if status != "ok" or hold_status != "ok":
        if status == "ok":
            row["status"] = f"hold {hold_status}"
        m = {k: (np.nan if not isinstance(v, np.ndarray) else v) for k, v in m.items()}
    series = {k: m.pop(k) for k in ("y", "dev_mm") if k in m}
    row.update(m)
    if keep_series:
        row["t"] = np.asarray(log.t, float)
        row.update(series)
    return row


def run_directions(worlds=WORLDS, controllers=CONTROLLERS, tasks=("step", "push"), *, keep_series=False) -> list[dict]:
    """Every world × direction × task × controller (32 trials and 8 hold trials by default)."""
    rows = []
    for world in worlds:
        dirs = directions(plant_model(world))
        holds = {c: hold_trial(world, c) for c in controllers}
        for direction in ("low", "high"):
            for task in tasks:
                for c in controllers:
                    rows.append(run_one(world, c, direction, task, keep_series=keep_series, dirs=dirs, hold=holds[c]))
    return rows


def main(argv=None) -> int:
    """``python -m dqadmittance.experiments.directions OUT``: the table (csv, md) and the figure."""
    import pandas as pd

    from ..analysis.directions import directions_figure, directions_table

    out = Path((argv or sys.argv[1:])[0])
    out.mkdir(parents=True, exist_ok=True)
    rows = run_directions(keep_series=True)
    df = pd.DataFrame([{k: v for k, v in r.items() if not isinstance(v, np.ndarray)} for r in rows])
    df.to_csv(out / "directions.csv", index=False)
    info = []
    for world in WORLDS:
        d = directions(plant_model(world))
        info.append({"world": world, "cond_M": d["cond_M"], "low": np.round(d["low"], 4).tolist(), "low_inertia_kg": d["low_inertia"],
                     "high": np.round(d["high"], 4).tolist(), "high_inertia_kg": d["high_inertia"]})
    pd.DataFrame(info).to_csv(out / "worlds.csv", index=False)
    (out / "directions.md").write_text(directions_table(df) + "\n")
    directions_figure(rows, out / "directions.png")
    print((out / "directions.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
