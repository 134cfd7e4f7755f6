"""The inner-loop gains of the configuration per robot: the paper's for the LWR4+ (unchanged),
``"auto"`` — designed for the arm by dqadmittance.inner_gains — for the Panda and a URDF arm,
resolved when a trial's controller options are made; an explicit setting wins (issue 19, item 2)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import dqadmittance as dqa
from dqadmittance.errors import ConfigError
from dqadmittance.experiments.config import DESIGNED_GAINS, load_config
from dqadmittance.experiments.trials import TrialRequest, common_fields
from dqadmittance.inner_gains import design_gains

DATA = Path(__file__).resolve().parents[1] / "robots" / "data"
READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]


def _request(cfg, controller="tac", q0=None):
    return TrialRequest(id="t", experiment="wrench", controller=controller, q0=tuple(q0 or cfg.wrench.q0), q_d=None,
                        duration=1.0, seed=0, **common_fields(cfg))


def test_the_lwr4_keeps_the_papers_gains():
    g = load_config().gains
    assert (g.K_Pq, g.K_Dq, g.K_Iq) == (25.0, 10.0, 10.0)
    opts = _request(load_config()).controller_options()
    assert (opts["K_Pq"], opts["K_Dq"], opts["K_Iq"]) == (25.0, 10.0, 10.0)


def test_the_panda_defaults_to_the_designed_gains():
    cfg = load_config(overrides={"robot": "panda"})
    assert DESIGNED_GAINS == {"gains.K_Pq": "auto", "gains.K_Dq": "auto", "gains.K_Iq": "auto"}
    assert (cfg.gains.K_Pq, cfg.gains.K_Dq, cfg.gains.K_Iq) == ("auto", "auto", "auto")
    for controller in ("tidfl", "tpid", "tac", "tac_nodbar"):
        opts = _request(cfg, controller).controller_options()
        # designed independently of the request: the panda preset's controller model (armature
        # 0.01 kg m^2, link parameters x 1.1), Ts = 1 ms, at the request's q0 (the ready pose)
        model = dqa.robot("panda", armature=0.01, link_scale=1.1)
        g = design_gains(model, 0.001, controller, q=READY, alpha=cfg.tac.alpha)
        assert opts["K_Pq"] == list(g.K_Pq) and opts["K_Dq"] == list(g.K_Dq) and opts["K_Iq"] == list(g.K_Iq), controller
        assert opts["null_space_damping"] == 0.0


def test_an_explicit_gain_wins_key_by_key():
    cfg = load_config(overrides={"robot": "panda", "gains.K_Pq": 400.0, "gains.K_Dq": [40.0] * 7})
    assert cfg.gains.K_Pq == 400.0 and cfg.gains.K_Dq == (40.0,) * 7 and cfg.gains.K_Iq == "auto"
    opts = _request(cfg, "tpid").controller_options()
    g = design_gains(dqa.robot("panda", armature=0.01, link_scale=1.1), 0.001, "tpid", q=READY)
    assert opts["K_Pq"] == 400.0 and opts["K_Dq"] == [40.0] * 7 and opts["K_Iq"] == list(g.K_Iq)
    # and the LWR4+ may ask for designed gains
    lwr = load_config(overrides={"gains.K_Pq": "auto"})
    assert lwr.gains.K_Pq == "auto" and lwr.gains.K_Dq == 10.0
    opts = _request(lwr, "tidfl").controller_options()
    ref = design_gains(dqa.robot("lwr4", armature=0.1, link_scale=1.1), 0.005, "tidfl", q=lwr.wrench.q0)
    assert opts["K_Pq"] == list(ref.K_Pq) and opts["K_Dq"] == 10.0


def test_a_urdf_arm_defaults_to_the_designed_gains():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the FR3's gripper joints are dropped with a URDFWarning
        cfg = load_config(overrides={"robot": str(DATA / "fr3.urdf"), "robot_effector": "fr3_hand_tcp"})
        assert (cfg.gains.K_Pq, cfg.gains.K_Dq, cfg.gains.K_Iq) == ("auto",) * 3
        opts = _request(cfg, "tac").controller_options()
        # the urdf preset: 10 % (rotor_inertia_fraction) of the assumed nominal 0.1 kg m^2, as it computes it
        model = dqa.robot(DATA / "fr3.urdf", effector="fr3_hand_tcp", armature=0.1 * 0.1)
    g = design_gains(model, 0.001, "tac", q=cfg.wrench.q0, alpha=cfg.tac.alpha)
    assert opts["K_Pq"] == list(g.K_Pq)


@pytest.mark.parametrize("value, match", [
    ("designed", r'gains.K_Pq .*allowed: "auto", a number or a list of 7 numbers'),
    ([1.0] * 6, r"gains.K_Pq has 6 entries; allowed: a list of exactly 7 numbers"),
    (0.0, r"gains.K_Pq = 0.0"),
    ([25.0] * 6 + [-1.0], r"gains.K_Pq\[6\] = -1.0"),
])
def test_bad_gains_are_refused_naming_the_key(value, match):
    with pytest.raises(ConfigError, match=match):
        load_config(overrides={"robot": "panda", "gains.K_Pq": value})


def test_the_gains_round_trip_through_toml(tmp_path):
    cfg = load_config(overrides={"robot": "panda", "gains.K_Dq": [40.0, 41.0, 42.0, 43.0, 4.0, 5.0, 6.0]})
    path = tmp_path / "c.toml"
    path.write_text(cfg.to_toml())
    back = load_config(path)
    assert back == cfg and back.gains.K_Pq == "auto" and back.gains.K_Dq == (40.0, 41.0, 42.0, 43.0, 4.0, 5.0, 6.0)


def test_a_trial_of_the_panda_runs_the_designed_gains(tmp_path):
    """The whole route: configuration → request → spec → the trial's log (its spec's options)."""
    from dqadmittance.experiments.sim_adapter import to_trial_spec
    from dqadmittance.sim.trial import run_trial

    cfg = load_config(overrides={"robot": "panda"})
    req = _request(cfg, "tpid")
    spec = to_trial_spec(req).replace(duration=0.05)
    log = run_trial(spec)
    g = design_gains(dqa.robot("panda", armature=0.01, link_scale=1.1), 0.001, "tpid", q=READY)
    assert np.allclose(log.meta["spec"]["controller_options"]["K_Pq"], g.K_Pq, rtol=0, atol=0)


def test_simulate_says_which_gains_it_designed(tmp_path, capsys):
    from dqadmittance.cli import main

    assert main(["simulate", "--robot", "panda", "--controller", "tpid", "--duration", "0.01", "--no-snapshot",
                 "--set", "gains.K_Dq=30", "--out", str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    (line,) = [s for s in out.splitlines() if s.startswith("inner gains designed for the arm")]
    g = design_gains(dqa.robot("panda", armature=0.01, link_scale=1.1), 0.001, "tpid", q=READY)
    assert "K_Pq = [" in line and "K_Iq = [" in line and "K_Dq" not in line  # the explicit K_Dq is not designed
    printed = [float(v) for v in line.split("K_Pq = [")[1].split("]")[0].split(", ")]
    np.testing.assert_allclose(printed, g.K_Pq, rtol=5e-3)  # printed to 3 significant digits
    assert main(["simulate", "--duration", "0.01", "--no-snapshot", "--out", str(tmp_path / "l")]) == 0
    assert "inner gains designed" not in capsys.readouterr().out  # the LWR4+: the paper's, nothing to say
