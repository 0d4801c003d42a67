"""Calibration: measurements of real skeletons, Drillis-Contini ratios, avatar scaling and the
T/A-pose calibration.

References: segment lengths as norms of the BVH OFFSETs (the arm and leg chains are direct
parent-child links, so each length is one offset), the Drillis & Contini (1966) fractions of
height typed in from Winter (2009) fig. 4.1, and T/A-pose wrist positions computed by hand from
the humanoid's joint offsets.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.app.units import CMU_TO_METERS
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.motion.humanoid import humanoid_skeleton
from armatura.skeleton import Skeleton
from armatura.vr.calibrate import (
    Body,
    calibrate_from_height,
    calibrate_from_pose,
    measure,
    scale_avatar,
)
from armatura.vr.rig import rig_from_skeleton
from assets import TEST_DATA

DATA = TEST_DATA / "bvh"


@pytest.fixture(scope="module")
def walk() -> Skeleton:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bvh.read(DATA / "cmu_131_01_start_walk_stop.bvh", scale=CMU_TO_METERS).skeleton


def _offset(s: Skeleton, name: str) -> float:
    return float(np.linalg.norm(s.rest.translation[s.index(name)]))


def test_measure_cmu_walk(walk: Skeleton) -> None:
    body = measure(walk, rig_from_skeleton(walk))

    def pair(left: str, right: str) -> float:
        return 0.5 * (_offset(walk, left) + _offset(walk, right))

    assert body.upper_arm == pytest.approx(pair("LeftElbow", "RightElbow"), abs=1e-9)
    assert body.forearm == pytest.approx(pair("LeftWrist", "RightWrist"), abs=1e-9)
    assert body.thigh == pytest.approx(pair("LeftKnee", "RightKnee"), abs=1e-9)
    assert body.shin == pytest.approx(pair("LeftAnkle", "RightAnkle"), abs=1e-9)
    # real lengths in meters: the CMU file's offsets (inches / 0.45) times its scale
    assert body.upper_arm == pytest.approx(0.5 * (4.25 + 4.46) * CMU_TO_METERS, abs=2e-3)
    # shoulder width: the upper-arm joints both hang from Chest2 through the collars
    t = walk.rest.translation
    left = t[walk.index("LeftCollar")] + t[walk.index("LeftShoulder")]
    right = t[walk.index("RightCollar")] + t[walk.index("RightShoulder")]
    assert body.shoulder_width == pytest.approx(float(np.linalg.norm(left - right)), abs=1e-9)


def test_calibrate_from_height_drillis_contini() -> None:
    h = 1.75
    body = calibrate_from_height(h)
    expected = {
        "eye_height": 0.936, "shoulder_width": 0.259, "hip_width": 0.191, "upper_arm": 0.186,
        "forearm": 0.146, "hand": 0.108, "thigh": 0.245, "shin": 0.246, "ankle_height": 0.039,
        "torso": 0.818 - 0.530, "neck": 0.870 - 0.818,
    }  # fmt: skip
    for name, ratio in expected.items():
        assert getattr(body, name) == pytest.approx(ratio * h, rel=1e-12), name
    assert body.height == h
    assert body.shoulder_height == pytest.approx(0.818 * h)


def test_calibrate_from_height_arm_span() -> None:
    body = calibrate_from_height(1.75, arm_span=1.80)
    plain = calibrate_from_height(1.75)
    assert body.arm_span == pytest.approx(1.80)
    assert body.thigh == plain.thigh
    assert body.upper_arm / body.forearm == pytest.approx(0.186 / 0.146)


def test_scale_avatar_identity(walk: Skeleton) -> None:
    for skeleton in (walk, humanoid_skeleton()):
        rig = rig_from_skeleton(skeleton)
        out = scale_avatar(skeleton, rig, measure(skeleton, rig))
        np.testing.assert_array_equal(out.rest.translation, skeleton.rest.translation)


@settings(max_examples=15, deadline=None)
@given(st.floats(1.2, 2.1), st.floats(0.9, 1.1))
def test_scale_avatar_reaches_body(height: float, span: float) -> None:
    skeleton = humanoid_skeleton()
    rig = rig_from_skeleton(skeleton)
    body = calibrate_from_height(height, arm_span=span * 1.139 * height)
    got = measure(scale_avatar(skeleton, rig, body), rig)
    for name in ("shoulder_width", "hip_width", "torso", "neck", "upper_arm", "forearm",
                 "thigh", "shin", "ankle_height"):  # fmt: skip
        assert getattr(got, name) == pytest.approx(getattr(body, name), rel=1e-9), name


def test_scale_avatar_keeps_directions(walk: Skeleton) -> None:
    rig = rig_from_skeleton(walk)
    out = scale_avatar(walk, rig, calibrate_from_height(1.9))
    a, b = walk.rest.translation, out.rest.translation
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    assert np.all(cross <= 1e-9 * (1 + np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)))
    assert np.all(np.sum(a * b, axis=-1) >= 0)


def _humanoid_pose(height: float, down: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Headset at eye level and wrists with the arms ``down`` radians below horizontal, from
    the humanoid's offsets (1.75 m figure: upper arm joint at x 0.18, y 1.37; arm 0.53)."""
    s = height / 1.75
    shoulder = np.array([0.18, 1.37, 0.0]) * s
    arm = 0.53 * s
    left = shoulder + arm * np.array([math.cos(down), -math.sin(down), 0.0])
    right = left * [-1, 1, 1]
    head = np.array([0.0, 0.936 * height, 0.1])
    return head, left, right, 2 * (0.18 + 0.53) * s


def test_calibrate_from_t_pose() -> None:
    head, left, right, span = _humanoid_pose(1.80, 0.0)
    body = calibrate_from_pose(head, left, right, pose="t")
    assert body.height == pytest.approx(1.80, abs=0.01)
    assert body.wrist_span == pytest.approx(span, abs=0.01)


def test_calibrate_from_t_pose_offsets() -> None:
    head, left, right, span = _humanoid_pose(1.65, 0.0)
    grip = np.array([0.05, -0.02, 0.03])
    lift = np.array([0.0, 0.02, 0.0])
    body = calibrate_from_pose(head + lift, left + grip, right + grip * [-1, 1, 1],
                               head_offset=-lift, hand_offset=grip)  # fmt: skip
    assert body.height == pytest.approx(1.65, abs=0.01)
    assert body.wrist_span == pytest.approx(span, abs=0.01)


def test_calibrate_from_a_pose() -> None:
    # a Drillis-Contini figure (shoulders at 0.818 H, 0.259 H apart, arms 0.186 + 0.146 H)
    # in an A-pose 40 degrees down: wrists computed by hand
    h, down = 1.70, math.radians(40)
    shoulder = np.array([0.1295 * h, 0.818 * h, 0.0])
    left = shoulder + 0.332 * h * np.array([math.cos(down), -math.sin(down), 0.0])
    body = calibrate_from_pose([0, 0.936 * h, 0.1], left, left * [-1, 1, 1], pose="a")
    assert body.height == pytest.approx(h, abs=0.01)
    assert body.wrist_span == pytest.approx((0.259 + 2 * 0.332) * h, abs=0.01)
    # the humanoid's shoulders sit lower than Drillis-Contini's: a coarser estimate
    head, left, right, span = _humanoid_pose(1.80, math.radians(45))
    body = calibrate_from_pose(head, left, right, pose="a")
    assert body.wrist_span == pytest.approx(span, rel=0.1)


def test_calibrate_wrong_pose() -> None:
    head, left, right, _ = _humanoid_pose(1.80, math.radians(45))
    with pytest.raises(ValidationError, match="T-pose"):
        calibrate_from_pose(head, left, right, pose="t")
    with pytest.raises(ValidationError, match="pose"):
        calibrate_from_pose(head, left, right, pose="x")  # type: ignore[arg-type]


def test_calibrate_hands_together() -> None:
    head = np.array([0.0, 1.6, 0.0])
    with pytest.raises(ValidationError, match="apart"):
        calibrate_from_pose(head, [0.01, 1.4, 0.3], [-0.01, 1.4, 0.3])


def test_calibrate_bad_inputs() -> None:
    with pytest.raises(ValidationError, match="head"):
        calibrate_from_pose([0, np.nan, 0], [0.8, 1.4, 0], [-0.8, 1.4, 0])
    with pytest.raises(ValidationError, match="head"):
        calibrate_from_pose([0, -1.0, 0], [0.8, 1.4, 0], [-0.8, 1.4, 0])
    with pytest.raises(ValidationError, match="height"):
        calibrate_from_height(-1.0)
    with pytest.raises(ValidationError, match="arm_span"):
        calibrate_from_height(1.7, arm_span=0.0)
    with pytest.raises(ValidationError, match="thigh"):
        Body(1.7, 1.6, 0.4, 0.3, 0.5, 0.1, 0.3, 0.25, 0.18, -0.4, 0.4, 0.07)
    with pytest.raises(ValidationError, match="height"):
        Body(0.0, 1.6, 0.4, 0.3, 0.5, 0.1, 0.3, 0.25, 0.18, 0.4, 0.4, 0.07)


def test_measure_wrong_rig(walk: Skeleton) -> None:
    with pytest.raises(ValidationError, match="rig"):
        measure(walk, rig_from_skeleton(humanoid_skeleton()))
    with pytest.raises(ValidationError, match="body"):
        scale_avatar(walk, rig_from_skeleton(walk), 1.75)  # type: ignore[arg-type]
