"""Run every benchmark (results in docs/BENCHMARKS.md)."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
for script, args in (("bench_floor.py", []), ("bench_core_trial.py", []), ("bench_control_step.py", []), ("bench_trial.py", []),
                     ("bench_reproduce.py", ["--full"])):
    print(f"== {script}", flush=True)
    subprocess.run([sys.executable, str(HERE / script), *args], check=True)
