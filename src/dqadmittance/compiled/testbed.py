"""The torque saturation of :class:`~dqadmittance.sim.safety.Safety` (``filter``): the C++ core's
``dqa::saturate``, the one the fused trial step uses too (``cpp/include/dqadmittance/closed_loop.hpp``).
The testbed's other per-step kernels (the sensor model, the estimator, the state monitor, the
sensor guard, the plant's motor limit) are in the C++ core as well
(``cpp/include/dqadmittance/{sensors,estimator,safety}.hpp``, ``dqadmittance._core.testbed``).
"""

from __future__ import annotations

from . import native


def saturate(tau, tau_max, per_joint):
    """(τ clipped to ±τ_max (new array), any clipped, τ finite); ``per_joint`` (int64) counts
    the clipped joints in place. A non-finite τ is returned unclipped and counts nothing."""
    return native().saturate(tau, tau_max, per_joint)
