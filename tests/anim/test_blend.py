"""Pose blending: blend, crossfade, additive layers and masks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.spatial.transform import Rotation

from armatura.anim.blend import (
    additive_delta,
    apply_additive,
    blend,
    crossfade,
    joint_mask,
    mask_blend,
)
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton
from strategies import unit_quats

J = 5


def random_pose(rng: np.random.Generator, shape: tuple[int, ...] = (), joints: int = J) -> Pose:
    r = rng.normal(size=(*shape, joints, 4))
    r /= np.linalg.norm(r, axis=-1, keepdims=True)
    return Pose(rng.normal(size=(*shape, joints, 3)), r, rng.uniform(0.5, 2.0, (*shape, joints, 3)))


def pose_from_quats(q: np.ndarray, rng: np.random.Generator) -> Pose:
    shape = q.shape[:-1]
    return Pose(rng.normal(size=(*shape, 3)), q, rng.uniform(0.5, 2.0, (*shape, 3)))


def assert_same_pose(a: Pose, b: Pose) -> None:
    np.testing.assert_array_equal(a.translation, b.translation)
    np.testing.assert_array_equal(a.rotation, b.rotation)
    np.testing.assert_array_equal(a.scale, b.scale)


def same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> None:
    d = np.minimum(np.abs(a - b).max(axis=-1), np.abs(a + b).max(axis=-1))
    assert np.all(d <= atol), d.max()


weight_rows = hnp.arrays(
    np.float64,
    st.integers(1, 4),
    elements=st.floats(0.0, 10.0, allow_nan=False, allow_subnormal=False),
).filter(lambda w: w.sum() > 1e-3)


@settings(max_examples=60, deadline=None)
@given(w=weight_rows, seed=st.integers(0, 2**32 - 1))
def test_weights_summing_to_one_give_unit_quaternions(w: np.ndarray, seed: int) -> None:
    rng = np.random.default_rng(seed)
    poses = [random_pose(rng, (2,)) for _ in range(w.size)]
    out = blend(poses, w / w.sum())
    np.testing.assert_allclose(np.linalg.norm(out.rotation, axis=-1), 1.0, atol=1e-12)
    assert out.shape == (2,)
    assert out.joint_count == J


@settings(max_examples=40, deadline=None)
@given(n=st.integers(1, 4), k=st.data(), seed=st.integers(0, 2**32 - 1))
def test_weight_one_returns_the_pose_exactly(n: int, k: st.DataObject, seed: int) -> None:
    rng = np.random.default_rng(seed)
    poses = [random_pose(rng) for _ in range(n)]
    i = k.draw(st.integers(0, n - 1))
    w = np.zeros(n)
    w[i] = 1.0
    assert_same_pose(blend(poses, w), poses[i])


def test_per_frame_weights_and_exact_rows() -> None:
    rng = np.random.default_rng(0)
    a, b = random_pose(rng), random_pose(rng)
    w = np.array([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])
    out = blend([a, b], w)
    assert out.shape == (3,)
    assert_same_pose(out[0], a)
    assert_same_pose(out[2], b)
    np.testing.assert_allclose(out[1].translation, 0.5 * (a.translation + b.translation))


@settings(max_examples=60, deadline=None)
@given(a=unit_quats(batch=(J,)), b=unit_quats(batch=(J,)), seed=st.integers(0, 2**32 - 1))
def test_two_equal_weights_is_the_slerp_midpoint(a: np.ndarray, b: np.ndarray, seed: int) -> None:
    rng = np.random.default_rng(seed)
    out = blend([pose_from_quats(a, rng), pose_from_quats(b, rng)], [0.5, 0.5])
    same_rotation(out.rotation, quat.slerp(a, b, 0.5), atol=1e-9)


def test_two_close_rotations_match_scipy_mean() -> None:
    rng = np.random.default_rng(1)
    a = Rotation.random(J, random_state=2).as_quat()
    b = (Rotation.from_rotvec(rng.normal(scale=0.2, size=(J, 3))) * Rotation.from_quat(a)).as_quat()
    b[::2] *= -1.0  # hemisphere must not matter
    out = blend([pose_from_quats(a, rng), pose_from_quats(b, rng)], [0.5, 0.5])
    for j in range(J):
        mean = Rotation.from_quat([a[j], b[j]]).mean().as_quat()
        same_rotation(out.rotation[j], mean, atol=1e-6)


def test_weights_are_normalized_with_a_warning() -> None:
    rng = np.random.default_rng(3)
    a, b = random_pose(rng), random_pose(rng)
    with pytest.warns(ArmaturaWarning):
        out = blend([a, b], [1.0, 3.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ref = blend([a, b], [0.25, 0.75])
    np.testing.assert_allclose(out.translation, ref.translation)


@pytest.mark.parametrize(
    "w", [[0.5, np.nan], [-0.1, 1.1], [0.0, 0.0], [1.0], [[0.5, 0.5, 0.0]], 0.5]
)
def test_bad_weights_are_rejected(w: object) -> None:
    rng = np.random.default_rng(4)
    with pytest.raises(ValidationError):
        blend([random_pose(rng), random_pose(rng)], w)


def test_joint_counts_must_match() -> None:
    rng = np.random.default_rng(5)
    with pytest.raises(ValidationError, match="joint count"):
        blend([random_pose(rng), random_pose(rng, joints=3)], [0.5, 0.5])
    with pytest.raises(ValidationError):
        blend([], [])


@pytest.mark.parametrize("curve", ["smoothstep", "linear", "cubic_in_out", "back_out"])
def test_crossfade_endpoints(curve: str) -> None:
    rng = np.random.default_rng(6)
    a, b = random_pose(rng), random_pose(rng)
    t = np.array([-1.0, 0.0, 0.25, 0.5, 1.0, 2.0])
    out = crossfade(a, b, t, duration=1.0, curve=curve)
    assert out.shape == (6,)
    for k in (0, 1):
        assert_same_pose(out[k], a)
    for k in (4, 5):
        assert_same_pose(out[k], b)
    np.testing.assert_allclose(np.linalg.norm(out.rotation, axis=-1), 1.0, atol=1e-12)


def test_crossfade_linear_midpoint_and_bad_args() -> None:
    rng = np.random.default_rng(7)
    a, b = random_pose(rng), random_pose(rng)
    mid = crossfade(a, b, 0.5, duration=1.0, curve="linear")
    np.testing.assert_allclose(mid.translation, 0.5 * (a.translation + b.translation))
    smooth = crossfade(a, b, 0.25, duration=1.0)
    w = 0.25**2 * (3 - 2 * 0.25)
    np.testing.assert_allclose(smooth.translation, (1 - w) * a.translation + w * b.translation)
    with pytest.raises(ValidationError):
        crossfade(a, b, 0.5, duration=0.0)
    with pytest.raises(ValidationError, match="curve"):
        crossfade(a, b, 0.5, duration=1.0, curve="wobble")


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_additive_with_reference_is_identity(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pose, ref = random_pose(rng, (3,)), random_pose(rng, (3,))
    delta = additive_delta(ref, ref)
    identity = Pose.identity(J, (3,))
    np.testing.assert_allclose(delta.translation, identity.translation, atol=0)
    np.testing.assert_allclose(delta.scale, identity.scale, atol=1e-15)
    same_rotation(delta.rotation, identity.rotation, atol=1e-12)
    # an identity delta leaves the base exactly
    assert_same_pose(apply_additive(pose, Pose.identity(J), 0.37), pose)
    # the full delta on its reference gives the pose back
    d = additive_delta(pose, ref)
    back = apply_additive(ref, d, 1.0)
    np.testing.assert_allclose(back.translation, pose.translation, atol=1e-12)
    np.testing.assert_allclose(back.scale, pose.scale, atol=1e-12)
    same_rotation(back.rotation, pose.rotation, atol=1e-12)
    # weight 0 is the base
    zero = apply_additive(pose, d, 0.0)
    np.testing.assert_allclose(zero.translation, pose.translation, atol=0)
    same_rotation(zero.rotation, pose.rotation, atol=1e-15)


def test_apply_additive_per_frame_weight() -> None:
    rng = np.random.default_rng(8)
    base, ref, pose = random_pose(rng), random_pose(rng), random_pose(rng)
    d = additive_delta(pose, ref)
    out = apply_additive(base, d, [0.0, 0.5, 1.0])
    assert out.shape == (3,)
    half = quat.multiply(base.rotation, quat.slerp(quat.identity(), d.rotation, 0.5))
    same_rotation(out.rotation[1], half, atol=1e-12)


def skeleton() -> Skeleton:
    names = ["Hips", "Spine", "Head", "LeftArm", "LeftHand", "LeftLeg", "RightLeg"]
    parents = np.array([-1, 0, 1, 1, 3, 0, 0])
    return Skeleton.from_offsets(names, parents, np.ones((7, 3)) * 0.1)


def test_joint_mask_subtrees() -> None:
    sk = skeleton()
    np.testing.assert_array_equal(joint_mask(sk, ["Spine"]), [0, 1, 1, 1, 1, 0, 0])
    np.testing.assert_array_equal(
        joint_mask(sk, ["Spine"], exclude=["LeftArm"]), [0, 1, 1, 0, 0, 0, 0]
    )
    np.testing.assert_array_equal(joint_mask(sk, [5, "RightLeg"]), [0, 0, 0, 0, 0, 1, 1])
    with pytest.raises(ValidationError):
        joint_mask(sk, ["Tail"])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), weight=st.floats(0.0, 1.0))
def test_masked_joints_are_untouched(seed: int, weight: float) -> None:
    rng = np.random.default_rng(seed)
    sk = skeleton()
    mask = joint_mask(sk, ["Spine"])
    base, layer = random_pose(rng, (2,), 7), random_pose(rng, (2,), 7)
    out = mask_blend(base, layer, mask, weight)
    off = mask == 0
    np.testing.assert_array_equal(out.translation[:, off], base.translation[:, off])
    np.testing.assert_array_equal(out.rotation[:, off], base.rotation[:, off])
    np.testing.assert_array_equal(out.scale[:, off], base.scale[:, off])
    np.testing.assert_allclose(np.linalg.norm(out.rotation, axis=-1), 1.0, atol=1e-12)
    full = mask_blend(base, layer, mask)
    np.testing.assert_array_equal(full.rotation[:, ~off], layer.rotation[:, ~off])


def test_mask_blend_checks() -> None:
    rng = np.random.default_rng(9)
    a, b = random_pose(rng), random_pose(rng)
    with pytest.raises(ValidationError):
        mask_blend(a, b, np.ones(J + 1))
    with pytest.raises(ValidationError):
        mask_blend(a, b, np.full(J, 1.5))
    out = mask_blend(a, b, np.full(J, 0.5), [0.0, 1.0])
    assert_same_pose(out[0], a)
    same_rotation(out[1].rotation, quat.slerp(a.rotation, b.rotation, 0.5))
