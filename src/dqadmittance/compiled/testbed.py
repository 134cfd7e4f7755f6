"""Compiled (Numba) torque saturation of :class:`~dqadmittance.sim.safety.Safety` (``filter``),
used by the fused trial step (:mod:`.loop`) too. The testbed's other per-step kernels (the
sensor model, the estimator, the state monitor, the sensor guard, the plant's motor limit) are
in the C++ core (``cpp/include/dqadmittance/{sensors,estimator,safety}.hpp``,
``dqadmittance._core.testbed``); this one moves there with the control step.
"""

from __future__ import annotations

import math

import numpy as np
from . import kernel


@kernel
def saturate(tau, tau_max, per_joint):
    """(τ clipped to ±τ_max (new array), any clipped, τ finite); ``per_joint`` counts the
    clipped joints in place. A non-finite τ is returned unclipped and counts nothing."""
    n = tau.shape[0]
    out = np.empty(n)
    finite = True
    for i in range(n):
        if not math.isfinite(tau[i]):
            finite = False
    if not finite:
        return tau.copy(), False, False
    any_clipped = False
    for i in range(n):
        v = tau[i]
        hi = tau_max[i]
        if v > hi:
            out[i] = hi
        elif v < -hi:
            out[i] = -hi
        else:
            out[i] = v
            continue
        any_clipped = True
    if any_clipped:
        for i in range(n):
            if out[i] != tau[i]:
                per_joint[i] += 1
    return out, any_clipped, True
