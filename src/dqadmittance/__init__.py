"""dqadmittance: task-space admittance control on the dual-quaternion logarithm (outer loop) over
the torque loops TIDFL, TPID and TAC (adaptive conditioning of the joint-space inertia matrix),
on a simulated KUKA LWR4+.

The public API, importable from the top level::

    import dqadmittance as dqa

    robot = dqa.robot("lwr4", armature=0.1)            # RobotModel: fkm, terms (x, J, M, C, g)
    plant = dqa.IdealPlant(robot, Ts=0.005)            # the control period lives in the plant
    outer = dqa.Admittance(K_d=dict(rotation=100.0, translation=100.0), Ts=plant.Ts)
    inner = dqa.make_controller("tac", Ts=plant.Ts)    # "tidfl" | "tpid" | "tac"
    loop = dqa.ControlLoop(plant, outer, inner)         # refuses parts with another Ts

A serial arm of revolute joints from your own URDF, a :class:`RobotModel` like the LWR4+'s
(Pinocchio dynamics, DQ kinematics, a MuJoCo model for the testbed)::

    arm = dqa.robot("arm.urdf", effector="tool0")       # effector: the URDF link of the tool frame
    arm = dqa.from_urdf("arm.urdf", "tool0", armature=0.1)  # the same, directly (and the options)

(:func:`dqadmittance.robots.urdf.from_urdf`, ``docs/URDF.md``; ``dqadmittance.robots.urdf.lwr4_urdf()``
returns the LWR4+ as URDF text, effector link ``"flange"``, to try it on.)

One trial on the MuJoCo testbed, with the log of every step: ``dqa.run_trial(dqa.TrialSpec(...))``
→ :class:`TrialLog`.

Layers (``docs/INTERFACES.md``): :mod:`dqadmittance.robots` / :mod:`dqadmittance.model` (the
robot), :mod:`dqadmittance.admittance` (outer loop), :mod:`dqadmittance.controllers` (inner
loops), :mod:`dqadmittance.sim` (plants, testbed, trial), :mod:`dqadmittance.experiments`
(configuration, campaigns, results store), :mod:`dqadmittance.analysis` (statistics, report).

Conventions: SI units; ``vec8`` order ``[w x y z | w' x' y' z']``; wrenches ``[f; m]`` (force
first), but the admittance's 6 coordinates are ``[rotation; translation]``
(:data:`dqadmittance.admittance.AXES`).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from . import dq
from .errors import (
    ConfigError,
    DivergenceError,
    DQAdmittanceError,
    InvalidInputError,
    NonFiniteError,
    UnknownNameError,
)
from .model import ModelTerms, RobotModel
from .robots import from_urdf, lwr4, robot

__version__ = "0.1.0"

# heavier parts load on first use (importing dqadmittance stays cheap and loads no MuJoCo)
_LAZY = {
    "Admittance": "dqadmittance.admittance",
    "CompliantReference": "dqadmittance.admittance",
    "make_controller": "dqadmittance.controllers",
    "InnerController": "dqadmittance.controllers",
    "Command": "dqadmittance.controllers",
    "ControlLoop": "dqadmittance.loop",
    "LoopStep": "dqadmittance.loop",
    "pose_distance": "dqadmittance.loop",
    "IdealPlant": "dqadmittance.sim.ideal",
    "MujocoPlant": "dqadmittance.sim.mujoco_plant",
    "Measurement": "dqadmittance.sim.plant",
    "Plant": "dqadmittance.sim.plant",
    "Payload": "dqadmittance.sim.testbed",
    "TestbedConfig": "dqadmittance.sim.testbed",
    "TrialSpec": "dqadmittance.sim.trial",
    "TrialLog": "dqadmittance.sim.trial",
    "run_trial": "dqadmittance.sim.trial",
    "make_plant": "dqadmittance.sim.trial",
    "load_config": "dqadmittance.experiments.config",
}

if TYPE_CHECKING:  # for type checkers and IDEs (py.typed): the same names, imported eagerly
    from .admittance import Admittance, CompliantReference
    from .controllers import Command, InnerController, make_controller
    from .experiments.config import load_config
    from .loop import ControlLoop, LoopStep, pose_distance
    from .sim.ideal import IdealPlant
    from .sim.mujoco_plant import MujocoPlant
    from .sim.plant import Measurement, Plant
    from .sim.testbed import Payload, TestbedConfig
    from .sim.trial import TrialLog, TrialSpec, make_plant, run_trial


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'dqadmittance' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    # the robot
    "robot",
    "lwr4",
    "from_urdf",
    "RobotModel",
    "ModelTerms",
    # the two loops and a loop to step them
    "Admittance",
    "CompliantReference",
    "make_controller",
    "InnerController",
    "Command",
    "ControlLoop",
    "LoopStep",
    "pose_distance",
    # plants and trials
    "Plant",
    "Measurement",
    "IdealPlant",
    "MujocoPlant",
    "make_plant",
    "Payload",
    "TestbedConfig",
    "TrialSpec",
    "run_trial",
    "TrialLog",
    "load_config",
    # errors
    "DQAdmittanceError",
    "ConfigError",
    "InvalidInputError",
    "NonFiniteError",
    "DivergenceError",
    "UnknownNameError",
    "dq",
    "__version__",
]
