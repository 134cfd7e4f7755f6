"""The inner motion loops behind one interface, created by name."""

from __future__ import annotations

import functools
import inspect

from ..errors import InvalidInputError, UnknownNameError
from .base import Command, InnerController, pinv
from .tac import TAC, TACNoDbar
from .tidfl import TIDFL
from .tpid import TPID

#: the paper's three inner loops and the ablation ``"tac_nodbar"`` (TAC without D̄, not in the paper)
CONTROLLERS: dict[str, type[InnerController]] = {"tidfl": TIDFL, "tpid": TPID, "tac": TAC, "tac_nodbar": TACNoDbar}


def controller_options(name: str) -> tuple[str, ...]:
    """The keyword options the controller ``name`` accepts (its constructor's and, through
    ``**kwargs``, those of its bases), sorted."""
    return _options_of(_controller_class(name))


@functools.lru_cache(maxsize=None)
def _options_of(cls: type) -> tuple[str, ...]:
    names: set[str] = set()
    for klass in cls.__mro__:
        if "__init__" not in vars(klass):
            continue
        params = inspect.signature(klass.__init__).parameters.values()
        names |= {p.name for p in params if p.name != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    # a subclass may withhold options of its base (TACNoDbar: TAC's adaptation options)
    return tuple(sorted(names - set(getattr(cls, "excluded_options", ()))))


def _controller_class(name) -> type[InnerController]:
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise UnknownNameError("controller", name if isinstance(name, str) else repr(name), list(CONTROLLERS))
    return CONTROLLERS[name]


def check_controller_options(name: str, options) -> None:
    """Refuse an option that the controller ``name`` does not have (e.g. TAC's ``alpha`` given
    to TIDFL), listing the allowed ones."""
    allowed = controller_options(name)
    bad = sorted(str(k) for k in options if k not in allowed)
    if bad:
        raise InvalidInputError(
            f"unknown option(s) {', '.join(map(repr, bad))} for controller {name!r}; allowed: {', '.join(allowed)}"
        )


def make_controller(name: str, **options) -> InnerController:
    """Create an inner loop by name: ``"tidfl" | "tpid" | "tac" | "tac_nodbar"`` (the last: TAC
    without D̄, the ablation; not in the paper); options go to its constructor
    (an option it does not have raises :class:`InvalidInputError` listing the allowed ones)."""
    cls = _controller_class(name)
    check_controller_options(name, options)
    return cls(**options)


__all__ = ["CONTROLLERS", "Command", "InnerController", "TAC", "TACNoDbar", "TIDFL", "TPID", "check_controller_options", "controller_options", "make_controller", "pinv"]
