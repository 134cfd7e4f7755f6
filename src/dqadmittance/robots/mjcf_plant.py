"""An existing MuJoCo MJCF of an arm as the simulated plant (:func:`with_mjcf_plant`), the
controller's model staying the URDF's.

A user who has an MJCF of the arm (MuJoCo Menagerie's ``fr3.xml``, say) and its URDF
(Franka's ``fr3.urdf``) can simulate the MJCF's bodies while the controllers use the URDF's
model — two descriptions of one arm, as a real controller's model and the real arm differ.
The MJCF is read by MuJoCo (``MjSpec``) and reduced to what the testbed needs; what it keeps,
what it drops and what it takes from elsewhere:

* kept: every body's placement and inertial as MuJoCo compiles them (its explicit
  ``<inertial>`` elements: the geoms are removed first, since their meshes are not shipped and
  never read, so a body whose mass came from its geoms is refused), and the arm's hinge joints,
  which must be the URDF arm's joints by name, in chain order (``fr3_joint1..7`` in both);
* dropped: every other joint (a gripper's slide joints: held at 0, their bodies' mass counted),
  the geoms and meshes, actuators, tendons, equality constraints, contact pairs and excludes,
  sensors, keyframes;
* from the URDF model and the testbed, as on the URDF's own plant: the joint ranges (the URDF's
  limits in force, so that the controller's model and the plant agree on them; Menagerie's FR3
  ranges are narrower than Franka's), a ``<motor>`` ``tau<i>`` per joint at ``±effort``, the
  armature, damping and friction loss of the testbed (the MJCF's own ``armature``,
  ``damping``, ``frictionloss`` are not used), the timestep and integrator, and the testbed's
  fragments: the effector site ``effector`` and the tool with the F/T site ``ft`` are placed in
  the MJCF body ``body`` at the pose of the URDF's effector link relative to the URDF link
  ``link`` that corresponds to that body (both rigid on the last joint's body; the two frames
  are taken to be the same frame — tests/robots/test_real_urdfs.py checks it for the FR3 to
  1 mm).

Usage::

    fr3 = from_urdf("fr3.urdf", "fr3_hand_tcp")                   # the controller's model
    arm = with_mjcf_plant(fr3, "fr3.xml", body="hand", link="fr3_hand", armature=0.01)
    plant = MujocoPlant(get_preset("urdf"), Ts=0.001, robot=arm, pushes=[...])
    log = run_trial(TrialSpec(robot=fr3, Ts=0.001), plant=plant)
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np
import pinocchio as pin

from ..errors import InvalidInputError
from .mjcf import EFFECTOR_SITE, MjcfExtras, mjcf_document, motors_xml
from .params import _positive_vector


def _fmt(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _read(mjcf: str | os.PathLike) -> str:
    if isinstance(mjcf, str) and mjcf.lstrip().startswith("<"):
        return mjcf
    if not isinstance(mjcf, (str, os.PathLike)):
        raise InvalidInputError(f"mjcf must be a path or the MJCF text, got {type(mjcf).__name__}")
    try:
        return Path(mjcf).read_text()
    except OSError as err:
        raise InvalidInputError(f"cannot read the MJCF {str(mjcf)!r}: {err.strerror or err}") from None


def reduced_mjcf_model(mjcf: str | os.PathLike) -> mujoco.MjModel:
    """The MJCF compiled without what the testbed does not take (see the module doc): its
    bodies, their explicit inertials and all its joints."""
    try:
        spec = mujoco.MjSpec.from_string(_read(mjcf))
        for items in (spec.geoms, spec.meshes, spec.actuators, spec.tendons, spec.equalities, spec.keys,
                      spec.sensors, spec.pairs, spec.excludes):
            for item in list(items):
                spec.delete(item)
        return spec.compile()
    except ValueError as err:  # MuJoCo's parse and compile errors
        raise InvalidInputError(f"MuJoCo cannot read the MJCF: {err}") from None


def with_mjcf_plant(robot, mjcf: str | os.PathLike, *, body: str, link: str | None = None,
                    armature: float | np.ndarray | None = None):
    """A new :class:`~dqadmittance.model.RobotModel` of the URDF arm ``robot`` (from
    :func:`~dqadmittance.robots.from_urdf`) whose MuJoCo model (:meth:`mjcf`, the plant of
    :class:`~dqadmittance.sim.mujoco_plant.MujocoPlant`) is built from the MJCF ``mjcf``.

    Args:
        robot: the URDF arm (its ``urdf`` text, effector and limits are used).
        mjcf: the MJCF file or its text. Meshes are not read.
        body: the MJCF body that carries the effector (on the last joint's body).
        link: the URDF link that is the same frame as ``body`` (default: ``body``); it must be on
            the last joint's rigid body, as the effector.
        armature: the plant's armature per joint [kg m²] (default: ``robot``'s).

    Raises:
        InvalidInputError: an MJCF MuJoCo cannot read; hinge joints that are not the URDF arm's
            (by name, in order); a joint other than hinge or slide; a body with joints and no
            explicit mass; an unknown ``body`` or ``link``, or one not on the last joint's body.
    """
    from ..robots.urdf import from_urdf
    from ..robots.urdf_check import effector_links

    text, effector = getattr(robot, "urdf", None), getattr(robot, "effector", None)
    if not isinstance(text, str) or not isinstance(effector, str):
        raise InvalidInputError("robot must be a URDF arm (robots.from_urdf): its urdf text and effector are used")
    link = body if link is None else link
    arm = robot.armature if armature is None else _positive_vector(armature, robot.n, "armature", allow_zero=True)
    model = reduced_mjcf_model(mjcf)
    joints = list(robot.joint_names)
    hinge, slide = int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)
    hinges = [model.joint(i).name for i in range(model.njnt) if int(model.jnt_type[i]) == hinge]
    odd = [model.joint(i).name for i in range(model.njnt) if int(model.jnt_type[i]) not in (hinge, slide)]
    if odd:
        raise InvalidInputError(f"the MJCF's joints {odd} are neither hinge nor slide joints; allowed: an arm of hinge joints "
                                "(a gripper's slide joints are dropped)")
    if hinges != joints:
        raise InvalidInputError(
            f"the MJCF's hinge joints {hinges} are not the URDF arm's {joints} (by name, in chain order); allowed: an MJCF "
            "of the same arm, its joints named as in the URDF"
        )
    try:
        bid = model.body(body).id
    except KeyError:
        names = [model.body(i).name for i in range(model.nbody)]
        raise InvalidInputError(f"body {body!r} is not a body of the MJCF; allowed: {', '.join(map(repr, names))}") from None
    # the URDF's effector relative to `link`, both rigid on the last joint's body
    from .urdf import _Chain

    chain = _Chain(text, effector)
    allowed = effector_links(chain.tree, chain.chain)
    if link not in allowed:
        raise InvalidInputError(
            f"link {link!r} is not a URDF link on the last joint {chain.chain[-1]!r}; allowed: {', '.join(map(repr, allowed))} "
            f"(the URDF link whose frame is the MJCF body {body!r})"
        )
    last_body = model.jnt_bodyid[model.joint(joints[-1]).id]
    b = bid
    while b != last_body and b != 0:
        if model.body_jntnum[b]:
            break
        b = model.body_parentid[b]
    if b != last_body:
        raise InvalidInputError(f"body {body!r} is not on the MJCF's last joint {joints[-1]!r} (rigidly): choose the body of the effector")
    pmodel = robot.pin_model
    data = pmodel.createData()
    pin.framesForwardKinematics(pmodel, data, pin.neutral(pmodel))
    rel = data.oMf[pmodel.getFrameId(link, pin.FrameType.BODY)].actInv(data.oMf[robot.effector_frame_id])
    rel_quat = pin.Quaternion(rel.rotation).coeffs()  # x y z w
    rel_pos, rel_wxyz = rel.translation.copy(), np.array([rel_quat[3], rel_quat[0], rel_quat[1], rel_quat[2]])
    for j in joints:
        jb = model.jnt_bodyid[model.joint(j).id]
        if not model.body_mass[jb] > 0:
            raise InvalidInputError(
                f"the MJCF body {model.body(jb).name!r} moved by joint {j!r} has no explicit <inertial> mass (its mass came "
                "from its geoms, whose meshes are not read); allowed: bodies with <inertial>"
            )
    q_min, q_max, tau_max = robot.q_min.copy(), robot.q_max.copy(), robot.tau_max.copy()
    index = {name: i for i, name in enumerate(joints)}

    def builder(*, armature=arm, damping=0.0, frictionloss=0.0, timestep=1e-3, integrator="RK4",
                extras: MjcfExtras | None = None) -> str:
        n = len(joints)
        a = _positive_vector(armature, n, "armature", allow_zero=True)
        damp = _positive_vector(damping, n, "damping", allow_zero=True)
        fric = _positive_vector(frictionloss, n, "frictionloss", allow_zero=True)
        ex = extras or MjcfExtras()

        def body_xml(i: int, depth: int) -> str:
            pad = "  " * depth
            name = model.body(i).name or f"body{i}"
            lines = [f'{pad}<body name={quoteattr(name)} pos="{_fmt(model.body_pos[i])}" quat="{_fmt(model.body_quat[i])}">']
            for k in range(model.body_jntadr[i], model.body_jntadr[i] + model.body_jntnum[i]):
                jname = model.joint(k).name
                if jname not in index:
                    continue  # dropped (a gripper's slide joint): the body is held at its origin
                m = index[jname]
                lines.append(
                    f'{pad}  <joint name={quoteattr(jname)} type="hinge" pos="{_fmt(model.jnt_pos[k])}" axis="{_fmt(model.jnt_axis[k])}" '
                    f'range="{q_min[m]:.17g} {q_max[m]:.17g}" limited="true" armature="{a[m]:.17g}" '
                    f'damping="{damp[m]:.17g}" frictionloss="{fric[m]:.17g}"/>'
                )
            if model.body_mass[i] > 0:
                lines.append(f'{pad}  <inertial pos="{_fmt(model.body_ipos[i])}" quat="{_fmt(model.body_iquat[i])}" '
                             f'mass="{model.body_mass[i]:.17g}" diaginertia="{_fmt(model.body_inertia[i])}"/>')
            if model.body_jntnum[i]:
                lines.append(f'{pad}  <geom class="link" type="sphere" size="0.05"/>')
            children = [c for c in range(1, model.nbody) if model.body_parentid[c] == i]
            for c in children:
                if np.linalg.norm(model.body_pos[c]) > 1e-9:
                    lines.append(f'{pad}  <geom class="link" type="capsule" size="0.04" fromto="0 0 0 {_fmt(model.body_pos[c])}"/>')
            if i == bid:
                lines.append(f'{pad}  <body name={quoteattr(effector)} pos="{_fmt(rel_pos)}" quat="{_fmt(rel_wxyz)}">')
                lines.append(f'{pad}    <site name="{EFFECTOR_SITE}" size="0.01" rgba="1 0 0 1"/>')
                lines.append(ex.effector)
                lines.append(f"{pad}  </body>")
            lines.extend(body_xml(c, depth + 1) for c in children)
            lines.append(f"{pad}</body>")
            return "\n".join(lines)

        tree = "\n".join(body_xml(c, 2) for c in range(1, model.nbody) if model.body_parentid[c] == 0)
        return mjcf_document(robot.name, tree, motors_xml(joints, tau_max), timestep=timestep, integrator=integrator, extras=ex)

    plant = from_urdf(text, effector, armature=arm)  # its own Pinocchio data: never shared with the controller's model
    plant._mjcf_builder = builder
    return plant


__all__ = ["reduced_mjcf_model", "with_mjcf_plant"]
