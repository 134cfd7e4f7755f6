"""The compiled control core (C++, ``cpp/``): its Python module ``dqadmittance._core`` checked
against the libraries it runs with, and where its native programs (the C++ tests and the
example program) were installed.

The core is built by ``pip install .`` (scikit-build-core + nanobind) against the C++ parts of
the registry wheels: Pinocchio from ``pin``, Eigen from ``cmeel-eigen`` and MuJoCo's C API from
``mujoco``. Importing this module (it does not import MuJoCo's Python package, so ``MUJOCO_GL`` may
still be set afterwards) checks that the MuJoCo library loaded at run time is the one
whose headers the core was compiled with, and that Pinocchio's version is the one it was built
against; a mismatch (an upgraded wheel without a rebuild) is a :class:`~dqadmittance.errors.CoreBuildError`
naming both versions and the fix, never a crash in a step.
"""

from __future__ import annotations

import os
from pathlib import Path

import pinocchio

from .errors import CoreBuildError

try:
    from . import _core
except ImportError as err:  # pragma: no cover - only on a broken install
    raise CoreBuildError(
        f"the compiled core dqadmittance._core cannot be imported ({err}); rebuild it: "
        "`pip install --no-build-isolation -e .` (or `make setup`) with a C++17 compiler and CMake >= 3.18"
    ) from err


def _check_versions() -> None:
    built_mj, run_mj = int(_core.mujoco_header_version()), int(_core.mujoco_runtime_version())
    if built_mj != run_mj:
        raise CoreBuildError(
            f"the compiled core was built against MuJoCo {built_mj} but MuJoCo {run_mj} is loaded; "
            "rebuild it (`make setup` or `pip install --no-build-isolation -e .`)"
        )
    built_pin, run_pin = _core.pinocchio_version(), pinocchio.__version__
    if built_pin != run_pin:
        raise CoreBuildError(
            f"the compiled core was built against Pinocchio {built_pin} but Pinocchio {run_pin} is loaded; "
            "rebuild it (`make setup` or `pip install --no-build-isolation -e .`)"
        )


_check_versions()


def native_binary(name: str) -> Path:
    """Path of a native program built with the core (``cpp/tests/*.cpp``, ``cpp/examples/*.cpp``).

    Installed next to the module in ``_native/``; in a developer build (``make core-dev``) it
    is in the checkout's ``build/dev/``. Raises :class:`FileNotFoundError` naming both places.
    """
    here = Path(_core.__file__).resolve().parent
    candidates = [here / "_native" / name]
    root = Path(__file__).resolve().parents[2]  # src/dqadmittance/core.py -> the checkout
    candidates.append(root / "build" / "dev" / name)
    for path in candidates:
        if path.is_file() and os.access(path, os.X_OK):
            return path
    raise FileNotFoundError(f"native program {name!r} not built; looked in " + ", ".join(map(str, candidates)))


__all__ = ["native_binary"]
