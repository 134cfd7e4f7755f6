"""Every schedule of a trial is treated alike: one that starts at or after the end of the trial
(a push, a payload, a sensor fault, a move, a waypoint) is refused with a message, never run as
a trial in which it silently never happens."""

from __future__ import annotations

from pathlib import Path

import pytest

from dqadmittance import cli
from dqadmittance.errors import InvalidInputError
from dqadmittance.sim.trial import TrialSpec

Q_D = [0.1, 0.6, 1.6, -1.4, 0.1, 0.1, 0.1]

LATE = [
    ("push", dict(push=[{"kind": "step", "t": 0.2, "f": [0, 0, -5]}]), "push"),
    ("payload", dict(payload={"mass": 0.5, "t_on": 0.2}), "t_on"),
    ("sensor fault", dict(sensor_faults=[{"kind": "ft_spike", "time": 0.2, "magnitude": 5.0}]), "sensor fault"),
    ("minjerk move", dict(trajectory={"kind": "minjerk", "goal": {"q": Q_D}, "duration": 1.0, "t_start": 0.2}), "t_start"),
    ("minjerk move long after", dict(trajectory={"kind": "minjerk", "goal": {"q": Q_D}, "duration": 1.0, "t_start": 5.0}), "t_start"),
    ("circle", dict(trajectory={"kind": "circle", "radius": 0.05, "period": 5.0, "t_start": 0.3}), "t_start"),
    ("waypoint", dict(trajectory={"kind": "waypoints", "points": [{"t": 0.1, "q": Q_D}, {"t": 0.5, "q": Q_D}]}), "waypoint"),
]


@pytest.mark.parametrize("what, fields, needle", LATE, ids=[c[0] for c in LATE])
def test_a_schedule_at_or_after_the_end_is_refused(what, fields, needle):
    with pytest.raises(InvalidInputError, match=needle) as err:
        TrialSpec(controller="tac", duration=0.2, testbed="lwr4", **fields)
    assert "end of the trial" in str(err.value) or "after the trial" in str(err.value)


IN_TIME = [
    ("push", dict(push=[{"kind": "step", "t": 0.1, "f": [0, 0, -5]}])),
    ("minjerk move", dict(trajectory={"kind": "minjerk", "goal": {"q": Q_D}, "duration": 1.0, "t_start": 0.1})),
    ("circle", dict(trajectory={"kind": "circle", "radius": 0.05, "period": 5.0, "t_start": 0.1})),
    ("waypoint at the end", dict(trajectory={"kind": "waypoints", "points": [{"t": 0.1, "q": Q_D}, {"t": 0.2, "q": Q_D}]})),
]


@pytest.mark.parametrize("what, fields", IN_TIME, ids=[c[0] for c in IN_TIME])
def test_a_schedule_before_the_end_is_accepted(what, fields):
    spec = TrialSpec(controller="tac", duration=0.2, testbed="lwr4", **fields)
    assert spec.steps == 40


@pytest.mark.parametrize("kind, extra", [
    ("minjerk", ["--target-offset", "0.3", "-0.2", "0.2", "0.3", "-0.3", "0.2", "0.4"]),
    ("circle", []),
])
@pytest.mark.parametrize("start", ["5", "0.2"])
def test_simulate_refuses_a_move_that_starts_after_the_end(kind, extra, start, tmp_path, capsys):
    argv = ["simulate", "--duration", "0.2", "--trajectory", kind, *extra, "--move-start", start,
            "--no-snapshot", "--quiet", "--out", str(tmp_path)]
    rc = cli.main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    assert err.strip().startswith("dqadmittance: error:") and len(err.strip().splitlines()) == 1, err
    assert "--move-start" in err and "--duration" in err, err
    assert not list(Path(tmp_path).iterdir())  # nothing was run or written
