"""The C++ test of the trial loop skeleton (cpp/tests/test_trial_loop.cpp: step order, stop
statuses and steps, held-reading events, chunked runs, zero allocations in run())."""

import subprocess

from dqadmittance.core import native_binary


def test_trial_loop_native_test_passes():
    exe = native_binary("test_trial_loop")  # FileNotFoundError (a failure) if it was not built
    out = subprocess.run([str(exe)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "all passed" in out.stdout
