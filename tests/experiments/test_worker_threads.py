"""Native thread pools pinned to one thread in the workers (issue 12, item 4)."""

from __future__ import annotations

import ctypes
import os

from dqadmittance.experiments.executors import THREAD_ENV, LocalPoolExecutor, pin_native_threads


def openblas_threads(_=None) -> dict[str, int]:
    """The thread count of every OpenBLAS loaded in this process (after waking it)."""
    import numpy as np
    import scipy.linalg

    scipy.linalg.expm(np.eye(6) * 0.1)
    out = {}
    with open("/proc/self/maps") as fh:
        paths = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    for path in paths:
        lib = ctypes.CDLL(path)
        for getter in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads", "openblas_get_num_threads"):
            fn = getattr(lib, getter, None)
            if fn is not None:
                out[os.path.basename(path)] = int(fn())
                break
    return {**out, "env": os.environ.get("OPENBLAS_NUM_THREADS")}


def test_workers_run_openblas_with_one_thread():
    results = [r for _, r in LocalPoolExecutor(2).run(openblas_threads, [0, 1])]
    for r in results:
        assert r.pop("env") == "1"
        assert r and set(r.values()) == {1}, r


def test_pin_native_threads_tells_the_loaded_libraries(monkeypatch):
    import numpy  # noqa: F401  (its OpenBLAS is loaded)

    for key in THREAD_ENV:
        monkeypatch.setenv(key, "")
    before = openblas_threads()
    before.pop("env")
    try:
        told = pin_native_threads(1)
        assert any("openblas" in t for t in told)
        assert all(os.environ[k] == "1" for k in THREAD_ENV)
        after = openblas_threads()
        after.pop("env")
        assert set(after.values()) == {1}
    finally:  # this (test) process goes back to what it had
        for lib, n in before.items():
            for setter in ("scipy_openblas_set_num_threads64_", "scipy_openblas_set_num_threads"):
                for path in [p.split()[-1] for p in open("/proc/self/maps") if lib in p][:1]:
                    fn = getattr(ctypes.CDLL(path), setter, None)
                    if fn is not None:
                        fn(n)
