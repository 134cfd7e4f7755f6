"""Robot parameter tables and the models built from them."""

from __future__ import annotations

import os

import numpy as np

from typing import TYPE_CHECKING

from ..errors import UnknownNameError
from .mjcf import MjcfExtras, build_mjcf
from .params import RobotParams, load_lwr4_params, load_panda_params
from .pinocchio_model import build_pinocchio_model

if TYPE_CHECKING:
    from ..model import RobotModel

ROBOTS = ("lwr4", "panda")


def lwr4(armature: float | np.ndarray = 0.0, link_scale: float | np.ndarray = 1.0, *, dynamics: str = "physical_equivalent") -> "RobotModel":
    """The KUKA LWR4+ model (dqrobotics DH kinematics with the flange, Pinocchio dynamics).

    Args:
        armature: reflected rotor inertia per joint [kg m²] (scalar or shape (7,)), added to
            M's diagonal in the Pinocchio model and in the MJCF. Default 0 (link side only).
        link_scale: factor on every link's mass and inertia (scalar or (7,)): a model with a
            relative parameter error. Default 1.
        dynamics: which inertial table, ``"physical_equivalent"`` (default) or ``"as_published"``.

    Returns:
        :class:`dqadmittance.model.RobotModel`.
    """
    from ..model import RobotModel

    from .params import _positive_vector

    params = load_lwr4_params(dynamics=dynamics)
    scale = _positive_vector(link_scale, params.n, "link_scale")
    if not np.all(scale == 1.0):
        params = params.scaled(scale)
    return RobotModel(params, armature=armature)


def panda(armature: float | np.ndarray = 0.0, link_scale: float | np.ndarray = 1.0) -> "RobotModel":
    """The Franka Emika Panda model (dqrobotics modified-DH kinematics with the flange at 0.107 m
    along z7, Pinocchio dynamics with the link parameters of Gaz et al., RA-L 2019).

    Args:
        armature: reflected rotor inertia per joint [kg m²] (scalar or shape (7,)), added to
            M's diagonal. Default 0 (link side only; none is published for the Panda).
        link_scale: factor on every link's mass and inertia (scalar or (7,)). Default 1.

    Returns:
        :class:`dqadmittance.model.RobotModel`.
    """
    from ..model import RobotModel

    from .params import _positive_vector

    params = load_panda_params()
    scale = _positive_vector(link_scale, params.n, "link_scale")
    if not np.all(scale == 1.0):
        params = params.scaled(scale)
    return RobotModel(params, armature=armature)


def from_urdf(path, effector: str, *, armature: float | np.ndarray = 0.0, limits=None) -> "RobotModel":
    """A serial arm from a URDF (Pinocchio dynamics and DQ kinematics, MuJoCo model from
    MuJoCo's URDF import). See :func:`dqadmittance.robots.urdf.from_urdf`."""
    from .urdf import from_urdf as _from_urdf

    return _from_urdf(path, effector, armature=armature, limits=limits)


#: the options ``robot("PATH.urdf", ...)`` takes (those of :func:`from_urdf`)
URDF_OPTIONS = ("effector", "armature", "limits")


def _urdf_effector_hint(path: str) -> str:
    """The links an effector may be (on the URDF's last revolute joint), or ``""`` if the file
    cannot be read as a serial arm (``from_urdf`` then names what is wrong)."""
    from ..errors import URDFError
    from .urdf import _Chain, read_urdf
    from .urdf_check import effector_links

    try:
        chain = _Chain(read_urdf(path))
    except URDFError:
        return ""
    links = effector_links(chain.tree, chain.chain)
    return f"; the links on its last joint {chain.chain[-1]!r}: {', '.join(map(repr, links))}" if links else ""


def robot(name: str | os.PathLike, **kwargs) -> "RobotModel":
    """Build a robot by name, or from a URDF file.

    Args:
        name: a built-in robot, ``"lwr4"`` (options ``armature``, ``link_scale``, ``dynamics``:
            :func:`lwr4`) or ``"panda"`` (``armature``, ``link_scale``: :func:`panda`); or the path
            of an existing URDF file, a name ending in ``".urdf"`` (any case), which goes to
            :func:`from_urdf` with the options ``effector`` (required: the URDF link that is the
            effector), ``armature`` and ``limits``: ``robot("arm.urdf", effector="tool0")`` is
            ``from_urdf("arm.urdf", "tool0")``.
        **kwargs: the options above; any other is refused.

    Raises:
        UnknownNameError: an unknown robot name (the message lists the known ones).
        InvalidInputError: an option the robot does not take, a URDF without ``effector=``
            (the message lists the links it may be), a ``".urdf"`` path that is no file.
        URDFError: what :func:`from_urdf` refuses.
    """
    from ..errors import InvalidInputError

    if isinstance(name, os.PathLike):
        name = os.fspath(name)
    if isinstance(name, str) and name.lower().endswith(".urdf"):
        bad = sorted(set(kwargs) - set(URDF_OPTIONS))
        if bad:
            raise InvalidInputError(
                f"unknown option(s) {', '.join(map(repr, bad))} for the URDF robot {name!r}; allowed: {', '.join(URDF_OPTIONS)}"
            )
        if not os.path.isfile(name):
            raise InvalidInputError(f"URDF file {name!r} does not exist (or is not a file); the built-in robots: {', '.join(ROBOTS)}")
        if "effector" not in kwargs:
            raise InvalidInputError(
                f"robot({name!r}) is a URDF: give its effector link, robot({name!r}, effector=\"LINK\")"
                + _urdf_effector_hint(name)
            )
        options = dict(kwargs)
        effector = options.pop("effector")
        return from_urdf(name, effector, **options)
    if not isinstance(name, str) or name not in ROBOTS:
        raise UnknownNameError("robot", str(name), [*ROBOTS, "PATH.urdf"])
    allowed = ("armature", "link_scale", "dynamics") if name == "lwr4" else ("armature", "link_scale")
    bad = sorted(set(kwargs) - set(allowed))
    if bad:
        raise InvalidInputError(f"unknown option(s) {', '.join(map(repr, bad))} for robot {name!r}; allowed: {', '.join(allowed)}")
    return lwr4(**kwargs) if name == "lwr4" else panda(**kwargs)


__all__ = ["ROBOTS", "RobotParams", "MjcfExtras", "build_mjcf", "build_pinocchio_model", "from_urdf", "load_lwr4_params", "load_panda_params", "lwr4", "panda", "robot", "URDF_OPTIONS"]
