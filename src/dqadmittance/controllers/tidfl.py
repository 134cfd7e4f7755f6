"""TIDFL: task-space inverse dynamics with feedback linearisation (eqs. 20–22)."""

from __future__ import annotations

import numpy as np

from .base import InnerController, condition_number


class TIDFL(InnerController):
    """``u = M a_q + C q̇ + g`` (eq. 20), ``a_q = J⁺ (a_x − J̇ q̇)`` (eq. 21), a_x of eq. 22,
    task gains ``K = J K_q J⁺`` (eq. 27)."""

    name = "tidfl"
    gain_mapping = "pinv"

    def _torque(self, q, dq, ref, terms, J_pinv):
        a_x, _, _ = self.task_acceleration(ref, terms, dq, J_pinv)
        a_q = J_pinv @ (a_x - terms.J_dot @ dq)
        tau = terms.M @ a_q + terms.C @ dq + terms.g
        return tau, {"cond_M": condition_number(terms.M)}

    def _torque_compiled(self, dq, ref, terms):
        out = self._core.step(dq, terms.x_vec, terms.J, terms.J_dot, terms.M, terms.C, terms.g, ref.x_c_vec,
                              ref.x_c_dot, ref.x_c_ddot, ref.wrench_c)
        return None if out is None else (out[0], {"cond_M": out[1]})
