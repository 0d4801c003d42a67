"""The avatar rig: which joint of a skeleton plays which role for the three-point VR solver.

An :class:`AvatarRig` names, by index, the pelvis, the spine chain (pelvis child up to the
neck's parent), the neck chain (1-2 joints), the head, and per side a :class:`Limb`: clavicle
(optional, -1), upper arm, forearm, hand (the wrist), thigh, shin, foot (the ankle) and toe
(optional, -1). The arm and leg chains are direct parent-child links, so two-bone IK applies.

:func:`rig_from_skeleton` finds the roles by name and structure, for the armatura humanoid
(``Hips, Spine, Chest, Neck, Head, LeftShoulder, LeftUpperArm, ...``), the CMU BVH files
(``LeftCollar, LeftShoulder`` = upper arm, ``LeftWrist``; ``LeftHip`` = thigh ...), Mixamo
(``mixamorig:LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftUpLeg ...``) and similar rigs:
the hand is the joint called ``<side>wrist`` or ``<side>hand`` (names compared ignoring case,
``_``, ``.``, spaces and a ``prefix:``); forearm and upper arm are its parent and grandparent, the
clavicle the next parent up unless that is already the spine. The foot is ``<side>ankle`` or
``<side>foot``, shin and thigh its parent and grandparent; the toe the foot's first child. The
neck chain is the run of ``neck`` joints above ``head``; the spine runs from the pelvis (the
common ancestor of the thighs and the head) up to the neck. A missing role is a
:class:`~armatura.errors.ValidationError` naming it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

from armatura.errors import ValidationError
from armatura.skeleton import Skeleton

__all__ = ["AvatarRig", "Limb", "rig_from_skeleton"]

_SIDES = {"left": ("left", "l"), "right": ("right", "r")}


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


def _key(name: str) -> str:
    return name.split(":")[-1].replace("_", "").replace(".", "").replace(" ", "").lower()


def _find(lookup: dict[str, int], side: str, parts: tuple[str, ...]) -> int | None:
    for part in parts:
        for token in _SIDES[side]:
            for key in (token + part, part + token):
                if key in lookup:
                    return lookup[key]
    return None


def rig_from_skeleton(skeleton: Skeleton) -> AvatarRig:
    """The roles of ``skeleton``'s joints, found by name and structure (module docstring)."""
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    lookup: dict[str, int] = {}
    for j, n in enumerate(skeleton.names):
        lookup.setdefault(_key(n), j)
    parents = skeleton.parents

    def parent(j: int, role: str) -> int:
        p = int(parents[j])
        if p < 0:
            raise ValidationError(f"rig: no joint for role {role!r} (the chain ends at a root)")
        return p

    head = lookup.get("head")
    if head is None:
        raise ValidationError("rig: no joint for role 'head' (expected a joint named Head)")
    neck: list[int] = []
    j = parent(head, "neck")
    while "neck" in _key(skeleton.names[j]):
        neck.insert(0, j)
        j = parent(j, "spine")
    if not neck:
        neck = [parent(head, "neck")]
        j = parent(neck[0], "spine")
    chest = j
    sides: dict[str, Limb] = {}
    thighs: list[int] = []
    for side in ("left", "right"):
        hand = _find(lookup, side, ("wrist", "hand"))
        if hand is None:
            raise ValidationError(f"rig: no joint for role '{side}.hand' (<side>Wrist/Hand)")
        foot = _find(lookup, side, ("ankle", "foot"))
        if foot is None:
            raise ValidationError(f"rig: no joint for role '{side}.foot' (<side>Ankle/Foot)")
        forearm = parent(hand, f"{side}.forearm")
        upper = parent(forearm, f"{side}.upper_arm")
        above = parent(upper, f"{side}.clavicle")
        clavicle = -1 if above == chest or above in skeleton.ancestors(chest) else above
        shin = parent(foot, f"{side}.shin")
        thigh = parent(shin, f"{side}.thigh")
        kids = skeleton.children(foot)
        toe = int(kids[0]) if kids.size else -1
        sides[side] = Limb(clavicle, upper, forearm, hand, thigh, shin, foot, toe)
        thighs.append(thigh)
    # pelvis: the deepest common ancestor of both thighs and the chest
    common = set(skeleton.ancestors(thighs[0])) & set(skeleton.ancestors(thighs[1]))
    common &= {chest, *skeleton.ancestors(chest)}
    if not common:
        raise ValidationError("rig: no joint for role 'pelvis' (no common ancestor of the legs)")
    pelvis = max(common)
    spine = skeleton.chain(pelvis, chest)[1:]
    if not spine:
        raise ValidationError("rig: no joint for role 'spine' between the pelvis and the neck")
    return AvatarRig(skeleton, pelvis, tuple(spine), tuple(neck), head, sides["left"],
                     sides["right"])  # fmt: skip
