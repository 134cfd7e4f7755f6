"""Exception types of dqadmittance.

Every error raised at the public boundary is a :class:`DQAdmittanceError`; the message says
what was wrong and what is allowed, and the exception carries its evidence as attributes.
"""

from __future__ import annotations

from typing import Any


class DQAdmittanceError(Exception):
    """Base class of every exception raised by dqadmittance."""


class InvalidInputError(DQAdmittanceError, ValueError):
    """An argument has the wrong shape, type, sign or is not finite."""


class UnknownNameError(DQAdmittanceError, KeyError):
    """A name (robot, controller, preset) is not registered; the message lists the known ones."""

    def __init__(self, kind: str, name: str, known: list[str] | tuple[str, ...]):
        self.kind = kind
        self.name = name
        self.known = tuple(sorted(known))
        super().__init__(f"unknown {kind} {name!r}; known: {', '.join(self.known)}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.args[0]


class ConfigError(DQAdmittanceError, ValueError):
    """A configuration key is unknown, of the wrong type or out of range."""


class NonFiniteError(DQAdmittanceError, FloatingPointError):
    """A controller input or output is NaN or infinite.

    Attributes:
        step: control step index at which it happened (``None`` outside a loop).
        what: name of the offending quantity.
        values: the offending values.
    """

    def __init__(self, what: str, values: Any, step: int | None = None):
        self.what = what
        self.values = values
        self.step = step
        where = "" if step is None else f" at step {step}"
        super().__init__(f"non-finite {what}{where}: {values!r}")


class DivergenceError(DQAdmittanceError, RuntimeError):
    """The simulation diverged (non-finite state or speed beyond the bound); the trial stopped.

    Attributes:
        reason: why the trial was stopped.
        step: control step index.
        log: the partial trial log up to the stop (may be ``None``).
    """

    def __init__(self, reason: str, step: int, log: Any = None):
        self.reason = reason
        self.step = step
        self.log = log
        super().__init__(f"simulation stopped at step {step}: {reason}")


class SensorFaultError(DQAdmittanceError, RuntimeError):
    """A sensor reading stayed implausible beyond the hold-last-good limit; the trial stopped
    (status ``"sensor_fault"``: a sensor failure, not a controller failure).

    Attributes:
        reason: what was implausible (sensor, channel, value, why).
        step: control step of the reading (not logged: the log has ``step`` rows).
        sensor: ``"encoder"`` or ``"ft"``; channel: joint / F/T channel index (0-based);
        value: the implausible reading; log: the partial trial log (may be ``None``).
    """

    def __init__(self, reason: str, step: int, sensor: str, channel: int, value: float, log: Any = None):
        self.reason, self.step, self.sensor, self.channel, self.value, self.log = reason, step, sensor, channel, value, log
        super().__init__(f"sensor fault at step {step}: {reason}")


class SafetyStopError(DQAdmittanceError, RuntimeError):
    """The optional joint-speed reflex stopped the trial (status ``"safety_stop"``), as the
    real arm stops when a joint exceeds its speed limit.

    Attributes: reason, step, log (the partial trial log, may be ``None``).
    """

    def __init__(self, reason: str, step: int, log: Any = None):
        self.reason, self.step, self.log = reason, step, log
        super().__init__(f"safety stop at step {step}: {reason}")


class URDFError(InvalidInputError):
    """A URDF this library cannot use as a serial arm: unreadable, not one tree of links, a
    tree of moving joints, a joint other than revolute or fixed, a malformed or unphysical
    number (mass, inertia, origin, axis, limit), a moving body without mass, a missing limit,
    an unknown effector link or one before the last joint. The message names the joint or link,
    the element and attribute, what is wrong and what is allowed
    (:mod:`dqadmittance.robots.urdf_check`)."""


class URDFWarning(UserWarning):
    """A URDF value that is physically odd but valid, used as written (e.g. a link inertia far
    above a solid body's of the link's mass and size: :mod:`dqadmittance.robots.urdf_check`)."""


class CoreBuildError(DQAdmittanceError, ImportError):
    """The compiled core (``dqadmittance._core``) is missing or was built against other library
    versions than those loaded; the message says which and how to rebuild."""
