"""The command line explains itself: python -m, --version, help with examples, simulate's task,
options, units and aliases, the model card's two cond(M), report of a simulate output."""

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dqadmittance
from dqadmittance.cli import build_parser, main
from dqadmittance.sim.trial import TrialLog

SRC = str(Path(dqadmittance.__file__).resolve().parents[1])
SIM = ["simulate", "--duration", "0.1", "--no-snapshot", "--no-progress"]


def _run(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_python_dash_m_and_version():
    env = dict(os.environ, PYTHONPATH=SRC)
    run = subprocess.run([sys.executable, "-m", "dqadmittance", "--version"], capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"dqadmittance {dqadmittance.__version__}"


def test_top_level_help_is_plain_text_with_examples():
    text = build_parser().format_help()
    assert "``" not in text and ":class:" not in text
    assert "examples:" in text and "dqadmittance reproduce --quick" in text and "exit status" in text
    for command in ("model", "simulate", "reproduce", "report", "config"):
        assert command in text


def test_every_option_of_every_command_has_a_help_text():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    for name, p in sub.choices.items():
        for action in p._actions:
            if action.help is None:
                pytest.fail(f"{name} {'/'.join(action.option_strings) or action.dest} has no help text")


def test_model_card_shows_link_side_and_controller_model_conditioning(capsys):
    rc, out, _ = _run(["model", "lwr4", "--samples", "20", "--seed", "1"], capsys)
    assert rc == 0
    rows = re.findall(r"at q\(0\) (\S+)", out)
    assert len(rows) == 2
    link, with_armature = map(float, rows)
    assert 1e4 < link < 3e4 and 10 < with_armature < 30  # 1.6e4 and 19.7 (the paper's Fig. 8: ~20)
    assert "armature 0 (link side only)" in out and "armature 0.1 kg m^2 (the experiments' controller model)" in out
    assert "Why two values" in out
    rc, out, _ = _run(["model", "lwr4", "--samples", "20", "--armature", "0.1"], capsys)
    assert rc == 0 and len(re.findall(r"at q\(0\)", out)) == 1  # already the experiments' armature


def test_config_toml_names_the_commands_that_take_it(capsys, tmp_path):
    rc, out, _ = _run(["config"], capsys)
    assert rc == 0
    header = "".join(line for line in out.splitlines(True) if line.startswith("#"))[:400]
    assert "dqadmittance --config" not in out
    assert "reproduce | wrench | campaign" in header and "simulate" in header
    (tmp_path / "c.toml").write_text(out)
    parser = build_parser()
    for command in ("reproduce", "wrench", "campaign", "simulate"):
        extra = ["--out", str(tmp_path)] if command == "simulate" else []
        assert parser.parse_args([command, "--config", str(tmp_path / "c.toml"), *extra]).config == str(tmp_path / "c.toml")


def test_simulate_says_what_it_does_with_units(tmp_path, capsys):
    rc, out, err = _run([*SIM, "--out", str(tmp_path)], capsys)
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[0].startswith("task: hold the start pose x_d = x(0) = fkm(q0)")
    assert "tac on the mujoco plant (testbed lwr4), 0.1 s at Ts = 5 ms" in lines[0]
    assert "d = |x - x_c|, the vec8 norm of effector pose minus compliant pose (dimensionless)" in out
    assert re.search(r"saturated steps \d+ of 20 +\(control periods in which at least one joint torque was clipped to tau_max\)", out)
    log = TrialLog.load(tmp_path / "trial-tac-seed0.npz")
    final_d = re.search(r"final d (\S+),", out).group(1)
    assert float(final_d) == pytest.approx(log.d[-1], rel=1e-3)


def test_simulate_moves_to_a_target(tmp_path, capsys):
    offset = ["0.2", "0", "0", "0", "0", "0", "0"]
    rc, out, err = _run([*SIM, "--duration", "3", "--plant", "ideal", "--target-offset", *offset, "--out", str(tmp_path)], capsys)
    assert rc == 0, err
    assert "free motion from q0 = [0, 0.5, 1.57, -1.57, 0, 0, 0] rad to x_d = fkm(q_d), q_d = [0.2, 0.5," in out
    log = TrialLog.load(tmp_path / "trial-tac-seed0.npz")
    q_d = np.array(log.meta["spec"]["q_d"])
    np.testing.assert_allclose(q_d, np.array(log.meta["spec"]["q0"]) + [0.2, 0, 0, 0, 0, 0, 0])
    e = np.minimum(np.linalg.norm(log.x - log.x_d, axis=1), np.linalg.norm(log.x + log.x_d, axis=1))
    # x_c approaches x_d with the admittance's slow pole, s ≈ −K_d/B_d = −1/3 1/s (1.5 s² + 300 s + 100):
    # e(3 s)/e(0) ≈ exp(−1) = 0.37; the arm lags x_c a little (measured 0.40)
    assert 0.3 < e[-1] / e[0] < 0.5
    with pytest.raises(SystemExit) as exit_:  # argparse: the two targets exclude each other
        main([*SIM, "--target-q", *offset, "--target-offset", *offset, "--out", str(tmp_path)])
    assert exit_.value.code == 2 and "not allowed with argument" in capsys.readouterr().err


def test_simulate_reads_the_configuration_sections(tmp_path, capsys):
    from dqadmittance.experiments.config import load_config

    cfg = load_config(overrides={"admittance.K_d": [50, 50, 50, 200, 200, 200], "gains.K_Pq": 30.0, "tac.alpha": 0.7})
    (tmp_path / "c.toml").write_text(cfg.to_toml())
    rc, _, err = _run([*SIM, "--config", str(tmp_path / "c.toml"), "--set", "sim.testbed.ft_filter_hz=10",
                       "--set", "admittance.B_d=250", "--out", str(tmp_path / "a")], capsys)
    assert rc == 0, err
    spec = TrialLog.load(tmp_path / "a" / "trial-tac-seed0.npz").meta["spec"]
    assert spec["K_d"] == [50.0, 50.0, 50.0, 200.0, 200.0, 200.0] and spec["B_d"] == 250.0
    assert spec["controller_options"]["K_Pq"] == 30.0 and spec["controller_options"]["alpha"] == 0.7
    assert spec["testbed"]["ft_filter_hz"] == 10.0
    rc, _, err = _run([*SIM, "--set", "campaign.sigma=0.3", "--out", str(tmp_path / "b")], capsys)
    assert rc == 2 and "simulate reads only the sim, admittance, gains, tac, task sections" in err


def test_old_option_names_still_work_and_give_the_same_trial(tmp_path, capsys):
    new = [*SIM, "--duration", "0.3", "--payload", "0.44", "--attach-time", "0.1", "--remove-time", "0.2",
           "--set", "sim.testbed.ft_filter_hz=10"]
    old = ["simulate", "--duration", "0.3", "--no-snapshot", "--quiet", "--payload", "0.44", "--attach", "0.1",
           "--detach", "0.2", "--set-testbed", "ft_filter_hz=10"]
    assert _run([*new, "--out", str(tmp_path / "new")], capsys)[0] == 0
    assert _run([*old, "--out", str(tmp_path / "old")], capsys)[0] == 0
    a = TrialLog.load(tmp_path / "new" / "trial-tac-seed0.npz")
    b = TrialLog.load(tmp_path / "old" / "trial-tac-seed0.npz")
    assert a.equals(b)
    assert a.meta["spec"]["payload"]["t_off"] == 0.2
    help_text = build_parser()._subparsers._group_actions[0].choices["simulate"].format_help()
    assert "--quiet" not in help_text and "--no-progress" in help_text  # the old name is a hidden alias


def test_report_of_a_simulate_output(tmp_path, capsys):
    rc, _, err = _run([*SIM, "--out", str(tmp_path)], capsys)
    assert rc == 0, err
    rc, out, err = _run(["report", str(tmp_path)], capsys)
    assert rc == 0, err
    page = (tmp_path / "report" / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 3
    for needle in ("Error norm d(t)", "External wrench", "Conditioning", "trial-tac-seed0", "saturated steps"):
        assert needle in page
    for stem in ("trial_error_norm", "trial_wrench", "trial_conditioning"):
        assert (tmp_path / "report" / "figures" / f"{stem}.png").stat().st_size > 1000
    rc, _, err = _run(["report", str(tmp_path / "report" / "figures")], capsys)
    assert rc == 2 and "simulate --out folder (trial-*.npz)" in err


# --------------------------------------------------------------------------------------------
# exit status: each code of docs/GUIDE.md's table, from a real short run

ROOT = Path(__file__).resolve().parents[1]
# TPID with the paper's gains on the plant without rotor inertia diverges within a few steps (docs/DEPARTURES.md)
# no armature: TPID's paper gains are unstable; the diverging mode starts from the reading's bias
# (with the calibrated sensor's ~1e-3 N residual, Coulomb friction holds the hold pose for 10 s)
DIVERGES = ["--set", "sim.testbed.rotor_inertia_fraction=0", "--set", "sim.testbed.controller_armature=0",
            "--set", "sim.testbed.tool_compensation=exact"]
SMALL_CAMPAIGN = ["campaign", "--quick", "--trials-per-start", "1", "--duration", "1", "--set", 'campaign.controllers=["tpid"]',
                  "--jobs", "1", "--no-progress"]


def test_the_exit_status_is_documented_the_same_everywhere():
    guide = (ROOT / "docs" / "GUIDE.md").read_text(encoding="utf-8")
    section = guide[guide.index("## Exit status"):]
    section = section[:section.index("\n## ")]
    rows = [line.split("|")[1].strip() for line in section.splitlines() if re.match(r"\| \d+ \|", line)]
    assert rows == ["0", "1", "2", "130", "143"]
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    line = " ".join(readme[readme.index("Exit status: 0 done"):].split("docs/GUIDE.md")[0].split())
    for claim in ("0 done (in an experiment, diverged and stopped trials are results, not errors)",
                  "1 `simulate`'s trial diverged or stopped, or an experiment's trial raised an error (rerun to retry)",
                  "2 bad input", "130 Ctrl-C", "143 SIGTERM"):
        assert claim in line, line
    epilog = " ".join(build_parser().epilog.split())
    assert "0 done (an experiment's diverged or stopped trials are results, not errors)" in epilog
    assert "1 simulate's trial diverged or stopped, or an experiment's trial raised an error" in epilog


def test_simulate_exit_status_1_when_the_trial_diverges_and_2_for_an_existing_output(tmp_path, capsys):
    argv = ["simulate", "--controller", "tpid", "--duration", "1", *DIVERGES, "--no-snapshot", "--no-progress",
            "--out", str(tmp_path)]
    rc, out, err = _run(argv, capsys)
    assert rc == 1 and "dqadmittance: trial diverged at step" in err and "tpid diverged:" in out
    log = TrialLog.load(tmp_path / "trial-tpid-seed0.npz")  # the partial log is kept
    assert log.meta["status"] == "diverged" and 0 < len(log) < 200
    rc, _, err = _run(argv, capsys)  # the same again: its log is there, no --force
    assert rc == 2 and err.startswith("dqadmittance: error:") and "--force" in err
    rc, _, err = _run(["simulate", "--duration", "-1", "--out", str(tmp_path / "b")], capsys)
    assert rc == 2 and err.strip() == "dqadmittance: error: duration must be a positive finite number, got -1.0"


def test_an_experiment_whose_trials_diverge_exits_0(tmp_path, capsys):
    """Diverged trials are results: the campaign and the sweep finish with exit status 0."""
    rc, out, err = _run([*SMALL_CAMPAIGN, *DIVERGES, "--out", str(tmp_path / "c")], capsys)
    assert rc == 0, err
    assert "campaign: 3/3 trials finished, 3 run now in" in out and ", 3 diverged" in out
    assert "FAILED" not in out and "retry" not in err
    rc, out, err = _run(["sweep", "--grid", "sim.testbed.controller_armature=0,0.01", "--set", "sim.testbed.rotor_inertia_fraction=0",
                         "--set", "campaign.trials_per_start=1", "--set", "campaign.duration=1",
                         "--set", 'campaign.controllers=["tpid"]', "--jobs", "1", "--no-progress", "--no-report",
                         "--out", str(tmp_path / "s")], capsys)
    assert rc == 0, err
    assert out.count("3/3 trials finished") == 2 and out.count(", 3 diverged") == 2 and "study: 6/6 trials finished" in out


def test_an_experiment_with_a_trial_that_raises_exits_1_and_the_rerun_retries_it(tmp_path, capsys, monkeypatch):
    """A real campaign in this process (``--jobs 1``) in which one trial raises (injected here:
    the stand-in for a crash in a trial): exit 1, its error recorded; the same command again
    runs only that trial and exits 0."""
    from dqadmittance.experiments import sim_adapter

    real = sim_adapter.run_request
    broken = {}

    def run_request(request, **kwargs):
        if not broken:
            broken["id"] = request.id
            raise RuntimeError("injected: the trial function crashed")
        return real(request, **kwargs)

    monkeypatch.setattr(sim_adapter, "run_request", run_request)
    argv = [*SMALL_CAMPAIGN, "--out", str(tmp_path)]
    rc, out, err = _run(argv, capsys)
    assert rc == 1
    assert "campaign: 2/3 trials finished" in out and f"FAILED {broken['id']}: RuntimeError: injected" in out
    assert "1 FAILED (rerun to retry; see trials/*.error.json)" in out
    assert (tmp_path / "trials" / f"{broken['id']}.error.json").is_file()
    rc, out, err = _run(argv, capsys)
    assert rc == 0, err
    assert "campaign: 3/3 trials finished, 2 from earlier runs, 1 run now in" in out


def _start(args: list[str]) -> subprocess.Popen:
    """The real command line in a child whose SIGINT is the default (it may be ignored where the
    suite itself was started in the background), so that Python turns Ctrl-C into KeyboardInterrupt."""
    env = dict(os.environ, PYTHONPATH=SRC)
    return subprocess.Popen([sys.executable, "-m", "dqadmittance", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


@pytest.mark.parametrize("sig, status, message", [(signal.SIGINT, 130, "dqadmittance: interrupted"),
                                                  (signal.SIGTERM, 143, "dqadmittance: terminated (SIGTERM)")])
def test_simulate_stopped_by_a_signal_exits_128_plus_its_number(tmp_path, sig, status, message):
    proc = _start(["simulate", "--duration", "300", "--no-snapshot", "--no-progress", "--out", str(tmp_path)])
    try:
        assert proc.stdout.readline().startswith("task: ")  # printed as the trial starts
        time.sleep(0.3)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == status == 128 + sig, err
    assert err.strip().endswith(message), err
    assert not list(tmp_path.iterdir())  # the trial is abandoned: no log written


def test_ctrl_c_stops_a_campaign_with_exit_status_130_keeping_the_finished_trials(tmp_path):
    """(SIGTERM, 143, is tested the same way in tests/faults/test_kill_resume.py.)"""
    proc = _start(["campaign", "--quick", "--set", "campaign.duration=2", "--jobs", "2", "--no-progress", "--out", str(tmp_path)])
    try:
        t0 = time.monotonic()
        while not list((tmp_path / "trials").glob("*.json")) and proc.poll() is None and time.monotonic() - t0 < 120:
            time.sleep(0.05)
        assert proc.poll() is None, "the campaign ended before it could be interrupted"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "every finished trial is stored" in err and "run the same command again to resume" in err
    assert 1 <= len(list((tmp_path / "trials").glob("*.json"))) < 18
