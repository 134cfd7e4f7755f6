"""Issue 19, item 2: with the inner-loop gains designed for the arm (inner_gains.design_gains, as
a trial resolves "auto"), the effector follows the admittance under a push — on the MuJoCo
testbed with each arm's preset and control period (LWR4+ ``lwr4`` 5 ms, Panda ``panda`` 1 ms,
FR3 with its hand and xArm7 as URDF arms, ``urdf`` 1 ms), from its hold pose.

A 10 N push along base x for 1.5 s against an SI admittance of 500 N/m (x_c yields 20 mm), then
1 s free. Target (the issue's): x's yield within 10 % of x_c's, ``|x − x_c| ≤ 2 mm`` at the end of
the push, torque saturated in fewer than 5 % of the steps. The measurement is the one of
benchmarks/inner_gains_table.py (docs/GAINS.md's table), which the last test runs.
"""

from __future__ import annotations

import io
import re
import warnings

import numpy as np
import pytest

from tests.benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def table():
    return load_benchmark("inner_gains_table")


@pytest.fixture(autouse=True)
def _quiet_urdf():
    with warnings.catch_warnings():  # the FR3's gripper joints are dropped with a URDFWarning
        warnings.simplefilter("ignore")
        yield


@pytest.mark.parametrize("robot", ["lwr4", "panda", "fr3", "xarm7"])
def test_effector_follows_the_admittance_with_the_designed_gains(table, robot):
    q = table.HORIZONS["quick"]
    for controller in ("tidfl", "tpid", "tac"):
        r = table.push_trial(robot, controller, "designed", q["push"], q["settle"])
        what = f"{robot} {controller}: {r}"
        assert r.status == "ok", what
        # the admittance itself: f / k = 20 mm (within the testbed's F/T bias, <= 0.2 N / 500 N/m)
        assert r.yield_c == pytest.approx(0.02, abs=4e-4), what
        assert abs(r.yield_x - r.yield_c) <= table.YIELD_TOLERANCE * r.yield_c, what
        assert r.end_push <= table.STEADY_DISTANCE, what
        assert r.saturation < table.SATURATION_SHARE, what
        assert table.meets_target(r)


def test_the_paper_gains_do_not_meet_the_target_on_the_panda(table):
    """What the issue reported (the Panda's effector yields twice as far as x_c): the paper's
    gains, unchanged, the default of the controllers."""
    q = table.HORIZONS["quick"]
    r = table.push_trial("panda", "tac", "paper", q["push"], q["settle"])
    assert r.status == "ok" and r.yield_x > 1.5 * r.yield_c and not table.meets_target(r)


def test_the_script_prints_the_rows_it_measured(table):
    out = io.StringIO()
    horizon = table.HORIZONS["quick"]
    lines = table.table(["panda"], ["tac"], horizon, out=out)
    assert out.getvalue().splitlines() == lines and len(lines) == 4  # header, rule, paper, designed
    designed = lines[3].split("|")[1:-1]
    assert [c.strip() for c in designed[:3]] == ["Panda", "TAC", "designed"]
    r = table.push_trial("panda", "tac", "designed", horizon["push"], horizon["settle"])
    m = table.move_trial("panda", "tac", "designed", horizon["move"])
    cells = [c.strip() for c in designed]
    assert float(cells[4]) == pytest.approx(1e3 * r.yield_c, abs=0.005)
    assert float(cells[5]) == pytest.approx(1e3 * r.yield_x, abs=0.005)
    assert float(cells[6]) == pytest.approx(1e3 * r.end_push, abs=0.005)
    assert int(cells[10]) == r.overspeed
    assert cells[11] == "met"
    assert float(cells[12]) == pytest.approx(1e3 * m.max_error, abs=0.005)
    assert re.fullmatch(r"[0-9.]+ \((torque|sampling|max_bandwidth)\)", cells[3])
    assert float(cells[9].rstrip(" %")) == pytest.approx(100 * r.saturation, abs=0.05)
    assert np.isfinite(m.final_error)
