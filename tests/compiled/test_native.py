"""The C++ test programs of the core (cpp/tests/*.cpp), run from pytest.

They are looked up where an install puts them (``dqadmittance/_native/<name>``), then in a
developer build (``build/dev/<name>``, ``make core-dev``); a missing program FAILS the test (it
is part of the suite, not optional)."""

import subprocess
from pathlib import Path

import pytest

from dqadmittance.core import native_binary


def native_program(name: str) -> Path:
    """The built C++ program ``name`` (:func:`dqadmittance.core.native_binary`: the package's
    ``_native/`` first, then ``build/dev/``); not built FAILS the test."""
    try:
        return native_binary(name)
    except FileNotFoundError as err:
        pytest.fail(f"{err} (make core-dev, or install the package)")


def test_control_step_allocates_nothing():
    """10,000 closed-loop steps of each inner loop (paper and DLS pinv; N = 7 and Dynamic): zero
    heap allocations, with a canary allocation that the counter must see."""
    out = subprocess.run([str(native_program("test_alloc_control"))], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "canary: 2 allocation(s) counted" in out.stdout
    lines = [line for line in out.stdout.splitlines() if "N=7:" in line]
    assert len(lines) == 6  # 3 controllers × (paper, DLS)
    for line in lines:
        assert "N=7: 0 allocations in 10000 steps (10000 ok); N=Dynamic: 0 allocations (10000 ok)" in line, line
    assert out.stdout.rstrip().endswith("OK: zero allocations")
