"""The C++ example program cpp/examples/closed_loop_mujoco.cpp (the closed loop against MuJoCo's C
API, no Python) on the inputs dqadmittance.sim.core_inputs writes, against the Python trial of
the same spec. The program gets every number the Python trial uses (the MJCF, the exported
Pinocchio model, gains, initial states, the plant's own noise draws; all as %.17g: exact) and
runs the same arithmetic, so nothing differs and the tolerance is zero: the same status and
rows, the same last pose and joint angles, bit for bit."""

import subprocess

import numpy as np
import pytest

import dqadmittance.sim  # noqa: F401  (sets MUJOCO_GL before mujoco loads)
from dqadmittance.core import native_binary
from dqadmittance.sim.core_inputs import write_inputs
from dqadmittance.sim.testbed import Payload
from dqadmittance.sim.trial import TrialSpec, run_trial


def _run(exe, folder):
    out = subprocess.run([str(exe), str(folder)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    lines = dict(line.split(" ", 1) for line in out.stdout.strip().splitlines())
    head = lines["status"].split()
    return {
        "status": int(head[0]), "stop_step": int(head[2]), "rows": int(head[4]),
        "q_true": np.array([float(v) for v in lines["q_true"].split()]),
        "x": np.array([float(v) for v in lines["x"].split()]),
        "rtf": float(lines["us_per_step"].split()[2]),
    }


@pytest.mark.parametrize("controller, payload", [("tac", True), ("tpid", False)])
def test_closed_loop_mujoco_example_is_the_python_trial(tmp_path, controller, payload):
    exe = native_binary("closed_loop_mujoco")  # FileNotFoundError (a failure) if it was not built
    spec = TrialSpec(controller=controller, duration=1.5, testbed="lwr4", seed=3,
                     payload=Payload(0.44, 0.06, t_on=0.5) if payload else None)
    write_inputs(tmp_path, spec)
    got = _run(exe, tmp_path)
    log = run_trial(spec)
    assert got["status"] == 0 and got["stop_step"] == -1 and got["rows"] == len(log) == 300
    assert np.array_equal(got["x"], log.x[-1]), np.abs(got["x"] - log.x[-1]).max()
    assert np.array_equal(got["q_true"], log.q_true[-1]), np.abs(got["q_true"] - log.q_true[-1]).max()
    assert np.abs(log.q_true[-1] - log.q_true[0]).max() > 1e-4  # the arm moved (the payload, the noise)
    assert got["rtf"] > 1.0


def test_whole_trial_loop_allocates_nothing(tmp_path):
    """cpp/tests/test_trial_alloc.cpp: zero heap allocations (malloc interposed, canary counted)
    inside Trial::run() with the core's real parts, over a 10,000-step TAC trial with a payload."""
    exe = native_binary("test_trial_alloc")
    spec = TrialSpec(controller="tac", duration=50.0, testbed="lwr4", payload=Payload(0.44, 0.06, t_on=10.0, t_off=30.0))
    write_inputs(tmp_path, spec)
    out = subprocess.run([str(exe), str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "rows 10000" in out.stdout and "0 allocations inside Trial::run(): all passed" in out.stdout
