"""Named degenerate cases and broken inputs of armatura.capture; the round-trip law as a
property (hypothesis): any pose, any re-axed, rescaled target."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.capture import (
    RetargetMap,
    contact_intervals,
    find_contacts,
    gait_features,
    neutral_body,
    normalized_mse,
    retarget,
    retarget_map,
    round_trip_error,
    transfer,
)
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.motion import humanoid_skeleton
from armatura.skeleton import Pose, Skeleton, local_to_model, model_to_local
from armatura.skeleton.bone_map import find_bone_map


def _positions(skeleton: Skeleton, pose: Pose) -> np.ndarray:
    return local_to_model(skeleton, pose)[..., :3, 3]


def test_retarget_single_pose() -> None:
    """A pose with no batch axes retargets like a batch of one."""
    s, t = humanoid_skeleton(), neutral_body()
    mapping = retarget_map(find_bone_map(s), find_bone_map(t))
    one = retarget(mapping, s.rest)
    batch = retarget(mapping, s.rest.broadcast_to((1,)))
    assert one.shape == ()
    np.testing.assert_allclose(one.rotation, batch.rotation[0], atol=1e-12)


def test_transfer_single_frame_has_no_contacts() -> None:
    s = humanoid_skeleton()
    bones = find_bone_map(s)
    moved = transfer(retarget_map(bones, bones), s.rest.broadcast_to((1,)), [0.0])
    assert moved.contacts == {}


def test_find_contacts_never_low() -> None:
    times = np.arange(10) / 10.0
    p = np.zeros((10, 1, 3))
    p[:, 0, 1] = np.linspace(0.0, 1.0, 10)  # rising: low only at the start, too briefly
    assert not find_contacts(p, times).any()
    assert contact_intervals(np.zeros(4, dtype=bool)).shape == (0, 2)


def test_contact_intervals_needs_one_axis() -> None:
    with pytest.raises(ValidationError, match="mask: expected a 1-D"):
        contact_intervals(np.zeros((2, 2), dtype=bool))


def test_bad_inputs() -> None:
    s = humanoid_skeleton()
    bones = find_bone_map(s)
    mapping = retarget_map(bones, bones)
    with pytest.raises(ValidationError, match="times: expected shape"):
        transfer(mapping, s.rest.broadcast_to((3,)), [0.0, 1.0])
    with pytest.raises(ValidationError, match="joints: expected 'roles' or 'all'"):
        round_trip_error(mapping, s.rest.broadcast_to((2,)), joints="some")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="b: expected shape"):
        normalized_mse(np.zeros((2, 3)), np.zeros((3, 3)), 1.0)
    with pytest.raises(ValidationError, match="height"):
        normalized_mse(np.zeros((2, 3)), np.zeros((2, 3)), 0.0)
    with pytest.raises(ValidationError, match="height"):
        neutral_body(-1.0)
    with pytest.raises(ValidationError, match="positions: expected shape"):
        gait_features(bones, np.zeros((5, 3, 3)), np.arange(5.0))
    with pytest.raises(ValidationError, match="alignment: expected shape"):
        RetargetMap(bones, bones, ("hips",), np.zeros((2, 4)), quat.identity(), 1.0)
    with pytest.raises(ValidationError, match="scale: expected a positive"):
        RetargetMap(bones, bones, ("hips",), np.zeros((1, 4)), quat.identity(), 0.0)
    with pytest.raises(ValidationError, match="speed"):
        find_contacts(np.zeros((3, 1, 3)), [0.0, 1.0, 2.0], speed=0.0)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    size=st.floats(0.5, 2.5),
    angle=st.floats(-np.pi, np.pi),
)
def test_round_trip_law(seed: int, size: float, angle: float) -> None:
    """Source -> target -> source returns every joint of the humanoid (all of them roles)
    exactly, whatever the pose and whatever the target's size, facing and local axes."""
    rng = np.random.default_rng(seed)
    s = humanoid_skeleton()
    t = humanoid_skeleton(1.75 * size)
    model = local_to_model(t)
    turn = quat.as_matrix(quat.from_rotvec(rng.normal(size=(len(t), 3))))
    model[:, :3, :3] = model[:, :3, :3] @ turn
    face = np.eye(4)
    face[:3, :3] = quat.as_matrix(quat.from_axis_angle([0.0, 1.0, 0.0], angle))
    t = Skeleton(t.names, t.parents, model_to_local(t, face @ model))  # turned, re-axed
    rest = s.rest.broadcast_to((3,))
    rotation = quat.multiply(
        rest.rotation, quat.from_rotvec(rng.normal(scale=0.5, size=(3, len(s), 3)))
    )
    translation = rest.translation.copy()
    translation[:, 0] += rng.normal(scale=0.5, size=(3, 3))
    pose = Pose(translation, rotation, rest.scale.copy())
    mapping = retarget_map(find_bone_map(s), find_bone_map(t))
    assert mapping.scale == pytest.approx(size)
    back = retarget(mapping.inverse(), retarget(mapping, pose))
    np.testing.assert_allclose(_positions(s, back), _positions(s, pose), atol=1e-9)


def test_plant_without_toes() -> None:
    """A figure with no toe joints plants its ankles alone."""
    s = humanoid_skeleton()
    keep = [j for j, n in enumerate(s.names) if "Toes" not in n]
    new = {old: k for k, old in enumerate(keep)}
    bare = Skeleton(
        tuple(s.names[j] for j in keep),
        np.array([new.get(int(s.parents[j]), -1) for j in keep]),
        Pose(s.rest.translation[keep], s.rest.rotation[keep], s.rest.scale[keep]),
    )
    bones = find_bone_map(bare)
    assert "leftToes" not in bones.roles
    times = np.arange(20) / 20.0
    pose = bare.rest.broadcast_to((20,))
    moved = transfer(retarget_map(find_bone_map(s), bones), s.rest.broadcast_to((20,)), times)
    assert moved.pose.shape == pose.shape == (20,)
    assert set(moved.contacts) == {"leftFoot", "rightFoot"}
