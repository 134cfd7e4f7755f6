"""The compiled hot path.

The control laws run in the C++ core (:mod:`dqadmittance._core`, ``cpp/``): the admittance step
(``_core.Admittance``), the inner loops (``_core.InnerLoop7`` / ``InnerLoopX``: TIDFL, TPID, TAC)
and the fused control step of a trial (``_core.ClosedLoop7`` / ``ClosedLoopX``: outer loop →
inner loop → saturation → one log row, :func:`row_layout`); the torque saturation
(:mod:`.testbed`) and the testbed's sensor model, estimator and checks (``_core.testbed``) too. The readable NumPy implementations in
:mod:`dqadmittance.admittance` and :mod:`dqadmittance.controllers` stay the reference
(``backend="numpy"``); the core computes the same arithmetic and is tested equal to them to
round-off.

Nothing here is Numba any more: the core replaced every kernel.
"""

from __future__ import annotations

BACKENDS = ("compiled", "numpy")


def native():
    """The C++ core's Python module (``dqadmittance._core``, through :mod:`dqadmittance.core`,
    which checks its build against the loaded MuJoCo and Pinocchio). Imported on first use, so
    that importing the package loads no MuJoCo (``MUJOCO_GL`` may still be chosen)."""
    from ..core import _core

    return _core

#: the inner loops of the fused step (``_core.ClosedLoop*``): their ``kind``
KIND_TIDFL, KIND_TPID, KIND_TAC = 0, 1, 2
#: (``"tac_nodbar"``, TAC without D̄, is TAC's kind with its conditioning switched off)
KINDS = {"tidfl": KIND_TIDFL, "tpid": KIND_TPID, "tac": KIND_TAC, "tac_nodbar": KIND_TAC}

#: status codes of the fused step (``dqa::Status`` of the core): ``BAD_WRENCH`` (nothing
#: updated), ``BAD_INPUT`` (q or x not finite: nothing updated; or an inner-loop input not
#: finite: the inner loop's state untouched), ``BAD_TORQUE`` (a non-finite torque, or one whose
#: squared norm overflows: not logged, not applied)
OK, BAD_WRENCH, BAD_INPUT, BAD_TORQUE = 0, 1, 2, 3


def row_layout(n: int, kind: int) -> dict[str, tuple[int, int, bool]]:
    """``{field: (start, stop, is_bool)}`` of a log row of the fused step: ``q, dq, q_true,
    tau_cmd, tau_applied`` (n each), ``x, x_c`` (8 each), ``wrench_eff, wrench_c`` (6 each), then
    the controller's diagnostics: ``cond_M`` and for TAC ``cond_MD, a_hat (n), beta_min,
    beta_max, projected (n, 0/1), bounds_valid (0/1), md_indefinite (0/1)``
    (``cpp/include/dqadmittance/closed_loop.hpp``)."""
    sizes = [("q", n), ("dq", n), ("q_true", n), ("tau_cmd", n), ("tau_applied", n), ("x", 8), ("x_c", 8),
             ("wrench_eff", 6), ("wrench_c", 6), ("diag_cond_M", 1)]
    if kind == KIND_TAC:
        sizes += [("diag_cond_MD", 1), ("diag_a_hat", n), ("diag_beta_min", 1), ("diag_beta_max", 1),
                  ("diag_projected", n), ("diag_bounds_valid", 1), ("diag_md_indefinite", 1)]
    out, at = {}, 0
    for name, size in sizes:
        out[name] = (at, at + size, name in ("diag_projected", "diag_bounds_valid", "diag_md_indefinite"))
        at += size
    return out
