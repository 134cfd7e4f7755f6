"""What one trial is, independent of how it is simulated.

A :class:`TrialRequest` is the experiment layer's description of one trial (controller,
q(0), q_d, payload schedule, duration, noise seed and every parameter from the configuration).
It is JSON-able and picklable, so it travels to worker processes and into the results store.

The simulation is injected: a *trial function* ``trial_fn(request) -> log`` runs it, where
``log`` has ``.meta`` (dict with ``status`` ``"ok"``/``"diverged"`` and ``reason``) and
``.save(path)``.  It may instead raise :class:`~dqadmittance.errors.DivergenceError` (with the
partial log in ``err.log``).  :func:`simulate` is the real one (``dqadmittance.sim.trial``);
tests pass fakes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from .config import ExperimentConfig

# SeedSequence tags: one independent stream per purpose, all from the root seed
SEED_TAG_WRENCH_NOISE = 0
SEED_TAG_CAMPAIGN_NOISE = 1
SEED_TAG_DRAWS = 2


def derived_seed(root: int, *path: int) -> int:
    """A 32-bit seed derived from ``root`` and an integer path (``numpy.random.SeedSequence``)."""
    return int(np.random.SeedSequence([int(root), *map(int, path)]).generate_state(1, dtype=np.uint32)[0])


@dataclass(frozen=True)
class Payload:
    """An object of ``mass`` [kg] on the effector between ``attach_time`` and ``remove_time`` [s]."""

    mass: float
    attach_time: float
    remove_time: float


@dataclass(frozen=True)
class TrialRequest:
    """One trial as the experiment layer sees it.

    Attributes:
        id: unique within its results store (file stem of the log).
        experiment: ``"wrench"`` or ``"campaign"``.
        controller: ``"tidfl" | "tpid" | "tac" | "tac_nodbar"`` (TAC without D̄, the ablation).
        q0: initial configuration [rad], (7,); x_c(0) = x(0) = fkm(q0).
        q_d: desired configuration [rad] (x_d = fkm(q_d)); ``None``: x_d = x(0) (wrench).
        duration: trial length [s].
        seed: noise seed of the plant (the same for every controller on the same pair).
        pair: global pair index (campaign) or ``None``; start: index of q0 in the campaign.
        payload: payload schedule or ``None``.
        Ts, plant, preset: the testbed (``sim`` section).
        robot, robot_effector: the arm (``robot``, ``robot_effector``; ``None`` for a built-in
            robot), carried to ``TrialSpec.robot`` / ``robot_effector``.
        testbed: ``sim.testbed``, overrides of the preset's ``TestbedConfig`` fields (plain,
            JSON-able); the trial's testbed is ``get_preset(preset).replace(**testbed)``.
        admittance: ``{"M_d", "B_d", "K_d"}`` (each × I6).
        gains: the ``gains`` section; tac: the ``tac`` section (used by TAC; TAC without D̄ takes
            its ``alpha`` only).
        sensor_faults: the sensor faults the bench injects (``campaign.sensor_faults`` /
            ``wrench.sensor_faults``: ``SensorFault`` dicts, carried to ``TrialSpec.sensor_faults``);
            default none (the paper). Left out of :meth:`to_dict` when empty, so the requests of
            trials without a fault read as before.
    """

    id: str
    experiment: str
    controller: str
    q0: tuple[float, ...]
    q_d: tuple[float, ...] | None
    duration: float
    seed: int
    Ts: float
    plant: str
    preset: str
    admittance: dict[str, Any] = field(default_factory=dict)
    gains: dict[str, Any] = field(default_factory=dict)
    tac: dict[str, Any] = field(default_factory=dict)
    testbed: dict[str, Any] = field(default_factory=dict)
    payload: Payload | None = None
    pair: int | None = None
    start: int | None = None
    label: str | None = None
    robot: str = "lwr4"
    robot_effector: str | None = None
    sensor_faults: tuple[dict[str, Any], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        if self.sensor_faults:
            d["sensor_faults"] = [dict(f) for f in self.sensor_faults]
        else:
            del d["sensor_faults"]
        d["q0"] = list(self.q0)
        d["q_d"] = None if self.q_d is None else list(self.q_d)
        for k in ("gains", "tac", "testbed"):
            d[k] = {kk: (list(v) if isinstance(v, tuple) else v) for kk, v in d[k].items()}
        return d

    def controller_options(self) -> dict[str, Any]:
        """Keyword options for ``make_controller(self.controller, n=7, Ts=Ts, ...)`` (JSON-able).

        A joint gain ``gains.K_Pq | K_Dq | K_Iq = "auto"`` (the configuration's default for every
        robot but the LWR4+) becomes the gain designed for the trial's arm here
        (:func:`dqadmittance.inner_gains.resolve_auto`: the controller's model on the request's
        testbed, at its Ts and q0)."""
        g = self.gains
        joint = lambda v: list(v) if isinstance(v, (list, tuple)) else v  # noqa: E731
        opts: dict[str, Any] = {
            "K_Pq": joint(g["K_Pq"]),
            "K_Dq": joint(g["K_Dq"]),
            "K_Iq": joint(g["K_Iq"]),
            "integral_limit": list(g["integral_limit"]),
            "null_space_damping": g.get("null_space_damping", 0.0),
        }
        if g.get("pinv", "paper") != "paper":  # the paper's inverse adds no option (its specs stay as they were)
            opts.update(pinv=g["pinv"], dls_epsilon=g["dls_epsilon"], dls_lambda_max=g["dls_lambda_max"])
        t = self.tac
        if self.controller == "tac":
            opts.update(
                alpha=t["alpha"], L=t["L"], a_hat0=list(t["a_hat0"]), Lambda=list(t["Lambda"]), projection=t["projection"]
            )
            # the departures add an option only where they are on (the paper's specs stay as they were)
            if t.get("rate_limit", 0.0):
                opts["rate_limit"] = t["rate_limit"]
            if t.get("clip_to_region", False):
                opts["clip_to_region"] = True
        elif self.controller == "tac_nodbar":  # TAC without D̄: TAC's α, no adaptation
            opts["alpha"] = t["alpha"]
        if any(isinstance(opts[k], str) for k in ("K_Pq", "K_Dq", "K_Iq")):
            from ..inner_gains import resolve_auto

            testbed = self.preset
            if self.testbed:
                from ..sim.testbed import get_preset

                testbed = get_preset(self.preset).replace(**self.testbed)
            opts = resolve_auto(opts, controller=self.controller, robot=self.robot, effector=self.robot_effector,
                                Ts=self.Ts, q0=self.q0, testbed=testbed)
        return opts


def common_fields(cfg: ExperimentConfig) -> dict[str, Any]:
    """The request fields taken from the shared sections of the configuration."""
    d = cfg.to_dict()
    return {
        "Ts": cfg.sim.Ts,
        "plant": cfg.sim.plant,
        "preset": cfg.sim.preset,
        "testbed": d["sim"]["testbed"],
        "admittance": d["admittance"],
        "gains": d["gains"],
        "tac": d["tac"],
        "robot": cfg.robot,
        "robot_effector": cfg.robot_effector or None,
    }


class TrialFn(Protocol):
    """``trial_fn(request) -> log`` (``log.meta``, ``log.save(path)``); must be picklable
    (a module-level function) to run in worker processes."""

    def __call__(self, request: TrialRequest) -> Any: ...


def simulate(request: TrialRequest, progress: bool = False) -> Any:
    """The real trial function: run ``request`` with :func:`dqadmittance.sim.trial.run_trial`."""
    from .sim_adapter import run_request  # late import: the simulation layer is heavy

    return run_request(request, progress=progress)


TrialFunction = Callable[[TrialRequest], Any]

__all__ = [
    "Payload",
    "TrialFn",
    "TrialFunction",
    "TrialRequest",
    "common_fields",
    "derived_seed",
    "simulate",
]
