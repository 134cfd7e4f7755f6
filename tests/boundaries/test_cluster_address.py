"""A bad ``--cluster`` address fails fast, with one line on stderr (issue 18, item 2).

The real command line runs in a subprocess (a half-started Dask client used to hang 60 s in its
``__del__`` at interpreter exit and print "Exception ignored ... TimeoutError", so only a whole
process shows it).  Each run is timed from start to exit:

* a malformed address (no scheme, another scheme, no host, a port that is not an integer from
  1 to 65535) is refused before anything connects: exit 2 within :data:`MALFORMED_S`;
* an unreachable scheduler (a refused port, an unknown host) ends after ``--cluster-timeout``:
  exit 2 within that timeout + :data:`SLACK_S`; ``tls://`` without certificates at once;
* a bad ``--cluster-timeout`` (0, -1, nan, inf, over an hour, a word) is refused.

Nothing is written: the results folder is not created.  No mocks: a real port bound and closed
again, a host name under ``.invalid`` (reserved, never resolves), Dask's own parser and comm.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

# These bounds tell "refused at once" from the old hangs (61 s malformed, 31 s unreachable), not
# a speed target: measured 1.1-2.4 s malformed and timeout + 2 s unreachable on 2 idle cores; the
# margins leave room for a loaded machine (python start-up and Dask's imports take seconds there).
MALFORMED_S = 20.0  # python start-up, imports (Dask's too) and the check; no connection attempted
TIMEOUT_S = 2.0  # --cluster-timeout of the unreachable cases
SLACK_S = 12.0  # start-up and exit around the connect timeout (the old default alone was 30 s)
HUNG_S = 30.0  # a run still going after this long is a hang (the old code took 61 s)
ALLOWED = "allowed: SCHEME://HOST:PORT with SCHEME one of tcp, tls, ws, wss"


def _free_port() -> int:
    with socket.socket() as s:  # bound and closed: nobody listens on it, so it is refused
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run(args: list[str], cwd: Path) -> tuple[int, str, float]:
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    t0 = time.monotonic()
    try:
        proc = subprocess.run([sys.executable, "-m", "dqadmittance", *args], cwd=cwd, env=env,
                              capture_output=True, text=True, timeout=HUNG_S)
    except subprocess.TimeoutExpired as err:
        pytest.fail(f"dqadmittance {' '.join(args)} still running after {HUNG_S:g} s (a hang); stderr:\n{err.stderr}")
    return proc.returncode, proc.stderr, time.monotonic() - t0


def _one_line(stderr: str) -> str:
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and stderr.strip() == lines[0], stderr
    assert lines[0].startswith("dqadmittance: error: "), stderr
    return lines[0]


MALFORMED = [
    ("not an address", "no SCHEME://"),
    ("foo://127.0.0.1:8786", "unknown scheme 'foo://'"),
    ("tcp://host:notaport", "the port 'notaport' is not an integer"),
    ("tcp://:8786", "no host"),
    ("tcp://host:99999", "the port 99999 is not from 1 to 65535"),
    ("tcp://host:0", "the port 0 is not from 1 to 65535"),
    ("tcp://host", "no :PORT"),
    ("head-node:8786", "did you mean tcp://head-node:8786?"),
    ("inproc://10.0.0.1/1/1", "unknown scheme 'inproc://'"),
    ("", "must be a Dask scheduler address"),
]


@pytest.mark.parametrize("address, reason", MALFORMED, ids=[a or "empty" for a, _ in MALFORMED])
def test_a_malformed_address_is_refused_at_once(address, reason, tmp_path):
    out = tmp_path / "out"
    rc, err, wall = _run(["campaign", "--quick", "--no-progress", "--cluster", address, "--out", str(out)], tmp_path)
    line = _one_line(err)
    assert rc == 2, err
    assert repr(address) in line and reason in line and ALLOWED in line, line
    assert wall < MALFORMED_S, f"{wall:.1f} s"
    assert not out.exists()  # refused before anything was written


@pytest.mark.parametrize("command", ["reproduce", "wrench", "contact"])
def test_every_command_with_cluster_checks_the_address(command, tmp_path):
    out = tmp_path / "out"
    rc, err, wall = _run([command, "--quick", "--no-progress", "--cluster", "foo://127.0.0.1:8786", "--out", str(out)], tmp_path)
    line = _one_line(err)
    assert rc == 2 and "'foo://127.0.0.1:8786'" in line and ALLOWED in line, err
    assert wall < MALFORMED_S, f"{wall:.1f} s"
    assert not out.exists()


@pytest.mark.parametrize("kind", ["refused port", "unknown host"])
def test_an_unreachable_scheduler_fails_after_the_connect_timeout(kind, tmp_path):
    address = f"tcp://127.0.0.1:{_free_port()}" if kind == "refused port" else "tcp://no-such-host.invalid:8786"
    out = tmp_path / "out"
    rc, err, wall = _run(["campaign", "--quick", "--no-progress", "--cluster", address,
                          "--cluster-timeout", f"{TIMEOUT_S:g}", "--out", str(out)], tmp_path)
    line = _one_line(err)
    assert rc == 2, err
    assert f"cannot reach the Dask scheduler at {address!r} within {TIMEOUT_S:g} s" in line, line
    assert "--cluster-timeout" in line, line
    assert TIMEOUT_S - 0.5 < wall < TIMEOUT_S + SLACK_S, f"{wall:.1f} s"  # it waited for the scheduler, not longer
    assert not out.exists()


def test_tls_without_certificates_is_one_line_at_once(tmp_path):
    """Dask's Client raised a TypeError here: a traceback, exit 1, and the 60 s hang at exit."""
    address = f"tls://127.0.0.1:{_free_port()}"
    rc, err, wall = _run(["campaign", "--quick", "--no-progress", "--cluster", address, "--out", str(tmp_path / "out")], tmp_path)
    line = _one_line(err)
    assert rc == 2 and repr(address) in line and "TLS certificate" in line, err
    assert wall < MALFORMED_S, f"{wall:.1f} s"


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "1e308", "3601", "abc", ""])
def test_a_bad_cluster_timeout_is_refused(value, tmp_path):
    out = tmp_path / "out"
    rc, err, wall = _run(["campaign", "--quick", "--no-progress", "--cluster", "tcp://127.0.0.1:8786",
                          "--cluster-timeout", value, "--out", str(out)], tmp_path)
    assert rc == 2, err
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert "argument --cluster-timeout: expected a positive" in err and repr(value) in err, err
    assert wall < MALFORMED_S, f"{wall:.1f} s"
    assert not out.exists()


def test_cluster_timeout_needs_cluster(tmp_path):
    rc, err, _ = _run(["campaign", "--quick", "--no-progress", "--cluster-timeout", "2", "--out", str(tmp_path / "out")], tmp_path)
    assert rc == 2 and "--cluster-timeout applies to --cluster" in _one_line(err), err


def test_the_help_states_the_default_timeout():
    proc = subprocess.run([sys.executable, "-m", "dqadmittance", "campaign", "--help"], capture_output=True,
                          text=True, timeout=HUNG_S)
    text = " ".join(proc.stdout.split())
    assert proc.returncode == 0 and "--cluster-timeout S" in text and "(default 5, at most 3600)" in text, proc.stdout
