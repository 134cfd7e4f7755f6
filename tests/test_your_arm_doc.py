"""docs/YOUR_ARM.md runs as printed: every command it shows (fenced lines and ``$`` lines with
their output, by the README's rules: tests/test_readme_commands.py) runs in document order in one
fresh folder holding links to ``examples/`` and ``tests/``, exits 0 and prints what the page
shows (words exact, each number within one unit of its last printed digit); its Python block runs
there too. The numbers themselves are checked against independent computations by
tests/test_examples.py (``your_arm.py --quick``)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_readme_commands import (
    TIMEOUT_S,
    assert_ran_as_printed,
    readme_commands,
    run_commands_upto,
)

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "YOUR_ARM.md"
TEXT = DOC.read_text(encoding="utf-8")
COMMANDS = readme_commands(TEXT)
PYTHON = re.findall(r"^```python\n(.*?)^```\n", TEXT, re.DOTALL | re.MULTILINE)


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.setdefault("MUJOCO_GL", "osmesa")
    env.setdefault("MPLBACKEND", "Agg")
    return env


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("your_arm")
    for name in ("examples", "tests"):
        (cwd / name).symlink_to(ROOT / name, target_is_directory=True)
    return cwd, {}


def _run_upto(session, index: int) -> subprocess.CompletedProcess:
    return run_commands_upto(COMMANDS, session, index, env=_env())


def test_the_page_shows_the_tutorial_and_its_commands():
    texts = [c.text for c in COMMANDS]
    assert texts[0] == "python examples/your_arm.py" and COMMANDS[0].output, texts
    assert any(t.startswith("dqadmittance simulate --robot tests/robots/data/fr3.urdf") for t in texts), texts
    assert "dqadmittance model tests/robots/data/fr3.urdf --effector fr3_hand_tcp" in texts
    assert "dqadmittance report results/examples/your_arm" in texts
    for c in COMMANDS:
        words = c.text.split()
        assert words[0] == "dqadmittance" or (words[0] == "python" and words[1].startswith("examples/")), c
    assert len(PYTHON) == 1
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "docs/YOUR_ARM.md" in readme[readme.index("## Where to go next"):]


@pytest.mark.parametrize("index", range(len(COMMANDS)), ids=[f"line{c.line}-{c.text.split()[1]}" for c in COMMANDS])
def test_doc_command_runs_as_printed(session, index):
    c = COMMANDS[index]
    done = _run_upto(session, index)
    assert_ran_as_printed(c, done, f"docs/YOUR_ARM.md line {c.line}: {c.text}")


def test_what_the_commands_write(session):
    cwd, _ = session
    _run_upto(session, len(COMMANDS) - 1)
    logs = cwd / "results" / "examples" / "your_arm"
    assert (logs / "trial-push.npz").is_file() and (logs / "trial-move.npz").is_file()
    assert (logs / "report" / "report.html").read_text(encoding="utf-8").lower().startswith("<!doctype html>")
    assert (cwd / "fr3-out" / "trial-tac-seed0.npz").is_file()


def test_doc_python_block_runs(session):
    cwd, _ = session
    script = cwd / "your_arm_block.py"
    script.write_text(PYTHON[0], encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], cwd=cwd, env=_env(), capture_output=True, text=True,
                          timeout=TIMEOUT_S, check=False)
    assert done.returncode == 0, f"{done.stdout}\n{done.stderr}"
    lines = done.stdout.splitlines()
    assert lines[0] == "{'stable': True, 'sampling': True, 'torque': True, 'admittance': False}", done.stdout
    m = re.fullmatch(r"ok (\d+) saturated steps of 2000", lines[1])
    assert m and int(m.group(1)) < 100, done.stdout  # under 5 %
