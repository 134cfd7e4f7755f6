"""The reliability documentation says what the code does: every sensor-fault kind is described,
and docs/URDF.md names the route a trial takes to a URDF arm (issue 18, item 7)."""

from __future__ import annotations

import re
from pathlib import Path

from dqadmittance.robots.urdf import lwr4_urdf
from dqadmittance.sim.safety import FAULT_KINDS, SensorFault
from dqadmittance.sim.trial import TrialSpec

DOCS = Path(__file__).resolve().parents[2] / "docs"


def test_reliability_doc_has_a_row_for_every_sensor_fault_kind():
    text = (DOCS / "RELIABILITY.md").read_text(encoding="utf-8")
    rows = set(re.findall(r"^\| `(\w+)` \|", text, re.M))
    assert rows == set(FAULT_KINDS), (rows, FAULT_KINDS)
    for kind in FAULT_KINDS:  # every documented kind is one the code accepts
        SensorFault(kind, time=0.0, magnitude=0.0 if kind in ("ft_dropout", "encoder_freeze") else 1.0)


def test_urdf_doc_shows_a_trial_spec_naming_a_urdf_arm_and_that_it_works(tmp_path):
    text = (DOCS / "URDF.md").read_text(encoding="utf-8")
    assert "cannot name a URDF arm" not in text
    assert 'TrialSpec(robot="arm.urdf", robot_effector="tool0", testbed="urdf")' in text
    path = tmp_path / "arm.urdf"
    path.write_text(lwr4_urdf())
    spec = TrialSpec(robot=str(path), robot_effector="flange", testbed="urdf", duration=0.1)
    assert spec.steps == 100  # a URDF arm's default Ts: 1 ms
