"""The inner motion loops behind one interface, created by name."""

from __future__ import annotations

from ..errors import UnknownNameError
from .base import Command, InnerController, pinv
from .tac import TAC
from .tidfl import TIDFL
from .tpid import TPID

CONTROLLERS: dict[str, type[InnerController]] = {"tidfl": TIDFL, "tpid": TPID, "tac": TAC}


def make_controller(name: str, **options) -> InnerController:
    """Create an inner loop by name: ``"tidfl" | "tpid" | "tac"``; options go to its constructor."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise UnknownNameError("controller", name, list(CONTROLLERS)) from None
    return cls(**options)


__all__ = ["CONTROLLERS", "Command", "InnerController", "TAC", "TIDFL", "TPID", "make_controller", "pinv"]
