"""Any serial arm from a URDF: :func:`from_urdf`, and the LWR4+ as a URDF (:func:`lwr4_urdf`).

Two independent readers of the same file:

* Pinocchio (``buildModelFromXML``) gives the dynamics M, C, g and, through
  :mod:`.dq_pinocchio`, the DQ kinematics x, J, J̇ of the effector link's frame;
* MuJoCo's URDF import (``MjSpec.from_string``) gives the body tree of the simulated arm, written
  out as MJCF (full precision) with the conventions of :mod:`.mjcf`: hinge joints with the
  URDF's names, a ``<motor>`` ``tau<i>`` on every joint (``ctrlrange = ±effort``), the site
  ``"effector"`` at the effector link's frame and the testbed's fragments (``tool`` body, ``ft``
  site, sensors, payload) inside it, so :class:`~dqadmittance.sim.mujoco_plant.MujocoPlant`
  runs it (``MujocoPlant(config, robot=...)``).

Fixed joints are merged (Pinocchio: into frames; the MJCF keeps them as bodies with no joint).
The arm is the chain of revolute joints on the path from the base to the effector link; a joint
off that path (a gripper's fingers: prismatic, mimic) is dropped — held fixed, its links' mass
counted — with one :class:`~dqadmittance.errors.URDFWarning` naming it. Anything else on the
path — a continuous, prismatic, floating or planar joint, a mimic joint — and a branch of
moving joints off an earlier link (a tree) is refused with :class:`~dqadmittance.errors.URDFError`,
and so is a malformed or unphysical number, a broken tree, a moving body without mass: the file
is checked by :mod:`.urdf_check` before Pinocchio or MuJoCo read it.
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Mapping
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np
import pinocchio as pin

from ..errors import InvalidInputError, URDFError, URDFWarning
from .mjcf import EFFECTOR_SITE, MjcfExtras, mjcf_document, motors_xml
from .params import RobotParams, _positive_vector, load_lwr4_params
from .pinocchio_model import effector_placement, joint_placement, link_inertia_in_joint_frame
from .urdf_check import TOL, _rpy, check_arm, check_tree, effector_links, number, rigid, vector

#: the keys of ``from_urdf(limits=...)``
LIMIT_KEYS = ("q_min", "q_max", "qd_max", "tau_max")


def _fmt(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def read_urdf(source: str | os.PathLike) -> str:
    """The URDF text of ``source``: a path to a file, or the XML text itself (a string that
    starts with ``<``)."""
    if isinstance(source, str) and source.lstrip().startswith("<"):
        return source
    if not isinstance(source, (str, os.PathLike)):
        raise URDFError(f"the URDF must be a path or the XML text, got {type(source).__name__}")
    path = Path(source)
    try:
        return path.read_text()
    except OSError as err:
        raise URDFError(f"cannot read the URDF {str(path)!r}: {err.strerror or err}") from None


class _Chain:
    """What the URDF says of its joints (read with ElementTree: the chain, limits, friction,
    and clear errors before Pinocchio or MuJoCo read it; the structure is checked by
    :func:`.urdf_check.check_tree`).

    The arm is the chain of revolute joints from the base to the effector link. With an
    ``effector`` that is a link of the file, every joint on the path from the base to it must
    be revolute or fixed (not a mimic joint); the joints off that path — a gripper's fingers,
    prismatic or mimic joints anywhere off it — are *dropped*: listed in :attr:`dropped` and
    held fixed (:meth:`lock_dropped`). A branch of revolute joints off an earlier link of the
    chain is still refused (a tree), and so is an effector with revolute joints after it on a
    single branch (the arm goes on: choose a link after its last joint); two or more moving
    branches on the effector's rigid body (counting mimic and prismatic ones) are a tool's, and
    are dropped.
    """

    def __init__(self, text: str, effector: str | None = None):
        try:
            root = ET.fromstring(text)
        except ET.ParseError as err:
            raise URDFError(f"the URDF is not valid XML: {err}") from None
        if root.tag != "robot":
            raise URDFError(f"the URDF's root element must be <robot>, got <{root.tag}>")
        self.root = root
        self.name = root.get("name", "robot")
        self.tree = tree = check_tree(root)
        self.links = list(tree.links)
        self.joints = tree.joints
        path = self._path(effector) if effector in tree.links else None
        for name in path or ():
            j = tree.joints[name]
            kind = j.get("type")
            if kind not in ("revolute", "fixed"):
                raise URDFError(
                    f"joint {name!r} is {kind!r} (<joint type={kind!r}>) on the chain from the base to the effector link "
                    f"{effector!r}: the chain must be revolute and fixed joints (a continuous joint needs limits: make it "
                    f"revolute; joints off this chain, such as a gripper's, are dropped)"
                )
            if j.find("mimic") is not None:
                raise URDFError(
                    f"joint {name!r} is a mimic joint on the chain from the base to the effector link {effector!r}: "
                    f"not supported (a serial arm of independent joints)"
                )
        children = {link: [tree.joints[j] for j in names] for link, names in tree.children.items()}

        def moving(j) -> bool:  # an independent revolute joint at or below joint j
            own = j.get("type") == "revolute" and j.find("mimic") is None
            return own or any(moving(c) for c in children[j.find("child").get("link")])

        def jointed(j) -> bool:  # any joint but a fixed one at or below joint j
            return j.get("type") != "fixed" or any(jointed(c) for c in children[j.find("child").get("link")])

        # the rigid body the effector rides on (the child of the last revolute joint on its path)
        tool_body: set[str] = set()
        if path is not None:
            last = [j for j in path if tree.joints[j].get("type") == "revolute"]
            tool_body = set(rigid(tree, tree.child_link(last[-1]) if last else tree.base))
        self.chain: list[str] = []  # the revolute joints from the root out
        link = tree.base
        while True:
            branches = [j for j in children[link] if moving(j)]
            if link in tool_body and sum(jointed(j) for j in children[link]) > 1:
                break  # a tool's (a gripper's) branches on the effector's body, mimic joints too: dropped
            if len(branches) > 1:
                raise URDFError(
                    f"not a serial arm: link {link!r} carries the moving branches {[j.get('name') for j in branches]} "
                    f"(a tree: the <joint>s with <parent link={link!r}> lead to revolute joints on more than one branch); "
                    f"allowed: one chain of revolute joints from the base (remove the branch, or make its joints fixed)"
                )
            if not branches:
                break
            if branches[0].get("type") == "revolute":
                self.chain.append(branches[0].get("name"))
            link = branches[0].find("child").get("link")
        on_chain = set(self.chain)
        #: the non-fixed joints off the chain (file order): held fixed by :meth:`lock_dropped`
        self.dropped: list[str] = [n for n, j in tree.joints.items() if j.get("type") != "fixed" and n not in on_chain]

    def _path(self, effector: str) -> list[str]:
        """The joints from the base to ``effector``, base first."""
        out, link = [], effector
        while link in self.tree.parent:
            j = self.tree.parent[link]
            out.append(j)
            link = self.tree.parent_link(j)
        return out[::-1]

    def lock_dropped(self) -> list[str]:
        """Make every joint of :attr:`dropped` a fixed joint, held at position 0 (or at the limit
        nearest 0 where 0 is outside its ``<limit lower upper>``): its links then move with the
        link it hangs on, one rigid body, their masses counted. Returns one description per
        joint, ``"'fr3_finger_joint1' (prismatic, held at 0 m)"``."""
        out = []
        for name in self.dropped:
            j = self.joints[name]
            kind, where = j.get("type"), f"joint {name!r}"
            mimic = j.find("mimic")
            q = 0.0
            tag = j.find("limit")
            if kind in ("revolute", "prismatic") and tag is not None:
                lo = number(tag.get("lower", "0"), where, ("limit",), "lower", "a finite number")
                hi = number(tag.get("upper", "0"), where, ("limit",), "upper", "a finite number")
                if lo <= hi:
                    q = min(max(0.0, lo), hi)
            origin = j.find("origin")
            if origin is None:
                origin = ET.SubElement(j, "origin")
            xyz = vector(origin.get("xyz", "0 0 0"), where, ("origin",), "xyz", "3 finite numbers [m]")
            rpy = vector(origin.get("rpy", "0 0 0"), where, ("origin",), "rpy", "3 finite numbers [rad]")
            axis_tag = j.find("axis")
            axis = np.array([1.0, 0.0, 0.0])
            if axis_tag is not None and axis_tag.get("xyz") is not None:
                axis = vector(axis_tag.get("xyz"), where, ("axis",), "xyz", "3 finite numbers")
                axis = axis / np.linalg.norm(axis)
            rot = _rpy(rpy)
            if q != 0.0 and kind == "prismatic":
                xyz = xyz + rot @ axis * q
            elif q != 0.0:  # revolute: rotate about the axis by q
                rot = rot @ pin.AngleAxis(q, axis).matrix()
                rpy = pin.rpy.matrixToRpy(rot)
            origin.set("xyz", _fmt(xyz))
            origin.set("rpy", _fmt(rpy))
            j.set("type", "fixed")
            if mimic is not None:
                j.remove(mimic)
            unit = "m" if kind == "prismatic" else "rad"
            what = kind + (", mimic" if mimic is not None else "")
            out.append(f"{name!r} ({what}, held at {q:g} {unit})" if kind in ("revolute", "prismatic", "continuous")
                       else f"{name!r} ({what}, held at its origin)")
        return out

    @staticmethod
    def _number(tag, attr: str, joint: str) -> float | None:
        if tag is None or tag.get(attr) is None:
            return None
        return number(tag.get(attr), f"joint {joint!r}", (tag.tag,), attr, "a finite number")

    def limits(self, name: str) -> dict[str, float | None]:
        tag = self.joints[name].find("limit")
        keys = {"q_min": "lower", "q_max": "upper", "qd_max": "velocity", "tau_max": "effort"}
        return {key: self._number(tag, attr, name) for key, attr in keys.items()}

    def friction(self, name: str) -> tuple[float, float]:
        tag = self.joints[name].find("dynamics")
        damping, friction = self._number(tag, "damping", name), self._number(tag, "friction", name)
        return (damping or 0.0), (friction or 0.0)

    def with_limits(self, lim: dict[str, np.ndarray]) -> str:
        """The URDF text with every chain joint's ``<limit>`` set to ``lim`` (so Pinocchio and
        MuJoCo read the limits in force, also where the file lacked one)."""
        keys = {"q_min": "lower", "q_max": "upper", "qd_max": "velocity", "tau_max": "effort"}
        for i, name in enumerate(self.chain):
            j = self.joints[name]
            tag = j.find("limit")
            if tag is None:
                tag = ET.SubElement(j, "limit")
            for key, attr in keys.items():
                tag.set(attr, f"{float(lim[key][i]):.17g}")
        return ET.tostring(self.root, encoding="unicode")


def _joint_limits(chain: _Chain, joints: list[str], limits: Mapping | None) -> dict[str, np.ndarray]:
    n = len(joints)
    given = {}
    if limits is not None:
        if not isinstance(limits, Mapping):
            raise InvalidInputError(f"limits must be a mapping with keys among {LIMIT_KEYS}, got {type(limits).__name__}")
        bad = sorted(set(limits) - set(LIMIT_KEYS))
        if bad:
            raise InvalidInputError(f"unknown limit(s) {bad}; allowed: {', '.join(LIMIT_KEYS)}")
        for key, value in limits.items():
            arr = np.asarray(value, dtype=float)
            arr = np.full(n, float(arr)) if arr.ndim == 0 else arr
            if arr.shape != (n,) or not np.all(np.isfinite(arr)):
                raise InvalidInputError(f"limits[{key!r}] must be a finite number or {n} finite numbers, got {value!r}")
            given[key] = arr.copy()
    out = {}
    what = {"q_min": "lower", "q_max": "upper", "qd_max": "velocity", "tau_max": "effort"}
    for key in LIMIT_KEYS:
        if key in given:
            out[key] = given[key]
            continue
        vals = []
        for name in joints:
            v = chain.limits(name)[key]
            if v is None:
                raise URDFError(
                    f"joint {name!r} has no <limit {what[key]}=...> in the URDF; add it, or give limits={{{key!r}: ...}} "
                    f"({n} numbers)"
                )
            vals.append(v)
        out[key] = np.array(vals)

    def written(name: str, *keys: str) -> str:  # where the URDF's values in force came from
        if any(key in given for key in keys):
            return "from limits="
        tag = chain.joints[name].find("limit")
        return "<limit " + " ".join(f"{what[key]}={tag.get(what[key])!r}" for key in keys) + ">"

    for key in ("qd_max", "tau_max"):
        for name, v in zip(joints, out[key]):
            if not v > 0:
                raise URDFError(
                    f"joint {name!r}: the {what[key]} limit must be > 0, got {v:g} ({written(name, key)}); "
                    f"allowed: a finite number > 0 (or give limits={{{key!r}: ...}})"
                )
    for name, lo, hi in zip(joints, out["q_min"], out["q_max"]):
        if not lo < hi:
            raise URDFError(
                f"joint {name!r}: the lower limit {lo:g} must be below the upper {hi:g} ({written(name, 'q_min', 'q_max')}); "
                f"allowed: lower < upper (or give limits={{'q_min': ..., 'q_max': ...}})"
            )
    return out


def _pinocchio_model(text: str) -> pin.Model:
    try:
        return pin.buildModelFromXML(text)
    except (RuntimeError, ValueError) as err:
        raise URDFError(f"Pinocchio cannot read the URDF: {err}") from None


def from_urdf(path: str | os.PathLike, effector: str, *, armature: float | np.ndarray = 0.0, limits: Mapping | None = None):
    """A :class:`~dqadmittance.model.RobotModel` of the serial arm in a URDF.

    Args:
        path: the URDF file (or its XML text, a string starting with ``<``). Meshes are not read.
        effector: the name of the URDF link whose frame is the effector (the F/T sensor frame of
            the testbed); it must ride on the last revolute joint (directly or through fixed
            joints).
        armature: reflected rotor inertia per joint [kg m²], scalar or shape (n,), added to M's
            diagonal (Pinocchio and MuJoCo). Default 0.
        limits: optional overrides ``{"q_min", "q_max", "qd_max", "tau_max"}`` (each a number or
            n numbers); a limit the URDF lacks must be given here.

    Returns:
        the model: M, C, g from Pinocchio, x, J, J̇ by :mod:`.dq_pinocchio`, limits from the URDF
        ``<limit lower upper velocity effort>``, joint friction ``<dynamics damping friction>``
        (``viscous``, ``coulomb``), and ``mjcf()`` the MuJoCo model from MuJoCo's URDF import;
        also ``robot.effector`` (the link name), ``robot.urdf`` (the text read, with the
        limits in force written into it and the dropped joints made fixed) and
        ``robot.dropped_joints`` (the joints off the chain, held fixed). ``params`` is ``None`` (no DH table).

    Raises:
        URDFError: no serial arm of revolute (and fixed) joints from the base to the effector
            (a joint off it is dropped, not refused), an unknown effector link or
            one before the last joint, a missing or invalid limit, a malformed or unphysical
            number (mass, inertia, origin, axis), a moving body without mass: every check of
            :mod:`.urdf_check`, made before Pinocchio or MuJoCo read the file.

    Warns:
        URDFWarning: a physically odd but valid value, used as written (a link inertia far
            above a solid body's of its mass and size; see :mod:`.urdf_check`); and, as a
            note, the joints off the chain from the base to the effector that are dropped (held
            fixed; ``robot.dropped_joints``), such as a gripper's fingers.
    """
    from ..model import RobotModel

    text = read_urdf(path)
    if not isinstance(effector, str):
        raise InvalidInputError(f"effector must be a link name (str), got {type(effector).__name__}")
    chain = _Chain(text, effector)
    if effector not in chain.links:
        after = effector_links(chain.tree, chain.chain)
        allowed = f"a link on the last joint {chain.chain[-1]!r}: {', '.join(map(repr, after))}" if after else "a link"
        raise URDFError(
            f"effector link {effector!r} is not a link of the URDF (no <link name={effector!r}>); allowed: {allowed}; "
            f"links: {', '.join(map(repr, chain.links))}"
        )
    joints = chain.chain
    n = len(joints)
    if n == 0:
        raise URDFError("the URDF has no revolute joint")
    check_arm(chain.tree, joints, effector)
    lim = _joint_limits(chain, joints, limits)
    dropped = chain.lock_dropped()
    if dropped:
        warnings.warn(
            f"joints off the chain from the base to the effector link {effector!r} are dropped: {', '.join(dropped)}; "
            f"their links are held fixed to the link they hang on (their mass counts); the arm is the {n} revolute "
            f"joints {', '.join(map(repr, joints))}",
            URDFWarning, stacklevel=1,  # its place here: said once per file and process, as check_arm's
        )
    text = chain.with_limits(lim)
    model = _pinocchio_model(text)
    if list(model.names[1:]) != joints:  # pragma: no cover - the ElementTree walk is Pinocchio's order
        raise URDFError(f"Pinocchio reads the joints {list(model.names[1:])}, expected the chain {joints}")
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:  # pragma: no cover - refused above with the branch named
            raise URDFError(f"not a serial arm: joint {model.names[i]!r} hangs on {model.names[model.parents[i]]!r}")
    if model.nq != n or model.nv != n:  # pragma: no cover - only revolute joints reach here
        raise URDFError(f"the URDF's joints have nq = {model.nq}, nv = {model.nv} for {n} joints: only bounded revolute joints are supported")
    fid = model.getFrameId(effector, pin.FrameType.BODY)
    if fid >= model.nframes:  # pragma: no cover - every URDF link is a BODY frame
        raise URDFError(f"effector link {effector!r} has no frame in the Pinocchio model")
    parent = model.frames[fid].parentJoint
    if parent != n:  # pragma: no cover - refused by check_arm from the XML
        raise URDFError(
            f"effector link {effector!r} rides on joint {model.names[parent]!r}, not on the last joint {model.names[n]!r}: "
            f"choose a link after the last joint"
        )
    arm = _positive_vector(armature, n, "armature", allow_zero=True)
    friction = np.array([chain.friction(name) for name in joints])
    model.armature = arm.copy()
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    model.name = chain.name

    def mjcf_builder(**kwargs) -> str:
        return urdf_mjcf(text, effector=effector, joints=joints, q_min=lim["q_min"], q_max=lim["q_max"], tau_max=lim["tau_max"], **kwargs)

    robot = RobotModel.from_pinocchio(
        model, fid, q_min=lim["q_min"], q_max=lim["q_max"], qd_max=lim["qd_max"], tau_max=lim["tau_max"],
        viscous=friction[:, 0], coulomb=friction[:, 1], mjcf_builder=mjcf_builder,
    )
    robot.effector = effector
    robot.urdf = text
    robot.dropped_joints = tuple(chain.dropped)
    return robot


def _quat_matrix(quat) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float) / np.linalg.norm(quat))
    return mat.reshape(3, 3)


def _inertial_xml(body) -> str:
    """The MJCF ``<inertial>`` of a body of MuJoCo's URDF import, in the body's frame: its
    ``fullinertia``; or, for a tensor at the triangle inequality's bound (within
    :data:`.urdf_check.TOL`, as :func:`.urdf_check.check_arm` accepts), its principal moments
    with the largest set to the sum of the other two (``diaginertia`` and the principal axes'
    ``quat``), which MuJoCo's compiler, testing A + B >= C without tolerance on the moments it
    computes, accepts."""
    rot = _quat_matrix(body.iquat)
    full = np.asarray(body.fullinertia, dtype=float)
    if np.isnan(full[0]):
        tensor = np.diag(np.asarray(body.inertia, dtype=float))
    else:
        ixx, iyy, izz, ixy, ixz, iyz = full
        tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    ib = rot @ tensor @ rot.T
    pos = f'pos="{_fmt(body.ipos)}" mass="{body.mass:.17g}"'
    moments, axes = np.linalg.eigh(ib)
    if moments[2] < (moments[0] + moments[1]) * (1 - TOL):
        six = [ib[0, 0], ib[1, 1], ib[2, 2], ib[0, 1], ib[0, 2], ib[1, 2]]
        return f'<inertial {pos} fullinertia="{_fmt(six)}"/>'
    if np.linalg.det(axes) < 0:
        axes[:, 2] = -axes[:, 2]
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, axes.ravel())
    moments[2] = min(moments[2], moments[0] + moments[1])
    return f'<inertial {pos} quat="{_fmt(quat)}" diaginertia="{_fmt(moments)}"/>'


def urdf_mjcf(
    urdf: str,
    *,
    effector: str,
    joints: list[str],
    q_min,
    q_max,
    tau_max,
    armature: np.ndarray | float = 0.0,
    damping: np.ndarray | float = 0.0,
    frictionloss: np.ndarray | float = 0.0,
    timestep: float = 1e-3,
    integrator: str = "RK4",
    extras: MjcfExtras | None = None,
) -> str:
    """The MJCF of a URDF arm from MuJoCo's URDF import (``MjSpec.from_string``), written at
    full precision with :func:`~.mjcf.build_mjcf`'s conventions and keywords.

    Args:
        urdf: the URDF text. effector: the effector link (gets the site ``"effector"`` and
            ``extras.effector``). joints: the revolute joints in chain order (``tau1..taun``).
        q_min, q_max: joint ranges [rad]; tau_max: motor ``ctrlrange`` [N m].
        armature, damping, frictionloss, timestep, integrator, extras: as :func:`build_mjcf`.
    """
    n = len(joints)
    arm = _positive_vector(armature, n, "armature", allow_zero=True)
    damp = _positive_vector(damping, n, "damping", allow_zero=True)
    fric = _positive_vector(frictionloss, n, "frictionloss", allow_zero=True)
    ex = extras or MjcfExtras()
    try:
        spec = mujoco.MjSpec.from_string(urdf)
    except Exception as err:  # MuJoCo raises ValueError / mujoco.FatalError
        raise URDFError(f"MuJoCo cannot import the URDF: {err}") from None
    index = {name: i for i, name in enumerate(joints)}
    seen: list[str] = []

    def body_xml(body, depth: int) -> str:
        pad = "  " * depth
        lines = [f"{pad}<body name={quoteattr(body.name)} pos=\"{_fmt(body.pos)}\" quat=\"{_fmt(body.quat)}\">"]
        for j in body.joints:
            if j.type != mujoco.mjtJoint.mjJNT_HINGE or j.name not in index:
                raise URDFError(f"MuJoCo reads joint {j.name!r} as {j.type.name}, not one of the arm's revolute joints")
            i = index[j.name]
            seen.append(j.name)
            lines.append(
                f"{pad}  <joint name={quoteattr(j.name)} type=\"hinge\" pos=\"{_fmt(j.pos)}\" axis=\"{_fmt(j.axis)}\" "
                f'range="{q_min[i]:.17g} {q_max[i]:.17g}" limited="true" '
                f'armature="{arm[i]:.17g}" damping="{damp[i]:.17g}" frictionloss="{fric[i]:.17g}"/>'
            )
        if body.mass > 0:
            lines.append(f"{pad}  {_inertial_xml(body)}")
        if len(body.joints):
            lines.append(f'{pad}  <geom class="link" type="sphere" size="0.05"/>')
        for child in body.bodies:
            if np.linalg.norm(child.pos) > 1e-9:
                lines.append(f'{pad}  <geom class="link" type="capsule" size="0.04" fromto="0 0 0 {_fmt(child.pos)}"/>')
        if body.name == effector:
            lines.append(f'{pad}  <site name="{EFFECTOR_SITE}" size="0.01" rgba="1 0 0 1"/>')
            lines.append(ex.effector)
        lines.extend(body_xml(child, depth + 1) for child in body.bodies)
        lines.append(f"{pad}</body>")
        return "\n".join(lines)

    tree = "\n".join(body_xml(b, 2) for b in spec.worldbody.bodies)
    if seen != list(joints):
        raise URDFError(f"MuJoCo's import of the URDF has the joints {seen}, expected {list(joints)} in chain order")
    return mjcf_document(spec.modelname or "robot", tree, motors_xml(joints, np.asarray(tau_max, dtype=float)), timestep=timestep, integrator=integrator, extras=ex)


# -- the LWR4+ (any DH table) as a URDF ---------------------------------------------------------


def _origin(placement: pin.SE3) -> str:
    rpy = pin.rpy.matrixToRpy(placement.rotation)
    return f'<origin xyz="{_fmt(placement.translation)}" rpy="{_fmt(rpy)}"/>'


def urdf_from_params(params: RobotParams) -> str:
    """A URDF of a standard-DH table arm: links ``base_link``, ``link1..linkn`` (frame of joint
    i, as :mod:`.pinocchio_model`), the effector link ``flange`` (fixed), revolute joints
    ``joint1..jointn`` about z with the table's limits and its friction as ``<dynamics>``."""
    if not isinstance(params, RobotParams):
        raise InvalidInputError(f"params must be a RobotParams table, got {type(params).__name__}")
    lines = [f'<?xml version="1.0"?>', f"<robot name={quoteattr(params.name)}>", '  <link name="base_link"/>']
    for i in range(params.n):
        inertia = link_inertia_in_joint_frame(params, i)
        ic = inertia.inertia
        lines += [
            f'  <link name="link{i + 1}">',
            "    <inertial>",
            f'      <origin xyz="{_fmt(inertia.lever)}" rpy="0 0 0"/>',
            f'      <mass value="{inertia.mass:.17g}"/>',
            f'      <inertia ixx="{ic[0, 0]:.17g}" iyy="{ic[1, 1]:.17g}" izz="{ic[2, 2]:.17g}" '
            f'ixy="{ic[0, 1]:.17g}" ixz="{ic[0, 2]:.17g}" iyz="{ic[1, 2]:.17g}"/>',
            "    </inertial>",
            "  </link>",
            f'  <joint name="joint{i + 1}" type="revolute">',
            f'    <parent link="{"base_link" if i == 0 else f"link{i}"}"/>',
            f'    <child link="link{i + 1}"/>',
            f"    {_origin(joint_placement(params, i))}",
            '    <axis xyz="0 0 1"/>',
            f'    <limit lower="{params.q_min[i]:.17g}" upper="{params.q_max[i]:.17g}" '
            f'velocity="{params.qd_max[i]:.17g}" effort="{params.tau_max[i]:.17g}"/>',
            f'    <dynamics damping="{params.viscous[i]:.17g}" friction="{params.coulomb[i]:.17g}"/>',
            "  </joint>",
        ]
    lines += [
        '  <link name="flange"/>',
        '  <joint name="flange_joint" type="fixed">',
        f'    <parent link="link{params.n}"/>',
        '    <child link="flange"/>',
        f"    {_origin(effector_placement(params))}",
        "  </joint>",
        "</robot>",
    ]
    return "\n".join(lines) + "\n"


def lwr4_urdf(dynamics: str = "physical_equivalent") -> str:
    """The KUKA LWR4+ of the shipped table as a URDF (effector link ``"flange"``): an example
    of what :func:`from_urdf` reads; ``from_urdf(lwr4_urdf(), "flange")`` is the built-in
    ``lwr4()`` to round-off."""
    return urdf_from_params(load_lwr4_params(dynamics=dynamics))


__all__ = ["LIMIT_KEYS", "from_urdf", "lwr4_urdf", "read_urdf", "urdf_from_params", "urdf_mjcf"]
