"""The floor benchmark's C++ program runs on a recorded trial and its fused step computes the
same torques as the trial (the benchmark times real work, not a stand-in). No timing asserts."""

import subprocess

import numpy as np

from dqadmittance.core import native_binary
from tests.benchmark_scripts import load_benchmark


def _bench():
    return load_benchmark("bench_floor")


def test_bench_floor_runs_on_a_recorded_trial(tmp_path):
    from dqadmittance.robots.core_model import model_spec, write_spec

    bench = _bench()
    spec, log = bench.record(0.5)
    model, adm, ctrl, safety = bench.parts(spec, log)
    write_spec(tmp_path / "spec.txt", model_spec(model.pin_model, model.effector_frame_id))
    bench.write_inputs(tmp_path / "inputs.bin", log, adm, ctrl, safety)
    out = subprocess.run([str(native_binary("bench_floor")), str(tmp_path / "spec.txt"), str(tmp_path / "inputs.bin"), "1"],
                         check=True, capture_output=True, text=True).stdout
    rows = {line.split()[0]: [float(v) for v in line.split()[1:]] for line in out.splitlines() if not line.startswith("steps")}
    for key in ("computeAllTerms", "jacobi_svd_8x7", "eigensolver_7x7", "floor", "fused_step", "ratio"):
        assert key in rows and all(np.isfinite(rows[key])) and rows[key][0] > 0
    floor = sum(rows[k][0] for k in ("computeAllTerms", "jdot_and_frame_jacobians", "coriolis", "dq_maps",
                                     "jacobi_svd_8x7", "eigensolver_7x7", "admittance_step"))
    assert abs(rows["floor"][0] - floor) < 1e-2
    assert f"steps {len(log)} rounds 1" in out


def test_bench_floor_python_fused_step_reproduces_the_trials_torques():
    bench = _bench()
    spec, log = bench.record(0.5)
    model, adm, ctrl, safety = bench.parts(spec, log)
    from dqrobotics import DQ

    from dqadmittance.compiled import native

    loop = native().ClosedLoop7(adm._core, ctrl._core, safety.tau_max, safety.saturated_per_joint)
    buf = np.empty((len(log), loop.width))
    loop.bind_log(buf)
    loop.set_target(np.ascontiguousarray(log.x_d[0]), np.zeros(8), np.zeros(8))
    adm.reset(DQ(log.x_d[0]), model.fkm(log.q[0]))
    for k in range(len(log)):
        q, dq = np.ascontiguousarray(log.q[k]), np.ascontiguousarray(log.dq[k])
        x_vec, J, J_dot, M, C, g, _ = model._raw_terms(q, dq)
        assert loop.step(k, q, dq, np.ascontiguousarray(log.q_true[k]), np.ascontiguousarray(log.wrench_eff[k]),
                         x_vec, J, J_dot, M, C, g) == 0
    # the same inputs in the same order as the trial: the same commanded torques
    assert np.array_equal(buf[:, 21:28], log.tau_cmd)
