"""Write one section of docs/BENCHMARKS.md, replacing an earlier run of the same section."""

from __future__ import annotations

import datetime
import os
import platform
import re
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / "docs" / "BENCHMARKS.md"


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()}"


def write_section(title: str, body: str) -> Path:
    """Replace (or append) the ``## title`` section of docs/BENCHMARKS.md."""
    stamp = f"_Measured {datetime.date.today().isoformat()} on {machine()}._\n\n"
    section = f"## {title}\n\n{stamp}{body.rstrip()}\n"
    text = DOC.read_text() if DOC.exists() else "# Benchmarks\n\nShared, noisy machine: medians and ratios measured in one run.\n"
    pattern = re.compile(rf"^## {re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    if pattern.search(text):
        text = pattern.sub(lambda _: section + "\n", text)
    else:
        text = text.rstrip() + "\n\n" + section
    DOC.parent.mkdir(parents=True, exist_ok=True)
    DOC.write_text(text)
    return DOC
