"""The simulated testbed in MuJoCo (:class:`MujocoPlant`): the LWR4+, or the Panda (``robot="panda"``).

The MJCF comes from the same parameter table as the controller's model
(:meth:`RobotModel.mjcf`), with the testbed's :class:`~.testbed.TestbedConfig` on top:

* torque motors at the robot's torque limits, joint limits (MuJoCo limit constraints);
* reflected rotor inertia (``armature``), viscous (``damping``) and Coulomb (``frictionloss``,
  with stiction: its constraint is made stiff, ``solreffriction = 2·timestep``, ``solimp`` ≈ 1,
  so a joint below its Coulomb level creeps < 1e-5 rad/s);
* a 6-axis F/T sensor (MuJoCo ``force`` + ``torque`` pair) at site ``ft`` in body ``tool``,
  whose frame is the flange (effector) frame; body ``tool`` is welded to the flange and carries
  the tool plate (a cylinder of ``tool_mass``) and, when configured, the payload;
* a payload (:class:`~.testbed.Payload`): a child body of ``tool`` whose mass and inertia are
  switched on at ``t_on`` and off at ``t_off`` (``model.body_mass``/``body_inertia``), with its
  box drawn only while attached. Chosen over a free body held by a weld equality: the weld is
  soft (the object would wobble and bias the 1 % static check), its constraint force is not
  part of the ``force`` sensor's subtree balance, and the free body adds 6 DOFs that keep
  falling after release. A detached payload has zero mass and no contact, so it no longer
  touches the robot.

Torque is held over ``Ts`` (zero-order hold) and the physics is sub-stepped at ``timestep``
(≤ 1 ms, RK4 by default).

Measured wrench. MuJoCo's ``force``/``torque`` sensors give the wrench that the parent (the
flange) applies to the child subtree (tool + payload), in the site frame, the torque about the
site (checked: a static subtree reads +m g upwards). The wrench the *environment* applies to the
effector is then, with the tool's own weight removed by the tool model of
``TestbedConfig.tool_compensation`` (static, as a real F/T gravity compensation does; ``lwr4`` /
``panda``: the mass, CoM and sensor offsets *identified* by :mod:`.ft_calibration`, the offsets
``b̂`` subtracted; ``"exact"``: the plate's true model, no offset removed):

    ς = −[f_s; τ_s] − [R_sᵀ m̂ g;  ĉ × R_sᵀ m̂ g] − b̂

so a payload of mass m at rest reads ``f = R_sᵀ m g`` (−4.3 N along the world vertical for
0.44 kg) and ``m = c × f`` about the sensor origin. Noise and bias are added on top.

Pushes (:mod:`dqadmittance.tasks.wrench_profile`, ``pushes=``): a wrench ``[f; m]`` at the
sensor site (the effector origin) goes into ``data.xfrc_applied`` of body ``tool``, which MuJoCo
applies at the body's centre of mass in world coordinates, so the torque is moved there:
``τ_com = m + (p_site − p_com) × f``. It is set in :meth:`MujocoPlant.measure` from the pose of
that instant (``mj_kinematics``) and held, in world coordinates, over the period. The F/T
sensor, between the flange and the tool, reads it as the environment's wrench (static:
``ς = [R_sᵀ f; R_sᵀ m]``), through its low-pass; :attr:`MujocoPlant.push_wrench` is the
applied one in the sensor frame.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

import mujoco

from .._core import testbed as _core
from ..validation import control_period
from ..errors import DivergenceError, InvalidInputError
from ..model import MjcfExtras, RobotModel
from .plant import Measurement, Plant
from .testbed import Payload, TestbedConfig, check_robot_name, get_preset, published_rotor_inertia, robot_model

SENSOR_SITE = "ft"
TOOL_BODY = "tool"
PAYLOAD_BODY = "payload"
_BAD_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)


_STAGE_VEL = int(mujoco.mjtStage.mjSTAGE_VEL)
#: the integrator call of mj_step, by MJCF name
_INTEGRATE = {
    "Euler": mujoco.mj_Euler,
    "RK4": lambda m, d: mujoco.mj_RungeKutta(m, d, 4),
    "implicit": mujoco.mj_implicit,
    "implicitfast": mujoco.mj_implicit,
}


def _f(v) -> str:
    return " ".join(f"{float(x):.17g}" for x in np.ravel(v))


def testbed_extras(config: TestbedConfig, payload: Payload | None, surface=None) -> MjcfExtras:
    """The MJCF fragments of the testbed: tool body with F/T site, tool plate, payload, sensors;
    with a :class:`~.contact.Surface`, its box, the tool's contact sphere and their contact
    pair (collision detection on; without one, off as before)."""
    h, r, m = config.tool_height, config.tool_radius, config.tool_mass
    tool_inertial = ""
    if m > 0:
        ixx = m * (3 * r * r + h * h) / 12.0
        izz = 0.5 * m * r * r
        tool_inertial = f'<inertial pos="0 0 {h / 2:.17g}" mass="{m:.17g}" diaginertia="{ixx:.17g} {ixx:.17g} {izz:.17g}"/>'
    payload_xml = ""
    if payload is not None:
        c = payload.com(h)
        payload_xml = (
            f'<body name="{PAYLOAD_BODY}" pos="{_f(c)}">'
            f'<inertial pos="0 0 0" mass="{payload.mass:.17g}" diaginertia="{_f(payload.inertia_diag)}"/>'
            f'<geom name="payload" type="box" size="{_f(0.5 * np.asarray(payload.size))}" mass="0" '
            f'contype="0" conaffinity="0" rgba="0.2 0.4 0.9 1"/>'
            f"</body>"
        )
    tip = world = pair = ""
    if surface is not None:
        from .contact import surface_fragments

        tip, world, pair = surface_fragments(surface, h)
    effector = (
        f'<body name="{TOOL_BODY}">'
        f"{tool_inertial}"
        f'<site name="{SENSOR_SITE}" size="0.012" rgba="0 0.8 0 1"/>'
        f'<geom name="tool_plate" type="cylinder" fromto="0 0 0 0 0 {h:.17g}" size="{r:.17g}" mass="0" '
        f'contype="0" conaffinity="0" rgba="0.7 0.7 0.75 1"/>'
        f"{payload_xml}"
        f"{tip}"
        f"</body>"
    )
    sensor = f'<force name="ft_force" site="{SENSOR_SITE}"/><torque name="ft_torque" site="{SENSOR_SITE}"/>'
    # stiff dry friction (stiction) — see the module docstring
    default = f'<joint solreffriction="{2 * config.timestep:.17g} 1" solimpfriction="0.999 0.9999 0.001"/>'
    if surface is None:
        return MjcfExtras(effector=effector, sensor=sensor, default=default)
    return MjcfExtras(effector=effector, sensor=sensor, default=default, worldbody=world, pair=pair, contact=True)


class MujocoPlant(Plant):
    """The testbed in MuJoCo (the LWR4+ by default).

    Args:
        config: a :class:`TestbedConfig` or a preset name (default ``"lwr4"``).
        Ts: control period [s], a whole multiple of ``config.timestep`` (default 5 ms).
        payload: an optional :class:`Payload` (attached and detached on its own schedule).
        seed: seed of the sensor noise (the noise restarts at every :meth:`reset`).
        surface: an optional :class:`~.contact.Surface` to press against (contact on only then;
            its MuJoCo solref is set from its physical stiffness and damping, see
            :mod:`.contact`). :meth:`measure` then also reads :attr:`last_contact`.
        robot: the arm to simulate: ``"lwr4"`` | ``"panda"`` (a built-in table robot with the
            config's armature), a :class:`RobotModel` with a MuJoCo model (e.g. from
            :func:`dqadmittance.robots.from_urdf`; its own armature is the plant's, and the
            config's friction fractions apply to its ``viscous`` / ``coulomb``), or ``None``
            (default): the config's ``robot``, else ``"lwr4"``. A config made for another
            built-in robot is refused.
        pushes: :class:`~dqadmittance.tasks.wrench_profile.WrenchProfile` s applied at the
            effector (module docstring); default none.

    Attributes:
        robot: the plant's :class:`RobotModel` (link side + the plant's armature; no tool).
        config, payload, model (``mujoco.MjModel``), data (``mujoco.MjData``), substeps, n, Ts,
        armature (the plant's, shape (7,)), tau_max.
    """

    def __init__(
        self, config: TestbedConfig | str = "lwr4", *, Ts: float = 0.005, payload: Payload | None = None, seed: int = 0,
        robot: str | RobotModel | None = None, surface=None, pushes: Sequence[Any] = (),
    ):
        self.config = get_preset(config) if isinstance(config, str) else config
        if not isinstance(self.config, TestbedConfig):
            raise InvalidInputError(f"config must be a TestbedConfig or a preset name, got {type(config).__name__}")
        if payload is not None and not isinstance(payload, Payload):
            raise InvalidInputError(f"payload must be a Payload or None, got {type(payload).__name__}")
        if surface is not None:
            from .contact import Surface

            if not isinstance(surface, Surface):
                raise InvalidInputError(f"surface must be a Surface or None, got {type(surface).__name__}")
        self.surface = surface
        cfg = self.config
        Ts = control_period(Ts)
        substeps = int(round(Ts / cfg.timestep))
        if substeps < 1 or abs(substeps * cfg.timestep - Ts) > 1e-9 * Ts:
            raise InvalidInputError(f"Ts = {Ts} s must be a whole multiple of the physics timestep {cfg.timestep} s")
        self.Ts, self.substeps, self.payload = Ts, substeps, payload
        self.seed = int(seed)
        if isinstance(robot, RobotModel):
            if cfg.robot is not None:
                raise InvalidInputError(f"testbed config {cfg.name!r} is for robot {cfg.robot!r}, not the model {robot.name!r}")
            self.robot_name = robot.name
            self.robot, self.armature = robot, robot.armature.copy()
        elif robot is None or isinstance(robot, str):
            name = check_robot_name(robot if robot is not None else (cfg.robot or "lwr4"))
            if cfg.robot is not None and cfg.robot != name:
                raise InvalidInputError(f"testbed config {cfg.name!r} is for robot {cfg.robot!r}, not {name!r}")
            self.robot_name = name
            self.armature = cfg.plant_armature(published_rotor_inertia(name))
            self.robot: RobotModel = robot_model(name, armature=self.armature)
        else:
            raise InvalidInputError(f"robot must be a robot name, a RobotModel or None, got {type(robot).__name__}")
        p = self.robot
        self.n = p.n
        self.tau_max = p.tau_max.copy()
        xml = self.robot.mjcf(
            damping=cfg.friction_viscous_fraction * p.viscous,
            frictionloss=cfg.friction_coulomb_fraction * p.coulomb,
            timestep=cfg.timestep,
            integrator=cfg.integrator,
            extras=testbed_extras(cfg, payload, surface),
        )
        self.xml = xml
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._qadr = np.array([m.jnt_qposadr[m.joint(name).id] for name in self.robot.joint_names])
        self._vadr = np.array([m.jnt_dofadr[m.joint(name).id] for name in self.robot.joint_names])
        if not (np.array_equal(self._qadr, np.arange(self.n)) and np.array_equal(self._vadr, np.arange(self.n))):
            raise InvalidInputError("the testbed model must have exactly the arm's hinge joints")  # pragma: no cover
        self._site = m.site(SENSOR_SITE).id
        fa = m.sensor_adr[m.sensor("ft_force").id]
        ta = m.sensor_adr[m.sensor("ft_torque").id]
        self._fa, self._ta = int(fa), int(ta)
        self._g = m.opt.gravity.copy()
        # the tool model the reading is compensated with (cfg.tool_compensation: exact, none or
        # identified); an identified sensor offset is removed from the sensor's bias
        tool = cfg.tool_model()
        self.tool_model = tool
        self._tool_weight = tool.mass * self._g
        self._tool_com = np.array(tool.com)
        self._bias = cfg.residual_ft_bias()
        self._ft_std = np.array([cfg.ft_force_noise] * 3 + [cfg.ft_torque_noise] * 3)
        self._noisy_ft = bool(np.any(self._ft_std > 0))
        fc = cfg.ft_filter_hz
        self._ft_alpha = 0.0 if fc == 0 else float(np.exp(-2.0 * np.pi * fc * Ts))
        self._enc_noise, self._enc_res = float(cfg.encoder_noise), float(cfg.encoder_resolution)
        # the sensor model (C++, dqadmittance/sensors.hpp): encoders, F/T with the tool's weight
        # removed, bias, noise and low-pass, read straight from this plant's mjData
        self._sensor = _core.SensorModel(
            self.n, self._enc_noise, self._enc_res, self._tool_weight, float(self._tool_com[2]), self._bias,
            self._ft_std, self._ft_alpha, int(self._site), self._fa, self._ta,
        )
        self._n_normals = self._sensor.normals_per_reading
        self._readings = (self._sensor.q, self._sensor.wrench, self._sensor.true_wrench)  # read-only views
        if self._n_normals != (self.n if cfg.encoder_noise > 0 else 0) + (6 if self._noisy_ft else 0):
            raise RuntimeError("the sensor model's noise draws differ from the plant's")  # pragma: no cover
        self._no_normals = np.zeros(0)
        self._opt = m.opt
        self._forwarded = False
        self._integrate = _INTEGRATE[cfg.integrator]
        if payload is not None:
            self._pid = m.body(PAYLOAD_BODY).id
            self._pgeom = m.geom("payload").id
            self._payload_inertia = m.body_inertia[self._pid].copy()
            # attached_at(k Ts) ⟺ k_on ≤ k < k_off
            self._k_on, self._k_off = self._first_step(payload.t_on, Ts), self._first_step(payload.t_off, Ts)
        self.last_contact = np.zeros(3)
        if surface is not None:
            self._setup_surface()
        from ..tasks.wrench_profile import as_pushes

        self.pushes = as_pushes(pushes)
        self._tool = m.body(TOOL_BODY).id
        #: the pushes' wrench applied at the last measure(), ``[f; m]`` in the sensor frame (6,)
        self.push_wrench = np.zeros(6)
        self._bad_idx = np.array([int(w) for w in _BAD_WARNINGS])
        lo, hi = int(self._bad_idx.min()), int(self._bad_idx.max()) + 1
        if hi - lo != len(_BAD_WARNINGS):  # pragma: no cover - MuJoCo's enum keeps them adjacent
            raise RuntimeError("MuJoCo's BADQPOS/BADQVEL/BADQACC warnings are not adjacent")
        self._bad_lo = lo
        self._sensor_flag = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        m.opt.disableflags |= self._sensor_flag  # sensors are evaluated only in measure()
        self._rng = np.random.default_rng(self.seed)
        self._steps = 0
        self._attached = None
        self.last_true_wrench = np.zeros(6)
        self.reset(np.clip(np.zeros(self.n), p.q_min, p.q_max))  # zeros (the Panda's joint 4: its upper limit)

    # -- surface --------------------------------------------------------------------------
    def _setup_surface(self) -> None:
        """Elliptic friction cone, impratio, and the pair's solref from the physical stiffness
        and damping: ``Â`` is the tool's translational ``body_invweight0`` (the solver's
        ``efc_diagApprox`` of the contact's normal row: the surface is world-fixed)."""
        from .contact import SURFACE_GEOM, TIP_GEOM

        m, s = self.model, self.surface
        m.opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        m.opt.impratio = s.impratio
        self.contact_diag_approx = float(m.body_invweight0[m.body(TOOL_BODY).id, 0])
        m.pair_solref[0] = s.solref(self.contact_diag_approx)
        self._surface_geom, self._tip_geom = m.geom(SURFACE_GEOM).id, m.geom(TIP_GEOM).id
        self._cf = np.zeros(6)

    def _read_contact(self) -> np.ndarray:
        """``[normal force [N] (>= 0), penetration [m] (> 0 in contact), contacts]`` at the
        current forward state (MuJoCo's own contact force, ``mj_contactForce``)."""
        d = self.data
        force = pen = 0.0
        count = 0
        for i in range(d.ncon):
            c = d.contact[i]
            if {int(c.geom1), int(c.geom2)} != {self._surface_geom, self._tip_geom} or c.efc_address < 0:
                continue
            mujoco.mj_contactForce(self.model, d, i, self._cf)
            force += float(self._cf[0])
            pen = max(pen, -float(c.dist))
            count += 1
        return np.array([force, pen, float(count)])

    # -- payload --------------------------------------------------------------------------
    @property
    def payload_attached(self) -> bool:
        return bool(self._attached)

    @staticmethod
    def _first_step(t: float | None, Ts: float) -> int:
        """The first step k ≥ 0 with ``k Ts ≥ t − 1e-9`` (the test of ``Payload.attached_at``,
        monotone in k); a large number for ``t = None``."""
        if t is None:
            return 2**62
        k = max(int(np.floor(t / Ts)) - 2, 0)
        while k * Ts < t - 1e-9:
            k += 1
        return k

    def _sync_payload(self) -> bool:
        """Attach/detach the payload on schedule; True if the model changed."""
        if self.payload is None:
            return False
        want = self._k_on <= self._steps < self._k_off  # == payload.attached_at(self.time)
        if want == self._attached:
            return False
        self._forwarded = False
        m = self.model
        m.body_mass[self._pid] = self.payload.mass if want else 0.0
        m.body_inertia[self._pid] = self._payload_inertia if want else 0.0
        m.geom_rgba[self._pgeom, 3] = 1.0 if want else 0.0
        self._attached = want
        return True

    # -- Plant interface ------------------------------------------------------------------
    def reset(self, q0, dq0=None) -> None:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.n,) or not np.all(np.isfinite(q0)):
            raise InvalidInputError(f"q0 must be finite with shape ({self.n},), got {q0}")
        p = self.robot
        if np.any(q0 < p.q_min - 1e-9) or np.any(q0 > p.q_max + 1e-9):
            raise InvalidInputError(f"q0 is outside the joint limits [{p.q_min}, {p.q_max}]: {q0}")
        dq0 = np.zeros(self.n) if dq0 is None else np.asarray(dq0, dtype=float)
        if dq0.shape != (self.n,) or not np.all(np.isfinite(dq0)):
            raise InvalidInputError(f"dq0 must be finite with shape ({self.n},), got {dq0}")
        mujoco.mj_resetData(self.model, self.data)
        self._push_step = -1
        self._forwarded = False
        d = self.data
        # views into MjData (valid for its lifetime), read every step
        self._warnings = d.warning.number
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self.data.qpos[:] = q0
        self.data.qvel[:] = dq0
        self._steps = 0
        self._rng = np.random.default_rng(self.seed)
        self._normals, self._normal_row = np.zeros((0, self._n_normals)), 0
        self._attached = None
        self._sensor.reset()  # the F/T low-pass restarts at the next reading
        self._data_address = int(d._address)  # the C++ sensor model reads this mjData
        self._sync_payload()
        mujoco.mj_forward(self.model, self.data)
        # until the first apply() the arm is held still (as by the controller before the trial):
        # the t = 0 reading is static, with no inertial force of the tool
        self.data.ctrl[:] = np.clip(self.data.qfrc_bias[: self.n], -self.tau_max, self.tau_max)

    @property
    def time(self) -> float:
        return self._steps * self.Ts

    def _apply_pushes(self) -> None:
        """``xfrc_applied`` of the tool body from the pushes at this instant (module docstring)."""
        from ..tasks.wrench_profile import total_wrench

        m, d = self.model, self.data
        wb, we = total_wrench(self.pushes, self._steps * self.Ts)
        mujoco.mj_kinematics(m, d)
        # R (row-major (9,)): sensor (effector) frame → world. The rotations by MuJoCo's own
        # mju_mulMatVec3 / mju_mulMatTVec3 (not NumPy's BLAS, whose summation order differs
        # in the last bit), so that the compiled core's plant makes the same numbers
        R = d.site_xmat[self._site]
        r = np.empty(6)
        mujoco.mju_mulMatVec3(r[:3], R, we[:3])
        mujoco.mju_mulMatVec3(r[3:], R, we[3:])
        f = wb[:3] + r[:3]
        tq = wb[3:] + r[3:]
        arm = d.site_xpos[self._site] - d.xipos[self._tool]
        d.xfrc_applied[self._tool, :3] = f
        d.xfrc_applied[self._tool, 3:] = tq + np.cross(arm, f)
        pw = np.empty(6)
        mujoco.mju_mulMatTVec3(pw[:3], R, f)
        mujoco.mju_mulMatTVec3(pw[3:], R, tq)
        self.push_wrench = pw
        self._push_step = self._steps

    def measure(self) -> Measurement:
        self._sync_payload()
        if self.pushes:
            self._apply_pushes()
        opt = self._opt
        flags = opt.disableflags
        opt.disableflags = flags & ~self._sensor_flag
        mujoco.mj_forward(self.model, self.data)
        opt.disableflags = flags
        self._forwarded = True  # position and velocity stages of this state are current
        # encoders; F/T: environment on the effector, sensor frame, tool weight removed (module
        # docstring), bias, noise and low-pass — one call of the C++ sensor model on this mjData
        normals = self._next_normals() if self._n_normals else self._no_normals
        self._sensor.read_mjdata(self._data_address, normals)
        q, w, w_true = self._readings
        q, w = q.copy(), w.copy()
        self.last_true_wrench = w_true.copy()
        if self.surface is not None:
            self.last_contact = self._read_contact()
        return Measurement(self._steps * self.Ts, q, w)

    _NORMAL_BLOCK = 1024  # readings per block of noise draws

    def _next_normals(self) -> np.ndarray:
        """This reading's standard normal draws: the next ``_n_normals`` values of the seeded
        stream, drawn in blocks (the same values as drawing them one reading at a time)."""
        i = self._normal_row
        if i == len(self._normals):
            self._normals = self._rng.standard_normal((self._NORMAL_BLOCK, self._n_normals))
            i = 0
        self._normal_row = i + 1
        return self._normals[i]

    def apply(self, tau) -> np.ndarray:
        """Hold ``tau`` [N m] (clipped to ±τ_max) over one period; returns the applied torque.

        The first sub-step reuses the position and velocity stages of the ``mj_forward`` that
        :meth:`measure` ran on this state (bit-identical to a plain ``mj_step``). The plant owns
        its ``MjData``: write to ``data`` between ``measure()`` and ``apply()`` only through
        :meth:`reset` (or set ``_forwarded = False``), or the reused stages are stale.
        """
        tau_in = tau
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n,):
            raise InvalidInputError(f"tau must have shape ({self.n},), got {tau.shape}")
        if not tau.flags.c_contiguous:
            tau = np.ascontiguousarray(tau)
        tau, finite = _core.clip_finite(tau, self.tau_max)
        if not finite:
            raise DivergenceError(f"non-finite torque {np.asarray(tau_in)}", self._steps)
        self._sync_payload()
        if self.pushes and self._push_step != self._steps:  # apply() without measure() first
            self._apply_pushes()
        self._ctrl[:] = tau
        m, d = self.model, self.data
        if self._forwarded:
            # the first sub-step is mj_step without recomputing what measure()'s mj_forward
            # already did for this state (position and velocity stages): the same operations
            # in the same order (mj_step: checks, forward, integrator), so the same numbers
            mujoco.mj_checkPos(m, d)
            mujoco.mj_checkVel(m, d)
            mujoco.mj_forwardSkip(m, d, _STAGE_VEL, 1)
            mujoco.mj_checkAcc(m, d)
            self._integrate(m, d)
            if self.substeps > 1:
                mujoco.mj_step(m, d, nstep=self.substeps - 1)
        else:
            mujoco.mj_step(m, d, nstep=self.substeps)
        self._forwarded = False
        self._steps += 1
        # MuJoCo resets the state itself on a NaN/huge qpos, qvel or qacc: its warning counters
        # are the reliable signal (a finite check on the state afterwards would miss the reset).
        w = self._warnings
        if w[self._bad_lo] or w[self._bad_lo + 1] or w[self._bad_lo + 2]:
            counts = self.data.warning.number[self._bad_idx]
            bits = sum(1 << i for i, c in enumerate(counts) if c)
            raise DivergenceError(self.unstable_reason(bits), self._steps)
        return tau

    def true_state(self) -> tuple[np.ndarray, np.ndarray]:
        return self._qpos[: self.n].copy(), self._qvel[: self.n].copy()

    # -- the compiled core's plant on this plant's MjModel / MjData ----------------------------
    def core_plant(self):
        """The MuJoCo part of this plant in the compiled core (``dqadmittance._core.MujocoPlant``,
        ``cpp/include/dqadmittance/plant.hpp``): the same calls and arithmetic on this plant's own
        ``model`` and ``data`` (by pointer; it keeps them alive), continuing from the current
        state (step count, payload, whether measure()'s forward pass is current). It does the
        MuJoCo part of :meth:`measure` (payload, pushes, the forward pass with the sensors) and
        :meth:`apply`; the sensor model stays with the caller. After it has stepped, call
        :meth:`adopt_core_state` before using this object again. Not with a surface (contact)."""
        from ..compiled import native

        _core = native()
        if self.surface is not None:
            raise InvalidInputError("the compiled core's plant has no contact surface; allowed: surface=None")
        payload = None
        if self.payload is not None:
            payload = (int(self._pid), int(self._pgeom), float(self.payload.mass), self._payload_inertia.astype(float),
                       int(self._k_on), int(self._k_off))
        kinds = {"step": 0, "ramp": 1, "sine": 2, "impulse": 3}
        pushes = np.zeros((len(self.pushes), 13))
        for i, p in enumerate(self.pushes):
            pushes[i, :7] = (kinds[p.kind], p.t, p.end, p.frame == "effector", p.rise or 1.0, p.freq or 1.0, p.width or 0.1)
            pushes[i, 7:] = p.f + p.m
        attached = -1 if self._attached is None else int(bool(self._attached))
        return _core.MujocoPlant(
            self.model, self.data, n=self.n, substeps=self.substeps, Ts=self.Ts, tau_max=self.tau_max, site=int(self._site),
            tool=int(self._tool), payload=payload, pushes=pushes,
            state=(int(self._steps), attached, bool(self._forwarded), int(self._push_step)),
        )

    def adopt_core_state(self, core) -> None:
        """Take over the bookkeeping of a :meth:`core_plant` that stepped this plant's data."""
        steps, attached, forwarded, push_step = core.state
        self._steps, self._forwarded, self._push_step = int(steps), bool(forwarded), int(push_step)
        self._attached = None if attached < 0 else bool(attached)
        if self.pushes:
            self.push_wrench = np.array(core.push_wrench)

    def core_normals(self, readings: int) -> np.ndarray:
        """The standard normal draws of the last reading (row 0) and of the next ``readings``
        (rows 1…), shape (readings + 1, draws per reading), from the plant's seeded stream as
        :meth:`measure` would draw them (blocks of ``_NORMAL_BLOCK`` rows). The stream is put
        back as it was; :meth:`adopt_core_normals` then advances it past what was used."""
        k = self._n_normals
        if not k:
            return np.zeros((readings + 1, 0))
        i = self._normal_row
        if i == 0:
            raise InvalidInputError("core_normals needs a reading first (measure() after reset())")
        have = self._normals[i - 1 :]
        need = readings + 1 - len(have)
        self._saved_rng = (self._rng.bit_generator.state, self._normals, self._normal_row)
        if need <= 0:
            return np.ascontiguousarray(have[: readings + 1])
        blocks = -(-need // self._NORMAL_BLOCK)
        more = self._rng.standard_normal((blocks * self._NORMAL_BLOCK, k))  # = `blocks` block draws
        self._rng.bit_generator.state = self._saved_rng[0]
        return np.concatenate((have, more))[: readings + 1]

    def adopt_core_normals(self, used: int) -> None:
        """Advance the noise stream past ``used`` readings of a :meth:`core_normals` table (the
        state :meth:`measure` would have left: the same blocks drawn, the same row next)."""
        if not self._n_normals:
            return
        state, normals, row = self._saved_rng
        self._rng.bit_generator.state = state
        self._normals, self._normal_row = normals, row
        left = len(normals) - row
        if used <= left:
            self._normal_row = row + used
            return
        used -= left
        while used > 0:
            self._normals = self._rng.standard_normal((self._NORMAL_BLOCK, self._n_normals))
            take = min(used, self._NORMAL_BLOCK)
            self._normal_row = take
            used -= take

    @staticmethod
    def unstable_reason(bits: int) -> str:
        """The divergence reason of :meth:`apply` for MuJoCo warnings ``bits`` (bit i: the i-th
        of BADQACC, BADQPOS, BADQVEL has fired), as the compiled core's plant reports them."""
        names = [mujoco.mjtWarning(int(w)).name for i, w in enumerate(_BAD_WARNINGS) if bits >> i & 1]
        return f"MuJoCo warning {', '.join(names)}: the simulation is unstable"


__all__ = ["MujocoPlant", "PAYLOAD_BODY", "SENSOR_SITE", "TOOL_BODY", "testbed_extras"]
