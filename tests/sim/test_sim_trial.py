"""The trial loop: log fields, determinism, divergence with a partial log, saturation logging,
save/load, spec validation, CLI and rendering."""

import json

import numpy as np
import pytest

from dqadmittance.controllers import Command
from dqadmittance.errors import DivergenceError, InvalidInputError, UnknownNameError
from dqadmittance.sim.testbed import Payload, get_preset
from dqadmittance.sim.trial import LOG_FIELDS, TrialLog, TrialSpec, run_trial


class GravityHold:
    """A stub inner loop (the documented InnerController interface: reset, step → Command):
    gravity compensation plus a joint-space PD to the first q, or a fixed torque ``tau``."""

    def __init__(self, tau=None):
        self.tau = None if tau is None else np.asarray(tau, dtype=float)
        self.q_ref = None

    def reset(self):
        self.q_ref = None

    def step(self, q, dq, ref, terms, step=None):
        if self.tau is not None:
            return Command(terms.g + self.tau, {"cond_M": 1.0, "flag": np.array([True, False])})
        if self.q_ref is None:
            self.q_ref = q.copy()
        tau = terms.g + 20.0 * (self.q_ref - q) - 2.0 * dq
        return Command(tau, {"cond_M": float(np.linalg.cond(terms.M)), "flag": np.array([True, False])})


def test_log_has_exactly_the_documented_fields_with_stub_controller():
    spec = TrialSpec(controller="tpid", duration=0.2, testbed="ideal")
    log = run_trial(spec, controller=GravityHold())
    T = spec.steps
    assert len(log) == T == 40
    assert set(log.fields) == set(LOG_FIELDS) | {"diag_cond_M", "diag_flag"}
    shapes = {"t": (T,), "q": (T, 7), "dq": (T, 7), "q_true": (T, 7), "tau_cmd": (T, 7), "tau_applied": (T, 7),
              "x": (T, 8), "x_c": (T, 8), "x_d": (T, 8), "wrench_eff": (T, 6), "wrench_c": (T, 6), "d": (T,),
              "diag_cond_M": (T,), "diag_flag": (T, 2)}
    assert {k: log[k].shape for k in shapes} == shapes
    assert log.diag_flag.dtype == bool
    assert np.allclose(log.t, 0.005 * np.arange(T))
    assert np.abs(log.q_true - log.q_true[0]).max() < 1e-6  # holds still
    assert log.d.max() < 1e-6
    meta = log.meta
    for key in ("controller", "seed", "preset", "status", "reason", "saturated_steps", "duration", "Ts", "spec"):
        assert key in meta
    assert meta["status"] == "ok" and meta["preset"] == "ideal" and meta["saturated_steps"] == 0
    json.dumps(meta)
    assert TrialSpec.from_dict(meta["spec"]) == TrialSpec(**{**meta["spec"]})


def test_saturation_is_clipped_and_logged():
    tau = np.array([-500.0, 0, 0, 0, 0, 0, 0])  # on top of g(q); joint 1 (vertical) has g = 0
    log = run_trial(TrialSpec(controller="tpid", duration=0.025, testbed="ideal"), controller=GravityHold(tau=tau))
    assert log.meta["saturated_steps"] == len(log) == 5
    assert log.meta["safety"]["saturated_per_joint"] == [5, 0, 0, 0, 0, 0, 0]
    assert np.all(log.tau_applied[:, 0] == -176.0) and np.all(log.tau_cmd[:, 0] == -500.0)
    assert np.array_equal(log.tau_applied[:, 1:], log.tau_cmd[:, 1:])
    assert log.meta["status"] == "ok"


def test_paper_tpid_on_plant_without_armature_diverges_with_partial_log():
    testbed = get_preset("ideal").replace(rotor_inertia_fraction=0.0)  # link-side model only
    spec = TrialSpec(controller="tpid", duration=2.0, testbed=testbed,
                     q_d=np.array([0.1, 0.6, 1.5, -1.4, 0.1, 0.1, 0.1]))
    with pytest.raises(DivergenceError) as info:
        run_trial(spec)
    err = info.value
    log = err.log
    assert isinstance(log, TrialLog) and 0 < len(log) < spec.steps
    assert log.meta["status"] == "diverged" and log.meta["reason"] == err.reason
    assert err.step >= len(log) - 1
    assert np.all(np.isfinite(log.q_true))
    partial = run_trial(spec, on_divergence="return")
    assert partial.meta["status"] == "diverged" and len(partial) == len(log)


def test_same_seed_bit_identical_different_seed_different_noise(tmp_path):
    spec = TrialSpec(controller="tac", duration=0.4, testbed="lwr4", payload=Payload(0.44, 0.06, t_on=0.1, t_off=0.3), seed=7)
    a, b = run_trial(spec), run_trial(spec)
    assert a.equals(b)
    c = run_trial(spec.replace(seed=8))
    assert not np.array_equal(a.wrench_eff, c.wrench_eff) and not np.array_equal(a.q, c.q)
    path = a.save(tmp_path / "trial.npz")
    assert not list(tmp_path.glob(".*tmp"))  # no temp file left
    assert TrialLog.load(path).equals(a)


def test_payload_trial_reads_the_weight_then_nothing():
    cfg = get_preset("lwr4").replace(ft_force_noise=0.0, ft_torque_noise=0.0, ft_bias=(0.0,) * 6, tool_compensation="exact")
    spec = TrialSpec(controller="tac", duration=1.0, testbed=cfg, payload=Payload(0.44, 0.06, t_on=0.1, t_off=0.6))
    log = run_trial(spec)
    from dqrobotics import DQ, P, vec4

    def world_force(k):
        r = DQ(vec4(P(DQ(log.x[k])))) if False else P(DQ(log.x[k]))
        f = DQ([0.0, *log.wrench_eff[k, :3]])
        return (r * f * r.conj()).vec4()[1:]

    fz = world_force(int(0.55 / spec.Ts))[2]
    assert fz == pytest.approx(-0.44 * 9.81, rel=0.05)  # 5 Hz filter, arm moving slightly
    assert np.abs(log.wrench_eff[0]).max() < 1e-6
    assert np.abs(log.wrench_eff[-1, :3]).max() < 0.05  # filtered decay after t_off


def test_bad_trial_inputs_raise_package_errors():
    for bad, err in ((dict(controller="pid"), UnknownNameError), (dict(q0=[0, 1]), InvalidInputError),
                     (dict(duration=-1), InvalidInputError), (dict(duration=0.001), InvalidInputError),
                     (dict(initial_condition="zero"), InvalidInputError), (dict(testbed="nope"), UnknownNameError),
                     (dict(M_d=-1.0), InvalidInputError), (dict(x_d=[2, 0, 0, 0, 0, 0, 0, 0]), InvalidInputError),
                     (dict(q_d=[0] * 7, x_d=[1, 0, 0, 0, 0, 0, 0, 0]), InvalidInputError),
                     (dict(seed=-3), InvalidInputError), (dict(payload="heavy"), InvalidInputError),
                     (dict(controller_options={"K": object()}), InvalidInputError)):
        with pytest.raises(err):
            TrialSpec(**bad)
    spec = TrialSpec(duration=0.01)
    with pytest.raises(UnknownNameError):
        run_trial(spec, plant="gazebo")
    with pytest.raises(InvalidInputError):
        run_trial(spec.replace(payload=Payload()), plant="ideal")
    with pytest.raises(InvalidInputError):
        spec.replace(nonsense=1)
    with pytest.raises(InvalidInputError):
        TrialLog.load("/nonexistent/trial.npz")


def test_ideal_and_mujoco_plants_give_the_same_trial_when_ideal():
    spec = TrialSpec(controller="tidfl", duration=0.5, testbed="ideal", q_d=np.array([0.1, 0.6, 1.5, -1.4, 0.1, 0.1, 0.1]))
    a, b = run_trial(spec, plant="mujoco"), run_trial(spec, plant="ideal")
    assert np.abs(a.q_true - b.q_true).max() < 1e-9
    assert np.abs(a.q_true[-1] - a.q_true[0]).max() > 1e-3


def test_cli_simulate_writes_log_and_snapshot(tmp_path, capsys):
    from dqadmittance.cli import main

    rc = main(["simulate", "--controller", "tac", "--duration", "0.2", "--payload", "0.44", "--attach", "0.05",
               "--detach", "0.15", "--out", str(tmp_path), "--seed", "2", "--quiet"])
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert "final d" in out.out and "max d" in out.out and "saturated steps" in out.out
    log = TrialLog.load(tmp_path / "trial-tac-seed2.npz")
    assert len(log) == 40 and log.meta["seed"] == 2
    png = tmp_path / "trial-tac-seed2.png"
    if "no snapshot" not in out.err:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_render_snapshot_and_video_or_clear_error(tmp_path):
    from dqadmittance.sim.mujoco_plant import MujocoPlant
    from dqadmittance.sim.render import RenderError, encoder_available, save_video, snapshot

    plant = MujocoPlant("lwr4", payload=Payload())
    plant.reset(np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0]))
    # `make test` installs Debian's libosmesa6 (offscreen GL): rendering must work there
    path = snapshot(plant, tmp_path / "snap.png", width=160, height=120)
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000
    if encoder_available() is None:
        with pytest.raises(RenderError, match="no MP4 encoder"):
            save_video([np.zeros((8, 8, 3), np.uint8)], tmp_path / "v.mp4")
    else:
        video = save_video([np.full((64, 64, 3), 40 * i, np.uint8) for i in range(5)], tmp_path / "v.mp4", fps=5)
        head = video.read_bytes()[:12]
        assert head[4:8] == b"ftyp" and video.stat().st_size > 500
