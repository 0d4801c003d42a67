"""The avatar rig: which joint of a skeleton plays which role for the three-point VR solver.

An :class:`AvatarRig` names, by index, the pelvis, the spine chain (pelvis child up to the
neck's parent), the neck chain (1-2 joints), the head, and per side a :class:`Limb`: clavicle
(optional, -1), upper arm, forearm, hand (the wrist), thigh, shin, foot (the ankle) and toe
(optional, -1). The arm and leg chains are direct parent-child links, so two-bone IK applies.

:func:`rig_from_skeleton` takes the roles from the humanoid bone map
(:func:`armatura.skeleton.bone_map.find_bone_map`: VRM role names found by name patterns of
the armatura humanoid, CMU, Mixamo, Rigify, Unreal, VRM, SMPL and Biped rigs, and by topology;
``roles=`` names some by hand) and :func:`rig_from_bone_map` lays them out: the pelvis is the
``hips``, the neck chain runs from ``neck`` up to the head, the spine from the hips' child up
to the neck's parent, the clavicle is ``<side>Shoulder`` (-1 when absent) and the toe
``<side>Toes``. A missing role is a :class:`~armatura.errors.ValidationError` listing every
role that could not be found.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

from armatura.errors import ValidationError
from armatura.skeleton import Skeleton
from armatura.skeleton.bone_map import BoneMap, find_bone_map

__all__ = ["AvatarRig", "Limb", "rig_from_bone_map", "rig_from_skeleton"]


@dataclass(frozen=True, slots=True)
class Limb:
    """Joint indices of one side; ``clavicle`` and ``toe`` may be -1 (absent)."""

    clavicle: int
    upper_arm: int
    forearm: int
    hand: int
    thigh: int
    shin: int
    foot: int
    toe: int = -1

    def __post_init__(self) -> None:
        for name in ("upper_arm", "forearm", "hand", "thigh", "shin", "foot"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValidationError(f"{name}: expected a joint index >= 0, got {value!r}")
        for name in ("clavicle", "toe"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < -1:
                raise ValidationError(f"{name}: expected a joint index or -1, got {value!r}")


@dataclass(frozen=True, slots=True)
class AvatarRig:
    """Roles of the joints of ``skeleton`` (see the module docstring). Checked on construction:
    indices in range, the spine/neck/head a parent chain from the pelvis, arm and leg chains
    direct parent-child links, the arms below the spine and the legs below the pelvis."""

    skeleton: Skeleton
    pelvis: int
    spine: tuple[int, ...]
    neck: tuple[int, ...]
    head: int
    left: Limb
    right: Limb

    def __post_init__(self) -> None:
        s = self.skeleton
        if not isinstance(s, Skeleton):
            raise ValidationError(f"skeleton: expected a Skeleton, got {type(s).__name__}")
        spine, neck = tuple(int(j) for j in self.spine), tuple(int(j) for j in self.neck)
        if not spine:
            raise ValidationError("spine: expected at least one joint, got none")
        if not 1 <= len(neck) <= 3:
            raise ValidationError(f"neck: expected 1 to 3 joints, got {len(neck)}")
        object.__setattr__(self, "spine", spine)
        object.__setattr__(self, "neck", neck)
        count = len(s)
        for name, j in (("pelvis", self.pelvis), ("head", self.head), *(
            (f"spine[{i}]", j) for i, j in enumerate(spine)), *(
            (f"neck[{i}]", j) for i, j in enumerate(neck))):  # fmt: skip
            if not 0 <= int(j) < count:
                raise ValidationError(f"{name}: expected a joint index in 0..{count - 1}, got {j}")
        chain = (self.pelvis, *spine, *neck, self.head)
        for a, b in itertools.pairwise(chain):
            if int(s.parents[b]) != a:
                raise ValidationError(
                    f"spine: expected {s.names[b]!r} to be a child of {s.names[a]!r} "
                    "(pelvis, spine, neck and head form one parent chain)"
                )
        for side in ("left", "right"):
            limb = getattr(self, side)
            if not isinstance(limb, Limb):
                raise ValidationError(f"{side}: expected a Limb, got {type(limb).__name__}")
            for name in Limb.__slots__:
                j = getattr(limb, name)
                if j >= count:
                    raise ValidationError(f"{side}.{name}: index {j} out of range ({count})")
            links = [("forearm", "upper_arm"), ("hand", "forearm"), ("shin", "thigh")]
            links.append(("foot", "shin"))
            if limb.toe >= 0:
                links.append(("toe", "foot"))
            for child, parent in links:
                c, p = getattr(limb, child), getattr(limb, parent)
                if int(s.parents[c]) != p:
                    raise ValidationError(
                        f"{side}.{child}: expected {s.names[c]!r} to be a child of "
                        f"{s.names[p]!r} ({side}.{parent})"
                    )
            if spine[-1] not in s.ancestors(limb.upper_arm) and spine[-1] != limb.upper_arm:
                raise ValidationError(
                    f"{side}.upper_arm: expected {s.names[limb.upper_arm]!r} below the spine "
                    f"joint {s.names[spine[-1]]!r}"
                )
            if self.pelvis not in s.ancestors(limb.thigh):
                raise ValidationError(
                    f"{side}.thigh: expected {s.names[limb.thigh]!r} below the pelvis "
                    f"{s.names[self.pelvis]!r}"
                )

    @property
    def limbs(self) -> tuple[Limb, Limb]:
        """``(left, right)``."""
        return (self.left, self.right)


def rig_from_bone_map(bone_map: BoneMap) -> AvatarRig:
    """The avatar rig of a humanoid :class:`~armatura.skeleton.bone_map.BoneMap`: the neck
    chain runs from its ``neck`` role up to the head (1 to 3 joints), the spine from the hips'
    child up to the neck's parent."""
    if not isinstance(bone_map, BoneMap):
        raise ValidationError(f"bone_map: expected a BoneMap, got {type(bone_map).__name__}")
    skeleton, roles = bone_map.skeleton, bone_map.roles
    head, hips = roles["head"], roles["hips"]
    neck_start = roles.get("neck", int(skeleton.parents[head]))
    if neck_start not in skeleton.ancestors(head):
        raise ValidationError(
            f"neck: expected {skeleton.names[neck_start]!r} above the head {skeleton.names[head]!r}"
        )
    neck = skeleton.chain(neck_start, head)[:-1]
    chest = int(skeleton.parents[neck[0]])
    if hips != chest and hips not in skeleton.ancestors(chest):
        raise ValidationError(
            f"hips: expected {skeleton.names[hips]!r} below the neck {skeleton.names[neck[0]]!r}"
        )
    spine = skeleton.chain(hips, chest)[1:]
    limbs = []
    for side in ("left", "right"):
        clavicle = roles.get(side + "Shoulder", -1)
        toe = roles.get(side + "Toes", -1)
        limbs.append(Limb(
            clavicle, roles[side + "UpperArm"], roles[side + "LowerArm"], roles[side + "Hand"],
            roles[side + "UpperLeg"], roles[side + "LowerLeg"], roles[side + "Foot"], toe,
        ))  # fmt: skip
    return AvatarRig(skeleton, hips, tuple(spine), tuple(neck), head, limbs[0], limbs[1])


def rig_from_skeleton(
    skeleton: Skeleton, roles: Mapping[str, int | str] | None = None
) -> AvatarRig:
    """The roles of ``skeleton``'s joints, found by name and structure
    (:func:`~armatura.skeleton.bone_map.find_bone_map`; ``roles`` names some by hand)."""
    return rig_from_bone_map(find_bone_map(skeleton, roles))
