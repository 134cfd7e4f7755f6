"""Simulated testbed: plants (ideal, MuJoCo LWR4+), estimator, safety, trial loop, rendering.

Importing this package sets ``MUJOCO_GL=osmesa`` when the variable is unset and no display is
available (headless Linux), so MuJoCo's offscreen renderer can work; an explicit value is kept.
Submodules are imported lazily (``from dqadmittance.sim.trial import run_trial``) so importing
the plant interface does not load MuJoCo.
"""

from __future__ import annotations

import os
import sys

if sys.platform.startswith("linux") and "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "osmesa"
