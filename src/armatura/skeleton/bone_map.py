"""The humanoid bone map: which joint of a skeleton plays which humanoid role.

The roles are the VRM humanoid bone names (VRM 1.0, ``VRMC_vrm.humanoid``), the one vocabulary
every part of armatura that needs a human body uses (the VR avatar's rig, and later IK limits
and retargeting):

- required (:data:`REQUIRED`): ``hips, spine, head`` and per side ``upperArm, lowerArm, hand,
  upperLeg, lowerLeg, foot`` (``leftHand``, ``rightUpperLeg``, ...);
- optional (:data:`OPTIONAL`): ``chest, upperChest, neck`` and per side ``shoulder`` (the
  clavicle) and ``toes``.

:func:`find_bone_map` finds them in two steps.

1. **Names** find the landmarks: the head, each hand and each foot (and toes). A name is
   compared without its namespace (``mixamorig:``, ``Armature|``), a rig prefix (``DEF-``,
   ``ORG-``, ``J_Bip_C_`` / ``J_Bip_L_``, ``Bip01 ``), case, spaces, ``_``, ``.`` and ``-``;
   its side is a ``Left`` / ``Right`` word at either end (``LeftHand``, ``hand_left``), a
   single ``L`` / ``R`` set off by a separator (Rigify ``hand.L``, Unreal ``hand_l``,
   ``L_Hand``), or a lower-case ``l`` / ``r`` before a capital (Daz ``lHand``). The hand is
   the joint called ``wrist``, else ``hand``; the foot ``ankle``, else ``foot`` (SMPL's
   ``left_foot`` is its toes, below ``left_ankle``); the head ``head`` (Rigify: ``spine.006``).
   When a rig has ``DEF-`` bones (a Rigify rig), only they are candidates. This covers the
   armatura humanoid, CMU BVH, Mixamo, Rigify (metarig and generated rig), the Unreal
   mannequin, VRM, SMPL and Daz-like names.
2. **Topology** finds the rest, as names disagree across rigs (CMU's ``LeftShoulder`` is the
   upper arm, Mixamo's the clavicle): the lower arm is the hand's parent, the upper arm its
   parent, the shoulder the next joint up unless that is the chest; the lower and upper leg the
   foot's parent and grandparent; the toes a child of the foot called ``toe``, ``toes``,
   ``toebase`` or ``ball`` (else the foot's first child that is not a heel); the hips the
   deepest common ancestor of both upper legs and the head; the neck the joints called
   ``neck`` between the head and the shoulders (Rigify: ``spine.004``, ``spine.005``), else
   the head's parent; spine, chest and upper chest the joints from the hips up to the neck
   (the first is ``spine``, the last ``upperChest`` when there are three or more, the one
   before it ``chest``).

``roles=`` names any role by hand (joint names or indices, e.g. from a ``[roles]`` table of
a TOML file: :mod:`armatura.io.bone_map_file`); a named role is taken as given and the steps
above fill in the others around it. A role nobody can find is a ValidationError listing every
missing role and what was looked for.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from armatura.errors import ValidationError
from armatura.skeleton.skeleton import Skeleton

__all__ = ["OPTIONAL", "REQUIRED", "ROLES", "BoneMap", "find_bone_map", "split_side"]

_LIMB = ("shoulder", "upperArm", "lowerArm", "hand", "upperLeg", "lowerLeg", "foot", "toes")
_SIDED_REQUIRED = ("upperArm", "lowerArm", "hand", "upperLeg", "lowerLeg", "foot")

#: Roles every humanoid must have.
REQUIRED: tuple[str, ...] = (
    "hips",
    "spine",
    "head",
    *(side + part[0].upper() + part[1:] for side in ("left", "right") for part in _SIDED_REQUIRED),
)
#: Roles a humanoid may have.
OPTIONAL: tuple[str, ...] = (
    "chest",
    "upperChest",
    "neck",
    *(
        side + part[0].upper() + part[1:]
        for side in ("left", "right")
        for part in ("shoulder", "toes")
    ),
)
#: Every role, in the order a map lists them.
ROLES: tuple[str, ...] = (
    "hips", "spine", "chest", "upperChest", "neck", "head",
    *(side + part[0].upper() + part[1:] for side in ("left", "right") for part in _LIMB),
)  # fmt: skip

_NAMESPACE = re.compile(r"^.*[:|]")
_PREFIX = re.compile(r"^(def|org|mch)-|^j_(bip|adj|sec)_[clr]?_?|^bip0?1[ _]?", re.IGNORECASE)
_SIDE_WORD = re.compile(r"^(left|right)[\W_]*(.+)$|^(.+?)[\W_]*(left|right)$", re.IGNORECASE)
_SIDE_LETTER = re.compile(r"^(.+?)[._ -]([lr])$|^([lr])[._ -](.+)$", re.IGNORECASE)
_SIDE_CAMEL = re.compile(r"^([lr])([A-Z].*)$")
_VRM_SIDE = re.compile(r"^j_(?:bip|adj|sec)_([lr])_", re.IGNORECASE)
_HEELS = ("heel",)


def _base(text: str) -> str:
    return re.sub(r"[^0-9a-z]", "", text.lower())


def split_side(name: str) -> tuple[str | None, str]:
    """``(side, base)`` of a joint name: side ``"left"``, ``"right"`` or None, and the base
    compared lower-case without separators (``"mixamorig:LeftForeArm"`` -> ``("left",
    "forearm")``, ``"hand.L"`` -> ``("left", "hand")``, ``"J_Bip_C_Head"`` -> ``(None,
    "head")``)."""
    text = _NAMESPACE.sub("", name.strip())
    vrm = _VRM_SIDE.match(text)
    side_letter = vrm.group(1).lower() if vrm else None
    text = _PREFIX.sub("", text)
    if side_letter is not None:
        return ("left" if side_letter == "l" else "right"), _base(text)
    m = _SIDE_WORD.match(text)
    if m:
        word, rest = (m.group(1), m.group(2)) if m.group(1) else (m.group(4), m.group(3))
        return word.lower(), _base(rest)
    m = _SIDE_LETTER.match(text)
    if m:
        letter, rest = (m.group(2), m.group(1)) if m.group(2) else (m.group(3), m.group(4))
        return ("left" if letter.lower() == "l" else "right"), _base(rest)
    m = _SIDE_CAMEL.match(text)
    if m:
        return ("left" if m.group(1) == "l" else "right"), _base(m.group(2))
    base = _base(text)
    for letter, side in (("l", "left"), ("r", "right")):  # CMU's lhand / rfoot
        if base.startswith(letter) and base[1:] in ("hand", "foot", "wrist", "ankle"):
            return side, base[1:]
    return None, base


@dataclass(frozen=True, slots=True)
class BoneMap:
    """The joint index of each role found in ``skeleton`` (``roles``: role -> index; the
    optional roles a rig lacks are absent). ``map[role]`` reads one, ``map.get(role)`` gives
    None for an absent optional role; :meth:`names` gives role -> joint name."""

    skeleton: Skeleton
    roles: Mapping[str, int]

    def __post_init__(self) -> None:
        if not isinstance(self.skeleton, Skeleton):
            raise ValidationError(
                f"skeleton: expected a Skeleton, got {type(self.skeleton).__name__}"
            )
        roles = dict(self.roles)
        unknown = sorted(set(roles) - set(ROLES))
        if unknown:
            raise ValidationError(f"roles: unknown role {unknown[0]!r}; expected one of {ROLES}")
        missing = [r for r in REQUIRED if r not in roles]
        if missing:
            raise ValidationError(f"roles: missing {', '.join(missing)}")
        count = len(self.skeleton)
        for role, j in roles.items():
            if not isinstance(j, int) or not 0 <= j < count:
                raise ValidationError(
                    f"{role}: expected a joint index in 0..{count - 1}, got {j!r}"
                )
        ordered = {r: int(roles[r]) for r in ROLES if r in roles}
        object.__setattr__(self, "roles", MappingProxyType(ordered))

    def __getitem__(self, role: str) -> int:
        return self.roles[role]

    def get(self, role: str) -> int | None:
        return self.roles.get(role)

    def names(self) -> dict[str, str]:
        return {r: self.skeleton.names[j] for r, j in self.roles.items()}


def _sided(side: str, part: str) -> str:
    return side + part[0].upper() + part[1:]


class _Finder:
    """The two steps of :func:`find_bone_map` over one skeleton (module docstring)."""

    def __init__(self, skeleton: Skeleton, given: dict[str, int]) -> None:
        self.s = skeleton
        self.roles = dict(given)
        names = skeleton.names
        candidates: list[int] = list(range(len(names)))
        if any(n.upper().startswith("DEF-") for n in names):  # a Rigify rig: its deform bones
            candidates = [j for j in candidates if names[j].upper().startswith("DEF-")]
        self.lookup: dict[tuple[str | None, str], int] = {}
        for j in candidates:
            self.lookup.setdefault(split_side(names[j]), j)
        self.missing: list[str] = []

    def named(self, side: str | None, bases: tuple[str, ...]) -> int | None:
        for base in bases:
            j = self.lookup.get((side, base))
            if j is not None:
                return j
        return None

    def parent(self, j: int | None) -> int | None:
        if j is None:
            return None
        p = int(self.s.parents[j])
        return p if p >= 0 else None

    def take(self, role: str, found: int | None, looked: str | None) -> int | None:
        """``role``'s joint: as given, else ``found``; a missing one is reported with what was
        looked for (``looked`` None: it hangs on a role already reported missing)."""
        if role in self.roles:
            return self.roles[role]
        if found is None:
            if looked is not None:
                self.missing.append(f"{role} ({looked})")
            return None
        self.roles[role] = found
        return found

    def limbs(self, chest: int | None) -> list[int]:
        thighs: list[int] = []
        for side in ("left", "right"):
            cap = side.capitalize()
            hand = self.take(_sided(side, "hand"), self.named(side, ("wrist", "hand")),
                             f"a joint named {cap}Wrist or {cap}Hand")  # fmt: skip
            lower = self.take(_sided(side, "lowerArm"), self.parent(hand),
                              "the hand's parent" if hand is not None else None)  # fmt: skip
            upper = self.take(_sided(side, "upperArm"), self.parent(lower),
                              "the lower arm's parent" if lower is not None else None)  # fmt: skip
            above = self.parent(upper)
            if _sided(side, "shoulder") not in self.roles and above is not None:
                if chest is not None and above != chest and above not in self.s.ancestors(chest):
                    self.roles[_sided(side, "shoulder")] = above
            foot = self.take(_sided(side, "foot"), self.named(side, ("ankle", "foot")),
                             f"a joint named {cap}Ankle or {cap}Foot")  # fmt: skip
            shin = self.take(_sided(side, "lowerLeg"), self.parent(foot),
                             "the foot's parent" if foot is not None else None)  # fmt: skip
            thigh = self.take(_sided(side, "upperLeg"), self.parent(shin),
                              "the lower leg's parent" if shin is not None else None)  # fmt: skip
            if thigh is not None:
                thighs.append(thigh)
            if foot is not None and _sided(side, "toes") not in self.roles:
                toe = self.toe(side, foot)
                if toe is not None:
                    self.roles[_sided(side, "toes")] = toe
        return thighs

    def toe(self, side: str, foot: int) -> int | None:
        kids = [int(k) for k in self.s.children(foot)]
        for k in kids:
            if split_side(self.s.names[k])[1] in ("toe", "toes", "toebase", "ball", "foot"):
                return k
        for k in kids:
            base = split_side(self.s.names[k])[1]
            if not base.startswith(_HEELS) and not self.s.names[k].endswith("_End"):
                return k
        return None

    def neck(self, head: int) -> list[int]:
        if "neck" in self.roles:
            return self.s.chain(self.roles["neck"], head)[:-1]
        chain: list[int] = []
        j = self.parent(head)
        while j is not None and (
            "neck" in split_side(self.s.names[j])[1]
            or split_side(self.s.names[j])[1] in ("spine004", "spine005")
        ):
            chain.insert(0, j)
            j = self.parent(j)
        if not chain and (p := self.parent(head)) is not None:
            chain = [p]
        return chain


def find_bone_map(skeleton: Skeleton, roles: Mapping[str, int | str] | None = None) -> BoneMap:
    """The humanoid roles of ``skeleton`` (see the module docstring); ``roles`` names some by
    hand (role -> joint name or index)."""
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    given: dict[str, int] = {}
    for role, joint in (roles or {}).items():
        if role not in ROLES:
            raise ValidationError(
                f"roles: unknown role {role!r}; expected one of {', '.join(ROLES)}"
            )
        try:
            given[role] = skeleton.resolve(joint)
        except (KeyError, IndexError, ValidationError):
            raise ValidationError(
                f"roles: {role} names {joint!r}, not a joint of the skeleton"
            ) from None
    f = _Finder(skeleton, given)
    head = f.take("head", f.named(None, ("head", "spine006")), "a joint named Head")
    neck = f.neck(head) if head is not None else []
    chest = f.parent(neck[0]) if neck else None
    thighs = f.limbs(chest)
    if "neck" not in f.roles and neck:
        f.roles["neck"] = neck[0]
    if "hips" not in f.roles and len(thighs) == 2 and chest is not None:
        common = set(skeleton.ancestors(thighs[0])) & set(skeleton.ancestors(thighs[1]))
        common &= {chest, *skeleton.ancestors(chest)}
        if common:
            f.roles["hips"] = max(common)
    found_legs = len(thighs) == 2 and chest is not None
    looked = "the common ancestor of the legs and the head" if found_legs else None
    hips = f.take("hips", f.roles.get("hips"), looked)
    if hips is not None and chest is not None and "spine" not in f.roles:
        between = skeleton.chain(hips, chest)[1:] if hips in skeleton.ancestors(chest) else []
        if between:
            f.roles["spine"] = between[0]
            if len(between) >= 3:
                f.roles.setdefault("upperChest", between[-1])
                f.roles.setdefault("chest", between[-2])
            elif len(between) == 2:
                f.roles.setdefault("chest", between[-1])
    f.take("spine", f.roles.get("spine"),
           "a joint between the hips and the neck" if hips is not None else None)  # fmt: skip
    if f.missing:
        raise ValidationError(
            "bone map: no joint for " + "; ".join(f.missing) + ": name them in a `bone_map` "
            "file ([roles] table, role = joint name)"
        )
    return BoneMap(skeleton, f.roles)
