"""The example scripts run and print what they promise (short horizon)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ideal_plant_example_runs():
    out = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "ideal_plant_closed_loop.py"), "--duration", "2"],
        capture_output=True, text=True, timeout=300, check=True,
    ).stdout
    for name in ("tidfl", "tpid", "tac"):
        assert f"{name}: d(T) =" in out
