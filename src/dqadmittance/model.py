"""The robot model the controllers use: one call per control step returns every term.

Dynamics (M, C, g) come from Pinocchio. The DQ kinematics (x, J, J̇) have two backends that
agree to round-off (≤ 1e-12, tested): ``"pinocchio"`` (default: Pinocchio's frame Jacobian and
its time variation mapped to the DQ pose Jacobian, :mod:`dqadmittance.robots.dq_pinocchio`;
with this backend all six terms come from one call into the compiled core,
:mod:`dqadmittance.robots.core_model`: the same Pinocchio algorithms, in C++) and
``"dqrobotics"`` (dqrobotics' DH serial manipulator: ``pose_jacobian`` /
``pose_jacobian_derivative``, the reference). A table robot (:mod:`dqadmittance.robots`) has
both; a robot read from a URDF (:func:`dqadmittance.robots.from_urdf`) has the Pinocchio one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from dqrobotics import DQ, E_, k_, vec8
from dqrobotics.robot_modeling import DQ_SerialManipulatorDH, DQ_SerialManipulatorMDH

from .compiled.linalg import symmetrize_upper as _symmetrize_upper
from .errors import InvalidInputError
from .validation import TOO_LARGE, integer, real_array
from .robots.mjcf import MjcfExtras, build_mjcf
from .robots.core_model import packed_size, packed_views
from .robots.dq_pinocchio import PinocchioDQ
from .robots.params import RobotParams, _positive_vector
from .robots.pinocchio_model import EFFECTOR_FRAME, build_pinocchio_model

#: the DQ-kinematics backends of :class:`RobotModel` (see the module docstring)
DQ_BACKENDS = ("pinocchio", "dqrobotics")


@dataclass(frozen=True)
class ModelTerms:
    """Everything a controller needs at one configuration (q, q̇). Base frame, SI units.

    Attributes:
        x: effector (flange) pose, unit DQ.
        x_vec: ``vec8 x``, shape (8,).
        J: pose Jacobian, ``vec8 ẋ = J q̇``, shape (8, n).
        J_dot: its time derivative along q̇, shape (8, n).
        M: joint-space inertia matrix (eq. 19), symmetric, shape (n, n) [kg m²].
        C: Coriolis/centrifugal matrix, ``C q̇`` the Coriolis torque, shape (n, n).
        g: gravity torque, shape (n,) [N m].
    """

    x: DQ
    x_vec: np.ndarray
    J: np.ndarray
    J_dot: np.ndarray
    M: np.ndarray
    C: np.ndarray
    g: np.ndarray


def _check_joint_vector(value, n: int, name: str) -> np.ndarray:
    arr = real_array(value, name, f"{n} numbers")
    if arr.shape != (n,):
        raise InvalidInputError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise InvalidInputError(f"{name} must be finite (no NaN/Inf), got {arr}")
    return arr


class RobotModel:
    """A serial arm: Pinocchio dynamics and DQ kinematics, from one source.

    Built from a parameter table (this constructor; :func:`dqadmittance.robots.lwr4`) or from a
    URDF (:func:`dqadmittance.robots.from_urdf`, through :meth:`from_pinocchio`).

    Args:
        params: the parameter table (see :func:`dqadmittance.robots.load_lwr4_params`).
        armature: reflected rotor inertia per joint [kg m²], scalar or shape (n,), added to the
            diagonal of M (both in Pinocchio and in the MJCF); default none.
        dq_backend: where x, J, J̇ come from: ``"pinocchio"`` (default) or ``"dqrobotics"``
            (the reference; same numbers to ≤ 1e-12).

    Attributes:
        params (``None`` for a URDF robot), name, armature, n, dq_backend, kinematics (the
        dqrobotics ``DQ_SerialManipulatorDH``, or ``DQ_SerialManipulatorMDH`` for a modified-DH
        table, with the flange set as effector for a table robot; the :class:`~dqadmittance.robots.dq_pinocchio.PinocchioDQ` for a URDF robot —
        both have ``fkm``, ``pose_jacobian``, ``pose_jacobian_derivative``), dq_pinocchio (the
        Pinocchio route), pin_model, pin_data, effector_frame_id, joint_names.
    """

    def __init__(self, params: RobotParams, armature: float | np.ndarray = 0.0, *, dq_backend: str = "pinocchio"):
        if not isinstance(params, RobotParams):
            raise InvalidInputError(f"params must be a RobotParams table, got {type(params).__name__}")
        if not isinstance(dq_backend, str) or dq_backend not in DQ_BACKENDS:
            raise InvalidInputError(f"dq_backend must be one of {DQ_BACKENDS}, got {dq_backend!r}")
        self.params = params
        self.name = params.name
        self.n = params.n
        self.armature = _positive_vector(armature, self.n, "armature", allow_zero=True)
        dh = np.vstack([params.theta, params.d, params.a, params.alpha, np.zeros(self.n)])
        serial = DQ_SerialManipulatorMDH if params.convention == "modified" else DQ_SerialManipulatorDH
        self.kinematics = serial(dh)
        self.kinematics.set_effector(1 + 0.5 * E_ * k_ * params.flange_offset)
        self.kinematics.set_lower_q_limit(params.q_min)
        self.kinematics.set_upper_q_limit(params.q_max)
        self.kinematics.set_lower_q_dot_limit(-params.qd_max)
        self.kinematics.set_upper_q_dot_limit(params.qd_max)
        self.pin_model = build_pinocchio_model(params, self.armature)
        self.pin_data = self.pin_model.createData()
        self.effector_frame_id = self.pin_model.getFrameId(EFFECTOR_FRAME)
        self.joint_names = tuple(self.pin_model.names[1:])
        self.dq_pinocchio = PinocchioDQ(self.pin_model, self.effector_frame_id, self.pin_data)
        self.dq_backend = dq_backend
        self._init_core()
        self._limits = (params.q_min, params.q_max, params.qd_max, params.tau_max)
        self._friction = (params.viscous, params.coulomb)
        self._mjcf_builder = None

    @classmethod
    def from_pinocchio(
        cls,
        pin_model,
        effector_frame_id: int,
        *,
        q_min,
        q_max,
        qd_max,
        tau_max,
        viscous=0.0,
        coulomb=0.0,
        mjcf_builder=None,
    ) -> "RobotModel":
        """A model on a Pinocchio model of a serial revolute arm (how a URDF robot is made).

        Args:
            pin_model: ``pin.Model`` (a chain of revolute joints, its ``armature`` set, gravity
                −9.81 m/s² along base z); the model keeps it (do not change it afterwards).
            effector_frame_id: the effector frame (it must ride on the last joint).
            q_min, q_max, qd_max, tau_max: limits [rad], [rad/s], [N m], shape (n,).
            viscous, coulomb: joint friction of the real arm [N m s/rad], [N m] (the MuJoCo
                testbed keeps a fraction of them), scalar or (n,); default 0.
            mjcf_builder: ``builder(**mjcf_kwargs) -> str``, the MuJoCo model of the arm
                (:meth:`mjcf`); ``None``: the model has none.
        """
        self = cls.__new__(cls)
        self.params = None
        self.name = str(pin_model.name)
        self.n = int(pin_model.nv)
        n = self.n
        self.armature = _positive_vector(np.asarray(pin_model.armature, dtype=float).copy(), n, "armature", allow_zero=True)
        self.pin_model = pin_model
        self.pin_data = pin_model.createData()
        self.effector_frame_id = int(effector_frame_id)
        self.joint_names = tuple(pin_model.names[1:])
        self.dq_pinocchio = PinocchioDQ(pin_model, self.effector_frame_id, self.pin_data)
        self.kinematics = self.dq_pinocchio
        self.dq_backend = "pinocchio"
        self._init_core()
        lim = []
        for value, name in ((q_min, "q_min"), (q_max, "q_max"), (qd_max, "qd_max"), (tau_max, "tau_max")):
            arr = real_array(value, name, f"{n} numbers")
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"{name} must be {n} finite numbers, got {value!r}")
            lim.append(arr.copy())
        if not np.all(lim[0] < lim[1]):
            raise InvalidInputError(f"q_min must be below q_max for every joint, got {lim[0]} and {lim[1]}")
        for arr, name in ((lim[2], "qd_max"), (lim[3], "tau_max")):
            if not np.all(arr > 0):
                raise InvalidInputError(f"{name} must be > 0 for every joint, got {arr}")
        self._limits = tuple(lim)
        self._friction = (
            _positive_vector(viscous, n, "viscous", allow_zero=True),
            _positive_vector(coulomb, n, "coulomb", allow_zero=True),
        )
        if mjcf_builder is not None and not callable(mjcf_builder):
            raise InvalidInputError(f"mjcf_builder must be callable or None, got {type(mjcf_builder).__name__}")
        self._mjcf_builder = mjcf_builder
        return self

    def _init_core(self) -> None:
        """The compiled model (shared with :attr:`dq_pinocchio`) and the packed output vector
        that :meth:`_raw_terms` has it write into, with its six views (J, J̇ column-major as
        dqrobotics', M, C row-major as Pinocchio's Python bindings)."""
        self._core = self.dq_pinocchio.core
        self._size = packed_size(self.n)
        self._buf = np.zeros(self._size)
        self._out = packed_views(self._buf, self.n)

    # -- limits ---------------------------------------------------------------------------
    @property
    def q_min(self) -> np.ndarray:
        return self._limits[0]

    @property
    def q_max(self) -> np.ndarray:
        return self._limits[1]

    @property
    def qd_max(self) -> np.ndarray:
        return self._limits[2]

    @property
    def tau_max(self) -> np.ndarray:
        return self._limits[3]

    @property
    def viscous(self) -> np.ndarray:
        """Viscous joint friction of the real arm [N m s/rad], shape (n,) (the table's
        ``viscous``; a URDF's ``<dynamics damping>``)."""
        return self._friction[0]

    @property
    def coulomb(self) -> np.ndarray:
        """Coulomb joint friction of the real arm [N m], shape (n,) (the table's ``coulomb``;
        a URDF's ``<dynamics friction>``)."""
        return self._friction[1]

    # -- per-step terms -------------------------------------------------------------------
    def terms(self, q, dq) -> ModelTerms:
        """All model terms at (q [rad], q̇ [rad/s]), both shape (n,). One call per control step."""
        # one cheap test on the hot path (float64 arrays of the right shape, finite sum of
        # squares); the detailed one only to word the error
        if (
            type(q) is not np.ndarray or type(dq) is not np.ndarray or q.dtype != np.float64 or dq.dtype != np.float64
            or q.shape != (self.n,) or dq.shape != (self.n,) or not math.hypot(*q.tolist(), *dq.tolist()) <= TOO_LARGE
        ):
            q = _check_joint_vector(q, self.n, "q")
            dq = _check_joint_vector(dq, self.n, "dq")
            if not math.hypot(*q.tolist(), *dq.tolist()) <= TOO_LARGE:
                raise InvalidInputError(f"q and dq too large to be joint angles/velocities (norm beyond {TOO_LARGE:g}): {q}, {dq}")
        if self.dq_backend == "pinocchio":  # new arrays (views on one new vector) from the core
            buf = np.empty(self._size)
            if self._core.terms_packed(q, dq, buf):  # q, dq were checked finite above
                raise InvalidInputError(f"q and dq must be finite (no NaN/Inf), got {q}, {dq}")
            x_vec, J, J_dot, M, C, g = packed_views(buf, self.n)
            return ModelTerms(x=DQ(x_vec), x_vec=x_vec, J=J, J_dot=J_dot, M=M, C=C, g=g)
        x_vec, J, J_dot, M, C, g, x = self._raw_terms(q, dq)
        return ModelTerms(x=x, x_vec=x_vec, J=J, J_dot=J_dot, M=M.copy(), C=C.copy(), g=g.copy())

    def _raw_terms(self, q: np.ndarray, dq: np.ndarray):
        """``(x_vec, J, J̇, M, C, g, x)`` with no input checks (q, q̇ float64 arrays of shape
        (n,)) and no copies: with the ``"pinocchio"`` backend the arrays are this model's own
        output buffers (views on one vector), written by the compiled core (``terms_packed``)
        and valid until the next call (NaN throughout if q or q̇ is not finite); with ``"dqrobotics"`` Pinocchio's
        returns (M symmetrised in place). For the compiled trial loop, which consumes them at
        once; :meth:`terms` is the public form."""
        if self.dq_backend == "pinocchio":
            out = self._out
            if self._core.terms_packed(q, dq, self._buf):  # a non-finite input: NaN, as Pinocchio gives
                self._buf.fill(np.nan)
            return (*out, DQ(out[0]))
        model, data = self.pin_model, self.pin_data
        kin = self.kinematics
        x = kin.fkm(q)
        x_vec, J, J_dot = vec8(x), kin.pose_jacobian(q), kin.pose_jacobian_derivative(q, dq)
        return (
            x_vec,
            J,
            J_dot,
            _symmetrize_upper(pin.crba(model, data, q)),  # crba fills the upper triangle
            pin.computeCoriolisMatrix(model, data, q, dq),
            pin.computeGeneralizedGravity(model, data, q),
            x,
        )

    def fkm(self, q) -> DQ:
        """Effector pose (unit DQ) at q (by the model's DQ backend)."""
        q = _check_joint_vector(q, self.n, "q")
        if self.dq_backend == "pinocchio":
            return DQ(self.dq_pinocchio.pose(q))
        return self.kinematics.fkm(q)

    def mass_matrix(self, q) -> np.ndarray:
        """Symmetric M(q), shape (n, n)."""
        return _symmetrize_upper(pin.crba(self.pin_model, self.pin_data, _check_joint_vector(q, self.n, "q")).copy())

    def gravity(self, q) -> np.ndarray:
        """g(q) [N m], shape (n,)."""
        return pin.computeGeneralizedGravity(self.pin_model, self.pin_data, _check_joint_vector(q, self.n, "q")).copy()

    def forward_dynamics(self, q, dq, tau) -> np.ndarray:
        """q̈ of ``M q̈ + C q̇ + g = τ`` by Pinocchio's ABA (armature included)."""
        q = _check_joint_vector(q, self.n, "q")
        dq = _check_joint_vector(dq, self.n, "dq")
        tau = _check_joint_vector(tau, self.n, "tau")
        return pin.aba(self.pin_model, self.pin_data, q, dq, tau).copy()

    def mjcf(self, **kwargs) -> str:
        """The MuJoCo MJCF of this arm (same source, same armature): :func:`build_mjcf` for a
        table robot, :func:`dqadmittance.robots.urdf.urdf_mjcf` for a URDF robot (same
        keywords, same body, site, joint and actuator conventions)."""
        kwargs.setdefault("armature", self.armature)
        if self.params is not None:
            return build_mjcf(self.params, **kwargs)
        if self._mjcf_builder is None:
            raise InvalidInputError(f"robot {self.name!r} was built without a MuJoCo model")
        return self._mjcf_builder(**kwargs)

    def random_configurations(self, count: int, seed: int = 0) -> np.ndarray:
        """``count`` configurations uniform within the joint limits, shape (count, n)."""
        count = integer(count, "count", lo=1, hi=10**7)
        seed = integer(seed, "seed", lo=0)
        rng = np.random.default_rng(seed)
        return rng.uniform(self.q_min, self.q_max, size=(count, self.n))

    def within_limits(self, q) -> bool:
        """True if every joint angle of q (shape (n,)) is within [q_min, q_max]."""
        q = _check_joint_vector(q, self.n, "q")
        return bool(np.all(q >= self.q_min) and np.all(q <= self.q_max))


__all__ = ["DQ_BACKENDS", "ModelTerms", "RobotModel", "MjcfExtras"]
