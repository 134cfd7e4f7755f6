"""F/T calibration (issue 21, items 4-5): the least-squares identification against synthetic
readings and an independent solution, the pose-set check, the shipped calibration's accuracy,
the calibrate command end to end, the compensation with identified values, a wrong
calibration's drift, and a payload carried as an external wrench or as part of the tool."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.transform import Rotation

from dqadmittance.cli import main
from dqadmittance.errors import ConfigError, InvalidInputError
from dqadmittance.sim.calibrate import calibrate_testbed
from dqadmittance.sim.ft_calibration import (
    COND_LIMIT, SHIPPED_POSES, SHIPPED_TOOL_FILE, ToolModel, check_pose_set, identify, read_pose_file, read_tool_file,
)
from dqadmittance.sim.mujoco_plant import MujocoPlant
from dqadmittance.sim.testbed import Payload, get_preset

G = np.array([0.0, 0.0, -9.81])
TRUE = ToolModel(0.37, (0.004, -0.012, 0.031), (0.8, -1.5, 2.2), (0.03, 0.011, -0.02))


def _gravities(n, seed=0):
    return Rotation.random(n, random_state=seed).inv().apply(G)  # Rᵀ g for random sensor orientations


def test_identify_recovers_noise_free_parameters_exactly():
    gs = _gravities(6)
    ident = identify(gs, TRUE.reading(gs))
    np.testing.assert_allclose(ident.tool.as_tuple(), TRUE.as_tuple(), rtol=0, atol=1e-12)
    assert ident.force_rms < 1e-12 and ident.torque_rms < 1e-12 and ident.rank == 10 and ident.poses == 6


def test_identify_with_noise_against_an_independent_solution():
    """Noise as the lwr4 sensor's (0.06 N, 0.0015 N m) on 12 random orientations: within the
    expected error, and equal to an independent solution — the force channels by the closed form
    of a centred linear regression, the torque channels by SciPy's lstsq (gelsy) on their own."""
    gs = _gravities(12, seed=3)
    rng = np.random.default_rng(5)
    w = TRUE.reading(gs) + rng.standard_normal((12, 6)) * np.array([0.06] * 3 + [0.0015] * 3)
    ident = identify(gs, w)
    t = ident.tool
    # closed form for f = m g_s + f0: m = sum((g - ḡ)·(f - f̄)) / sum(|g - ḡ|²), f0 = f̄ - m ḡ
    dg, df = gs - gs.mean(0), w[:, :3] - w[:, :3].mean(0)
    m = float(np.sum(dg * df) / np.sum(dg * dg))
    f0 = w[:, :3].mean(0) - m * gs.mean(0)
    assert t.mass == pytest.approx(m, rel=1e-12)
    np.testing.assert_allclose(t.force_offset, f0, atol=1e-12)
    # torque: tau = p × g_s + tau0 with p = m c, rows built with np.cross on unit vectors
    A = np.vstack([np.hstack([np.cross(e, g)[:, None] for e in np.eye(3)] + [np.eye(3)]) for g in gs])
    sol, *_ = scipy.linalg.lstsq(A, w[:, 3:].reshape(-1), lapack_driver="gelsy")
    # the joint fit's m differs from the force-only one only through round-off: c = p / m
    np.testing.assert_allclose(np.array(t.com) * t.mass, sol[:3], atol=1e-12)
    np.testing.assert_allclose(t.torque_offset, sol[3:], atol=1e-12)
    # accuracy as expected from the noise (generous: 5 standard errors)
    assert abs(t.mass - TRUE.mass) < 5 * 0.06 / (9.81 * np.sqrt(12))
    assert np.abs(np.array(t.com) - TRUE.com).max() < 1e-3
    assert np.abs(np.array(t.force_offset) - TRUE.force_offset).max() < 0.06
    assert ident.force_rms == pytest.approx(0.06, rel=0.4) and ident.condition < 3


def test_pose_sets_that_cannot_identify_are_refused():
    # rotations about the world vertical only: g_s is the same at every pose (rank 6)
    yaw = Rotation.from_euler("z", np.linspace(0, 3, 6)[:, None]) * Rotation.from_euler("x", 0.7)
    with pytest.raises(InvalidInputError, match="rank 6 < 10"):
        check_pose_set(yaw.inv().apply(G))
    with pytest.raises(InvalidInputError, match="at least 3 orientations"):
        identify(_gravities(2), TRUE.reading(_gravities(2)))
    # only two gravity directions (each twice): the CoM along their difference is unseen, rank 9
    two = Rotation.from_euler("x", np.array([0.0, 1.0, 0.0, 1.0])[:, None]).inv().apply(G)
    with pytest.raises(InvalidInputError, match="rank 9"):
        check_pose_set(two)
    # three directions in one plane suffice (a tilt about one axis)
    assert check_pose_set(Rotation.from_euler("x", np.array([-1.0, 0.0, 1.0])[:, None]).inv().apply(G)) < COND_LIMIT
    # tilts of a few degrees: full rank, but ill-conditioned
    small = Rotation.from_rotvec(np.array([[0, 0, 0], [0.03, 0, 0], [0, 0.03, 0], [0.02, 0.02, 0]])).inv().apply(G)
    with pytest.raises(InvalidInputError, match=f"ill-conditioned.*> {COND_LIMIT:g}"):
        check_pose_set(small)
    for bad in ([[0, 0]], "x", np.full((4, 3), np.nan)):
        with pytest.raises(InvalidInputError):
            check_pose_set(bad)
    with pytest.raises(InvalidInputError, match="readings"):
        identify(_gravities(5), np.zeros((5, 5)))


def test_shipped_calibration_meets_the_issue_accuracy_and_is_what_calibrate_makes():
    """From the shipped pose set on the lwr4 testbed: mass within 1 %, CoM within 1 mm, the
    offsets within twice the sensor's noise; the shipped file is what the procedure gives now."""
    cfg = get_preset("lwr4")
    cal = calibrate_testbed("lwr4")
    t = cal.identification.tool
    assert abs(t.mass - cfg.tool_mass) < 0.01 * cfg.tool_mass
    assert np.linalg.norm(np.array(t.com) - [0, 0, cfg.tool_height / 2]) < 1e-3
    sigma = np.array([cfg.ft_force_noise] * 3 + [cfg.ft_torque_noise] * 3)
    assert np.all(np.abs(np.array(t.force_offset + t.torque_offset) - cfg.ft_bias) < 2 * sigma)
    shipped = read_tool_file(SHIPPED_TOOL_FILE)
    np.testing.assert_allclose(shipped.as_tuple(), t.as_tuple(), rtol=1e-12, atol=1e-15)
    assert cfg.tool_model() == shipped and get_preset("panda").tool_model() == shipped
    assert cal.identification.condition < 2 and len(read_pose_file(SHIPPED_POSES)) == cal.identification.poses


def test_calibrate_command_end_to_end_on_a_short_pose_set(tmp_path, capsys):
    poses = tmp_path / "poses.toml"
    poses.write_text("poses = [" + ", ".join(str(q.tolist()) for q in read_pose_file(SHIPPED_POSES)[:4]) + "]\n")
    out = tmp_path / "tool.toml"
    assert main(["calibrate", "--poses", str(poses), "--settle", "0.5", "--average", "0.5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "from 4 poses" in text and "condition" in text and str(out) in text
    tool = read_tool_file(out)
    assert abs(tool.mass - 0.1) < 0.003 and abs(tool.com[2] - 0.005) < 2e-3
    # the configuration reads it (values held, the file named once)
    from dqadmittance.experiments.config import load_config

    cfg = load_config(overrides={"sim.testbed.tool_compensation": str(out)})
    assert cfg.sim.testbed_config().tool_model() == tool
    assert main(["calibrate", "--poses", str(poses), "--out", str(out)]) == 2  # exists: --force
    rank_def = tmp_path / "bad.toml"
    rank_def.write_text("poses = [[0.0, 0.5, 1.57, -1.57, 0.0, 0.0, 0.0], [0.0, 0.5, 1.57, -1.57, 0.0, 0.0, 0.5]]\n")
    assert main(["calibrate", "--poses", str(rank_def), "--out", str(tmp_path / "x.toml")]) == 2
    assert "at least 3 orientations" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(overrides={"sim.testbed.tool_compensation": str(tmp_path / "none.toml")})


def test_tool_compensation_values_are_validated(tmp_path):
    cfg = get_preset("lwr4")
    with pytest.raises(InvalidInputError, match="10 numbers"):
        cfg.replace(tool_compensation=[0.1, 0, 0])
    with pytest.raises(InvalidInputError, match="off the flange z axis"):
        cfg.replace(tool_compensation=ToolModel(0.1, (0.002, 0, 0.005)))
    with pytest.raises(InvalidInputError, match="'exact', 'none'"):
        cfg.replace(tool_compensation="true")
    with pytest.raises(InvalidInputError, match="mass"):
        ToolModel(-1.0)
    bad = tmp_path / "bad.toml"
    bad.write_text("[tool]\nmass = 0.1\n")
    with pytest.raises(InvalidInputError, match=r"exactly \['com'"):
        read_tool_file(bad)
    assert get_preset("ideal").tool_compensation == "exact" and get_preset("urdf").tool_compensation == "exact"


def test_compensation_uses_the_identified_values_a_wrong_file_shows_the_predicted_force(tmp_path):
    """The reading removes the file's mass, CoM and offsets: with a 0.05 kg too heavy model and
    wrong offsets the static reading is exactly (m - m̂) Rᵀg + (b - b̂) and its moment (noise off)."""
    cfg = get_preset("lwr4").replace(encoder_noise=0.0, encoder_resolution=0.0, ft_force_noise=0.0,
                                     ft_torque_noise=0.0, ft_filter_hz=0.0)
    wrong = ToolModel(0.15, (0.0, 0.0, 0.02), (0.3, 0.0, -0.1), (0.0, 0.002, 0.0))
    from dqadmittance.sim.ft_calibration import write_tool_file, Identification

    path = tmp_path / "wrong.toml"
    write_tool_file(path, Identification(wrong, 0.0, 0.0, 1.0, 10, 8))
    q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.3, 0.4, 0.0])
    plant = MujocoPlant(cfg.replace(tool_compensation=str(path)))
    plant.reset(q0)
    w = plant.measure().wrench
    R = plant.data.site_xmat[plant.model.site("ft").id].reshape(3, 3)
    gs = R.T @ G
    true_c = np.array([0, 0, cfg.tool_height / 2])
    f_exp = (cfg.tool_mass - wrong.mass) * gs + np.array(cfg.ft_bias[:3]) - wrong.force_offset
    t_exp = np.cross(true_c, cfg.tool_mass * gs) - np.cross(wrong.com, wrong.mass * gs) + np.array(cfg.ft_bias[3:]) - wrong.torque_offset
    np.testing.assert_allclose(w, np.r_[f_exp, t_exp], rtol=0, atol=1e-9)
    assert np.linalg.norm(w[:3] - np.array(cfg.ft_bias[:3]) + wrong.force_offset) == pytest.approx(0.05 * 9.81, rel=1e-9)
    # the shipped (identified) model leaves only the identification error: < 0.01 N, 1e-4 N m
    good = MujocoPlant(cfg)
    good.reset(q0)
    assert np.abs(good.measure().wrench[:3]).max() < 0.01 and np.abs(good.measure().wrench[3:]).max() < 1e-4


def _positions(log, key):
    from dqrobotics import DQ, translation, vec4

    return np.array([vec4(translation(DQ(v)))[1:] for v in log[key]])


def test_a_wrong_calibration_drifts_the_arm_by_4f_over_Kd():
    """0.1 N of mass error (0.0102 kg too heavy a model) on the lwr4 testbed, holding the wrench
    experiment's start pose for 30 s: x_c rises by 4 f / K_d = 4 mm (paper K_d = 100), measured
    4.00 mm; the arm itself by 5.5 mm (friction holds it off x_c by ~1 mm either way)."""
    from dqadmittance.sim.trial import TrialSpec, run_trial

    cfg = get_preset("lwr4")
    tool = cfg.tool_model()
    ends = {}
    for df in (0.0, 0.1):
        model = ToolModel(tool.mass + df / 9.81, tool.com, tool.force_offset, tool.torque_offset)
        log = run_trial(TrialSpec(controller="tac", duration=30.0, testbed=cfg.replace(tool_compensation=model)))
        assert log.meta["status"] == "ok"
        ends[df] = _positions(log, "x_c")[-200:].mean(0), _positions(log, "x")[-200:].mean(0)
    drift_c = ends[0.1][0] - ends[0.0][0]
    drift_x = ends[0.1][1] - ends[0.0][1]
    assert drift_c[2] == pytest.approx(4 * 0.1 / 100, rel=0.02) and np.hypot(*drift_c[:2]) < 1e-4
    assert 0.003 < drift_x[2] < 0.007


def test_payload_is_an_external_wrench_unless_calibrated_as_part_of_the_tool():
    """Item 5: a 0.44 kg payload held from the start is an external wrench to the admittance
    (the paper's experiment: x_c sinks by 4 m g / K_d); calibrated with the tool (calibrate
    --payload) it is compensated and the arm carries it where it was."""
    from dqadmittance.sim.trial import TrialSpec, run_trial

    pay = Payload(0.44)
    short = read_pose_file(SHIPPED_POSES)[:4]
    with_payload = calibrate_testbed("lwr4", short, settle=0.5, average=0.5, payload=pay).identification.tool
    # the combined model: mass 0.54 kg, CoM between the plate's and the cube's
    m_c = 0.1 * 0.005 + 0.44 * pay.com(0.01)[2]
    assert with_payload.mass == pytest.approx(0.54, rel=0.01) and with_payload.com[2] == pytest.approx(m_c / 0.54, abs=1e-3)
    sink = {}
    for name, tb in (("external", get_preset("lwr4")), ("tool", get_preset("lwr4").replace(tool_compensation=with_payload))):
        log = run_trial(TrialSpec(controller="tac", duration=15.0, testbed=tb, payload=pay))
        xc = _positions(log, "x_c")
        sink[name] = xc[-1, 2] - xc[0, 2]
    assert sink["external"] == pytest.approx(-4 * 0.44 * 9.81 / 100, rel=0.05)  # -17 cm (15 s: 99 % of the step)
    assert abs(sink["tool"]) < 1e-3


def test_the_panda_testbed_identifies_the_same_plate_and_sensor():
    """The shipped calibration belongs to the sensor and plate, which the panda preset shares: the
    Panda (its 1 ms period) identifies the same model within the issue's bounds."""
    ready = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
    poses = [ready, [*ready[:4], 1.2, 1.571, 0.785], [*ready[:4], -1.2, 1.571, -0.5], [*ready[:5], 2.8, 2.0],
             [*ready[:5], 0.5, -1.5]]
    tool = calibrate_testbed("panda", poses, settle=0.5, average=1.0).identification.tool
    shipped = get_preset("panda").tool_model()
    assert abs(tool.mass - shipped.mass) < 0.01 * 0.1 and np.linalg.norm(np.subtract(tool.com, shipped.com)) < 1e-3
    assert np.abs(np.subtract(tool.force_offset, shipped.force_offset)).max() < 2 * 0.06
