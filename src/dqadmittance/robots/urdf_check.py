"""The validation of a URDF arm, from its XML text, before Pinocchio or MuJoCo read it.

Pinocchio's URDF parser (urdfdom) reports a malformed number on stderr and goes on (a mass
``"nan"`` becomes 0), and MuJoCo refuses some tensors only when the simulation is compiled; so
:func:`~dqadmittance.robots.urdf.from_urdf` checks everything it hands on here first, with
:class:`~dqadmittance.errors.URDFError` messages that name the link or joint, the element and
attribute, what is wrong and what is allowed. The steps:

* :func:`check_tree` — the structure: named, unique links and joints; every joint's
  ``<parent link>`` and ``<child link>`` an existing link; one parent per link, one root (the
  base), every link reachable from it (no loop, no separate tree).
* the joint types (in :mod:`.urdf`, which finds the chain): on the path from the base to the
  effector link, revolute and fixed joints only, no mimic joint; a branch of revolute joints off
  an earlier link of the chain is a tree (refused); every other joint off the path — a
  gripper's fingers, prismatic or mimic — is dropped (held fixed) with a
  :class:`~dqadmittance.errors.URDFWarning` naming it, not refused.
* :func:`check_arm` — given the chain of revolute joints from the base out and the effector link:

  - every link's ``<inertial>``: ``<mass value>`` a finite number ≥ 0 [kg]; ``<inertia ixx ixy
    ixz iyy iyz izz>`` all six finite numbers, and with a mass > 0 a tensor that is positive
    definite (smallest principal moment > ``TOL`` × the largest) and satisfies the triangle
    inequality (each principal moment ≤ the sum of the other two + ``TOL`` × the largest; MuJoCo
    refuses a body that breaks it); ``<origin xyz rpy>`` three finite numbers each;
  - a massless link (no ``<inertial>``, or mass 0) is accepted — a TCP or flange frame, a link
    fixed to the base — but every *moving body* (the child link of a chain joint together with
    the links fixed to it, the rigid body Pinocchio and MuJoCo move) needs a total mass > 0;
  - every joint's ``<origin xyz rpy>``: three finite numbers each; a revolute joint's ``<axis
    xyz>``: three finite numbers, not zero (a fixed joint's axis is read by nobody);
  - a chain joint's ``<limit lower upper velocity effort>`` and ``<dynamics damping friction>``:
    finite numbers, damping and friction ≥ 0 (lower < upper and velocity, effort > 0 are checked
    on the limits in force, which ``limits=`` may override: :func:`~.urdf.from_urdf`);
  - the effector link: after the last chain joint (on its child link or fixed to it).

  Physically odd but valid values are accepted with a :class:`~dqadmittance.errors.URDFWarning`:

  - an inertia far above a solid body's of the link's mass and size. The heuristic, for the
    child link of each chain joint (with mass m > 0): its moment of inertia about the joint's
    axis through its centre of mass, I_a = aᵀ I a, against the largest moment of a solid
    cylinder of mass m, length and diameter ℓ, I_est = (7/48) m ℓ²; it warns when
    I_a > ``ODD_INERTIA`` (10) × I_est. The size ℓ is the largest of: the distances from the
    link's frame to its child joints' origins (its distance to the next joint), twice its
    centre of mass's distance from its frame, and ``REACH_FRACTION`` (1/10) of the arm's reach
    (the sum of the joint offsets from the base to the effector) — a URDF written from a DH
    table puts a link's frame where two joints meet, which hides the link's length. The public
    UR5 URDF's wrist links (the inertia of a 0.6 m-radius cylinder on a 0.09 m link) are 35-70 ×
    this estimate; the built-in LWR4+ and Panda tables as URDFs stay below 3 ×. Links fixed to
    a moving link are not judged (their axis is another frame's);
  - a massless link with a non-zero ``<inertia>`` (Pinocchio counts that inertia; the MuJoCo
    model, which keeps only bodies with mass, does not).

``<visual>`` and ``<collision>`` are not read by this library (meshes are never loaded) and are
not checked.
"""

from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ..errors import URDFError, URDFWarning

#: relative tolerance of the positive-definiteness and triangle-inequality checks (× the largest
#: principal moment): round-off of a tensor written at the bound, not a license
TOL = 1e-9
#: a moving link's moment about its joint axis above this many times the solid estimate warns
ODD_INERTIA = 10.0
#: the smallest size ℓ of a link in the solid estimate, as a fraction of the arm's reach
REACH_FRACTION = 0.1
#: an axis shorter than this is zero
MIN_AXIS = 1e-9

_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")
_NON_FINITE = re.compile(r"[+-]?(?:nan|inf|infinity)", re.IGNORECASE)
_INERTIA = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _show(path: tuple[str, ...], attr: str, raw: str) -> str:
    """``<inertial><mass value='nan'>``: the element path and the attribute as written."""
    return "".join(f"<{p}>" for p in path[:-1]) + f"<{path[-1]} {attr}={raw!r}>"


def _parse(text: str) -> float | str:
    """The finite number ``text`` (a decimal, as URDF writes them), or what is wrong with it."""
    text = text.strip()
    if _NUMBER.fullmatch(text):
        value = float(text)
        return value if math.isfinite(value) else "is not finite (it overflows)"
    return "is not finite" if _NON_FINITE.fullmatch(text) else "is not a number"


def number(raw: str, where: str, path: tuple[str, ...], attr: str, allowed: str) -> float:
    """The finite number ``raw``, or a :class:`URDFError`
    ``"{where}: <tag attr='raw'> is not a number; allowed: {allowed}"``."""
    value = _parse(raw)
    if isinstance(value, str):
        raise URDFError(f"{where}: {_show(path, attr, raw)} {value}; allowed: {allowed}")
    return value


def vector(raw: str, where: str, path: tuple[str, ...], attr: str, allowed: str) -> np.ndarray:
    """Three finite numbers separated by spaces (``xyz``, ``rpy``), or a :class:`URDFError`."""
    parts = raw.split()
    if len(parts) != 3:
        raise URDFError(f"{where}: {_show(path, attr, raw)} has {len(parts)} number(s); allowed: {allowed}")
    values = []
    for i, part in enumerate(parts):
        value = _parse(part)
        if isinstance(value, str):
            raise URDFError(f"{where}: {_show(path, attr, raw)} {value} (its number {i + 1}, {part!r}); allowed: {allowed}")
        values.append(value)
    return np.array(values)


@dataclass
class Tree:
    """The links and joints of a URDF, checked to form one tree.

    Attributes:
        links: ``name -> <link>``, in file order. joints: ``name -> <joint>``, in file order.
        parent: ``link -> name of the joint whose child it is`` (the base has none).
        children: ``link -> [names of the joints whose parent it is]``, in file order.
        base: the root link.
    """

    links: dict[str, ET.Element]
    joints: dict[str, ET.Element]
    parent: dict[str, str]
    children: dict[str, list[str]]
    base: str

    def parent_link(self, joint: str) -> str:
        return self.joints[joint].find("parent").get("link")

    def child_link(self, joint: str) -> str:
        return self.joints[joint].find("child").get("link")


def check_tree(root: ET.Element) -> Tree:
    """Check the structure of the ``<robot>`` element ``root`` (see the module docstring)."""
    links: dict[str, ET.Element] = {}
    for i, link in enumerate(root.findall("link")):
        name = link.get("name")
        if not name:
            raise URDFError(f"<link> number {i + 1} has no name; allowed: <link name=...> with a unique name")
        if name in links:
            raise URDFError(f"link {name!r} is defined twice (<link name={name!r}>); link names must be unique")
        links[name] = link
    if not links:
        raise URDFError("the URDF has no <link>")
    joints: dict[str, ET.Element] = {}
    parent: dict[str, str] = {}
    children: dict[str, list[str]] = {name: [] for name in links}
    for i, joint in enumerate(root.findall("joint")):
        name = joint.get("name")
        if not name:
            raise URDFError(f"<joint> number {i + 1} has no name; allowed: <joint name=...> with a unique name")
        if name in joints:
            raise URDFError(f"joint {name!r} is defined twice (<joint name={name!r}>); joint names must be unique")
        ends = {}
        for end in ("parent", "child"):
            tag = joint.find(end)
            if tag is None or not tag.get("link"):
                raise URDFError(f"joint {name!r} needs a <parent link=...> and a <child link=...>")
            ends[end] = tag.get("link")
            if ends[end] not in links:
                raise URDFError(
                    f"joint {name!r}: <{end} link={ends[end]!r}> names a missing link (no <link name={ends[end]!r}>); "
                    f"allowed: one of the links {', '.join(map(repr, links))}"
                )
        if ends["parent"] == ends["child"]:
            raise URDFError(
                f"joint {name!r}: <parent link={ends['parent']!r}> and <child link={ends['child']!r}> are the same link: "
                f"a loop; allowed: a tree of links"
            )
        child = ends["child"]
        if child in parent:
            raise URDFError(
                f"link {child!r} has two parents: it is the <child link> of joints {parent[child]!r} and {name!r}; "
                f"allowed: a tree (one parent joint per link; a closed loop is not supported)"
            )
        joints[name] = joint
        parent[child] = name
        children[ends["parent"]].append(name)
    roots = [name for name in links if name not in parent]
    if not roots:
        raise URDFError(
            "the URDF has no root link: every link is the <child link> of a joint, so the joints form a loop; "
            "allowed: a tree from one base link"
        )
    if len(roots) > 1:
        raise URDFError(
            f"the URDF must have one root link, got {roots}: its links form {len(roots)} separate trees, with no path "
            f"between them; allowed: one tree from the base link (join them with a joint, or remove the extra links)"
        )
    reached, todo = {roots[0]}, [roots[0]]
    while todo:
        for j in children[todo.pop()]:
            child = joints[j].find("child").get("link")
            reached.add(child)
            todo.append(child)
    lost = [name for name in links if name not in reached]
    if lost:
        raise URDFError(
            f"the links {lost} are not connected to the base link {roots[0]!r}: their joints form a loop; "
            f"allowed: a tree from one base link"
        )
    return Tree(links=links, joints=joints, parent=parent, children=children, base=roots[0])


@dataclass(frozen=True)
class _Inertial:
    mass: float
    com: np.ndarray  # in the link's frame
    tensor: np.ndarray  # about the centre of mass, in the link's frame's axes
    odd: str | None = None  # what to warn of


def _rpy(rpy: np.ndarray) -> np.ndarray:
    """URDF's roll-pitch-yaw (about the fixed x, y, z): R = Rz(yaw) Ry(pitch) Rx(roll)."""
    (cr, cp, cy), (sr, sp, sy) = np.cos(rpy), np.sin(rpy)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def _inertial(name: str, link: ET.Element) -> _Inertial:
    where = f"link {name!r}"
    tag = link.find("inertial")
    if tag is None:
        return _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    pose = {"xyz": np.zeros(3), "rpy": np.zeros(3)}
    origin = tag.find("origin")
    if origin is not None:
        for attr, unit in (("xyz", "m"), ("rpy", "rad")):
            if origin.get(attr) is not None:
                pose[attr] = vector(origin.get(attr), where, ("inertial", "origin"), attr, f"3 finite numbers [{unit}]")
    mass_tag = tag.find("mass")
    if mass_tag is None or mass_tag.get("value") is None:
        raise URDFError(f"{where}: its <inertial> has no <mass value=...>; allowed: a finite number >= 0 [kg]")
    allowed = "a finite number >= 0 [kg] (> 0 on a link that moves)"
    mass = number(mass_tag.get("value"), where, ("inertial", "mass"), "value", allowed)
    if mass < 0:
        raise URDFError(f"{where}: {_show(('inertial', 'mass'), 'value', mass_tag.get('value'))} is negative; allowed: {allowed}")
    inertia = tag.find("inertia")
    if inertia is None:
        raise URDFError(f"{where}: its <inertial> has no <inertia ixx ixy ixz iyy iyz izz>; allowed: six finite numbers [kg m^2]")
    six = {}
    for attr in _INERTIA:
        raw = inertia.get(attr)
        if raw is None:
            raise URDFError(
                f"{where}: <inertial><inertia> has no {attr}; allowed: all six of {', '.join(_INERTIA)}, finite numbers [kg m^2]"
            )
        six[attr] = number(raw, where, ("inertial", "inertia"), attr, "a finite number [kg m^2]")
    tensor = np.array([
        [six["ixx"], six["ixy"], six["ixz"]],
        [six["ixy"], six["iyy"], six["iyz"]],
        [six["ixz"], six["iyz"], six["izz"]],
    ])
    shown = " ".join(f"{a}={inertia.get(a)!r}" for a in _INERTIA)
    moments = np.linalg.eigvalsh(tensor)  # ascending
    scale = max(abs(moments[0]), abs(moments[2]))
    if mass > 0:
        if not moments[0] > TOL * scale:
            raise URDFError(
                f"{where}: <inertial><inertia {shown}> is not positive definite (principal moments "
                f"{_moments(moments)} kg m^2); allowed: a tensor with all principal moments > 0 (a link with mass > 0)"
            )
        if moments[2] > moments[0] + moments[1] + TOL * moments[2]:
            raise URDFError(
                f"{where}: <inertial><inertia {shown}> violates the triangle inequality: its principal moment "
                f"{moments[2]:.6g} exceeds the sum of the other two, {moments[0]:.6g} + {moments[1]:.6g} kg m^2 "
                f"(no rigid body has it); allowed: each principal moment <= the sum of the other two"
            )
    odd = None
    if mass == 0 and np.any(tensor != 0):
        odd = (
            f"{where}: <inertial><mass value={mass_tag.get('value')!r}> with a non-zero <inertia {shown}>: "
            f"Pinocchio counts that inertia, the MuJoCo model (bodies with mass only) does not"
        )
    rot = _rpy(pose["rpy"])
    return _Inertial(mass, pose["xyz"], rot @ tensor @ rot.T, odd)


def _moments(m: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in m) + "]"


def _joint_values(tree: Tree, name: str, on_chain: bool) -> tuple[np.ndarray, np.ndarray]:
    """Check a joint's origin (and axis, limit, dynamics); its origin's xyz [m] and its unit axis."""
    joint, where = tree.joints[name], f"joint {name!r}"
    xyz, direction = np.zeros(3), np.array([1.0, 0.0, 0.0])  # URDF's default axis
    origin = joint.find("origin")
    if origin is not None:
        for attr, unit in (("xyz", "m"), ("rpy", "rad")):
            if origin.get(attr) is not None:
                value = vector(origin.get(attr), where, ("origin",), attr, f"3 finite numbers [{unit}]")
                if attr == "xyz":
                    xyz = value
    if joint.get("type") != "fixed":
        axis = joint.find("axis")
        if axis is not None and axis.get("xyz") is not None:
            raw = axis.get("xyz")
            value = vector(raw, where, ("axis",), "xyz", "3 finite numbers, not all zero (a direction)")
            if not np.linalg.norm(value) >= MIN_AXIS:
                raise URDFError(f"{where}: <axis xyz={raw!r}> is zero: no direction to turn about; allowed: 3 finite numbers, not all zero")
            direction = value / np.linalg.norm(value)
    if on_chain:
        tag = joint.find("limit")
        for attr, unit in (("lower", "rad"), ("upper", "rad"), ("velocity", "rad/s, > 0"), ("effort", "N m, > 0")):
            if tag is not None and tag.get(attr) is not None:
                number(tag.get(attr), where, ("limit",), attr, f"a finite number [{unit}]")
        tag = joint.find("dynamics")
        for attr, unit in (("damping", "N m s/rad"), ("friction", "N m")):
            if tag is not None and tag.get(attr) is not None:
                allowed = f"a finite number >= 0 [{unit}]"
                if number(tag.get(attr), where, ("dynamics",), attr, allowed) < 0:
                    raise URDFError(f"{where}: {_show(('dynamics',), attr, tag.get(attr))} is negative; allowed: {allowed}")
    return xyz, direction


def rigid(tree: Tree, link: str) -> list[str]:
    """The link and the links fixed to it (through fixed joints, any depth): one rigid body."""
    out = [link]
    for j in tree.children[link]:
        if tree.joints[j].get("type") == "fixed":
            out += rigid(tree, tree.child_link(j))
    return out


def effector_links(tree: Tree, chain: list[str]) -> list[str]:
    """The links an effector may be: those on the last chain joint (its child link and the links
    fixed to it)."""
    return rigid(tree, tree.child_link(chain[-1])) if chain else []


def check_arm(tree: Tree, chain: list[str], effector: str) -> None:
    """Check the numbers of every link and joint, the moving bodies' masses and the effector's
    place for the serial arm ``chain`` (its revolute joints, base first) of ``tree``; warn of odd
    inertias (see the module docstring). ``effector`` must be a link of ``tree``."""
    on_chain = set(chain)
    inertials = {name: _inertial(name, link) for name, link in tree.links.items()}
    values = {name: _joint_values(tree, name, name in on_chain) for name in tree.joints}

    for j in chain:
        links = rigid(tree, tree.child_link(j))
        if not sum(inertials[link].mass for link in links) > 0:
            head = tree.child_link(j)
            own = tree.links[head].find("inertial")
            what = "has no <inertial>" if own is None else f"has {_show(('inertial', 'mass'), 'value', own.find('mass').get('value'))}"
            fixed = f" and the links fixed to it ({', '.join(map(repr, links[1:]))}) have none" if len(links) > 1 else ", and no link with mass is fixed to it"
            raise URDFError(
                f"link {head!r}, moved by joint {j!r}, {what}{fixed}: a moving body needs mass; "
                f"allowed: <inertial><mass value=...> > 0 [kg] on it or on a link fixed to it"
            )
    reach = _check_effector(tree, chain, effector, values)
    for inertial in inertials.values():  # refused or not: now warn
        if inertial.odd:
            warnings.warn(inertial.odd, URDFWarning, stacklevel=3)
    for joint in chain:
        link = tree.child_link(joint)
        inertial = inertials[link]
        if inertial.mass <= 0:
            continue
        size = max(
            [2 * float(np.linalg.norm(inertial.com)), REACH_FRACTION * reach]
            + [float(np.linalg.norm(values[c][0])) for c in tree.children[link]]
        )
        if not size > 0:
            continue
        estimate = 7.0 / 48.0 * inertial.mass * size**2
        axis = values[joint][1]
        moment = float(axis @ inertial.tensor @ axis)
        if moment > ODD_INERTIA * estimate:
            warnings.warn(
                f"link {link!r}: its <inertial><inertia> has {moment:.4g} kg m^2 about the axis of joint {joint!r}, "
                f"{moment / estimate:.0f} x the {estimate:.3g} kg m^2 of a solid cylinder of its mass "
                f"({inertial.mass:g} kg) and size ({size:.3g} m, length and diameter): check the URDF's inertia "
                f"(used as written)",
                URDFWarning, stacklevel=3,
            )


def _check_effector(tree: Tree, chain: list[str], effector: str, values) -> float:
    """Check that the effector rides on the last chain joint; the arm's reach [m] (the sum of
    the joint offsets from the base to the effector)."""
    link, path, joint = effector, [], None
    while link in tree.parent:
        j = tree.parent[link]
        path.append(j)
        if joint is None and tree.joints[j].get("type") != "fixed":
            joint = j
        link = tree.parent_link(j)
    allowed = f"allowed: a link on joint {chain[-1]!r}: {', '.join(map(repr, effector_links(tree, chain)))}"
    if joint is None:
        raise URDFError(
            f"effector link {effector!r} rides on no joint (it is fixed to the base link {tree.base!r}), not on the "
            f"last joint {chain[-1]!r}: choose a link after the last joint; {allowed}"
        )
    if joint != chain[-1]:
        raise URDFError(
            f"effector link {effector!r} rides on joint {joint!r}, not on the last joint {chain[-1]!r}: "
            f"choose a link after the last joint (<link name={effector!r}> is below <joint name={joint!r}>); {allowed}"
        )
    return float(sum(np.linalg.norm(values[j][0]) for j in path))


__all__ = ["MIN_AXIS", "ODD_INERTIA", "REACH_FRACTION", "TOL", "Tree", "check_arm", "check_tree", "effector_links", "number", "rigid", "vector"]
