"""Fixtures shared by the trial-loop tests."""

import pytest

from dqadmittance.sim import trial


@pytest.fixture
def loops_run(monkeypatch):
    """Which loop class ran each trial ("core", "fused" or "object"), in order."""
    ran = []
    for cls, label in ((trial._CoreLoop, "core"), (trial._FusedLoop, "fused"), (trial._ObjectLoop, "object")):
        original = cls.__dict__["run"]

        def run(self, *args, _original=original, _label=label, **kwargs):
            ran.append(_label)
            return _original(self, *args, **kwargs)

        monkeypatch.setattr(cls, "run", run)
    return ran
