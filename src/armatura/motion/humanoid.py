"""A standard humanoid skeleton (meters, +Y up, facing +Z, arms down) and joint-name lookup."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton import Skeleton
from armatura.skeleton.fk import model_rotations  # re-exported: motion.gait imports it here

__all__ = ["find_chain", "humanoid_skeleton", "joints_named", "model_rotations", "pre_rotate"]

# (name, parent, offset from the parent) for a 1.75 m figure; the character's left is +X
_JOINTS: tuple[tuple[str, str | None, tuple[float, float, float]], ...] = (
    ("Hips", None, (0.0, 0.95, 0.0)),
    ("Spine", "Hips", (0.0, 0.10, 0.0)),
    ("Chest", "Spine", (0.0, 0.15, 0.0)),
    ("Neck", "Chest", (0.0, 0.20, 0.0)),
    ("Head", "Neck", (0.0, 0.10, 0.0)),
    ("LeftShoulder", "Chest", (0.06, 0.17, 0.0)),
    ("LeftUpperArm", "LeftShoulder", (0.12, 0.0, 0.0)),
    ("LeftLowerArm", "LeftUpperArm", (0.0, -0.28, 0.0)),
    ("LeftHand", "LeftLowerArm", (0.0, -0.25, 0.0)),
    ("RightShoulder", "Chest", (-0.06, 0.17, 0.0)),
    ("RightUpperArm", "RightShoulder", (-0.12, 0.0, 0.0)),
    ("RightLowerArm", "RightUpperArm", (0.0, -0.28, 0.0)),
    ("RightHand", "RightLowerArm", (0.0, -0.25, 0.0)),
    ("LeftUpperLeg", "Hips", (0.09, -0.05, 0.0)),
    ("LeftLowerLeg", "LeftUpperLeg", (0.0, -0.43, 0.0)),
    ("LeftFoot", "LeftLowerLeg", (0.0, -0.42, 0.0)),
    ("LeftToes", "LeftFoot", (0.0, -0.05, 0.13)),
    ("RightUpperLeg", "Hips", (-0.09, -0.05, 0.0)),
    ("RightLowerLeg", "RightUpperLeg", (0.0, -0.43, 0.0)),
    ("RightFoot", "RightLowerLeg", (0.0, -0.42, 0.0)),
    ("RightToes", "RightFoot", (0.0, -0.05, 0.13)),
)


def humanoid_skeleton(height: float = 1.75) -> Skeleton:
    """A 21-joint humanoid ``height`` meters tall (head top), arms-down rest, toes on ``y = 0``.

    Joints: Hips, Spine, Chest, Neck, Head, Left/Right Shoulder, UpperArm, LowerArm, Hand,
    Left/Right UpperLeg, LowerLeg, Foot, Toes. The figure faces +Z; its left is +X.
    """
    if not np.isfinite(height) or height <= 0.0:
        raise ValidationError(f"height: expected a positive number, got {height}")
    s = float(height) / 1.75
    names = tuple(j[0] for j in _JOINTS)
    lookup = {n: i for i, n in enumerate(names)}
    parents = np.array([-1 if p is None else lookup[p] for _, p, _ in _JOINTS], dtype=np.int32)
    offsets = np.array([o for _, _, o in _JOINTS]) * s
    return Skeleton.from_offsets(names, parents, offsets)


def _key(name: str) -> str:
    return name.split(":")[-1].replace("_", "").replace(" ", "").lower()


def find_chain(skeleton: Skeleton, candidates: Sequence[tuple[str, str, str]]) -> tuple[int, ...]:
    """The first of ``candidates`` (joint-name triples) whose names all exist in ``skeleton``,
    compared ignoring case, ``_``, spaces and a ``prefix:``; as joint indices."""
    lookup = {_key(n): j for j, n in enumerate(skeleton.names)}
    for names in candidates:
        found = [lookup.get(_key(n)) for n in names]
        if all(f is not None for f in found):
            return tuple(int(f) for f in found if f is not None)
    raise ValidationError(
        f"no chain found among {[c for c in candidates][:3]}...; pass the chains explicitly"
    )


def pre_rotate(skeleton: Skeleton, rot: Float, joint: int, axis: Float, angle: Float) -> None:
    """Rotate ``joint`` by ``angle (T,)`` about the model-space ``axis`` of the rest pose,
    applied in its parent's frame (in place on local rotations ``rot (T, J, 4)``)."""
    p = int(skeleton.parents[joint])
    rest_model = model_rotations(skeleton, skeleton.rest.rotation)
    a = axis if p < 0 else quat.rotate(quat.conjugate(rest_model[p]), axis)
    rot[:, joint, :] = quat.multiply(quat.from_axis_angle(a, angle), rot[:, joint, :])


def joints_named(skeleton: Skeleton, *keys: str) -> list[int]:
    """Joints whose lower-case name contains any of ``keys``."""
    return [j for j, n in enumerate(skeleton.names) if any(k in n.lower() for k in keys)]
