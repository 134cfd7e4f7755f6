"""The compiled model terms: a ``pin.Model`` exported as plain arrays to the C++ core
(``dqa::RobotModel<N>``, cpp/include/dqadmittance/model.hpp), which builds the same Pinocchio
model (same joint types, same order, the numbers copied exactly) and computes x, J, J̇, M, C, g
in one call.

Pinocchio's Python objects cannot cross into the core's bindings, hence the export: per joint
its type and axis, its placement in the previous joint's frame, its body's inertia (Pinocchio's
convention: mass, centre of mass in the joint frame, rotational inertia about the centre of
mass) and armature; the gravity vector; the effector frame's placement on the last joint.
A 7-joint arm gets ``_core.RobotModel7`` (fixed-size Eigen), any other ``_core.RobotModelX``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..compiled import native
from ..errors import InvalidInputError

#: the core's joint type codes (dqa::JointType)
JOINT_TYPES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2, "JointModelRevoluteUnaligned": 3}


def check_serial_chain(model: pin.Model, frame_id: int) -> None:
    """InvalidInputError unless ``model`` is a chain of n revolute joints (joint i's parent
    joint i − 1, nq = nv = n) and ``frame_id`` a frame on its last joint."""
    n = model.nv
    if model.nq != n or model.njoints != n + 1:
        raise InvalidInputError(f"the model must have n revolute joints with nq = nv = n, got nq = {model.nq}, nv = {n}, {model.njoints - 1} joints")
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise InvalidInputError(f"joint {model.names[i]!r} does not follow joint {model.names[i - 1]!r}: not a serial chain")
    if not 0 <= int(frame_id) < model.nframes:
        raise InvalidInputError(f"frame id {frame_id} is not a frame of the model ({model.nframes} frames)")
    frame = model.frames[int(frame_id)]
    if frame.parentJoint != n:
        raise InvalidInputError(f"the effector frame {frame.name!r} must ride on the last joint {model.names[n]!r}, not on {model.names[frame.parentJoint]!r}")
    for i in range(1, n + 1):
        if model.joints[i].shortname() not in JOINT_TYPES:
            raise InvalidInputError(f"joint type {model.joints[i].shortname()} is not a bounded revolute joint")


def model_spec(model: pin.Model, frame_id: int) -> dict:
    """The keyword arguments of ``_core.RobotModel7`` / ``RobotModelX`` for ``model`` and its
    effector frame (float64 C-contiguous arrays; see the module docstring)."""
    check_serial_chain(model, frame_id)
    n = model.nv
    if np.any(np.asarray(model.gravity.angular) != 0.0):
        raise InvalidInputError(f"the model's gravity must be a pure linear acceleration, got angular part {model.gravity.angular}")
    joints = [model.joints[i] for i in range(1, n + 1)]
    axes = np.zeros((n, 3))
    for k, joint in enumerate(joints):
        if joint.shortname() == "JointModelRevoluteUnaligned":
            axes[k] = np.asarray(joint.extract().axis, dtype=float).ravel()
        else:
            axes[k, JOINT_TYPES[joint.shortname()]] = 1.0
    placements = [model.jointPlacements[i] for i in range(1, n + 1)]
    inertias = [model.inertias[i] for i in range(1, n + 1)]
    effector = model.frames[int(frame_id)].placement

    def stack(values, shape):
        return np.ascontiguousarray(np.array([np.asarray(v, dtype=float) for v in values]).reshape(shape))

    return dict(
        joint_types=[JOINT_TYPES[j.shortname()] for j in joints],
        axes=np.ascontiguousarray(axes),
        rotations=stack([p.rotation for p in placements], (n, 3, 3)),
        translations=stack([p.translation for p in placements], (n, 3)),
        masses=np.array([float(Y.mass) for Y in inertias]),
        levers=stack([Y.lever for Y in inertias], (n, 3)),
        inertias=stack([Y.inertia for Y in inertias], (n, 3, 3)),
        armature=np.ascontiguousarray(np.asarray(model.armature, dtype=float).reshape(n)),
        gravity=np.ascontiguousarray(np.asarray(model.gravity.linear, dtype=float).reshape(3)),
        effector_rotation=np.ascontiguousarray(np.asarray(effector.rotation, dtype=float)),
        effector_translation=np.ascontiguousarray(np.asarray(effector.translation, dtype=float).reshape(3)),
        joint_names=[str(s) for s in model.names[1:]],
        name=str(model.name),
    )


def build_core_model(model: pin.Model, frame_id: int):
    """The core's model of ``model`` with effector ``frame_id``: ``_core.RobotModel7`` for 7
    joints, else ``_core.RobotModelX``. Methods (float64 arrays of shape (n,) in):
    ``terms(q, dq)`` → (x_vec (8,), J (8, n), J̇ (8, n), M, C (n, n), g (n,)) as new arrays;
    ``terms_into(q, dq, x, J, J_dot, M, C, g)`` → status (0 ok, 2 non-finite input), writing into
    the given arrays; ``terms_packed(q, dq, out)`` / ``kinematics_packed(q, dq, out)`` → status,
    writing into one float64 vector (:func:`packed_size`, :func:`packed_views`: the fastest form
    from Python, one array argument); ``kinematics(q, dq)`` → (x_vec, J, J̇)."""
    spec = model_spec(model, frame_id)
    core = native()  # imported on first use (importing the package loads no MuJoCo)
    cls = core.RobotModel7 if model.nv == 7 else core.RobotModelX
    try:
        return cls(**spec)
    except ValueError as exc:
        raise InvalidInputError(f"cannot build the compiled model of {model.name!r}: {exc}") from None


def packed_size(n: int, dynamics: bool = True) -> int:
    """Length of the packed output vector of ``terms_packed`` (``dynamics``) or
    ``kinematics_packed``: 8 + 16 n (+ 2 n² + n)."""
    return 8 + 16 * n + (2 * n * n + n if dynamics else 0)


def packed_views(buf: np.ndarray, n: int) -> tuple:
    """The arrays on a packed output vector (no copies): ``(x_vec (8,), J (8, n), J̇ (8, n))``
    and, if ``buf`` holds the dynamics, ``M (n, n), C (n, n), g (n,)`` as well. J, J̇ are
    column-major (as dqrobotics returns them), M, C row-major (as Pinocchio's Python
    bindings)."""
    a, b, c = 8, 8 + 8 * n, 8 + 16 * n
    views = (buf[:a], buf[a:b].reshape(n, 8).T, buf[b:c].reshape(n, 8).T)
    if buf.shape[0] == c:
        return views
    d, e = c + n * n, c + 2 * n * n
    return (*views, buf[c:d].reshape(n, n), buf[d:e].reshape(n, n), buf[e:])


def write_spec(path, spec: dict) -> None:
    """The spec as a text file for the C++ test and benchmark programs (cpp/tests): line 1
    ``n``; then per joint ``type axis(3) rotation(9, row-major) translation(3) mass lever(3)
    inertia(9) armature``; then ``gravity(3)``, ``effector_rotation(9)``,
    ``effector_translation(3)``; numbers in repr form (exact round trip)."""
    n = len(spec["joint_types"])
    lines = [str(n)]
    for i in range(n):
        row = [spec["joint_types"][i], *spec["axes"][i], *spec["rotations"][i].ravel(), *spec["translations"][i],
               spec["masses"][i], *spec["levers"][i], *spec["inertias"][i].ravel(), spec["armature"][i]]
        lines.append(" ".join(repr(float(v)) if k else str(int(v)) for k, v in enumerate(row)))
    lines.append(" ".join(repr(float(v)) for v in spec["gravity"]))
    lines.append(" ".join(repr(float(v)) for v in spec["effector_rotation"].ravel()))
    lines.append(" ".join(repr(float(v)) for v in spec["effector_translation"]))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


__all__ = ["JOINT_TYPES", "build_core_model", "check_serial_chain", "model_spec", "packed_size", "packed_views", "write_spec"]
