"""Closed loop on the ideal (exact-model) plant: LWR4+, outer admittance loop, each inner loop.

Build the robot, pick a controller by name, step the loop, print the final errors.

    python examples/ideal_plant_closed_loop.py [--duration 30] [--quick]

``--quick`` runs 2 s per controller (CI): the errors are then still converging; the bounds the
first line states hold after the default 30 s.
"""

import argparse

import numpy as np
from dqrobotics import P, vec8

import dqadmittance
from dqadmittance.admittance import Admittance
from dqadmittance.controllers import make_controller
from dqadmittance.sim.ideal import IdealPlant

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--duration", type=float, default=30.0, help="simulated time [s] (default 30)")
parser.add_argument("--quick", action="store_true", help="2 s per controller (CI); the expected bounds need the full 30 s")
args = parser.parse_args()
duration = 2.0 if args.quick else args.duration

robot = dqadmittance.lwr4(armature=0.1)  # 0.1 kg m^2 reflected rotor inertia per joint (plant and model)
q0 = np.array([0.0, 0.5, np.pi / 2, -np.pi / 2, 0.0, 0.0, 0.0])  # rad, the paper's q(0)
q_d = q0 + np.array([0.3, -0.2, 0.2, 0.3, -0.3, 0.2, 0.4])  # rad
x_d = robot.fkm(q_d)  # desired pose (unit DQ)
Ts = 0.005  # s

print(f"expected after 30 s: d(T) = |vec8(x - x_c)| < 1e-4 and |vec8(x - x_d)| < 1e-3; this run: T = {duration:g} s")
for name in ("tidfl", "tpid", "tac"):
    plant = IdealPlant(robot, Ts=Ts)
    plant.reset(q0)
    outer = Admittance(M_d=1.5, B_d=300.0, K_d=100.0, Ts=Ts)  # the paper's apparent impedance
    outer.reset(x_d, robot.fkm(q0))  # x_c(0) = x(0): free motion
    inner = make_controller(name, Ts=Ts, K_Pq=25.0, K_Dq=10.0, K_Iq=10.0, null_space_damping=1.0)
    q_prev = q0.copy()
    for k in range(int(duration / Ts)):
        meas = plant.measure()
        dq = (meas.q - q_prev) / Ts  # backward difference, as the paper
        q_prev = meas.q
        terms = robot.terms(meas.q, dq)
        ref = outer.step(x_d, np.zeros(8), np.zeros(8), meas.wrench, P(terms.x))
        plant.apply(inner.step(meas.q, dq, ref, terms, k).tau)
    d = np.linalg.norm(terms.x_vec - ref.x_c_vec)
    e = min(np.linalg.norm(terms.x_vec - vec8(x_d)), np.linalg.norm(terms.x_vec + vec8(x_d)))
    print(f"{name:>5}: d(T) = {d:.2e}   |x - x_d| = {e:.2e}")
