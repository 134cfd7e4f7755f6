"""The compiled hot path (Numba): one call per control step for the outer loop
(:mod:`.admittance`) and for each inner loop (:mod:`.inner`).

The readable NumPy implementations in :mod:`dqadmittance.admittance` and
:mod:`dqadmittance.controllers` stay the reference (``backend="numpy"``); these kernels compute
the same arithmetic and are tested equal to them to round-off. Kernels are compiled on first
use and cached on disk (``cache=True``; Numba's own cache directory rules apply), so only the
first process after an install pays the compile time (a few seconds per kernel).
"""

BACKENDS = ("compiled", "numpy")
