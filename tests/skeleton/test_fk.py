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


def test_fk_bad_out() -> None:
    skeleton = Skeleton.from_offsets(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    pose = Pose(np.zeros((5, 2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (5, 2, 1)), np.ones((5, 2, 3)))
    cases = [
        ([[0.0]], "out: expected a numpy array, got list"),
        (np.empty((5, 2, 4)), r"expected a float64 array of shape \(5, 2, 4, 4\), got float64"),
        (np.empty((5, 2, 4, 4), np.float32), "got float32"),
        (np.empty((2, 5, 4, 4)).transpose(1, 0, 2, 3), "C-contiguous, writeable"),
        (np.broadcast_to(np.eye(4), (5, 2, 4, 4)), "C-contiguous, writeable"),
    ]
    for out, message in cases:
        with pytest.raises(ValidationError, match=message):
            local_to_model(skeleton, pose, out=out)  # type: ignore[arg-type]
    shared = np.zeros((5, 2, 4, 4))
    overlapping = Pose(
        shared[..., 0, :3], np.tile([0.0, 0.0, 0.0, 1.0], (5, 2, 1)), np.ones((5, 2, 3))
    )
    with pytest.raises(ValidationError, match="apart from the pose"):
        local_to_model(skeleton, overlapping, out=shared)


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


def naive_chain(
    parents: list[int],
    local: np.ndarray,
    offsets: np.ndarray,
    root_rotation: np.ndarray,
    root_position: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """One batch element, one joint at a time, rotations composed by scipy."""
    rot = np.zeros(local.shape)
    pos = np.zeros(offsets.shape)
    for idx in np.ndindex(*local.shape[:-2]):
        frames: list[tuple[Rotation, np.ndarray]] = []
        for k, p in enumerate(parents):
            if p < 0:
                base = Rotation.from_quat(root_rotation[idx][k])
                here = (
                    base.apply(offsets[idx][k]) if root_position is None else root_position[idx][k]
                )
            else:
                base, parent_pos = frames[p]
                here = parent_pos + base.apply(offsets[idx][k])
            frame = base * Rotation.from_quat(local[idx][k])
            frames.append((frame, here))
            rot[idx][k] = frame.as_quat()
            pos[idx][k] = here
    return rot, pos


def _same_rotations(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_allclose(np.abs(np.einsum("...i,...i->...", a, b)), 1.0, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    joints=st.integers(1, 9),
    shape=st.sampled_from([(1,), (4,), (2, 3)]),
    placed=st.booleans(),
)
def test_chain_to_model_matches_scipy_composition(
    seed: int, joints: int, shape: tuple[int, ...], placed: bool
) -> None:
    from armatura.skeleton.fk import chain_to_model

    rng = np.random.default_rng(seed)
    parents = random_skeleton(rng, joints).parents.tolist()
    parents[int(rng.integers(joints))] = -1  # sometimes a second root
    parents = [p if p < k else -1 for k, p in enumerate(parents)]
    n = int(np.prod(shape)) * joints
    local = Rotation.random(n, random_state=rng.integers(1 << 31)).as_quat()
    base = Rotation.random(n, random_state=rng.integers(1 << 31)).as_quat()
    local, base = local.reshape(*shape, joints, 4), base.reshape(*shape, joints, 4)
    offsets = rng.normal(size=(*shape, joints, 3))
    where = rng.normal(size=(*shape, joints, 3)) if placed else None
    rot, pos = chain_to_model(parents, local, offsets, root_rotation=base, root_position=where)
    want_rot, want_pos = naive_chain(parents, local, offsets, base, where)
    assert rot.shape == (*shape, joints, 4) and pos.shape == (*shape, joints, 3)
    _same_rotations(rot, want_rot)
    np.testing.assert_allclose(pos, want_pos, atol=1e-12)


def test_chain_to_model_defaults_and_broadcast() -> None:
    """Identity roots at the origin: a skeleton's rest FK; one root frame broadcasts."""
    from armatura.skeleton.fk import chain_to_model

    rng = np.random.default_rng(3)
    skel = random_skeleton(rng, 7)
    pose = random_pose(rng, (5,), 7, scale=False)
    pose = Pose(np.broadcast_to(skel.rest.translation, (5, 7, 3)), pose.rotation, pose.scale)
    rot, pos = chain_to_model(skel.parents, pose.rotation, pose.translation)
    model = local_to_model(skel, pose)
    np.testing.assert_allclose(pos, model[..., :3, 3], atol=1e-12)
    _same_rotations(rot, Rotation.from_matrix(model[..., :3, :3].reshape(-1, 3, 3)).as_quat()
                    .reshape(5, 7, 4))  # fmt: skip
    # a 90-degree turn about +Y of the base frame turns a +X chain to -Z (closed form)
    turn = np.array([[0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)]])
    straight = np.tile([1.0, 0.0, 0.0], (3, 1))
    _, p = chain_to_model([-1, 0, 1], np.tile([0.0, 0.0, 0.0, 1.0], (3, 1)), straight,
                          root_rotation=turn, root_position=[[0.0, 1.0, 0.0]])  # fmt: skip
    np.testing.assert_allclose(p, [[0, 1, 0], [0, 1, -1], [0, 1, -2]], atol=1e-15)


def test_chain_to_model_rejects_bad_input() -> None:
    from armatura.skeleton.fk import chain_to_model

    q = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    o = np.ones((3, 3))
    with pytest.raises(ValidationError, match="parents: expected -1 or an index below"):
        chain_to_model([-1, 1, 1], q, o)
    with pytest.raises(ValidationError, match=r"parents: expected 3 integer indices"):
        chain_to_model([-1, 0], q, o)
    with pytest.raises(ValidationError, match=r"parents: expected 3 integer indices"):
        chain_to_model([-1.0, 0.0, 1.0], q, o)
    with pytest.raises(ValidationError, match=r"offsets: expected shape \(\.\.\., K, 3\)"):
        chain_to_model([-1, 0, 1], q, np.ones((2, 3)))
    with pytest.raises(ValidationError, match=r"rotation_local: expected shape \(\.\.\., 4\)"):
        chain_to_model([-1, 0, 1], o, o)
    with pytest.raises(ValidationError, match="batch shapes do not broadcast"):
        chain_to_model([-1, 0, 1], q, o, root_position=np.zeros((2, 3)))
    with pytest.raises(ValidationError, match="root_rotation, root_position: expected 1 rows"):
        chain_to_model([-1], q[:1], o[:1], root_rotation=np.tile(q[0], (4, 1)))


def test_model_rotations_match_fk_and_scipy() -> None:
    from armatura.skeleton.fk import model_rotations

    rng = np.random.default_rng(11)
    skel = random_skeleton(rng, 8)
    pose = random_pose(rng, (2, 3), 8, scale=False)
    got = model_rotations(skel, pose.rotation)
    want = np.zeros_like(got)
    for idx in np.ndindex(2, 3):
        frames: list[Rotation] = []
        for j, p in enumerate(skel.parents):
            r = Rotation.from_quat(pose.rotation[idx][j])
            frames.append(r if p < 0 else frames[p] * r)
            want[idx][j] = frames[-1].as_quat()
    _same_rotations(got, want)
    with pytest.raises(ValidationError, match=r"rotation: expected shape \(\.\.\., 8, 4\)"):
        model_rotations(skel, pose.rotation[..., :7, :])


def test_joint_to_model_one_step() -> None:
    from armatura.skeleton.fk import joint_to_model

    turn = np.array([0.0, np.sin(np.pi / 4), 0.0, np.cos(np.pi / 4)])  # 90 degrees about +Y
    rot, pos = joint_to_model(turn, [1.0, 2.0, 3.0], np.tile(turn, (4, 1)), [1.0, 0.0, 0.0])
    assert rot.shape == (4, 4) and pos.shape == (4, 3)
    np.testing.assert_allclose(pos, np.tile([1.0, 2.0, 2.0], (4, 1)), atol=1e-15)
    _same_rotations(rot, np.tile([0.0, 1.0, 0.0, 0.0], (4, 1)))  # 180 degrees about +Y
    with pytest.raises(ValidationError, match="batch shapes do not broadcast"):
        joint_to_model(np.tile(turn, (2, 1)), np.zeros((3, 3)), turn, np.zeros(3))
    with pytest.raises(ValidationError, match=r"translation_local: expected shape"):
        joint_to_model(turn, np.zeros(3), turn, np.zeros(4))
