"""Every command the README prints runs, exactly as printed, and prints what the README shows.

The commands are taken from the README itself: each line of a fenced block (but the
``python`` snippet, which tests/test_readme.py runs) and each inline code span whose first word
is a shell program (``dqadmittance``, ``python``, ``make``, ``pip``, ...), and a ``$ `` line
with the lines below it as its printed output.  They run in document order — as a reader types
them, so ``dqadmittance report sim-out`` finds the folder the ``simulate`` above it wrote — in
one fresh temporary working directory holding a link to ``examples/`` (so that
``python examples/X.py`` resolves), with ``dqadmittance`` the venv's script beside
``sys.executable`` and ``python`` that interpreter.  Each must exit with status 0.  A command
shown with its output must print the same lines with the same words; its numbers are seeded
(the same run prints the same digits), so each may differ from the README's only by one unit in
its last printed digit — the most that a round-off difference between machines can move a
rounded number.

Two commands are not run here: ``make reproduce`` (the main job, the full reproduction) and
``make test`` (the suite that runs this module).  The README must name exactly those two as
setup commands, and any other program (``pip``, ``dask``, another ``make`` target, ...) is an
error here: a command the suite cannot run does not belong in the README (docs/ has them).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DQA = Path(sys.executable).parent / "dqadmittance"

#: The setup commands, not run here: the main job and the suite that runs this module.
SETUP = ("make reproduce", "make test")
#: First words that make a line or a code span a shell command.
PROGRAMS = {"dqadmittance", "python", "python3", "make", "pip", "pip3", "dask", "git", "cmake", "bash", "sh",
            "cd", "export", "sudo", "apt-get", "jupyter", "pytest"}
NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")
TIMEOUT_S = 300


@dataclass(frozen=True)
class Command:
    text: str  # as printed (a comment after # dropped)
    line: int  # README line number
    output: tuple[str, ...] | None = None  # the printed output below a "$ " line


def _is_command(text: str) -> bool:
    words = text.split()
    return bool(words) and (words[0] in PROGRAMS or bool(re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", words[0])))


def _strip_comment(text: str) -> str:
    return shlex.join(shlex.split(text, comments=True)) if "#" in text else text.strip()


def readme_commands(text: str) -> list[Command]:
    """The README's commands in document order: block lines, ``$`` lines with their output,
    and inline code spans (outside the blocks)."""
    found: list[Command] = []
    fence = re.compile(r"^```(\w*)\n(.*?)^```\n", re.S | re.M)
    pos = 0
    for block in fence.finditer(text):
        found += _span_commands(text[pos:block.start()], text[:pos].count("\n") + 1)
        pos = block.end()
        if block.group(1) == "python":  # the library snippet: tests/test_readme.py runs it
            continue
        first = text[:block.start(2)].count("\n") + 1
        lines = block.group(2).splitlines()
        if any(line.startswith("$ ") for line in lines):
            i = 0
            while i < len(lines):
                assert lines[i].startswith("$ "), f"README line {first + i}: output without a command above it"
                j = i + 1
                while j < len(lines) and not lines[j].startswith("$ "):
                    j += 1
                found.append(Command(_strip_comment(lines[i][2:]), first + i, tuple(lines[i + 1:j])))
                i = j
        else:
            found += [Command(_strip_comment(line), first + k) for k, line in enumerate(lines) if _is_command(line)]
    found += _span_commands(text[pos:], text[:pos].count("\n") + 1)
    return found


def _span_commands(chunk: str, first_line: int) -> list[Command]:
    out = []
    for m in re.finditer(r"`([^`]+)`", chunk):
        span = " ".join(m.group(1).split())  # a span may wrap a line
        if " " in span and _is_command(span):  # one word (`cmake`, `dqadmittance`) names a program
            out.append(Command(span, first_line + chunk[:m.start()].count("\n")))
    return out


COMMANDS = readme_commands(README.read_text(encoding="utf-8"))
RUN: list[Command] = []
for _c in COMMANDS:
    if _c.text not in SETUP and _c.text not in {r.text for r in RUN}:  # printed twice: run once
        RUN.append(_c)


def test_the_readme_names_exactly_the_two_setup_commands():
    """``make reproduce`` and ``make test`` are the README's setup — its first block, and the
    only ``make`` commands it prints.  Neither runs here: ``make reproduce`` is the main job,
    ``make test`` is the suite that runs this module (CI, ``.ci/run``, calls it)."""
    text = README.read_text(encoding="utf-8")
    first_block = re.search(r"^```\n(.*?)^```\n", text, re.S | re.M).group(1)
    assert [_strip_comment(line) for line in first_block.splitlines()] == list(SETUP)
    assert text.index(first_block) < text.index("## What you get")
    makes = sorted({c.text for c in COMMANDS if c.text.split()[0] == "make"})
    assert makes == sorted(SETUP), makes
    makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
    recipes = dict(re.findall(r"^(reproduce|test): .*\n\t(.+)$", makefile, re.M))
    assert "dqadmittance reproduce" in recipes["reproduce"] and "-m pytest" in recipes["test"], recipes
    assert re.search(r"^make test$", (ROOT / ".ci" / "run").read_text(encoding="utf-8"), re.M)


def test_every_printed_command_is_one_this_module_runs():
    assert len(RUN) >= 5
    for c in RUN:
        words = c.text.split()
        assert words[0] == "dqadmittance" or (words[0] == "python" and words[1].startswith("examples/")), (
            f"README line {c.line} prints `{c.text}`, which the suite cannot run: move it to docs/")


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """The reader's working directory and the results of the commands run so far (in order)."""
    cwd = tmp_path_factory.mktemp("readme")
    (cwd / "examples").symlink_to(ROOT / "examples", target_is_directory=True)
    return cwd, {}


def command_argv(text: str) -> list[str]:
    """A printed command line as run: ``dqadmittance`` the venv's script, ``python`` this Python."""
    argv = shlex.split(text)
    if argv[0] == "dqadmittance":
        argv[0] = str(DQA)
    elif argv[0] == "python":
        argv[0] = sys.executable
    return argv


def run_commands_upto(commands, session, index: int, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run ``commands[0..index]`` in order in the session's folder (each once), return the last."""
    cwd, done = session
    if env is None:
        env = dict(os.environ)
        env.setdefault("MUJOCO_GL", "osmesa")
        env.setdefault("MPLBACKEND", "Agg")
    for i in range(index + 1):
        if i not in done:
            done[i] = subprocess.run(command_argv(commands[i].text), cwd=cwd, env=env, capture_output=True, text=True,
                                     timeout=TIMEOUT_S)
    return done[index]


def _run_upto(session, index: int) -> subprocess.CompletedProcess:
    return run_commands_upto(RUN, session, index)


def assert_ran_as_printed(c, done: subprocess.CompletedProcess, where: str) -> None:
    """A printed command exited 0 without a traceback and printed what the page shows (or something)."""
    assert done.returncode == 0, f"{where}\nexit status {done.returncode}\n{done.stdout}\n{done.stderr}"
    assert "Traceback" not in done.stderr, f"{where}\n{done.stderr}"
    if c.output is not None:
        assert_same_output(c.output, done.stdout, where)
    else:
        assert done.stdout.strip(), f"{where}: printed nothing"


def _last_digit(number: str) -> float:
    """One unit in the last printed digit of ``number`` (``0.01969`` -> 1e-5, ``2.1e-04`` -> 1e-5)."""
    mantissa, _, exponent = number.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def assert_same_output(printed: tuple[str, ...], got: str, where: str) -> None:
    lines = got.splitlines()
    assert len(lines) == len(printed), f"{where}: {len(printed)} lines printed in the README, {len(lines)} now:\n{got}"
    for k, (want, have) in enumerate(zip(printed, lines)):
        assert NUMBER.split(" ".join(want.split())) == NUMBER.split(" ".join(have.split())), (
            f"{where}, output line {k + 1}:\nREADME: {want}\nnow:    {have}")
        for a, b in zip(NUMBER.findall(want), NUMBER.findall(have)):
            if re.fullmatch(r"[-+]?\d+", a):
                assert a == b, f"{where}, output line {k + 1}: {a} printed, now {b}\n{have}"
            else:
                assert abs(float(a) - float(b)) <= _last_digit(a) * (1 + 1e-9), (
                    f"{where}, output line {k + 1}: {a} printed, now {b} (more than one unit in the last digit)\n{have}")


@pytest.mark.parametrize("index", range(len(RUN)), ids=[f"line{c.line}-{c.text.split()[1] if len(c.text.split()) > 1 else c.text}"
                                                        for c in RUN])
def test_readme_command_runs_as_printed(session, index):
    c = RUN[index]
    done = _run_upto(session, index)
    assert_ran_as_printed(c, done, f"README line {c.line}: {c.text}")


def test_what_the_commands_write(session):
    """What the README says of its commands' files: the trial's log and picture, its report,
    the configuration file (after every command has run)."""
    cwd, _ = session
    _run_upto(session, len(RUN) - 1)
    texts = {c.text for c in RUN}
    assert any("--out sim-out" in t for t in texts) and "dqadmittance report sim-out" in texts
    assert (cwd / "sim-out" / "trial-tac-seed0.npz").is_file()
    assert (cwd / "sim-out" / "trial-tac-seed0.png").read_bytes()[:4] == b"\x89PNG"
    html = (cwd / "sim-out" / "report" / "report.html").read_text(encoding="utf-8")
    assert html.lower().startswith("<!doctype html>") and "trial report" in html
    if "dqadmittance config --write my.toml" in texts:
        import tomllib

        config = tomllib.loads((cwd / "my.toml").read_text(encoding="utf-8"))
        assert config["admittance"]["K_d"] == 100.0


def test_output_comparison_is_strict_about_words_and_digits():
    """The comparison used above: words must match, a number may move by one unit in its last
    printed digit and no more, an integer not at all."""
    printed = ("tac ok: 2000 steps", "  final d 0.01969, max d 2.1e-04")
    assert_same_output(printed, "tac ok: 2000 steps\n  final d 0.01970, max d 2.2e-04\n", "ok")
    for got in ("tac ok: 2001 steps\n  final d 0.01969, max d 2.1e-04\n",
                "tac ok: 2000 steps\n  final d 0.01967, max d 2.1e-04\n",
                "tac ok: 2000 steps\n  final d 0.01969, max d 2.3e-04\n",
                "tac diverged: 2000 steps\n  final d 0.01969, max d 2.1e-04\n",
                "tac ok: 2000 steps\n"):
        with pytest.raises(AssertionError):
            assert_same_output(printed, got, "bad")
