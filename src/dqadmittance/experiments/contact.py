"""Contact experiment (not in the paper): the effector presses against a stiff surface.

The paper motivates the admittance by large interaction forces against rigid environments but
tests only free motion and a payload; this experiment tests the contact. For each inner loop
(``contact.controllers``) and each surface stiffness K (``contact.stiffnesses``, damping
``contact.damping``), the arm starts at ``contact.q0`` with the tool tip ``contact.approach``
in front of a fixed surface whose face is normal to the tool axis (:class:`~dqadmittance.sim.
contact.Surface`); the desired pose x_d is x(0) moved along the tool axis by ``approach +
depth``: ``depth`` beyond the surface. x_c(0) = x(0).

Predicted steady force. The admittance's translational stiffness in the DQ-log coordinates is
K_d on ``t = p/2`` against ``Γ_t = 2 f`` (:mod:`dqadmittance.admittance`; ``K_d t = −2 f``), so
a force f displaces x_c from x_d by ``p = 4 f / K_d``: ``K_t = K_d / 4`` [N/m] (25 N/m for the
paper's K_d = 100). With the effector on x_c (the inner loop's job), the admittance spring and
the surface are in series::

    F_ss = depth / (1/K_t + 1/K)      (4.88 N at K = 1e3, 4.99 N at 1e4, 5.00 N at 1e5, depth 0.2 m)

Per trial (:func:`dqadmittance.analysis.contact.contact_metrics` on MuJoCo's own normal
contact force at every control step): peak and steady force (mean over the last
``steady_window``), overshoot, bounces (contact-off intervals after the first touch, a loss of
contact at the end included), settling time (within ±``settle_band`` of the steady force for
good) and the status (``ok``/``diverged``/... as in the other experiments: a failure is a result).

Seeds: every controller gets the same plant-noise seed for the same stiffness (common random
numbers), ``SeedSequence([seed, 30, i])`` for stiffness index i.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import ConfigError, DivergenceError, InvalidInputError
from .campaign import RunSummary, run_trials
from .config import ExperimentConfig, check_no_task
from .executors import Executor
from .store import ResultsStore
from .trials import Payload, TrialRequest, common_fields, derived_seed  # noqa: F401 - Payload: the inherited annotation (API docs)

CONTACT_SECTIONS = ("seed", "sim", "admittance", "gains", "tac", "contact")
"""The configuration sections the contact experiment's results depend on."""

#: SeedSequence tag of the contact experiment's noise streams (apart from trials.SEED_TAG_*)
SEED_TAG_CONTACT_NOISE = 30


def translational_stiffness(K_d: Any) -> float:
    """The admittance's translational stiffness along a tool axis [N/m]: ``K_d / 4`` (module
    docstring); for per-axis gains, the translational block's mean (the axes differ only if
    K_d does)."""
    arr = np.asarray(K_d, dtype=float)
    if arr.ndim == 0:
        return float(arr) / 4.0
    return float(np.mean(arr[3:6])) / 4.0


def predicted_force(K_d: Any, stiffness: float, depth: float) -> float:
    """``depth / (1/K_t + 1/K)`` [N]: the admittance spring K_t and the surface K in series."""
    k_t = translational_stiffness(K_d)
    return float(depth / (1.0 / k_t + 1.0 / stiffness))


def _stiffness_tag(k: float) -> str:
    return f"k{k:.10g}".replace("+", "")


@dataclass(frozen=True)
class ContactRequest(TrialRequest):
    """A :class:`TrialRequest` with the surface: ``contact`` holds ``stiffness``, ``damping``,
    ``friction``, ``impedance``, ``approach``, ``depth``, ``settle_band``, ``steady_window``,
    ``contact_threshold`` (plain, JSON-able)."""

    contact: dict[str, Any] = field(default_factory=dict)


def contact_requests(cfg: ExperimentConfig) -> list[ContactRequest]:
    """Stiffness-major (every controller at the first stiffness, then the next): ids
    ``contact-<controller>-k<stiffness>``."""
    c = cfg.contact
    common = common_fields(cfg)
    out = []
    for i, k in enumerate(c.stiffnesses):
        seed = derived_seed(cfg.seed, SEED_TAG_CONTACT_NOISE, i)
        params = {
            "stiffness": float(k), "damping": c.damping, "friction": c.friction, "impedance": c.impedance,
            "approach": c.approach, "depth": c.depth, "settle_band": c.settle_band, "steady_window": c.steady_window,
            "contact_threshold": c.contact_threshold,
        }
        for ctrl in c.controllers:
            out.append(ContactRequest(
                id=f"contact-{ctrl}-{_stiffness_tag(k)}", experiment="contact", controller=ctrl, q0=tuple(c.q0), q_d=None,
                duration=c.duration, seed=seed, label=_stiffness_tag(k), start=i, contact=params, **common,
            ))
    return out


def surface_for(q0, testbed, contact: dict[str, Any], model: Any = None):
    """The :class:`Surface` of a trial and the desired pose: ``(surface, x_d vec8, axis)``.

    The flange pose at q0 is the arm's forward kinematics (the controller's and the plant's
    kinematics are the same table); the tool tip (front of the contact sphere) is at
    ``tool_height + 2 r`` along the flange z axis; the surface's face is ``approach`` beyond it,
    normal to that axis; x_d is x(0) moved ``approach + depth`` along it.  ``model``: the arm's
    :class:`~dqadmittance.model.RobotModel` (default the LWR4+)."""
    from dqrobotics import DQ, E_, rotation, translation, vec4, vec8

    from ..sim.contact import Surface
    from ..sim.testbed import lwr4_model

    x0 = (lwr4_model() if model is None else model).fkm(np.asarray(q0, dtype=float))
    p = np.asarray(vec4(translation(x0)))[1:]
    w, a, b, c = np.asarray(vec4(rotation(x0)))
    z = np.array([2 * (a * c + w * b), 2 * (b * c - w * a), 1 - 2 * (a * a + b * b)])  # R e_z
    z = z / np.linalg.norm(z)
    tip_radius = float(contact.get("tip_radius", 0.01))
    tip = p + z * (testbed.tool_height + 2.0 * tip_radius)
    surface = Surface(
        point=tip + contact["approach"] * z, normal=-z, stiffness=contact["stiffness"], damping=contact["damping"],
        friction=contact["friction"], impedance=contact["impedance"], tip_radius=tip_radius,
    )
    shift = (contact["approach"] + contact["depth"]) * z
    x_d = (1 + E_ * 0.5 * DQ([0.0, *shift])) * x0
    return surface, tuple(float(v) for v in vec8(x_d)), z


def contact_trial(request: ContactRequest, progress: bool = False) -> Any:
    """The contact experiment's trial function: ``run_trial`` on a :class:`MujocoPlant` with
    the request's surface; the log gains ``contact_force`` [N] (MuJoCo's normal contact force at
    each control instant t_k), ``penetration`` [m] and ``contact_count``, and ``meta["contact"]``
    (the surface, the solver's ``Â``, the added mass, the predicted steady force). A diverging
    trial raises DivergenceError with that log."""
    from ..sim.mujoco_plant import MujocoPlant
    from ..sim.trial import TrialLog, run_trial
    from .sim_adapter import to_trial_spec

    if request.plant != "mujoco":
        raise ConfigError(f"the contact experiment needs sim.plant = 'mujoco' (a surface to touch), got {request.plant!r}")
    spec = to_trial_spec(request)
    from ..sim import robot_choice

    surface, x_d, axis = surface_for(request.q0, spec.testbed_config, request.contact,
                                     robot_choice.robot_model(spec.robot, spec.robot_effector))
    spec = spec.replace(x_d=x_d)
    if spec.robot_effector is None:  # a built-in arm: the plant builds it from its table
        arm = spec.robot
    else:  # a URDF arm: its model with the plant's rotor inertia (as sim.trial.make_plant)
        cfg = spec.testbed_config
        arm = robot_choice.robot_model(spec.robot, spec.robot_effector,
                                       armature=cfg.plant_armature(robot_choice.rotor_inertia(spec.robot, spec.robot_effector)))
    plant = MujocoPlant(spec.testbed_config, Ts=spec.Ts, seed=spec.seed, surface=surface, robot=arm)
    rows: list[np.ndarray] = []

    def record(k: int, the_plant) -> None:
        rows.append(the_plant.last_contact.copy())  # read by measure() at t_k: row k

    def finish(log):
        n = len(log)
        c = np.array(rows[:n]).reshape(-1, 3) if rows else np.zeros((0, 3))
        if len(c) < n:  # a stop before the hook ran for row k: the plant's last reading
            c = np.vstack([c, np.tile(plant.last_contact, (n - len(c), 1))])
        arrays = dict(log.arrays)
        arrays.update(contact_force=c[:, 0].copy(), penetration=c[:, 1].copy(), contact_count=c[:, 2].copy())
        meta = dict(log.meta)
        K_d = spec.K_d
        meta["contact"] = {
            **request.contact,
            "surface": surface.to_dict(),
            "axis": [float(v) for v in axis],
            "diag_approx": plant.contact_diag_approx,
            "added_mass": surface.added_mass(plant.contact_diag_approx),
            "solref": list(surface.solref(plant.contact_diag_approx)),
            "K_trans": translational_stiffness(K_d),
            "predicted_force": predicted_force(K_d, surface.stiffness, request.contact["depth"]),
        }
        if "outcome" in meta and n:  # the contact's own limits beside the trial's (sim.outcome)
            from ..analysis.contact import contact_metrics
            from ..sim.outcome import judge_contact

            try:
                m = contact_metrics(log.t, arrays["contact_force"], band=request.contact["settle_band"],
                                    steady_window=request.contact["steady_window"], threshold=request.contact["contact_threshold"])
            except InvalidInputError:  # a diverged log's non-finite samples: the stop is the outcome
                m = None
            if m is not None:
                meta.update(judge_contact(meta, m, spec.testbed_config, meta.get("status", "ok")))
        return TrialLog(arrays, meta)

    try:
        log = run_trial(spec, plant=plant, progress=progress, on_step=record)
    except DivergenceError as err:
        log = finish(err.log) if err.log is not None else None
        raise DivergenceError(err.reason, err.step, log) from None
    return finish(log)


def contact_metrics_of_log(log: Any) -> dict[str, float]:
    """The metrics function of the contact experiment (computed in the worker)."""
    from ..analysis.contact import contact_metrics

    c = log.meta["contact"]
    out = contact_metrics(
        log.t, log.contact_force, band=c["settle_band"], steady_window=c["steady_window"], threshold=c["contact_threshold"],
    )
    out["stiffness"] = float(c["stiffness"])
    out["damping"] = float(c["damping"])
    out["predicted_force"] = float(c["predicted_force"])
    steady = out["steady_force"]
    out["steady_error"] = (steady - c["predicted_force"]) / c["predicted_force"] if np.isfinite(steady) else float("nan")
    pen = np.asarray(log.penetration, dtype=float)
    out["peak_penetration"] = float(pen.max()) if len(pen) else float("nan")
    # the F/T reading along the tool axis: the environment pushes back, −z in the sensor frame
    out["ft_peak_force"] = float(np.max(-np.asarray(log.wrench_eff)[:, 2])) if len(log) else float("nan")
    return out


def open_contact_store(cfg: ExperimentConfig, out: str | Path) -> ResultsStore:
    """Create or reopen the contact experiment's results directory, holding its lock; a
    non-default ``[task]`` is refused (ConfigError)."""
    check_no_task(cfg, "the contact experiment")
    requests = contact_requests(cfg)
    return ResultsStore.open(
        out,
        experiment="contact",
        config=cfg.to_dict(),
        config_key=cfg.section(*CONTACT_SECTIONS),
        trial_ids=[r.id for r in requests],
        seeds={"root": cfg.seed, "noise": {r.label: r.seed for r in requests}},
        config_toml=cfg.to_toml(),
        extra={"stiffnesses": list(cfg.contact.stiffnesses)},
    )


def check_plant_for_contact(cfg: ExperimentConfig) -> None:
    if cfg.sim.plant != "mujoco":
        raise ConfigError(
            f"sim.plant = {cfg.sim.plant!r} has no surface to touch; the contact experiment needs sim.plant = 'mujoco'"
        )


def run_contact(
    cfg: ExperimentConfig,
    out: str | Path,
    *,
    trial_fn: Callable[[TrialRequest], Any] = contact_trial,
    executor: Executor | None = None,
    metrics_fn: Callable[[Any], dict] | None = contact_metrics_of_log,
    progress: bool = True,
) -> tuple[ResultsStore, RunSummary]:
    """Run (or resume) the contact experiment into ``out`` (locked while it runs)."""
    check_plant_for_contact(cfg)
    with open_contact_store(cfg, out) as store:
        summary = run_trials(contact_requests(cfg), store, trial_fn, executor=executor, metrics_fn=metrics_fn,
                             progress=progress, desc="contact")
    return store, summary


__all__ = [
    "CONTACT_SECTIONS",
    "ContactRequest",
    "check_plant_for_contact",
    "contact_metrics_of_log",
    "contact_requests",
    "contact_trial",
    "open_contact_store",
    "predicted_force",
    "run_contact",
    "surface_for",
    "translational_stiffness",
]
