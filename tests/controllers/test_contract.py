"""One behavioural contract for every inner loop."""

import numpy as np
import pytest
from dqrobotics import P

from dqadmittance.admittance import Admittance
from dqadmittance.controllers import CONTROLLERS, make_controller
from dqadmittance.errors import InvalidInputError, NonFiniteError, UnknownNameError

from .loop import Q0, TOLERANCES

NAMES = sorted(CONTROLLERS)


def _reference_at(robot, q):
    x = robot.fkm(q)
    adm = Admittance()
    adm.reset(x, x)
    return adm.step(x, np.zeros(8), np.zeros(8), np.zeros(6), P(x))


@pytest.mark.parametrize("name", NAMES)
def test_equilibrium_gives_gravity_torque(arm, name):
    """At x = x_c, at rest, zero wrench: the command is exactly the gravity torque."""
    terms = arm.terms(Q0, np.zeros(7))
    cmd = make_controller(name).step(Q0, np.zeros(7), _reference_at(arm, Q0), terms, 0)
    assert np.abs(cmd.tau - terms.g).max() < 1e-10


@pytest.mark.parametrize("name", NAMES)
def test_converges_on_ideal_plant(converged_runs, name):
    log, tol = converged_runs[name], TOLERANCES[name]
    assert log.t[-1] == pytest.approx(30.0 - 0.005)
    assert np.all(np.isfinite(log.d))
    assert log.d.max() < tol["max_d"]  # bounded tracking error
    assert log.d[-1] < tol["final_d"]
    assert log.e_d[-1] < tol["final_xd"]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    "q, dq",
    [
        (np.zeros(7), np.zeros(7)),  # fully stretched: a kinematic singularity
        (Q0, np.full(7, 5.0)),  # fast
        (Q0 + 2.0, -np.full(7, 2.0)),  # far from the reference
    ],
)
def test_finite_output_on_bad_but_finite_inputs(arm, name, q, dq):
    cmd = make_controller(name).step(q, dq, _reference_at(arm, Q0), arm.terms(q, dq), 0)
    assert np.all(np.isfinite(cmd.tau))
    for value in cmd.diagnostics.values():
        assert np.all(np.isfinite(np.asarray(value, dtype=float)))


@pytest.mark.parametrize("name", NAMES)
def test_non_finite_input_raises_with_step(arm, name):
    terms = arm.terms(Q0, np.zeros(7))
    ref = _reference_at(arm, Q0)
    bad = Q0.copy()
    bad[2] = np.nan
    with pytest.raises(NonFiniteError, match="non-finite q at step 17") as info:
        make_controller(name).step(bad, np.zeros(7), ref, terms, 17)
    assert info.value.step == 17 and np.isnan(info.value.values[2])
    with pytest.raises(NonFiniteError, match="dq"):
        make_controller(name).step(Q0, np.full(7, np.inf), ref, terms, 3)


def test_non_finite_torque_raises(arm):
    terms = arm.terms(Q0, np.zeros(7))
    poisoned = type(terms)(**{**terms.__dict__, "g": np.full(7, np.inf)})
    with pytest.raises(NonFiniteError, match="torque"):
        make_controller("tpid").step(Q0, np.zeros(7), _reference_at(arm, Q0), poisoned, 5)


def test_unknown_controller_lists_valid_names():
    with pytest.raises(UnknownNameError, match="known: tac, tac_nodbar, tidfl, tpid"):
        make_controller("pid")


@pytest.mark.parametrize(
    "name, kwargs, match",
    [
        ("tpid", {"K_Pq": -1.0}, "K_Pq must be > 0"),
        ("tpid", {"K_Dq": np.ones(6)}, "K_Dq must be a scalar"),
        ("tidfl", {"K_Iq": np.nan}, "K_Iq must be finite"),
        ("tidfl", {"K_Pq": np.ones((7, 7))}, "K_Pq must be diagonal"),
        ("tidfl", {"integral_limit": np.ones(7)}, "integral_limit"),
        ("tac", {"alpha": 0.0}, "alpha"),
        ("tac", {"L": -0.1}, "L must be > 0"),
        ("tac", {"Lambda": 0.0}, "Lambda must be > 0"),
        ("tac", {"a_hat0": np.ones(3)}, "a_hat0"),
        ("tac", {"projection": "magic"}, "projection must be one of"),
        ("tac", {"Ts": -1}, "Ts must be"),
        ("tac", {"rate_limit": 0.0}, "rate_limit must be"),
        ("tac", {"rate_limit": np.inf}, "rate_limit must be"),
        ("tac", {"clip_to_region": "yes"}, "clip_to_region must be True or False"),
        ("tac_nodbar", {"alpha": 0.0}, "alpha"),
        ("tac_nodbar", {"Lambda": 1.0}, "unknown option.*'Lambda'.*tac_nodbar"),
        ("tac_nodbar", {"a_hat0": np.ones(7)}, "unknown option.*'a_hat0'"),
    ],
)
def test_bad_options_rejected(name, kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        make_controller(name, **kwargs)


def test_integral_is_saturated_per_coefficient(arm):
    ctrl = make_controller("tpid")
    far = Q0 + 1.0
    terms = arm.terms(far, np.zeros(7))
    ref = _reference_at(arm, Q0)
    for k in range(5000):
        ctrl.step(far, np.zeros(7), ref, terms, k)
    lim = np.array([1, 1, 1, 1, 0.06, 0.06, 0.06, 0.06])
    assert np.all(np.abs(ctrl.integral) <= lim + 1e-15)
    assert np.any(np.isclose(np.abs(ctrl.integral), lim))  # the saturation was active
