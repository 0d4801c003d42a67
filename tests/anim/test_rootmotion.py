"""Root motion: extract / remove / apply round trips on a synthetic walk and the CMU walk."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.anim.clip import Channel, Clip
from armatura.anim.rootmotion import (
    RootMotion,
    apply_root_motion,
    extract_root_motion,
    remove_root_motion,
)
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.math import quat
from armatura.skeleton.fk import model_positions
from armatura.skeleton.skeleton import Skeleton
from assets import TEST_DATA

CMU = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
UP = np.array([0.0, 1.0, 0.0])


def _walk() -> tuple[Clip, Skeleton]:
    """Root walks forward while turning 3 full turns (yaw crosses +-pi many times), bobbing."""
    skeleton = Skeleton.from_offsets(
        ["hips", "leg", "foot"], [-1, 0, 1], [[0.0, 1.0, 0.0], [0.1, -0.5, 0.0], [0.0, -0.5, 0.1]]
    )
    t = np.linspace(0.0, 6.0, 181)
    yaw = np.pi * t  # three turns
    pos = np.stack([np.sin(yaw) * 2.0, 1.0 + 0.05 * np.sin(8 * t), 2.0 - np.cos(yaw) * 2.0], -1)
    tilt = quat.from_axis_angle([1.0, 0.0, 0.0], 0.1 * np.sin(8 * t))
    rot = quat.multiply(quat.from_axis_angle(UP, yaw), tilt)
    leg = quat.from_axis_angle([1.0, 0.0, 0.0], 0.5 * np.sin(4 * t))
    clip = Clip(
        "walk",
        (
            Channel("hips", "translation", Track(t, pos)),
            Channel("hips", "rotation", Track(t, rot)),
            Channel("leg", "rotation", Track(t, leg)),
        ),
    )
    return clip, skeleton


def _world(clip: Clip, skeleton: Skeleton, times: np.ndarray) -> np.ndarray:
    return model_positions(skeleton, sample(clip, skeleton, times))


def test_synthetic_yaw_unwrapped_and_round_trip() -> None:
    clip, skeleton = _walk()
    motion = extract_root_motion(clip, skeleton)
    assert np.allclose(motion.yaw, np.pi * motion.times, atol=1e-9)
    assert np.all(np.abs(np.diff(motion.yaw)) < 0.5)
    assert np.all(motion.translation[:, 1] == 0.0)
    in_place = remove_root_motion(clip, skeleton)
    root = sample(in_place, skeleton, motion.times).translation[:, 0]
    assert np.max(np.hypot(root[:, 0], root[:, 2])) < 1e-9
    assert np.allclose(root[:, 1], 1.0 + 0.05 * np.sin(8 * motion.times))  # height kept
    back = apply_root_motion(in_place, skeleton, motion)
    t = motion.times
    assert np.max(np.abs(_world(back, skeleton, t) - _world(clip, skeleton, t))) < 1e-9


def test_follow_circle_path() -> None:
    clip, skeleton = _walk()
    in_place = remove_root_motion(clip, skeleton)
    t = np.linspace(0.0, 6.0, 181)
    angle = t / 6.0 * 2 * np.pi
    path = np.stack([3 * np.cos(angle), 3 * np.sin(angle)], -1)
    motion = RootMotion.from_path(t, path)
    moved = apply_root_motion(in_place, skeleton, motion)
    root = sample(moved, skeleton, t).translation[:, 0]
    assert np.allclose(np.hypot(root[:, 0], root[:, 2]), 3.0, atol=1e-9)
    again = extract_root_motion(moved, skeleton)
    assert np.allclose(again.yaw, motion.yaw, atol=1e-9)


def test_bad_motion_shapes() -> None:
    with pytest.raises(ValueError, match="translation"):
        RootMotion(np.zeros(3), np.zeros((4, 3)), np.zeros(3))


@pytest.mark.skipif(not CMU.exists(), reason="CMU walk not available")
def test_cmu_walk_round_trip() -> None:
    from armatura.io.bvh import read

    bvh = read(CMU, scale=0.056444)
    clip, skeleton = bvh.clip, bvh.skeleton
    motion = extract_root_motion(clip, skeleton)
    assert np.all(np.abs(np.diff(motion.yaw)) < 0.5)
    in_place = remove_root_motion(clip, skeleton, motion=motion)
    root = sample(in_place, skeleton, motion.times).translation[:, 0]
    assert np.max(np.hypot(root[:, 0], root[:, 2])) < 1e-9
    back = apply_root_motion(in_place, skeleton, motion)
    t = motion.times
    assert np.max(np.abs(_world(back, skeleton, t) - _world(clip, skeleton, t))) < 1e-9
