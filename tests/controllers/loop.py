"""A minimal closed loop on the ideal plant (exact model, no noise) for the controller tests."""

from dataclasses import dataclass

import numpy as np
from dqrobotics import P, vec8

from dqadmittance.admittance import Admittance
from dqadmittance.controllers import make_controller
from dqadmittance.sim.ideal import IdealPlant

Q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])
Q_D = Q0 + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4])

# The paper's laws have no null-space term. On the frictionless ideal plant the self-motion of
# the 7-DOF arm is then undamped; measured with TAC: |q̇| grows to ~0.4 rad/s by t = 30 s while
# d(t) rises back to ~8e-4 (test_tac_null_space_drift_without_damping). The contract runs
# therefore add the optional null-space damping (the same for all three controllers).
CONTRACT_OPTIONS = {"null_space_damping": 1.0}

# per-controller tolerances of the contract suite, in one place
TOLERANCES = {
    "tidfl": {"final_d": 1e-4, "final_xd": 1e-3, "max_d": 0.05},
    "tpid": {"final_d": 1e-4, "final_xd": 1e-3, "max_d": 0.05},
    "tac": {"final_d": 1e-4, "final_xd": 1e-3, "max_d": 0.05},
    "tac_nodbar": {"final_d": 1e-4, "final_xd": 1e-3, "max_d": 0.05},
}


@dataclass
class LoopLog:
    t: np.ndarray
    d: np.ndarray
    e_d: np.ndarray
    q: np.ndarray
    diagnostics: list


def run_loop(robot, name, q0=Q0, q_d=Q_D, duration=30.0, x_c0="x0", plant_robot=None, stop_dq=50.0, **options):
    """Admittance + inner loop on the ideal plant; backward-difference q̇ like the paper."""
    plant = IdealPlant(plant_robot or robot)
    plant.reset(q0)
    x_d = robot.fkm(q_d)
    adm = Admittance(Ts=plant.Ts)
    adm.reset(x_d, robot.fkm(q0) if x_c0 == "x0" else x_d)
    ctrl = make_controller(name, Ts=plant.Ts, **options)
    steps = int(round(duration / plant.Ts))
    t, d, e_d, qs, diags = (np.zeros(steps), np.zeros(steps), np.zeros(steps), np.zeros((steps, 7)), [])
    q_prev = q0.copy()
    xd_vec = vec8(x_d)
    for k in range(steps):
        m = plant.measure()
        dq = (m.q - q_prev) / plant.Ts
        q_prev = m.q
        terms = robot.terms(m.q, dq)
        ref = adm.step(x_d, np.zeros(8), np.zeros(8), m.wrench, P(terms.x))
        cmd = ctrl.step(m.q, dq, ref, terms, k)
        plant.apply(cmd.tau)
        t[k], qs[k] = m.t, m.q
        d[k] = np.linalg.norm(terms.x_vec - ref.x_c_vec)
        e_d[k] = min(np.linalg.norm(terms.x_vec - xd_vec), np.linalg.norm(terms.x_vec + xd_vec))
        diags.append(cmd.diagnostics)
        if not np.all(np.abs(dq) < stop_dq):
            return LoopLog(t[: k + 1], d[: k + 1], e_d[: k + 1], qs[: k + 1], diags)
    return LoopLog(t, d, e_d, qs, diags)
