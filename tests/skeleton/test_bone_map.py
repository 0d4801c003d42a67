"""The humanoid bone map: VRM roles found in the naming conventions of other tools.

Each convention's skeleton is written out here as its tool names it (Mixamo, the Unreal
mannequin, SMPL, VRM, Rigify's metarig and generated rig, 3ds Max Biped, CMU BVH), with the
roles a person reading those names would give; the real files (CMU captures, the armatura
humanoid) are read as they are. Blender's own Rigify human is tested in
tests/io/test_blender_rigify.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from armatura.errors import ValidationError
from armatura.io import bvh, gltf
from armatura.motion import humanoid_skeleton
from armatura.skeleton import Skeleton, build
from armatura.skeleton.bone_map import OPTIONAL, REQUIRED, ROLES, find_bone_map, split_side

DATA = Path(__file__).parents[1] / "data"

# role -> its name in each convention (None: the convention has no such joint); the tree is
# the humanoid's: hips > spine > chest > (upperChest >) neck > head; chest-most > shoulder >
# upperArm > lowerArm > hand; hips > upperLeg > lowerLeg > foot > toes
CONVENTIONS: dict[str, dict[str, str | None]] = {
    "mixamo": {
        "hips": "mixamorig:Hips",
        "spine": "mixamorig:Spine",
        "chest": "mixamorig:Spine1",
        "upperChest": "mixamorig:Spine2",
        "neck": "mixamorig:Neck",
        "head": "mixamorig:Head",
        "Shoulder": "mixamorig:{S}Shoulder",
        "UpperArm": "mixamorig:{S}Arm",
        "LowerArm": "mixamorig:{S}ForeArm",
        "Hand": "mixamorig:{S}Hand",
        "UpperLeg": "mixamorig:{S}UpLeg",
        "LowerLeg": "mixamorig:{S}Leg",
        "Foot": "mixamorig:{S}Foot",
        "Toes": "mixamorig:{S}ToeBase",
    },
    "unreal": {
        "hips": "pelvis",
        "spine": "spine_01",
        "chest": "spine_02",
        "upperChest": "spine_03",
        "neck": "neck_01",
        "head": "head",
        "Shoulder": "clavicle_{s}",
        "UpperArm": "upperarm_{s}",
        "LowerArm": "lowerarm_{s}",
        "Hand": "hand_{s}",
        "UpperLeg": "thigh_{s}",
        "LowerLeg": "calf_{s}",
        "Foot": "foot_{s}",
        "Toes": "ball_{s}",
    },
    "smpl": {
        "hips": "pelvis",
        "spine": "spine1",
        "chest": "spine2",
        "upperChest": "spine3",
        "neck": "neck",
        "head": "head",
        "Shoulder": "{side}_collar",
        "UpperArm": "{side}_shoulder",
        "LowerArm": "{side}_elbow",
        "Hand": "{side}_wrist",
        "UpperLeg": "{side}_hip",
        "LowerLeg": "{side}_knee",
        "Foot": "{side}_ankle",
        "Toes": "{side}_foot",
    },
    "vrm": {
        "hips": "J_Bip_C_Hips",
        "spine": "J_Bip_C_Spine",
        "chest": "J_Bip_C_Chest",
        "upperChest": "J_Bip_C_UpperChest",
        "neck": "J_Bip_C_Neck",
        "head": "J_Bip_C_Head",
        "Shoulder": "J_Bip_{S1}_Shoulder",
        "UpperArm": "J_Bip_{S1}_UpperArm",
        "LowerArm": "J_Bip_{S1}_LowerArm",
        "Hand": "J_Bip_{S1}_Hand",
        "UpperLeg": "J_Bip_{S1}_UpperLeg",
        "LowerLeg": "J_Bip_{S1}_LowerLeg",
        "Foot": "J_Bip_{S1}_Foot",
        "Toes": "J_Bip_{S1}_ToeBase",
    },
    "rigify_generated": {
        "hips": "DEF-spine",
        "spine": "DEF-spine.001",
        "chest": "DEF-spine.002",
        "upperChest": "DEF-spine.003",
        "neck": "DEF-spine.004",
        "head": "DEF-spine.006",
        "Shoulder": "DEF-shoulder.{S1}",
        "UpperArm": "DEF-upper_arm.{S1}",
        "LowerArm": "DEF-forearm.{S1}",
        "Hand": "DEF-hand.{S1}",
        "UpperLeg": "DEF-thigh.{S1}",
        "LowerLeg": "DEF-shin.{S1}",
        "Foot": "DEF-foot.{S1}",
        "Toes": "DEF-toe.{S1}",
    },
    "biped": {
        "hips": "Bip01 Pelvis",
        "spine": "Bip01 Spine",
        "chest": "Bip01 Spine1",
        "upperChest": None,
        "neck": "Bip01 Neck",
        "head": "Bip01 Head",
        "Shoulder": "Bip01 {S1} Clavicle",
        "UpperArm": "Bip01 {S1} UpperArm",
        "LowerArm": "Bip01 {S1} Forearm",
        "Hand": "Bip01 {S1} Hand",
        "UpperLeg": "Bip01 {S1} Thigh",
        "LowerLeg": "Bip01 {S1} Calf",
        "Foot": "Bip01 {S1} Foot",
        "Toes": "Bip01 {S1} Toe0",
    },
}


def convention_skeleton(table: dict[str, str | None]) -> tuple[Skeleton, dict[str, str]]:
    """The humanoid tree named as ``table`` says, and the roles expected of it."""
    names: list[str] = []
    parents: list[str | None] = []
    roles: dict[str, str] = {}

    def add(role: str, name: str | None, parent: str | None) -> str | None:
        if name is None:
            return parent
        names.append(name)
        parents.append(parent)
        roles[role] = name
        return name

    top = add("hips", table["hips"], None)
    for role in ("spine", "chest", "upperChest"):
        top = add(role, table[role], top)
    chest = top
    head_parent = add("neck", table["neck"], chest)
    add("head", table["head"], head_parent)
    for side in ("left", "right"):
        fill = {"S": side.capitalize(), "s": side[0], "side": side, "S1": side[0].upper()}
        up = chest
        for part in ("Shoulder", "UpperArm", "LowerArm", "Hand"):
            up = add(side + part, str(table[part]).format(**fill), up)
        up = roles["hips"]
        for part in ("UpperLeg", "LowerLeg", "Foot", "Toes"):
            up = add(side + part, str(table[part]).format(**fill), up)
    skeleton, _ = build(names, parents)
    return skeleton, roles


@pytest.mark.parametrize("convention", sorted(CONVENTIONS))
def test_each_convention_maps_every_role(convention: str) -> None:
    skeleton, expected = convention_skeleton(CONVENTIONS[convention])
    assert find_bone_map(skeleton).names() == {r: expected[r] for r in ROLES if r in expected}


@pytest.mark.parametrize(
    ("name", "side", "base"),
    [
        ("mixamorig:LeftForeArm", "left", "forearm"),
        ("hand.L", "left", "hand"),
        ("DEF-upper_arm.R", "right", "upperarm"),
        ("hand_r", "right", "hand"),
        ("L_Hand", "left", "hand"),
        ("lHand", "left", "hand"),  # Daz
        ("lhand", "left", "hand"),  # CMU
        ("Bip01 R Foot", "right", "foot"),
        ("J_Bip_L_UpperArm", "left", "upperarm"),
        ("J_Bip_C_Head", None, "head"),
        ("Armature|Spine.001", None, "spine001"),
        ("hand_left", "left", "hand"),
        ("Head", None, "head"),
        ("Leg", None, "leg"),  # a capital L starting a word is not a side
    ],
)
def test_split_side(name: str, side: str | None, base: str) -> None:
    assert split_side(name) == (side, base)


def test_cmu_captures() -> None:
    """The CMU converters' two namings: the 131 takes call the upper arm Shoulder, the clavicle
    Collar and the thigh Hip; 01_01 uses Arm / Shoulder / UpLeg, with LHipJoint above the
    thigh and the legs hung from Hips."""
    for name in ("cmu_131_01_start_walk_stop", "cmu_131_03_start_hop_stop"):
        got = find_bone_map(bvh.read(DATA / "bvh" / f"{name}.bvh").skeleton).names()
        assert got["leftShoulder"] == "LeftCollar" and got["leftUpperArm"] == "LeftShoulder"
        assert got["leftLowerArm"] == "LeftElbow" and got["leftHand"] == "LeftWrist"
        assert got["rightUpperLeg"] == "RightHip" and got["rightFoot"] == "RightAnkle"
        assert got["hips"] == "Hips" and got["head"] == "Head" and got["neck"] == "lowerneck"
        assert got["spine"] == "lowerback" and got["upperChest"] == "Chest2"
    got = find_bone_map(bvh.read(DATA / "bvh" / "cmu_01_01_forward_jumps.bvh").skeleton).names()
    assert got["leftShoulder"] == "LeftShoulder" and got["leftUpperArm"] == "LeftArm"
    assert got["rightUpperLeg"] == "RightUpLeg" and got["leftToes"] == "LeftToeBase"
    assert got["hips"] == "Hips" and got["neck"] == "Neck" and got["upperChest"] == "Spine1"


def test_the_armatura_humanoid_and_its_roles_are_vrm_names() -> None:
    got = find_bone_map(humanoid_skeleton()).names()
    assert got == {r: r[0].upper() + r[1:] for r in ROLES if r != "upperChest"} | {
        "leftLowerArm": "LeftLowerArm"
    }
    assert set(REQUIRED) | set(OPTIONAL) == set(ROLES) and not set(REQUIRED) & set(OPTIONAL)


def test_roles_by_hand_override_and_fill_the_rest() -> None:
    """A rig whose head and hands have names nobody would guess: named by hand, the rest is
    found around them."""
    table = dict(CONVENTIONS["unreal"], head="kopf", Hand="mano_{s}")
    skeleton, expected = convention_skeleton(table)
    with pytest.raises(ValidationError) as caught:
        find_bone_map(skeleton)
    message = str(caught.value)
    assert message.startswith("bone map: no joint for head (a joint named Head); leftHand")
    assert "rightHand" in message and "`bone_map`" in message and "leftLowerArm" not in message
    got = find_bone_map(skeleton, {"head": "kopf", "leftHand": "mano_l", "rightHand": 13})
    assert skeleton.names[13] == "mano_r"
    assert got.names() == {r: expected[r] for r in ROLES if r in expected}


def test_a_role_given_by_hand_wins() -> None:
    skeleton, _ = convention_skeleton(CONVENTIONS["mixamo"])
    got = find_bone_map(skeleton, {"chest": "mixamorig:Spine2"})
    assert got.names()["chest"] == "mixamorig:Spine2"


def test_bad_roles_are_refused() -> None:
    skeleton = humanoid_skeleton()
    with pytest.raises(ValidationError, match=r"^roles: unknown role 'hand'; expected one of hips"):
        find_bone_map(skeleton, {"hand": "LeftHand"})
    with pytest.raises(ValidationError, match=r"^roles: head names 'Kopf', not a joint"):
        find_bone_map(skeleton, {"head": "Kopf"})
    with pytest.raises(ValidationError, match=r"^skeleton: expected a Skeleton"):
        find_bone_map("skeleton")  # type: ignore[arg-type]


def test_a_quadruped_is_refused_with_every_missing_role() -> None:
    """The Fox has no hands, feet or head by any human name: the error lists each."""
    skeleton = gltf.read(DATA / "gltf" / "Fox" / "Fox.glb").skeleton
    with pytest.raises(ValidationError) as caught:
        find_bone_map(skeleton)
    message = str(caught.value)
    for role in ("leftHand", "rightHand", "leftFoot", "rightFoot"):
        assert role in message
    assert "\n" not in message
