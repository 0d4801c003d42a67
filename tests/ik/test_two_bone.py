"""Two-bone IK: reach, bone lengths, pole plane, soft IK, and the named degenerate cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.ik.limits import JointLimit, Limits, violation
from armatura.ik.two_bone import soft_distance, two_bone
from armatura.skeleton import Pose, Skeleton, model_positions

UPPER, LOWER = np.array([0.0, -0.5, 0.1]), np.array([0.0, -0.4, 0.0])
LA, LB = float(np.linalg.norm(UPPER)), float(np.linalg.norm(LOWER))
SKELETON = Skeleton.from_offsets(
    ["hips", "thigh", "shin", "foot"], [-1, 0, 1, 2], [[0, 1, 0], [0.1, 0, 0], UPPER, LOWER]
)
CHAIN = ("thigh", "shin", "foot")


def _random_pose(n: int, seed: int) -> Pose:
    rot = Rotation.random(n * 4, random_state=seed).as_quat().reshape(n, 4, 4)
    return Pose.from_arrays(np.broadcast_to(SKELETON.rest.translation, (n, 4, 3)), rot)


def _fk(pose: Pose, rotations: np.ndarray) -> np.ndarray:
    rot = np.broadcast_to(pose.rotation, (*rotations.shape[:-2], 4, 4)).copy()
    rot[..., 1:3, :] = rotations
    trans = np.broadcast_to(pose.translation, (*rotations.shape[:-2], 4, 3))
    return model_positions(SKELETON, Pose.from_arrays(trans, rot))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.05, 0.99), st.booleans())
def test_reachable_targets_reached_and_lengths_kept(seed: int, frac: float, use_pole: bool) -> None:
    pose = _random_pose(8, seed)
    rng = np.random.default_rng(seed)
    root = model_positions(SKELETON, pose)[:, 1]
    direction = rng.normal(size=(8, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    dist = abs(LA - LB) + frac * (2 * min(LA, LB))  # strictly inside the reachable shell
    target = root + dist * direction
    pole = root + rng.normal(size=(8, 3)) if use_pole else None
    res = two_bone(SKELETON, pose, CHAIN, target, pole=pole)
    assert res.reached.all()
    assert res.error.max() <= 1e-9
    pos = _fk(pose, res.rotations_local)
    np.testing.assert_allclose(pos[:, 1:4], res.positions, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(pos[:, 2] - pos[:, 1], axis=1), LA, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(pos[:, 3] - pos[:, 2], axis=1), LB, atol=1e-9)
    # the root stays put; other joints keep their local rotations
    np.testing.assert_allclose(pos[:, 1], root, atol=1e-12)


def test_pole_respected() -> None:
    pose = _random_pose(500, 1)
    rng = np.random.default_rng(1)
    root = model_positions(SKELETON, pose)[:, 1]
    target = root + rng.normal(size=(500, 3)) * 0.3
    pole = root + rng.normal(size=(500, 3))
    res = two_bone(SKELETON, pose, CHAIN, target, pole=pole)
    a, b = res.positions[:, 0], res.positions[:, 1]
    normal = np.cross(target - a, pole - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ij,ij->i", b - a, normal), 0.0, atol=1e-9)
    axis = (target - a) / np.linalg.norm(target - a, axis=1, keepdims=True)

    def side(x: np.ndarray) -> np.ndarray:
        return x - np.einsum("ij,ij->i", x, axis)[:, None] * axis

    bent = np.linalg.norm(side(b - a), axis=1) > 1e-6
    assert np.all(np.einsum("ij,ij->i", side(b - a), side(pole - a))[bent] > 0)


def test_default_keeps_the_current_bend_plane() -> None:
    pose = _random_pose(200, 2)
    pos = model_positions(SKELETON, pose)
    a, b, c = pos[:, 1], pos[:, 2], pos[:, 3]
    # a target on the current end effector's line: the solved plane is the current one
    target = a + 0.8 * (c - a)
    res = two_bone(SKELETON, pose, CHAIN, target)
    normal = np.cross(b - a, c - a)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ij,ij->i", res.positions[:, 1] - a, normal), 0, atol=1e-9)
    same_side = np.einsum("ij,ij->i", np.cross(res.positions[:, 1] - a, target - a), normal)
    bent = 0.8 * np.linalg.norm(c - a, axis=1) > abs(LA - LB) + 1e-3  # not folded flat
    assert np.all(same_side[bent] > 0)


def test_swivel_rotates_the_knee_about_the_target_axis() -> None:
    pose = _random_pose(50, 3)
    target = model_positions(SKELETON, pose)[:, 1] + [0.2, -0.5, 0.1]
    base = two_bone(SKELETON, pose, CHAIN, target)
    turned = two_bone(SKELETON, pose, CHAIN, target, swivel=np.pi / 2)
    assert turned.error.max() <= 1e-9
    a = base.positions[:, 0]
    u = (target - a) / np.linalg.norm(target - a, axis=1, keepdims=True)
    k0, k1 = base.positions[:, 1] - a, turned.positions[:, 1] - a
    np.testing.assert_allclose(Rotation.from_rotvec(u * np.pi / 2).apply(k0), k1, atol=1e-9)


def test_two_bone_unreachable_target() -> None:
    pose = _random_pose(100, 4)
    rng = np.random.default_rng(4)
    root = model_positions(SKELETON, pose)[:, 1]
    direction = rng.normal(size=(100, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    target = root + (LA + LB) * rng.uniform(1.01, 3.0, (100, 1)) * direction
    res = two_bone(SKELETON, pose, CHAIN, target)
    assert not res.reached.any()
    a, b, c = res.positions[:, 0], res.positions[:, 1], res.positions[:, 2]
    np.testing.assert_allclose(np.linalg.norm(c - a, axis=1), LA + LB, atol=1e-9)  # extended
    np.testing.assert_allclose((c - a) / (LA + LB), direction, atol=1e-9)  # at the target
    np.testing.assert_allclose(
        res.error, np.linalg.norm(target - root, axis=1) - LA - LB, atol=1e-9
    )
    np.testing.assert_allclose(np.linalg.norm(np.cross(b - a, c - a), axis=1), 0, atol=1e-9)


def test_soft_ik_is_continuous_through_full_reach() -> None:
    pose = _random_pose(1, 5)
    root = model_positions(SKELETON, pose)[0, 1]
    direction = np.array([0.6, -0.8, 0.0])
    reach = LA + LB
    dist = np.linspace(0.8 * reach, 1.2 * reach, 4001)
    target = root + dist[:, None] * direction
    pole = root + np.array([0.0, 0.0, 1.0])
    step = dist[1] - dist[0]
    for soft, bound in ((0.1, 5.0), (0.0, None)):
        res = two_bone(SKELETON, pose[0], CHAIN, target, pole=pole, soft=soft)
        knee = res.positions[:, 1]
        speed = np.linalg.norm(np.diff(knee, axis=0), axis=1) / step
        if bound is None:
            assert speed.max() > 5.0  # the hard solve pops as the knee locks
        else:
            assert speed.max() < bound
            assert np.all(np.linalg.norm(res.positions[:, 2] - root, axis=1) < reach)


def test_soft_distance_formula() -> None:
    d = np.array([0.0, 0.8, 0.9, 1.0, 2.0, 100.0])
    got = soft_distance(d, 1.0, 0.1)
    np.testing.assert_allclose(got[:3], d[:3])
    np.testing.assert_allclose(got[3:], 0.9 + 0.1 * (1 - np.exp(-(d[3:] - 0.9) / 0.1)))
    assert np.all(np.diff(got) >= 0) and got.max() <= 1.0 and got[3] < 1.0


def test_two_bone_target_on_pole_axis() -> None:
    pose = _random_pose(20, 6)
    root = model_positions(SKELETON, pose)[:, 1]
    target = root + np.array([0.0, -0.6, 0.0])
    pole = root + np.array([0.0, -1.5, 0.0])  # collinear with root and target
    res = two_bone(SKELETON, pose, CHAIN, target, pole=pole)
    assert np.all(np.isfinite(res.rotations_local)) and res.reached.all()
    plain = two_bone(SKELETON, pose, CHAIN, target)
    np.testing.assert_allclose(res.positions, plain.positions, atol=1e-12)  # current plane


def test_two_bone_zero_length_bone() -> None:
    skeleton = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 0, 0], [0, 1, 0]])
    with pytest.raises(ValidationError, match="zero-length"):
        two_bone(skeleton, skeleton.rest, ("a", "b", "c"), [0.5, 0.5, 0.0])


def test_two_bone_collinear_chain() -> None:
    skeleton = Skeleton.from_offsets(
        ["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, -1, 0], [0, -1, 0]]
    )
    target = np.array([[0.0, -1.5, 0.0], [0.5, -1.0, 0.2], [0.0, -2.0, 0.0]])
    res = two_bone(skeleton, skeleton.rest, ("a", "b", "c"), target)
    assert np.all(np.isfinite(res.positions)) and res.reached.all()
    with_pole = two_bone(skeleton, skeleton.rest, ("a", "b", "c"), target[:1], pole=[0, -1, 1])
    assert with_pole.positions[0, 1, 2] > 0 and with_pole.reached.all()


def test_two_bone_target_at_root() -> None:
    pose = _random_pose(5, 7)
    root = model_positions(SKELETON, pose)[:, 1]
    res = two_bone(SKELETON, pose, CHAIN, root)
    assert np.all(np.isfinite(res.rotations_local))
    np.testing.assert_allclose(res.error, abs(LA - LB), atol=1e-9)  # folded as far as it goes
    equal = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [1, 0, 0]])
    folded = two_bone(equal, equal.rest, ("a", "b", "c"), [0.0, 0.0, 0.0])
    assert folded.reached.all() and np.all(np.isfinite(folded.rotations_local))


def test_two_bone_nan_target() -> None:
    with pytest.raises(ValidationError, match="target"):
        two_bone(SKELETON, SKELETON.rest, CHAIN, [np.nan, 0, 0])
    with pytest.raises(ValidationError, match="pole"):
        two_bone(SKELETON, SKELETON.rest, CHAIN, [0, 0, 0], pole=[np.inf, 0, 0])


def test_bad_chains_and_arguments() -> None:
    with pytest.raises(ValidationError, match="chain"):
        two_bone(SKELETON, SKELETON.rest, ("thigh", "foot"), [0, 0, 0])
    with pytest.raises(ValidationError, match="descendant"):
        two_bone(SKELETON, SKELETON.rest, ("shin", "thigh", "foot"), [0, 0, 0])
    with pytest.raises(ValidationError, match="soft"):
        two_bone(SKELETON, SKELETON.rest, CHAIN, [0, 0, 0], soft=1.5)
    with pytest.raises(ValidationError, match="limits"):
        two_bone(SKELETON, SKELETON.rest, CHAIN, [0, 0, 0], limits=Limits.from_joints([None]))


def test_batch_of_ten_thousand_targets() -> None:
    rng = np.random.default_rng(8)
    target = rng.normal(size=(100, 100, 3)) * 0.4 + [0.1, 1.0, 0.0]
    res = two_bone(SKELETON, SKELETON.rest, CHAIN, target)
    assert res.rotations_local.shape == (100, 100, 2, 4)
    assert res.positions.shape == (100, 100, 3, 3)
    dist = np.linalg.norm(target - [0.1, 1.0, 0.0], axis=-1)
    inside = (dist < LA + LB - 1e-6) & (dist > abs(LA - LB) + 1e-6)
    assert res.reached[inside].all() and not res.reached[~inside].any()


def test_limits_projected() -> None:
    knee = JointLimit("hinge", axis=(1, 0, 0), min_angle=0.0, max_angle=np.radians(135))
    limits = Limits.from_joints([None, knee])
    pose = _random_pose(50, 9)
    target = model_positions(SKELETON, pose)[:, 1] + [0.0, -0.6, 0.3]
    res = two_bone(SKELETON, pose, CHAIN, target, limits=limits)
    rest = SKELETON.rest.rotation[[1, 2]]
    assert violation(res.rotations_local, limits, rest=rest).max() <= 1e-9
    np.testing.assert_allclose(_fk(pose, res.rotations_local)[:, 1:4], res.positions, atol=1e-9)
    full = Limits.from_joints([None, None, knee, None])
    again = two_bone(SKELETON, pose, CHAIN, target, limits=full)
    np.testing.assert_allclose(again.rotations_local, res.rotations_local)
