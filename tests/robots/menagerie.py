"""MuJoCo Menagerie's FR3 (tests/robots/data/fr3.xml) reduced to its arm, for the tests that hold
it against the FR3 URDF."""

from __future__ import annotations

from pathlib import Path

import mujoco

FR3_XML = Path(__file__).parent / "data" / "fr3.xml"


def fr3_arm() -> mujoco.MjModel:
    """fr3.xml reduced to its arm: meshes (not shipped) and every geom (its bodies' inertials are
    explicit), actuators, the fingers' tendon, equality and slide joints and the keyframe removed
    (the fingers' bodies stay, fixed); its armature set to 0 (a URDF has none)."""
    spec = mujoco.MjSpec.from_string(FR3_XML.read_text())
    for items in (spec.geoms, spec.meshes, spec.actuators, spec.tendons, spec.equalities, spec.keys):
        for item in list(items):
            spec.delete(item)
    for joint in list(spec.joints):
        if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
            spec.delete(joint)
    model = spec.compile()
    model.dof_armature[:] = 0.0
    return model
