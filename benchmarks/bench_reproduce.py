"""Benchmark: wall time of the reproduction and trials per minute, at two campaign sizes (the
cost grows linearly with trials), and optionally the full default run.

    python benchmarks/bench_reproduce.py [--full] [--jobs J]

Each size runs ``dqadmittance reproduce`` into a fresh temporary directory and reads its
``timing.json``. Writes the table to docs/BENCHMARKS.md.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import write_section  # noqa: E402


def run(args: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "dqadmittance.cli", "reproduce", "--out", tmp, "--no-progress", *args],
            check=True, stdout=subprocess.DEVNULL,
        )
        wall = time.perf_counter() - t0
        timing = json.loads((Path(tmp) / "timing.json").read_text())
    timing["command_wall_s"] = wall
    return timing


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--full", action="store_true", help="also the full default reproduction (a few minutes)")
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--from-timing", metavar="FILE", help="also report an existing full run's timing.json (e.g. results/timing.json)")
    parser.add_argument("--label", default="full default run", help="row label of --from-timing (say where it ran)")
    opts = parser.parse_args()
    jobs = ["--jobs", str(opts.jobs)] if opts.jobs else []
    sizes = [("1 pair per q0 (9 campaign trials)", ["--trials-per-start", "1"]), ("2 pairs per q0 (18 campaign trials)", ["--trials-per-start", "2"])]
    if opts.full:
        sizes.append(("full default (30 pairs, 90 campaign trials)", []))
    lines = [
        "`dqadmittance reproduce` (wrench experiment: 3 × 50 s; campaign trials of 75 s; analysis and report), "
        "MuJoCo `lwr4` preset, local process pool over all cores.",
        "",
        "| size | trials | trial wall [s] | analysis [s] | total [s] | trials / min |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for label, args in sizes:
        t = run(args + jobs)
        lines.append(
            f"| {label} | {t['trials_run']} | {t['trials_wall_s']:.1f} | {t['analysis_wall_s']:.1f} | "
            f"{t['total_wall_s']:.1f} | {t['trials_per_minute']:.1f} |"
        )
        print(lines[-1], flush=True)
    if opts.from_timing:
        t = json.loads(Path(opts.from_timing).read_text())
        lines.append(
            f"| {opts.label} | {t['trials_run']} | {t['trials_wall_s']:.1f} | "
            f"{t['analysis_wall_s']:.1f} | {t['total_wall_s']:.1f} | {t['trials_per_minute']:.1f} |"
        )
    body = "\n".join(lines) + "\n\nTarget: whole default reproduction ≤ 5 minutes."
    print(f"written to {write_section('Reproduction wall time', body)}")


if __name__ == "__main__":
    main()
