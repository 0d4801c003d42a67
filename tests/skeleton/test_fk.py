"""Forward kinematics against a naive per-frame reference built on scipy, and its inverse."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.skeleton import Pose, Skeleton, local_to_model, model_positions, model_to_local


def random_skeleton(rng: np.random.Generator, joints: int) -> Skeleton:
    parents = [-1]
    for j in range(1, joints):
        # depth-first by construction: attach to the previous joint or one of its ancestors
        chain = [j - 1]
        while parents[chain[-1]] >= 0:
            chain.append(parents[chain[-1]])
        parents.append(int(rng.choice(chain)))
    return Skeleton.from_offsets(
        [f"j{j}" for j in range(joints)], parents, rng.normal(size=(joints, 3))
    )


def random_pose(rng: np.random.Generator, shape: tuple[int, ...], joints: int, scale: bool) -> Pose:
    rot = Rotation.random(int(np.prod(shape)) * joints, random_state=rng.integers(1 << 31))
    s = rng.uniform(0.5, 2.0, (*shape, joints, 3)) if scale else np.ones((*shape, joints, 3))
    return Pose(rng.normal(size=(*shape, joints, 3)), rot.as_quat().reshape(*shape, joints, 4), s)


def naive_fk(skeleton: Skeleton, pose: Pose) -> np.ndarray:
    """One frame, one joint at a time, matrices from scipy."""
    out = np.zeros((*pose.shape, len(skeleton), 4, 4))
    for idx in np.ndindex(*pose.shape):
        for j in range(len(skeleton)):
            local = np.eye(4)
            local[:3, :3] = Rotation.from_quat(pose.rotation[idx][j]).as_matrix() @ np.diag(
                pose.scale[idx][j]
            )
            local[:3, 3] = pose.translation[idx][j]
            p = skeleton.parents[j]
            out[idx][j] = local if p < 0 else out[idx][p] @ local
    return out


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    joints=st.integers(1, 12),
    shape=st.sampled_from([(), (3,), (2, 3)]),
    scale=st.booleans(),
)
def test_fk_matches_naive_reference(
    seed: int, joints: int, shape: tuple[int, ...], scale: bool
) -> None:
    rng = np.random.default_rng(seed)
    skel = random_skeleton(rng, joints)
    pose = random_pose(rng, shape, joints, scale)
    got = local_to_model(skel, pose)
    assert got.shape == (*shape, joints, 4, 4)
    np.testing.assert_allclose(got, naive_fk(skel, pose), atol=1e-12, rtol=0)
    np.testing.assert_allclose(model_positions(skel, pose), got[..., :3, 3])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), joints=st.integers(1, 10), scale=st.booleans())
def test_model_to_local_inverts_fk(seed: int, joints: int, scale: bool) -> None:
    rng = np.random.default_rng(seed)
    skel = random_skeleton(rng, joints)
    pose = random_pose(rng, (4,), joints, scale)
    back = model_to_local(skel, local_to_model(skel, pose))
    np.testing.assert_allclose(back.translation, pose.translation, atol=1e-10)
    np.testing.assert_allclose(back.scale, pose.scale, atol=1e-10)
    # same rotation up to sign
    dots = np.abs(np.einsum("...i,...i->...", back.rotation, pose.rotation))
    np.testing.assert_allclose(dots, 1.0, atol=1e-10)


def test_fk_rest_default_and_known_positions() -> None:
    skel = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, 1], [[0, 1, 0], [0, 1, 0], [1, 0, 0]])
    np.testing.assert_allclose(model_positions(skel), [[0, 1, 0], [0, 2, 0], [1, 2, 0]])
    # rotate the middle joint 90 degrees about +Y: c's offset +X becomes -Z
    rot = np.array([[0, 0, 0, 1], [0, np.sin(np.pi / 4), 0, np.cos(np.pi / 4)], [0, 0, 0, 1]])
    pose = Pose.from_arrays(skel.rest.translation, rot)
    np.testing.assert_allclose(model_positions(skel, pose)[2], [0, 2, -1], atol=1e-15)


def test_fk_wrong_joint_count() -> None:
    skel = Skeleton.from_offsets(["a", "b"], [-1, 0], np.zeros((2, 3)))
    with pytest.raises(ValidationError, match="expected 2 joints"):
        local_to_model(skel, Pose.identity(3))
    with pytest.raises(ValidationError, match="expected a Pose"):
        local_to_model(skel, np.zeros((2, 3)))  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"expected shape \(\.\.\., 2, 4, 4\)"):
        model_to_local(skel, np.zeros((3, 4, 4)))


def test_pose_validation() -> None:
    with pytest.raises(ValidationError, match="share their leading shape"):
        Pose(np.zeros((2, 3)), np.zeros((3, 4)), np.ones((2, 3)))
    with pytest.raises(ValidationError, match="finite"):
        Pose(np.full((2, 3), np.nan), np.zeros((2, 4)), np.ones((2, 3)))
    with pytest.raises(ValidationError, match=r"rotation: expected shape \(\.\.\., 4\)"):
        Pose(np.zeros((2, 3)), np.zeros((2, 3)), np.ones((2, 3)))


def test_fk_across_frame_blocks() -> None:
    """More frames than one internal block: compare with a per-joint matmul chain."""
    from armatura.skeleton import fk

    rng = np.random.default_rng(7)
    skel = random_skeleton(rng, 9)
    pose = random_pose(rng, (fk.BLOCK + 37,), 9, scale=True)
    local = np.zeros((*pose.shape, 9, 4, 4))
    local[..., :3, :3] = (
        Rotation.from_quat(pose.rotation.reshape(-1, 4)).as_matrix().reshape(*pose.shape, 9, 3, 3)
        * pose.scale[..., None, :]
    )
    local[..., :3, 3] = pose.translation
    local[..., 3, 3] = 1.0
    want = np.empty_like(local)
    for j in range(9):
        p = skel.parents[j]
        want[:, j] = local[:, j] if p < 0 else want[:, p] @ local[:, j]
    np.testing.assert_allclose(local_to_model(skel, pose), want, atol=1e-12)
