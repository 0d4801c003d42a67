"""Human presets: stated ranges, one-way elbow, name mapping, axes from the rest pose."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.ik.limits import JointLimit, Limits, project, violation
from armatura.ik.presets import HUMAN_LIMITS, SOURCES, humanoid_limits, preset_key
from armatura.io import bvh
from armatura.math import quat
from armatura.skeleton import Skeleton

WALK = Path(__file__).resolve().parents[2] / "src" / "armatura" / "data" / "walk.bvh"
FLEX = np.array([1.0, 0.0, 0.0])  # canonical flexion axis
SECOND = np.array([0.0, 0.0, -1.0])  # canonical second swing axis, axis x ref = Y x X
BONE = np.array([0.0, 1.0, 0.0])


def _allowed(limit: JointLimit, q: np.ndarray) -> np.ndarray:
    return violation(q[..., None, :], Limits.from_joints([limit]))[..., 0] <= 1e-12


def _about(axis: np.ndarray, degrees: np.ndarray) -> np.ndarray:
    return quat.from_axis_angle(axis, np.radians(degrees))


def test_every_joint_has_a_preset_and_a_source() -> None:
    sided = ["clavicle", "shoulder", "elbow", "forearm_twist", "wrist", "hip", "knee", "ankle"]
    needed = ["spine", "chest", "neck", "head"] + [f"{j}_{s}" for j in sided for s in "lr"]
    needed += ["toes_l", "toes_r", "finger_l", "finger_r"]
    for key in needed:
        assert key in HUMAN_LIMITS
        assert SOURCES[key]
    assert set(SOURCES) == set(HUMAN_LIMITS)


@pytest.mark.parametrize("side", ["l", "r"])
def test_elbow_bends_one_way_only(side: str) -> None:
    elbow = HUMAN_LIMITS[f"elbow_{side}"]
    assert elbow.kind == "hinge"
    angles = np.array([0.0, 30.0, 90.0, 150.0, -1.0, -30.0, 151.0, 170.0])
    ok = _allowed(elbow, _about(FLEX, angles))
    np.testing.assert_array_equal(ok, [True] * 4 + [False] * 4)
    # hyperextension comes back straight
    p = project(_about(FLEX, np.array([-30.0]))[:, None], Limits.from_joints([elbow]))
    np.testing.assert_allclose(quat.angle_between(p[:, 0], quat.identity()), 0.0, atol=1e-12)


@pytest.mark.parametrize("side", ["l", "r"])
def test_shoulder_elevation_range(side: str) -> None:
    shoulder = HUMAN_LIMITS[f"shoulder_{side}"]
    assert shoulder.kind == "ball"
    # elevation from the T-pose: -115 (down, across) .. +75 (overhead); left: adduction = -elev
    sign = -1.0 if side == "l" else 1.0
    elevation = np.array([-115.0, -60.0, 0.0, 40.0, 75.0, -120.0, 80.0])
    ok = _allowed(shoulder, _about(SECOND, sign * elevation))
    np.testing.assert_array_equal(ok, [True] * 5 + [False] * 2)
    p = project(_about(SECOND, sign * np.array([90.0]))[:, None], Limits.from_joints([shoulder]))
    np.testing.assert_allclose(
        quat.angle_between(p[:, 0], _about(SECOND, sign * np.array([75.0]))), 0.0, atol=1e-9
    )


@pytest.mark.parametrize("side", ["l", "r"])
def test_wrist_range(side: str) -> None:
    wrist = HUMAN_LIMITS[f"wrist_{side}"]
    ok = _allowed(wrist, _about(FLEX, np.array([-45.0, 0.0, 45.0, -46.0, 50.0])))
    np.testing.assert_array_equal(ok, [True, True, True, False, False])
    p = project(_about(FLEX, np.array([60.0]))[:, None], Limits.from_joints([wrist]))
    np.testing.assert_allclose(
        quat.angle_between(p[:, 0], _about(FLEX, np.array([45.0]))), 0.0, atol=1e-9
    )
    # condyloid: no twist
    assert not _allowed(wrist, _about(BONE, np.array([10.0])))[0]


def test_knee_is_a_one_way_hinge_and_mirrors_agree() -> None:
    for side in "lr":
        ok = _allowed(HUMAN_LIMITS[f"knee_{side}"], _about(FLEX, np.array([0.0, 135.0, -5.0])))
        np.testing.assert_array_equal(ok, [True, True, False])
    hip_l, hip_r = HUMAN_LIMITS["hip_l"], HUMAN_LIMITS["hip_r"]
    assert (hip_l.min_angle, hip_l.max_angle) == (-hip_r.max_angle, -hip_r.min_angle)


@pytest.mark.parametrize(
    ("name", "parent", "key"),
    [
        ("LeftArm", "LeftShoulder", "shoulder_l"),
        ("LeftForeArm", "LeftArm", "elbow_l"),
        ("LeftHand", "LeftForeArm", "wrist_l"),
        ("LeftUpLeg", "LHipJoint", "hip_l"),
        ("LeftLeg", "LeftUpLeg", "knee_l"),
        ("LeftFoot", "LeftLeg", "ankle_l"),
        ("LeftToeBase", "LeftFoot", "toes_l"),
        ("RightShoulder", "Spine1", "clavicle_r"),
        ("RightShoulder", "RightCollar", "shoulder_r"),
        ("mixamorig:LeftHandIndex1", "mixamorig:LeftHand", "finger_base_l"),
        ("mixamorig:RightHandIndex2", "mixamorig:RightHandIndex1", "finger_r"),
        ("upperarm_l", "clavicle_l", "shoulder_l"),
        ("lowerarm_twist_01_r", "lowerarm_r", "forearm_twist_r"),
        ("calf_r", "thigh_r", "knee_r"),
        ("spine_02", "spine_01", "chest"),
        ("Neck", "Spine2", "neck"),
        ("Head", "Neck", "head"),
        ("lhand", "LeftWrist", None),
        ("LHipJoint", "Hips", None),
        ("Hips", None, None),
        ("LeftHand_End", "LeftHand", None),
    ],
)
def test_preset_key_patterns(name: str, parent: str | None, key: str | None) -> None:
    assert preset_key(name, parent) == key


def test_humanoid_limits_on_walk_bvh() -> None:
    skeleton = bvh.read(WALK).skeleton
    limits = humanoid_limits(skeleton)
    names = {skeleton.names[j]: lim for j, lim in limits.items()}
    assert names["LeftElbow"].kind == "hinge" and names["LeftShoulder"].kind == "ball"
    model = skeleton.rest
    for name, lim in names.items():
        j = skeleton.index(name)
        kids = skeleton.children(j)
        if lim.kind != "hinge" and kids.size == 1:
            d = model.translation[kids[0]]
            np.testing.assert_allclose(lim.axis, d / np.linalg.norm(d), atol=1e-12)
    # the knee's hinge axis bends the shin backwards (-Z) from the rest pose
    knee = skeleton.index("LeftKnee")
    shin = skeleton.rest.translation[skeleton.children(knee)[0]]
    bent = quat.rotate(quat.from_axis_angle(names["LeftKnee"].axis, 0.5), shin)
    assert bent[2] < 0
    # the elbow flexes forward (+Z)
    elbow = skeleton.index("LeftElbow")
    forearm = skeleton.rest.translation[skeleton.children(elbow)[0]]
    assert quat.rotate(quat.from_axis_angle(names["LeftElbow"].axis, 0.5), forearm)[2] > 0


def test_humanoid_limits_canonical_and_overrides() -> None:
    skeleton = Skeleton.from_offsets(
        ["root", "arm_l", "elbow_l", "hand_l"],
        [-1, 0, 1, 2],
        [[0, 0, 0], [0.2, 0, 0], [0.3, 0, 0], [0.25, 0, 0]],
    )
    canonical = humanoid_limits(skeleton, axes_from_rest=False)
    assert canonical[1] == HUMAN_LIMITS["shoulder_l"] and canonical[2] == HUMAN_LIMITS["elbow_l"]
    oriented = humanoid_limits(skeleton, names={"root": "spine"})
    assert 0 in oriented
    np.testing.assert_allclose(oriented[1].axis, [1, 0, 0], atol=1e-12)  # along the bone
    np.testing.assert_allclose(oriented[2].axis, [0, -1, 0], atol=1e-12)  # X x Z
    with pytest.raises(ValidationError, match="unknown preset"):
        humanoid_limits(skeleton, names={"root": "tail"})


def test_rigify_names_get_their_presets_from_the_bone_map() -> None:
    """Rigify's metarig names its trunk ``spine`` (the hips), ``spine.001`` ... ``spine.006``
    (the head): no name pattern knows them; the humanoid bone map's roles give the presets,
    and the hips (called ``spine``) take none."""
    from armatura.ik.presets import HUMAN_LIMITS, humanoid_limits
    from armatura.skeleton import build

    trunk = ["spine", "spine.001", "spine.002", "spine.003", "spine.004", "spine.005", "spine.006"]
    names, parents = list(trunk), [None, *trunk[:-1]]
    for s in ("L", "R"):
        for chain, top in ((("shoulder", "upper_arm", "forearm", "hand"), "spine.003"),
                           (("thigh", "shin", "foot", "toe"), "spine")):  # fmt: skip
            up = top
            for part in chain:
                names.append(f"{part}.{s}")
                parents.append(up)
                up = f"{part}.{s}"
    skeleton, _ = build(names, parents)
    got = {
        skeleton.names[j]: lim for j, lim in humanoid_limits(skeleton, axes_from_rest=False).items()
    }
    want = {
        "spine.001": "spine", "spine.002": "chest", "spine.003": "chest", "spine.004": "neck",
        "spine.005": "neck", "spine.006": "head", "shoulder.L": "clavicle_l",
        "upper_arm.L": "shoulder_l", "forearm.L": "elbow_l", "hand.L": "wrist_l",
        "thigh.R": "hip_r", "shin.R": "knee_r", "foot.R": "ankle_r", "toe.R": "toes_r",
    }  # fmt: skip
    for name, key in want.items():
        assert got[name] == HUMAN_LIMITS[key], name
    assert "spine" not in got  # the hips
