"""Aim (look-at): the forward axis points at the target, weights share it, limits hold."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.ik.aim import aim
from armatura.ik.limits import JointLimit, Limits, violation
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton, local_to_model

SKELETON = Skeleton.from_offsets(
    ["hips", "spine", "neck", "head"],
    [-1, 0, 1, 2],
    [[0, 1, 0], [0, 0.3, 0], [0, 0.3, 0], [0, 0.1, 0]],
)
JOINTS = ("spine", "neck", "head")


def _solved(pose: Pose, rotations: np.ndarray) -> np.ndarray:
    batch = rotations.shape[:-2]
    rot = np.broadcast_to(pose.rotation, (*batch, 4, 4)).copy()
    rot[..., 1:4, :] = rotations
    trans = np.broadcast_to(pose.translation, (*batch, 4, 3))
    return local_to_model(SKELETON, Pose.from_arrays(trans, rot))


def _targets(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 3)) * 2 + [0, 1.7, 0]


@pytest.mark.parametrize("up", [(0.0, 1.0, 0.0), None])
def test_forward_points_at_target(up: tuple[float, float, float] | None) -> None:
    rot = Rotation.random(40 * 4, random_state=1).as_quat().reshape(40, 4, 4) * [1, 1, 1, 1]
    pose = Pose.from_arrays(np.broadcast_to(SKELETON.rest.translation, (40, 4, 3)), rot)
    target = _targets(40, 1)
    res = aim(SKELETON, pose, JOINTS, target, up=up)
    assert res.reached.all() and res.error.max() < 1e-9
    model = _solved(pose, res.rotations_local)
    head, eye = model[:, 3, :3, :3], model[:, 3, :3, 3]
    forward = head @ [0, 0, 1]
    want = (target - eye) / np.linalg.norm(target - eye, axis=1, keepdims=True)
    np.testing.assert_allclose(forward, want, atol=1e-9)
    np.testing.assert_allclose(res.positions[:, :3], model[:, 1:4, :3, 3], atol=1e-9)
    if up is not None:  # no roll: the head's up axis lies in the plane of the aim and +Y
        side = np.cross(forward, [0, 1, 0])
        np.testing.assert_allclose(np.einsum("ij,ij->i", side, head @ [0, 1, 0]), 0, atol=1e-9)
        assert np.all((head @ [0, 1, 0])[:, 1] >= -1e-9)


def test_weights_distribute_the_rotation() -> None:
    target = np.array([2.0, 1.7, 0.5])  # mostly a turn about +Y (the chain is along +Y)
    one = aim(SKELETON, SKELETON.rest, ["head"], target, up=None)
    res = aim(SKELETON, SKELETON.rest, JOINTS, target, weights=[0.5, 0.3, 0.2], up=None)
    assert res.reached.all()
    angles = quat.as_axis_angle(res.rotations_local)[1]
    total = quat.as_axis_angle(one.rotations_local[0])[1]
    # a pure turn about the chain's own axis does not move the eye: the shares are exact
    np.testing.assert_allclose(angles, total * np.array([0.5, 0.3, 0.2]), atol=1e-9)
    equal = aim(SKELETON, SKELETON.rest, JOINTS, target, up=None)
    np.testing.assert_allclose(quat.as_axis_angle(equal.rotations_local)[1], total / 3, atol=1e-9)


def test_weights_with_an_offset_eye_still_reach() -> None:
    target = _targets(30, 2)
    res = aim(SKELETON, SKELETON.rest, JOINTS, target, weights=[0.6, 0.3, 0.1])
    assert res.reached.all()


def test_limits_respected() -> None:
    cone = JointLimit("ball", axis=(0, 1, 0), min_angle=-0.3, max_angle=0.3, swing=(0.2, 0.2))
    limits = Limits.from_joints([cone] * 3)
    target = _targets(60, 3)
    res = aim(SKELETON, SKELETON.rest, JOINTS, target, limits=limits)
    rest = SKELETON.rest.rotation[1:4]
    assert violation(res.rotations_local, limits, rest=rest).max() <= 1e-9
    easy = np.array([[0.05, 1.7, 3.0]])  # a small turn ahead: within the limits
    assert aim(SKELETON, SKELETON.rest, JOINTS, easy, limits=limits).reached.all()
    assert not res.reached.all()  # most random targets are out of range
    full = Limits.from_joints([None, cone, cone, cone])
    again = aim(SKELETON, SKELETON.rest, JOINTS, target, limits=full)
    np.testing.assert_allclose(again.rotations_local, res.rotations_local)


def test_batch_and_target_at_the_eye() -> None:
    target = _targets(12, 4).reshape(3, 4, 3)
    res = aim(SKELETON, SKELETON.rest, JOINTS, target)
    assert res.rotations_local.shape == (3, 4, 3, 4) and res.positions.shape == (3, 4, 4, 3)
    eye = aim(SKELETON, SKELETON.rest, JOINTS, [0.0, 1.7, 0.0])
    assert np.all(np.isfinite(eye.rotations_local)) and eye.reached


def test_bad_input() -> None:
    rest = SKELETON.rest
    with pytest.raises(ValidationError, match="target"):
        aim(SKELETON, rest, JOINTS, [np.nan, 0, 0])
    with pytest.raises(ValidationError, match="weights"):
        aim(SKELETON, rest, JOINTS, [0, 0, 1], weights=[0.5, 0.6, 0.1])
    with pytest.raises(ValidationError, match="ancestor"):
        aim(SKELETON, rest, ("head", "neck"), [0, 0, 1])
    with pytest.raises(ValidationError, match="up"):
        aim(SKELETON, rest, JOINTS, [0, 0, 1], up=(0, 0, 2))
    with pytest.raises(ValidationError, match="forward"):
        aim(SKELETON, rest, JOINTS, [0, 0, 1], forward=(0, 0, 0))
    with pytest.raises(ValidationError, match="limits"):
        aim(SKELETON, rest, JOINTS, [0, 0, 1], limits=Limits.from_joints([None]))
