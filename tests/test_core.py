"""The compiled core's Python face: built against the libraries it runs with."""

import mujoco
import pinocchio
import pytest

from dqadmittance import core
from dqadmittance.errors import CoreBuildError


def test_core_built_against_the_loaded_libraries():
    assert int(core._core.mujoco_header_version()) == mujoco.mj_version() == core._core.mujoco_runtime_version()
    assert core._core.pinocchio_version() == pinocchio.__version__


def test_version_mismatch_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(core._core, "pinocchio_version", lambda: "0.0.1")
    with pytest.raises(CoreBuildError, match=r"built against Pinocchio 0\.0\.1 but Pinocchio .* rebuild"):
        core._check_versions()


def test_unknown_native_program_names_where_it_looked():
    with pytest.raises(FileNotFoundError, match="no_such_program.*_native"):
        core.native_binary("no_such_program")
