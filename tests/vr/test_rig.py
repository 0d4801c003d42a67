"""Avatar rig roles found by name and structure, on the real BVH skeletons and the humanoid.

References: the joint names of each file, typed in from the files' HIERARCHY sections.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.motion.humanoid import humanoid_skeleton
from armatura.skeleton import Skeleton
from armatura.vr.rig import AvatarRig, Limb, rig_from_skeleton
from assets import TEST_DATA

DATA = TEST_DATA / "bvh"


def _read(name: str) -> Skeleton:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bvh.read(DATA / name).skeleton


def _roles(skeleton: Skeleton) -> dict[str, object]:
    rig = rig_from_skeleton(skeleton)
    n = skeleton.names
    out: dict[str, object] = {
        "pelvis": n[rig.pelvis],
        "spine": tuple(n[j] for j in rig.spine),
        "neck": tuple(n[j] for j in rig.neck),
        "head": n[rig.head],
    }
    for side in ("left", "right"):
        limb = getattr(rig, side)
        for role in Limb.__slots__:
            j = getattr(limb, role)
            out[f"{side}.{role}"] = n[j] if j >= 0 else None
    return out


def test_rig_cmu() -> None:
    roles = _roles(_read("cmu_131_01_start_walk_stop.bvh"))
    assert roles["pelvis"] == "Hips"
    assert roles["spine"] == ("lowerback", "Chest", "Chest2")
    assert roles["neck"] == ("lowerneck", "Neck")
    assert roles["head"] == "Head"
    expected = ("LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist", "LeftHip", "LeftKnee",
                "LeftAnkle", "LeftToe")  # fmt: skip
    assert tuple(roles[f"left.{r}"] for r in Limb.__slots__) == expected
    assert roles["right.upper_arm"] == "RightShoulder"
    assert roles["right.hand"] == "RightWrist"


def test_rig_cmu_mixamo_names() -> None:
    roles = _roles(_read("cmu_01_01_forward_jumps.bvh"))
    assert roles["spine"] == ("LowerBack", "Spine", "Spine1")
    assert roles["neck"] == ("Neck", "Neck1")
    expected = ("LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand", "LeftUpLeg", "LeftLeg",
                "LeftFoot", "LeftToeBase")  # fmt: skip
    assert tuple(roles[f"left.{r}"] for r in Limb.__slots__) == expected


def test_rig_mixamo_prefix() -> None:
    s = _read("cmu_01_01_forward_jumps.bvh")
    renamed = Skeleton(tuple(f"mixamorig:{n}" for n in s.names), s.parents, s.rest)
    roles = _roles(renamed)
    assert roles["left.upper_arm"] == "mixamorig:LeftArm"
    assert roles["right.foot"] == "mixamorig:RightFoot"


def test_rig_boxing() -> None:
    roles = _roles(_read("Boxing_Toes.bvh"))
    assert roles["spine"] == ("Ab", "Chest")
    assert roles["neck"] == ("Neck",)
    expected = ("LeftCollar", "LeftShoulder", "LeftElbow", "LeftWrist", "LeftHip", "LeftKnee",
                "LeftAnkle", "LeftToes")  # fmt: skip
    assert tuple(roles[f"left.{r}"] for r in Limb.__slots__) == expected


def test_rig_humanoid() -> None:
    roles = _roles(humanoid_skeleton())
    assert roles["spine"] == ("Spine", "Chest")
    assert roles["left.clavicle"] == "LeftShoulder"
    assert roles["left.upper_arm"] == "LeftUpperArm"
    assert roles["right.toe"] == "RightToes"


def test_rig_no_clavicle() -> None:
    s = humanoid_skeleton()
    # drop the clavicles: the upper arms hang straight from the chest
    keep = [j for j, n in enumerate(s.names) if n not in ("LeftShoulder", "RightShoulder")]
    names = [s.names[j] for j in keep]
    parents = []
    for j in keep:
        p = int(s.parents[j])
        if p >= 0 and s.names[p] in ("LeftShoulder", "RightShoulder"):
            p = int(s.parents[p])
        parents.append(-1 if p < 0 else keep.index(p))
    bare = Skeleton.from_offsets(names, np.array(parents), s.rest.translation[keep])
    rig = rig_from_skeleton(bare)
    assert rig.left.clavicle == -1 and bare.names[rig.left.upper_arm] == "LeftUpperArm"


def test_rig_missing_head() -> None:
    s = humanoid_skeleton()
    names = tuple("Skull" if n == "Head" else n for n in s.names)
    with pytest.raises(
        ValidationError, match=r"^bone map: no joint for head \(a joint named Head\)"
    ):
        rig_from_skeleton(Skeleton(names, s.parents, s.rest))


def test_rig_missing_hand() -> None:
    s = humanoid_skeleton()
    names = tuple("LeftPaw" if n == "LeftHand" else n for n in s.names)
    with pytest.raises(ValidationError, match=r"no joint for leftHand \(a joint named LeftWrist"):
        rig_from_skeleton(Skeleton(names, s.parents, s.rest))


def test_rig_not_a_skeleton() -> None:
    with pytest.raises(ValidationError, match="skeleton"):
        rig_from_skeleton("Hips")  # type: ignore[arg-type]


def test_rig_broken_chain() -> None:
    s = humanoid_skeleton()
    rig = rig_from_skeleton(s)
    bad = Limb(rig.left.clavicle, rig.left.upper_arm, rig.left.hand, rig.left.forearm,
               rig.left.thigh, rig.left.shin, rig.left.foot)  # fmt: skip
    with pytest.raises(ValidationError, match=r"left\.forearm"):
        AvatarRig(s, rig.pelvis, rig.spine, rig.neck, rig.head, bad, rig.right)


def test_rig_index_out_of_range() -> None:
    s = humanoid_skeleton()
    rig = rig_from_skeleton(s)
    with pytest.raises(ValidationError, match="head"):
        AvatarRig(s, rig.pelvis, rig.spine, rig.neck, 99, rig.left, rig.right)
    with pytest.raises(ValidationError, match="clavicle"):
        Limb(-2, 1, 2, 3, 4, 5, 6)
