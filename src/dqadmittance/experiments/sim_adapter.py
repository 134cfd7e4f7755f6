"""Wiring of :class:`~dqadmittance.experiments.trials.TrialRequest` to the simulation layer
(:mod:`dqadmittance.sim.trial`): request → ``TrialSpec`` → ``run_trial``.

Kept apart so that the experiment layer (config, pairs, runner, store) imports and tests
without MuJoCo.
"""

from __future__ import annotations

from typing import Any

from .trials import TrialRequest


def to_trial_spec(request: TrialRequest):
    """The :class:`dqadmittance.sim.trial.TrialSpec` of ``request``.

    Both experiments start with x_c(0) = x(0) (``initial_condition="x0"``); the wrench
    experiment has no q_d, so x_d = x(0) as well (Section 5.2); the campaign's x_d is fkm(q_d).
    The testbed is the preset with the request's ``testbed`` overrides applied
    (``get_preset(preset).replace(**testbed)``; the preset name alone when there are none).
    The request's ``sensor_faults`` (the bench's injected faults) become the spec's.
    """
    from ..sim.testbed import Payload, get_preset
    from ..sim.trial import TrialSpec

    payload = None
    if request.payload is not None and request.payload.mass > 0:
        p = request.payload
        payload = Payload(mass=p.mass, t_on=p.attach_time, t_off=p.remove_time)
    a = request.admittance
    testbed = get_preset(request.preset).replace(**request.testbed) if request.testbed else request.preset
    return TrialSpec(
        controller=request.controller,
        controller_options=request.controller_options(),
        q0=request.q0,
        q_d=request.q_d,
        duration=request.duration,
        Ts=request.Ts,
        initial_condition="x0",
        payload=payload,
        testbed=testbed,
        M_d=a["M_d"],
        B_d=a["B_d"],
        K_d=a["K_d"],
        seed=request.seed,
        robot=request.robot,
        robot_effector=request.robot_effector,
        sensor_faults=tuple(dict(f) for f in request.sensor_faults),
    )


def run_request(request: TrialRequest, progress: bool = False) -> Any:
    """Run ``request`` on its plant; a diverging trial raises DivergenceError with ``.log``."""
    from ..sim.trial import run_trial

    return run_trial(to_trial_spec(request), plant=request.plant, progress=progress)


__all__ = ["run_request", "to_trial_spec"]
