"""positions_to_rotations: round trips through scipy FK, twist kept, hemisphere continuity."""

from __future__ import annotations

import numpy as np
import pytest
from ik_helpers import naive_fk, random_chain, random_pose

from armatura.errors import ValidationError
from armatura.ik.reconstruct import positions_to_rotations
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton


def test_positions_to_rotations_round_trip() -> None:
    rng = np.random.default_rng(10)
    sk = random_chain(7, rng)
    solved = random_pose(sk, 300, rng)
    positions = naive_fk(sk, solved.rotation[:, :6])
    start = random_pose(sk, 300, rng)
    rot = positions_to_rotations(sk, start, range(7), positions)
    assert rot.shape == (300, 6, 4)
    np.testing.assert_allclose(naive_fk(sk, rot), positions, atol=1e-9)


def test_positions_to_rotations_identity_on_own_positions() -> None:
    rng = np.random.default_rng(11)
    sk = random_chain(5, rng)
    pose = random_pose(sk, 50, rng)
    rot = positions_to_rotations(sk, pose, range(5), naive_fk(sk, pose.rotation[:, :4]))
    np.testing.assert_allclose(quat.angle_between(rot, pose.rotation[:, :4]), 0.0, atol=1e-7)


def test_positions_to_rotations_keeps_twist() -> None:
    """A swing-only change: the twist about each bone of the pose's rotation survives."""
    sk = Skeleton.from_offsets(list("abc"), [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]])
    twist = quat.from_axis_angle([0.0, 1.0, 0.0], 0.7)
    pose = Pose.from_arrays(sk.rest.translation, np.stack([twist, twist, quat.identity()]))
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 1.0]])
    rot = positions_to_rotations(sk, pose, [0, 1, 2], positions)
    np.testing.assert_allclose(naive_fk(sk, rot[None])[0], positions, atol=1e-12)
    for k in range(2):
        _, t = quat.swing_twist(rot[k], [0.0, 1.0, 0.0])
        assert quat.angle_between(t, twist) < 1e-9


def test_positions_to_rotations_previous_hemisphere() -> None:
    """With ``previous`` the result takes its sign: no q / -q flips between frames."""
    rng = np.random.default_rng(12)
    sk = random_chain(4, rng)
    pose = random_pose(sk, 20, rng)
    positions = naive_fk(sk, pose.rotation[:, :3])
    previous = -pose.rotation[:, :3]
    rot = positions_to_rotations(sk, pose, range(4), positions, previous=previous)
    assert np.all(quat.dot(rot, previous) > 0)
    np.testing.assert_allclose(naive_fk(sk, rot), positions, atol=1e-9)


def test_positions_to_rotations_smooth_path_no_flips() -> None:
    """A chain following a circle, 500 frames with ``previous``: every joint's frame-to-frame
    change stays below 10x the path's angular step, and consecutive quaternions agree in sign."""
    sk = Skeleton.from_offsets(
        list("abcd"), [-1, 0, 1, 2], [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]]
    )
    a = np.linspace(0, 2 * np.pi, 500, endpoint=False)
    # joint 1 walks round a circle below the root: the bone passes through "straight down"
    tip = np.stack([np.cos(a), -0.2 * np.ones_like(a), np.sin(a)], axis=-1)
    tip /= np.linalg.norm(tip, axis=-1, keepdims=True)
    positions = np.stack([np.zeros_like(tip), tip, 2 * tip, 3 * tip], axis=1)
    rot = np.empty((500, 3, 4))
    prev = None
    for k in range(500):
        rot[k] = positions_to_rotations(sk, sk.rest, range(4), positions[k], previous=prev)
        prev = rot[k]
    change = quat.angle_between(rot[1:], rot[:-1])
    assert change.max() < 10 * (2 * np.pi / 500)
    assert np.all(quat.dot(rot[1:], rot[:-1]) > 0)


def test_positions_to_rotations_bad_input() -> None:
    sk = Skeleton.from_offsets(list("abc"), [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 1, 0]])
    with pytest.raises(ValidationError, match="positions"):
        positions_to_rotations(sk, sk.rest, [0, 1, 2], np.zeros((2, 3)))
    with pytest.raises(ValidationError, match="positions"):
        positions_to_rotations(sk, sk.rest, [0, 1, 2], np.full((3, 3), np.nan))
    with pytest.raises(ValidationError, match="previous"):
        positions_to_rotations(sk, sk.rest, [0, 1, 2], np.zeros((3, 3)), previous=np.zeros((3, 4)))
