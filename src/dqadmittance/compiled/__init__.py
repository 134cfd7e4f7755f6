"""The compiled hot path.

The control laws run in the C++ core (:mod:`dqadmittance._core`, ``cpp/``): the admittance step
(``_core.Admittance``), the inner loops (``_core.InnerLoop7`` / ``InnerLoopX``: TIDFL, TPID, TAC)
and the fused control step of a trial (``_core.ClosedLoop7`` / ``ClosedLoopX``: outer loop →
inner loop → saturation → one log row, :func:`row_layout`); the torque saturation
(:mod:`.testbed`) and the testbed's sensor model, estimator and checks (``_core.testbed``) too. The readable NumPy implementations in
:mod:`dqadmittance.admittance` and :mod:`dqadmittance.controllers` stay the reference
(``backend="numpy"``); the core computes the same arithmetic and is tested equal to them to
round-off.

What is still Numba here (:func:`kernel`): :func:`.linalg.symmetrize_upper` of the model and the
kernels of :mod:`dqadmittance.robots.dq_pinocchio`, until the core computes the model terms.
Numba kernels are compiled on first use and cached on disk (:data:`CACHE_DIR`), keyed by a
hash of their sources and of Numba's version (Numba's own cache only notices changes to the file
of the function it caches); stale directories are removed. ``NUMBA_CACHE_DIR``, if set, is
respected instead.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numba

BACKENDS = ("compiled", "numpy")


def native():
    """The C++ core's Python module (``dqadmittance._core``, through :mod:`dqadmittance.core`,
    which checks its build against the loaded MuJoCo and Pinocchio). Imported on first use, so
    that importing the package loads no MuJoCo (``MUJOCO_GL`` may still be chosen)."""
    from ..core import _core

    return _core

#: the inner loops of the fused step (``_core.ClosedLoop*``): their ``kind``
KIND_TIDFL, KIND_TPID, KIND_TAC = 0, 1, 2
KINDS = {"tidfl": KIND_TIDFL, "tpid": KIND_TPID, "tac": KIND_TAC}

#: status codes of the fused step (``dqa::Status`` of the core): ``BAD_WRENCH`` (nothing
#: updated), ``BAD_INPUT`` (q or x not finite: nothing updated; or an inner-loop input not
#: finite: the inner loop's state untouched), ``BAD_TORQUE`` (a non-finite torque, or one whose
#: squared norm overflows: not logged, not applied)
OK, BAD_WRENCH, BAD_INPUT, BAD_TORQUE = 0, 1, 2, 3


def row_layout(n: int, kind: int) -> dict[str, tuple[int, int, bool]]:
    """``{field: (start, stop, is_bool)}`` of a log row of the fused step: ``q, dq, q_true,
    tau_cmd, tau_applied`` (n each), ``x, x_c`` (8 each), ``wrench_eff, wrench_c`` (6 each), then
    the controller's diagnostics: ``cond_M`` and for TAC ``cond_MD, a_hat (n), beta_min,
    beta_max, projected (n, 0/1), bounds_valid (0/1)`` (``cpp/include/dqadmittance/closed_loop.hpp``)."""
    sizes = [("q", n), ("dq", n), ("q_true", n), ("tau_cmd", n), ("tau_applied", n), ("x", 8), ("x_c", 8),
             ("wrench_eff", 6), ("wrench_c", 6), ("diag_cond_M", 1)]
    if kind == KIND_TAC:
        sizes += [("diag_cond_MD", 1), ("diag_a_hat", n), ("diag_beta_min", 1), ("diag_beta_max", 1),
                  ("diag_projected", n), ("diag_bounds_valid", 1)]
    out, at = {}, 0
    for name, size in sizes:
        out[name] = (at, at + size, name in ("diag_projected", "diag_bounds_valid"))
        at += size
    return out

_HERE = Path(__file__).resolve().parent
_SOURCES = (*sorted(_HERE.glob("*.py")), _HERE.parent / "dq.py")


def _source_hash() -> str:
    h = hashlib.sha256(numba.__version__.encode())
    for path in _SOURCES:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _cache_dir() -> Path | None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    name = f"numba-{_source_hash()}"
    xdg = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "dqadmittance"
    for root in (_HERE / "__pycache__", xdg):
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if not os.access(root, os.W_OK):
            continue
        for old in root.glob("numba-*"):  # caches of other sources: stale
            if old.name != name:
                shutil.rmtree(old, ignore_errors=True)
        return root / name
    return None  # pragma: no cover - nowhere writable: Numba's defaults


#: where the compiled kernels are cached (None: Numba's defaults, e.g. ``NUMBA_CACHE_DIR``)
CACHE_DIR = _cache_dir()


def kernel(fn):
    """``numba.njit(cache=True)`` with the cache in :data:`CACHE_DIR`."""
    config = numba.core.config
    saved = config.CACHE_DIR
    if CACHE_DIR is not None:
        config.CACHE_DIR = str(CACHE_DIR)
    try:
        return numba.njit(cache=True)(fn)  # the cache locator is chosen here, at decoration
    finally:
        config.CACHE_DIR = saved
