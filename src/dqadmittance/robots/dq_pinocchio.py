"""Dual-quaternion kinematics of a serial arm from Pinocchio: the unit DQ pose ``x``, its 8×n
pose Jacobian ``J`` and the time derivative ``J̇`` (dqrobotics' conventions), for any Pinocchio
model of a serial chain of revolute joints (built from a DH table or read from a URDF).

The mapping (base frame throughout). With ``x = r + ε ½ p r`` (``r`` the unit quaternion of the
effector's rotation, ``p`` its position) and the spatial twist ``ξ = ω + ε (ṗ + p × ω)``,
``ẋ = ½ ξ x``; in ``vec8`` form (``vec8(a b) = H⁻(b) vec8(a)``, dqrobotics' ``haminus8``)

    J  = ½ H⁻(x) S J_w,        J̇ = ½ H⁻(ẋ) S J_w + ½ H⁻(x) S J̇_w,        ẋ = J q̇,

where ``J_w`` is Pinocchio's frame Jacobian in the ``WORLD`` frame, rows ``[v; ω]`` with
``v = ṗ + p × ω`` (the velocity of the body point at the base origin: exactly the dual part of
ξ), ``J̇_w`` is ``getFrameJacobianTimeVariation(..., WORLD)``, and ``S`` puts ``ω`` in rows 1–3
and ``v`` in rows 5–7 of the 8-vector (rows 0 and 4 zero).

Sign. ``x`` and ``−x`` are the same pose; the sign returned is that of the chain product
``r = c₁ e₁(q₁) c₂ e₂(q₂) ⋯ cₙ eₙ(qₙ) c_f`` with ``e_i = cos(q_i/2) + sin(q_i/2) a_i`` (joint
axis ``a_i``) and each fixed rotation ``c`` (joint placements, the effector frame's placement)
taken as Eigen's quaternion of its rotation matrix. For a DH arm (Rx(α) placements, |α| < π)
that is dqrobotics' own product of DH factors, so ``x`` equals ``DQ_SerialManipulatorDH.fkm``
with the same sign (tested on the LWR4+). The sign is a continuous function of q, as
dqrobotics' is (a sign taken from the rotation matrix alone would jump).

The computation is the compiled core's (``dqa::RobotModel<N>::kinematics``, built from the
``pin.Model`` by :func:`dqadmittance.robots.core_model.build_core_model`): the Pinocchio calls
``computeJointJacobiansTimeVariation``, ``updateFramePlacement``, ``getFrameJacobian`` and
``getFrameJacobianTimeVariation`` in C++, then the sign product and the two H⁻ products.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from dqrobotics import DQ

from ..errors import InvalidInputError
from .core_model import build_core_model, check_serial_chain, packed_size, packed_views

#: the reference frame of the Pinocchio Jacobians used (see the module docstring)
JACOBIAN_FRAME = pin.ReferenceFrame.WORLD

_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def joint_axis(joint) -> np.ndarray:
    """Unit axis of a revolute Pinocchio joint model (in its own frame); InvalidInputError for
    any other joint type."""
    name = joint.shortname()
    if name in _AXES:
        return np.array(_AXES[name])
    if name == "JointModelRevoluteUnaligned":
        axis = np.asarray(joint.extract().axis, dtype=float).ravel()
        return axis / np.linalg.norm(axis)
    raise InvalidInputError(f"joint type {name} is not a bounded revolute joint")


class PinocchioDQ:
    """DQ kinematics of an effector frame of a serial Pinocchio model (module docstring).

    Duck-compatible with the part of dqrobotics' ``DQ_SerialManipulator`` that the library uses
    (``fkm``, ``pose_jacobian``, ``pose_jacobian_derivative``), plus :meth:`terms` for all three
    in one pass.

    Args:
        model: a ``pin.Model`` whose joints are a chain of revolute joints (joint i's parent is
            joint i − 1), ``nq = nv = n``.
        frame_id: the effector frame (``model.getFrameId(name)``); it must ride on the last
            joint.
        data: a ``pin.Data`` of ``model`` kept as :attr:`data` for the caller (default: a new
            one); the terms are computed by :attr:`core`, which holds its own copy of the model
            (built here: do not change ``model`` afterwards) and its own data.
    """

    def __init__(self, model: pin.Model, frame_id: int, data: pin.Data | None = None):
        check_serial_chain(model, frame_id)
        self.model, self.frame_id, self.n = model, int(frame_id), model.nv
        self.data = model.createData() if data is None else data
        #: the compiled model (``_core.RobotModel7`` / ``RobotModelX``) that computes the terms
        self.core = build_core_model(model, self.frame_id)
        self._size = packed_size(self.n, dynamics=False)

    def terms(self, q: np.ndarray, dq: np.ndarray):
        """``(x_vec, J, J̇)`` at (q, q̇), both float64 arrays of shape (n,): new float64 arrays
        (J, J̇ column-major, as dqrobotics'). InvalidInputError if q or q̇ is not finite."""
        buf = np.empty(self._size)
        if self.core.kinematics_packed(q, dq, buf):
            raise InvalidInputError(f"q and dq must be finite (no NaN/Inf), got {q}, {dq}")
        return packed_views(buf, self.n)

    def pose(self, q: np.ndarray) -> np.ndarray:
        """``vec8 x`` at q."""
        q = np.asarray(q, dtype=float)
        return self.terms(q, np.zeros(self.n))[0]

    # -- the dqrobotics-style interface -----------------------------------------------------
    def fkm(self, q) -> DQ:
        return DQ(self.pose(q))

    def pose_jacobian(self, q) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return self.terms(q, np.zeros(self.n))[1]

    def pose_jacobian_derivative(self, q, dq) -> np.ndarray:
        return self.terms(np.asarray(q, dtype=float), np.asarray(dq, dtype=float))[2]


__all__ = ["JACOBIAN_FRAME", "PinocchioDQ", "joint_axis"]
