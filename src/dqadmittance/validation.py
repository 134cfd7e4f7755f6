"""Shared checks of scalar parameters at the public boundary (raise :class:`InvalidInputError`)."""

from __future__ import annotations

import math
from typing import Any

from .errors import InvalidInputError


def positive_number(value: Any, name: str, what: str = "number") -> float:
    """``value`` as a finite float > 0, else an error naming ``name`` (``what``: e.g. "time in s")."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a positive finite {what}, got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise InvalidInputError(f"{name} must be a positive finite {what}, got {value!r}")
    return v


def control_period(Ts: Any) -> float:
    """The control period Ts [s]: finite and > 0."""
    return positive_number(Ts, "Ts", "time in s")
