"""The compiled hot path (Numba): one call per control step for the outer loop
(:mod:`.admittance`), each inner loop (:mod:`.inner`), the testbed's sensor reading and checks
(:mod:`.testbed`) and the whole trial step (:mod:`.loop`).

The readable NumPy implementations in :mod:`dqadmittance.admittance` and
:mod:`dqadmittance.controllers` stay the reference (``backend="numpy"``); these kernels compute
the same arithmetic and are tested equal to them to round-off.

Kernels are compiled on first use and cached on disk (:data:`CACHE_DIR`): the first process
after an install or an edit pays the compile time (15–25 s for all of them on a 2-core machine),
later ones load them in under a second. Numba's own cache only notices changes to the file of
the function it caches, not to the kernels that function calls (here ``loop`` calls
``admittance``, ``inner``, ``testbed``, ``linalg`` and reads a constant of ``dqadmittance.dq``),
so the cache directory is keyed by a hash of all those sources and of Numba's version; stale
directories are removed. ``NUMBA_CACHE_DIR``, if set, is respected instead.
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

import numba

BACKENDS = ("compiled", "numpy")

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
