"""``--robot`` across the experiment layer: the configuration's ``robot`` / ``robot_effector``
keys and their per-robot defaults, the Panda's q0 choices, the results store's robot key, and
every command with ``--robot panda`` and with a URDF arm (short horizons)."""

import numpy as np
import pytest

from dqadmittance import cli, robot
from dqadmittance.errors import ConfigError
from dqadmittance.experiments.campaign import campaign_pairs, open_campaign_store
from dqadmittance.experiments.config import load_config
from dqadmittance.robots.urdf import lwr4_urdf

#: σ₆ of the 8×7 pose Jacobian the Panda's campaign q0 stay above (the LWR4+'s are 0.086–0.090)
SIGMA6_BOUND = 0.08
SHORT = ["--set", "campaign.duration=0.05", "--set", "wrench.duration=0.05", "--set", "wrench.remove_time=0.03"]


@pytest.fixture(scope="module")
def urdf_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "lwr4.urdf"
    path.write_text(lwr4_urdf())
    return str(path)


def test_panda_defaults_and_explicit_keys_win():
    cfg = load_config(overrides={"robot": "panda"})
    assert cfg.sim.Ts == 0.001 and cfg.sim.preset == "panda"
    assert cfg.wrench.q0 == pytest.approx((0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4))
    assert len(cfg.campaign.q0) == 3
    cfg = load_config(overrides={"robot": "panda", "sim.Ts": 0.002, "sim.preset": "panda-ideal"})
    assert cfg.sim.Ts == 0.002 and cfg.sim.preset == "panda-ideal"
    lwr = load_config()
    assert lwr.robot == "lwr4" and lwr.sim.Ts == 0.005 and lwr.sim.preset == "lwr4"


def test_panda_config_round_trips_through_toml(tmp_path):
    cfg = load_config(overrides={"robot": "panda"}, quick=True)
    path = tmp_path / "p.toml"
    path.write_text(cfg.to_toml())
    assert load_config(path) == cfg


def test_config_validation_names_the_key(urdf_file):
    with pytest.raises(ConfigError, match=r"^robot = 'kuka'.*allowed"):
        load_config(overrides={"robot": "kuka"})
    with pytest.raises(ConfigError, match=r"^robot_effector = ''.*effector link"):
        load_config(overrides={"robot": urdf_file})
    with pytest.raises(ConfigError, match=r"^robot_effector = 'flange'.*only for a URDF"):
        load_config(overrides={"robot": "panda", "robot_effector": "flange"})
    with pytest.raises(ConfigError, match=r"^robot = .*does not exist"):
        load_config(overrides={"robot": "/nonexistent/arm.urdf", "robot_effector": "flange"})
    with pytest.raises(ConfigError, match=r"^sim.preset = 'panda' is made for robot 'panda', but robot = 'lwr4'"):
        load_config(overrides={"sim.preset": "panda"})
    # the LWR4+'s q0 is outside the Panda's joint 4 range [-3.07, -0.07]: named by its key
    with pytest.raises(ConfigError, match=r"^wrench.q0\[3\] = .* outside the joint limits"):
        load_config(overrides={"robot": "panda", "wrench.q0": [0.0, 0.5, 1.5708, 1.0, 0.0, 0.0, 0.0]})


def test_urdf_robot_defaults_and_its_joint_count(tmp_path, urdf_file):
    cfg = load_config(overrides={"robot": urdf_file, "robot_effector": "flange"})
    assert cfg.sim.preset == "urdf" and cfg.sim.Ts == 0.001 and cfg.robot == urdf_file
    six = tmp_path / "arm6.urdf"
    from pathlib import Path

    six.write_text((Path(__file__).parents[1] / "robots" / "arm6.urdf").read_text())
    with pytest.raises(ConfigError, match=r"has 6 joints; every trial — simulate, wrench, campaign, contact, reproduce, "
                       r"sweep and TrialSpec — takes 7-joint arms only .*`dqadmittance model` and robots.from_urdf take any n"):
        load_config(overrides={"robot": str(six), "robot_effector": _arm6_effector(six)})


def _arm6_effector(path) -> str:
    """The last link of the 6-joint test URDF (the child of its last joint)."""
    import xml.etree.ElementTree as ET

    joints = ET.parse(path).getroot().findall("joint")
    return joints[-1].find("child").get("link")


def test_panda_q0_choices_inside_limits_and_away_from_singularities():
    cfg = load_config(overrides={"robot": "panda"})
    for backend in ("pinocchio", "dqrobotics"):  # two independent routes to J
        from dqadmittance.robots.params import load_panda_params
        from dqadmittance.model import RobotModel

        arm = RobotModel(load_panda_params(), dq_backend=backend)
        for q in cfg.campaign.q0:
            q = np.asarray(q)
            margin = np.minimum(q - arm.q_min, arm.q_max - q)
            assert margin.min() >= 1.6 * cfg.campaign.sigma
            sigma = np.linalg.svd(arm.terms(q, np.zeros(7)).J, compute_uv=False)
            assert sigma[5] > SIGMA6_BOUND
    # reachable and well separated: effectors 0.4-0.6 m up, >= 0.6 m apart
    arm = robot("panda")
    from dqrobotics import translation, vec4

    p = np.array([vec4(translation(arm.fkm(np.asarray(q))))[1:] for q in cfg.campaign.q0])
    assert np.all((p[:, 2] > 0.4) & (p[:, 2] < 0.6))
    assert min(np.linalg.norm(p[i] - p[j]) for i in range(3) for j in range(i)) > 0.6
    # the draws are the Panda's: within its limits (joint 4 below -0.07 rad)
    pairs = campaign_pairs(load_config(overrides={"robot": "panda", "campaign.trials_per_start": 20}))
    qd = np.array([pp.q_d for pp in pairs])
    assert np.all(qd >= arm.q_min) and np.all(qd <= arm.q_max) and np.all(qd[:, 3] < -0.0698)


def test_store_refuses_another_robot(tmp_path, urdf_file):
    out = tmp_path / "campaign"
    open_campaign_store(load_config(quick=True), out).close()
    with pytest.raises(ConfigError, match=r"different configuration[\s\S]*robot: stored '<absent>', requested 'panda'"):
        open_campaign_store(load_config(quick=True, overrides={"robot": "panda"}), out)
    out2 = tmp_path / "campaign-panda"
    open_campaign_store(load_config(quick=True, overrides={"robot": "panda"}), out2).close()
    with pytest.raises(ConfigError, match=r"robot: stored 'panda', requested '<absent>'"):
        open_campaign_store(load_config(quick=True), out2)
    urdf = {"robot": urdf_file, "robot_effector": "flange"}
    with pytest.raises(ConfigError, match=r"robot_urdf_sha256: stored '<absent>'"):
        open_campaign_store(load_config(quick=True, overrides=urdf), out2)
    open_campaign_store(load_config(quick=True, overrides={"robot": "panda"}), out2).close()  # same robot reopens


@pytest.mark.parametrize("which", ["panda", "urdf"])
def test_every_command_takes_robot(tmp_path, capsys, urdf_file, which):
    rob = ["--robot", "panda"] if which == "panda" else ["--robot", urdf_file, "--effector", "flange"]
    assert cli.main(["model", *rob, "--samples", "20"]) == 0
    card = capsys.readouterr().out
    assert ("Franka Emika Panda" in card) if which == "panda" else ("URDF" in card and "'flange'" in card)
    assert cli.main(["simulate", *rob, "--duration", "0.05", "--out", str(tmp_path / "s"), "--no-progress", "--no-snapshot"]) == 0
    assert "Ts = 1 ms" in capsys.readouterr().out
    assert cli.main(["wrench", *rob, "--quick", *SHORT, "--out", str(tmp_path / "w"), "--no-progress", "-j", "1"]) == 0
    assert cli.main(["campaign", *rob, "--quick", "--trials-per-start", "1", *SHORT, "--out", str(tmp_path / "c"),
                     "--no-progress", "-j", "1"]) == 0
    import json

    manifest = json.loads((tmp_path / "c" / "manifest.json").read_text())
    assert manifest["config_key"]["robot"] == ("panda" if which == "panda" else urdf_file)
    records = [json.loads(line) for line in (tmp_path / "c" / "trials.jsonl").read_text().splitlines()] \
        if (tmp_path / "c" / "trials.jsonl").exists() else []
    for r in records:
        assert r["request"]["robot"] == manifest["config_key"]["robot"]
    assert cli.main(["sweep", *rob, "--grid", "campaign.sigma=0.3,0.4", "--set", "campaign.trials_per_start=1",
                     "--set", "campaign.duration=0.05", "--out", str(tmp_path / "sw"), "--no-progress", "-j", "1",
                     "--no-report"]) == 0
    points = [json.loads(m.read_text()) for m in (tmp_path / "sw").rglob("manifest.json") if "config_key" in m.read_text()]
    assert points and all(m["config_key"]["robot"] == manifest["config_key"]["robot"] for m in points)
    capsys.readouterr()
    if which == "panda":
        out = tmp_path / "r"
        assert cli.main(["reproduce", *rob, "--quick", "--trials-per-start", "1", *SHORT, "--out", str(out),
                         "--no-progress", "-j", "1"]) in (0, 1)
        html = (out / "report" / "report.html").read_text()
        assert "on the Franka Emika Panda</" in html or "on the Franka Emika Panda" in html.split("</title>")[0]
        assert "MuJoCo model of the Franka Emika Panda" in html


def test_a_urdf_arms_q0_defaults_are_chosen_inside_its_limits():
    """The FR3 (its joint 6 range [0.44, 4.62] rad excludes the LWR4+'s q0): wrench.q0, contact.q0
    and campaign.q0 default to poses inside its limits, a quarter of each range away from them,
    away from singular configurations; a key that is set wins."""
    import warnings
    from pathlib import Path

    from dqadmittance.robots import from_urdf
    from dqadmittance.sim.robot_choice import hold_q0

    fr3 = str(Path(__file__).parents[1] / "robots" / "data" / "fr3.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the note on the gripper's joints
        cfg = load_config(overrides={"robot": fr3, "robot_effector": "fr3_hand_tcp"})
        arm = from_urdf(fr3, "fr3_hand_tcp")
    hold = hold_q0(fr3, "fr3_hand_tcp")
    assert cfg.wrench.q0 == hold and cfg.contact.q0 == hold and cfg.campaign.q0[0] == hold
    assert len(cfg.campaign.q0) == 3 and len(set(cfg.campaign.q0)) == 3
    width = arm.q_max - arm.q_min
    for q in cfg.campaign.q0:
        q = np.array(q)
        assert np.all(q - arm.q_min >= width / 4 - 1e-6) and np.all(arm.q_max - q >= width / 4 - 1e-6)
        assert np.linalg.svd(arm.terms(q, np.zeros(7)).J, compute_uv=False)[5] > 0.05
    mine = [0.1, -0.5, 0.1, -2.0, 0.1, 2.0, 0.3]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert load_config(overrides={"robot": fr3, "robot_effector": "fr3_hand_tcp", "wrench.q0": mine}).wrench.q0 == tuple(mine)
    lwr = load_config()  # the paper's arm: its own q0, unchanged
    assert lwr.wrench.q0 == pytest.approx((0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0))
    assert lwr.campaign.q0[0] == (0.0, 0.6, 0.0, -1.2, 0.0, 0.9, 0.0)
