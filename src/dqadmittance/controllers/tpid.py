"""TPID: task-space PID with gravity compensation (eqs. 22–23)."""

from __future__ import annotations

from .base import InnerController, condition_number


class TPID(InnerController):
    """``u = J⁺ a_x + g`` (eq. 23), a_x of eq. 22, task gains ``K = J K_q J⁺`` (eq. 27)."""

    name = "tpid"
    gain_mapping = "pinv"

    def _torque(self, q, dq, ref, terms, J_pinv):
        a_x, _, _ = self.task_acceleration(ref, terms, dq, J_pinv)
        tau = J_pinv @ a_x + terms.g
        return tau, {"cond_M": condition_number(terms.M)}

    def _torque_compiled(self, dq, ref, terms):
        out = self._core.step(dq, terms.x_vec, terms.J, terms.J_dot, terms.M, terms.C, terms.g, ref.x_c_vec,
                              ref.x_c_dot, ref.x_c_ddot, ref.wrench_c)
        return None if out is None else (out[0], {"cond_M": out[1]})
