"""``[admittance.si]``: the admittance gains in SI units (translation first) in the experiment
configuration, resolved to the DQ-log M_d, B_d, K_d (rotation first, × 4) everywhere downstream."""

import math

import pytest

from dqadmittance.errors import ConfigError
from dqadmittance.experiments.config import ExperimentConfig, load_config, to_toml
from dqadmittance.experiments.trials import TrialRequest, common_fields

SI_TOML = """
[admittance.si]
# translation first [x, y, z, rx, ry, rz]
mass = [0.5, 0.5, 0.5, 0.05, 0.05, 0.05]           # kg, kg m^2
stiffness = [500, 500, 500, 50, 50, 50]            # N/m, N m/rad
damping_ratio = [1, 1, 1, 0.7, 0.7, 0.7]           # b = 2 zeta sqrt(k m)
"""


def test_si_table_resolves_to_dq_log_gains(tmp_path):
    path = tmp_path / "si.toml"
    path.write_text(SI_TOML)
    cfg = load_config(path)
    a = cfg.admittance
    assert a.M_d == (0.2, 0.2, 0.2, 2.0, 2.0, 2.0)
    assert a.K_d == (200.0, 200.0, 200.0, 2000.0, 2000.0, 2000.0)
    b_rot, b_trans = 2 * 0.7 * math.sqrt(50 * 0.05), 2 * 1.0 * math.sqrt(500 * 0.5)
    assert a.B_d == pytest.approx((4 * b_rot,) * 3 + (4 * b_trans,) * 3, rel=1e-15)
    # the resolved configuration holds only the DQ-log form: manifests, trial requests, to_toml
    assert "si" not in cfg.to_dict()["admittance"]
    fields = common_fields(cfg)
    assert fields["admittance"] == {"M_d": list(a.M_d), "B_d": list(a.B_d), "K_d": list(a.K_d)}
    request = TrialRequest(id="t", experiment="simulate", controller="tac", q0=(0.0,) * 7, q_d=None,
                           duration=1.0, seed=0, **fields)
    assert request.admittance["K_d"] == list(a.K_d)
    text = to_toml(cfg)
    assert "stiffness [500, 500, 500, 50, 50, 50] N/m | N m/rad" in text  # the SI equivalent, as a comment
    back = tmp_path / "back.toml"
    back.write_text(text)
    assert load_config(back) == cfg


def test_si_keys_as_overrides_and_merged_with_a_file(tmp_path):
    cfg = load_config(overrides={"admittance.si.stiffness": [400, 400, 400, 40, 40, 40]})
    a = cfg.admittance
    assert a.K_d == (160.0,) * 3 + (1600.0,) * 3
    assert a.M_d == (1.5,) * 6 and a.B_d == (300.0,) * 6  # omitted: the paper's (0.375 kg, 75 N s/m)
    path = tmp_path / "si.toml"
    path.write_text(SI_TOML)
    merged = load_config(path, {"admittance.si.stiffness": [100, 100, 100, 10, 10, 10]})
    assert merged.admittance.K_d == (40.0,) * 3 + (400.0,) * 3
    assert merged.admittance.M_d == (0.2,) * 3 + (2.0,) * 3  # the file's mass stays
    # the paper's values written out (M_d = 1.5 ...) do not conflict with an SI table
    default = tmp_path / "default.toml"
    default.write_text(to_toml(ExperimentConfig()))
    assert load_config(default, {"admittance.si.stiffness": [400] * 3 + [40] * 3}).admittance == a


@pytest.mark.parametrize(
    "overrides, named",
    [
        ({"admittance.si.stiffness": [500] * 6, "admittance.K_d": 200}, "admittance.K_d = 200 and [admittance.si] are mutually exclusive"),
        ({"admittance.si.mass": [1] * 6, "admittance.B_d": [1, 2, 3, 4, 5, 6]}, "admittance.B_d = [1, 2, 3, 4, 5, 6] and [admittance.si]"),
        ({"admittance.si.stifness": [500] * 6}, "unknown key admittance.si.stifness; allowed keys in [admittance.si]: mass, stiffness, damping, damping_ratio"),
        ({"admittance.si.stiffness": [500, 500, -1, 50, 50, 50]}, "admittance.si.stiffness[2] (z) = -1.0 N/m: must be > 0"),
        ({"admittance.si.stiffness": [500] * 5}, "admittance.si.stiffness must be 6 numbers"),
        ({"admittance.si.mass": 1.0}, "ambiguous"),
        ({"admittance.si.damping_ratio": [1, 1, 1, 1, 1, 0]}, "admittance.si.damping_ratio[5] (rz) = 0.0: must be > 0"),
        ({"admittance.si.damping": [1] * 6, "admittance.si.damping_ratio": [1] * 6}, "admittance.si.damping or admittance.si.damping_ratio, not both"),
        ({"admittance.si.stiffness": ["x"] * 6}, "admittance.si.stiffness must be 6 numbers"),
        ({"admittance.si.stiffness": [1e12] * 6}, "admittance.si.stiffness[0] (x) = 1e+12 N/m is out of range"),
        ({"admittance.si.mass": [1e-9] * 6, "admittance.si.stiffness": [1e9] * 6}, "too stiff for Ts = 0.005 s"),
    ],
)
def test_si_errors_name_the_key(overrides, named):
    with pytest.raises(ConfigError) as exc:
        load_config(overrides=overrides)
    assert named in str(exc.value)


def test_si_table_of_the_wrong_type(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[admittance]\nsi = 3\n")
    with pytest.raises(ConfigError, match=r"admittance.si has the wrong type \(int: 3\)"):
        load_config(path)


# -- every command takes the SI gains: --mass, --stiffness, --damping | --damping-ratio ----------

SI_ARGS = ["--stiffness", "500", "400", "300", "50", "40", "30", "--damping-ratio", "1", "1", "1", "0.7", "0.7", "0.7"]


def _expected_dq_log():
    """docs/GAINS.md, computed here: K_d = 4 k and B_d = 4 × 2 ζ √(k m) (m the paper's 0.375),
    rotation first."""
    k = [500.0, 400.0, 300.0, 50.0, 40.0, 30.0]
    zeta = [1.0, 1.0, 1.0, 0.7, 0.7, 0.7]
    b = [2 * z * math.sqrt(kk * 0.375) for z, kk in zip(zeta, k)]
    rot_first = lambda v: [4 * x for x in (*v[3:], *v[:3])]  # noqa: E731
    return rot_first(k), rot_first(b)


@pytest.mark.parametrize("command", ["reproduce", "wrench", "campaign", "contact", "config", "sweep"])
def test_every_experiment_command_takes_si_gains(command):
    """The options parse on every command and resolve to the DQ-log gains of the configuration."""
    from dqadmittance.cli import build_parser
    from dqadmittance.experiments.commands import _config_from_args, si_gain_overrides

    argv = [command, *SI_ARGS] + (["--grid", "campaign.sigma=0.3,0.4"] if command == "sweep" else [])
    args = build_parser().parse_args(argv)
    K_d, B_d = _expected_dq_log()
    if command == "sweep":  # its points' base: the same overrides
        cfg = load_config(overrides=si_gain_overrides(args))
    else:
        cfg = _config_from_args(args, None)
    assert list(cfg.admittance.K_d) == K_d
    assert cfg.admittance.B_d == pytest.approx(B_d, rel=1e-15)


def test_wrench_run_with_si_gains_stores_the_dq_log_gains(tmp_path, capsys):
    import json

    from dqadmittance.cli import main

    out = tmp_path / "w"
    rc = main(["wrench", "--quick", *SI_ARGS, "--set", "wrench.duration=0.05", "--set", "wrench.remove_time=0.03",
               "--set", "wrench.controllers=['tpid']", "--out", str(out), "--no-progress", "-j", "1"])
    assert rc == 0, capsys.readouterr().err
    K_d, B_d = _expected_dq_log()
    stored = json.loads((out / "manifest.json").read_text())["config_key"]["admittance"]
    assert stored["K_d"] == K_d and stored["B_d"] == pytest.approx(B_d, rel=1e-15)


def test_the_paper_reproduction_keeps_its_dq_log_gains():
    a = load_config().admittance
    assert (a.M_d, a.B_d, a.K_d) == (1.5, 300.0, 100.0)
