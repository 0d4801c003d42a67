"""Simulated tracking from motion capture, checked on the real CMU walk.

References: an independent forward kinematics written here with scipy's ``Rotation`` over the
sampled local rotations, the device offsets in closed form (``world @ [offset, 1]``), exact
frame shifts for latency, and measured statistics for noise and dropout.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.anim.sample import sample
from armatura.app.units import CMU_TO_METERS
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.motion.humanoid import humanoid_skeleton
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton
from armatura.vr.simulate import DeviceOffsets, find_joint, head_and_hands, trace_from_motion
from assets import TEST_DATA

DATA = TEST_DATA / "bvh"
WALK = DATA / "cmu_131_01_start_walk_stop.bvh"


@pytest.fixture(scope="module")
def walk() -> tuple[Skeleton, Pose, np.ndarray, np.ndarray]:
    data = bvh.read(WALK, scale=CMU_TO_METERS)
    times = np.arange(data.frame_count) * data.frame_time
    pose = sample(data.clip, data.skeleton, times)
    return data.skeleton, pose, local_to_model(data.skeleton, pose), times


def scipy_fk(skeleton: Skeleton, pose: Pose, frame: int) -> tuple[np.ndarray, list[Rotation]]:
    """World positions and rotations of one frame, joint by joint (no armatura math)."""
    positions = np.zeros((len(skeleton), 3))
    rotations: list[Rotation] = []
    for j, parent in enumerate(skeleton.parents):
        local = Rotation.from_quat(pose.rotation[frame, j])
        offset = pose.translation[frame, j]
        if parent < 0:
            rotations.append(local)
            positions[j] = offset
        else:
            rotations.append(rotations[parent] * local)
            positions[j] = positions[parent] + rotations[parent].apply(offset)
    return positions, rotations


def synthetic(
    count: int, fps: float = 90.0, seed: int = 0
) -> tuple[Skeleton, np.ndarray, np.ndarray]:
    """A long clip of a 4-joint body with random joint matrices (statistics need many frames)."""
    names = ("Hips", "Head", "LeftHand", "RightHand")
    skeleton = Skeleton(names, np.array([-1, 0, 0, 0], dtype=np.int32), Pose.identity(4))
    rng = np.random.default_rng(seed)
    world = np.tile(np.eye(4), (count, 4, 1, 1))
    world[..., :3, :3] = (
        Rotation.random(count * 4, random_state=seed).as_matrix().reshape(count, 4, 3, 3)
    )
    world[..., :3, 3] = rng.normal(size=(count, 4, 3))
    return skeleton, world, np.arange(count) / fps


def runs(mask: np.ndarray) -> np.ndarray:
    """Lengths of the runs of True in a 1-D mask."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)


def test_zero_offsets_are_the_joints(walk: tuple) -> None:
    skeleton, pose, world, times = walk
    trace = trace_from_motion(skeleton, world, times, offsets=DeviceOffsets.zero())
    joints = [skeleton.names.index(n) for n in ("Head", "LeftWrist", "RightWrist")]
    for frame in (0, 250, 600, 993):
        positions, rotations = scipy_fk(skeleton, pose, frame)
        np.testing.assert_allclose(trace.positions[frame], positions[joints], atol=1e-9)
        for d, j in enumerate(joints):
            device = Rotation.from_quat(trace.rotations[frame, d])
            assert (rotations[j].inv() * device).magnitude() < 1e-7
    assert trace.valid.all()


def test_offsets_in_the_joint_frame(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    turn = Rotation.from_rotvec([0.3, -0.2, 0.5])
    offsets = DeviceOffsets(
        head=[0.01, 0.05, 0.1], hand=[0.02, -0.06, 0.03], hand_rotation=turn.as_quat()
    )
    trace = trace_from_motion(skeleton, world, times, offsets=offsets)
    h, lw, rw = (skeleton.names.index(n) for n in ("Head", "LeftWrist", "RightWrist"))
    for d, j, local in ((0, h, [0.01, 0.05, 0.1]), (1, lw, [0.02, -0.06, 0.03]),
                        (2, rw, [-0.02, -0.06, 0.03])):  # fmt: skip
        expected = world[:, j] @ np.array([*local, 1.0])
        np.testing.assert_allclose(trace.positions[:, d], expected[:, :3], atol=1e-12)
    mirror = Rotation.from_quat(turn.as_quat() * [1, -1, -1, 1])
    for d, j, offset in ((1, lw, turn), (2, rw, mirror)):
        expected = Rotation.from_matrix(world[:, j, :3, :3]) * offset
        error = (expected.inv() * Rotation.from_quat(trace.rotations[:, d])).magnitude()
        assert error.max() < 1e-7
    # the mirror quaternion is the reflection x -> -x of the left offset's matrix
    flip = np.diag([-1.0, 1.0, 1.0])
    np.testing.assert_allclose(mirror.as_matrix(), flip @ turn.as_matrix() @ flip, atol=1e-12)


def test_default_headset_is_ahead_of_the_face(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    trace = trace_from_motion(skeleton, world, times)
    head = world[:, skeleton.names.index("Head"), :3, 3]
    # the subject walks forward, sideways and backward: compare with where the pelvis faces
    facing = world[:, 0, :3, 2] * [1, 0, 1]
    facing /= np.linalg.norm(facing, axis=-1, keepdims=True)
    ahead = np.einsum("ti,ti->t", trace.positions[:, 0] - head, facing)
    assert ahead.min() > 0.03
    above = trace.positions[:, 0, 1] - head[:, 1]
    assert np.median(above) > 0.02
    distance = np.linalg.norm(trace.positions[:, 1] - world[:, 23, :3, 3], axis=-1)
    np.testing.assert_allclose(distance, np.hypot(0.03, 0.07), atol=1e-12)


def test_rotations_are_hemisphere_continuous(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    trace = trace_from_motion(skeleton, world, times)
    dots = np.einsum("tdi,tdi->td", trace.rotations[1:], trace.rotations[:-1])
    assert dots.min() > 0.5  # no sign flips (a flip would give a dot near -1)


def test_latency_shifts_by_whole_frames(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    step = times[1] - times[0]
    clean = trace_from_motion(skeleton, world, times)
    late = trace_from_motion(skeleton, world, times, latency=3 * step)
    np.testing.assert_allclose(late.positions[3:], clean.positions[:-3], atol=1e-9)
    np.testing.assert_allclose(late.rotations[3:], clean.rotations[:-3], atol=1e-9)
    np.testing.assert_allclose(late.positions[:3], clean.positions[[0, 0, 0]], atol=1e-12)
    half = trace_from_motion(skeleton, world, times, latency=0.5 * step)
    middle = 0.5 * (clean.positions[9] + clean.positions[10])
    np.testing.assert_allclose(half.positions[10], middle, atol=1e-12)


def test_dropout_share_and_bursts_on_a_long_clip() -> None:
    skeleton, world, times = synthetic(54_000)  # 10 minutes at 90 Hz
    trace = trace_from_motion(
        skeleton, world, times, dropout=0.2, burst=0.3, rng=np.random.default_rng(7)
    )
    assert trace.valid[:, 0].all()  # the headset never drops
    for d in (1, 2):
        lost = ~trace.valid[:, d]
        assert abs(lost.mean() - 0.2) <= 0.03
        lengths = runs(lost) / 90.0
        assert lengths.mean() == pytest.approx(0.3, rel=0.1)
        assert lengths.std() > 0.1  # bursts of random length, not a fixed pattern
        assert np.isnan(trace.positions[lost, d]).all() and np.isnan(trace.rotations[lost, d]).all()
        assert np.isfinite(trace.positions[~lost, d]).all()
    assert (trace.valid[:, 1] != trace.valid[:, 2]).any()  # independent controllers


def test_dropout_on_the_walk(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    trace = trace_from_motion(
        skeleton, world, times, dropout=0.2, burst=0.1, rng=np.random.default_rng(3)
    )
    share = 1.0 - trace.valid[:, 1:].mean(axis=0)
    assert np.all(np.abs(share - 0.2) <= 0.03)
    assert trace.valid[:, 0].all()
    assert runs(~trace.valid[:, 1]).mean() / trace.fps == pytest.approx(0.1, rel=0.15)


def test_noise_std_matches() -> None:
    skeleton, world, times = synthetic(20_000)
    clean = trace_from_motion(skeleton, world, times)
    noisy = trace_from_motion(
        skeleton, world, times, noise=0.004, rotation_noise=0.02, rng=np.random.default_rng(1)
    )
    error = noisy.positions - clean.positions
    assert error.std() == pytest.approx(0.004, rel=0.02)
    assert abs(error.mean()) < 1e-4
    kick = (
        Rotation.from_quat(noisy.rotations.reshape(-1, 4))
        * Rotation.from_quat(clean.rotations.reshape(-1, 4)).inv()
    )
    assert kick.as_rotvec().std(axis=0) == pytest.approx([0.02] * 3, rel=0.03)


def test_seeds_reproduce(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    options = {"noise": 0.01, "rotation_noise": 0.01, "dropout": 0.3}
    a = trace_from_motion(skeleton, world, times, rng=np.random.default_rng(5), **options)
    b = trace_from_motion(skeleton, world, times, rng=np.random.default_rng(5), **options)
    c = trace_from_motion(skeleton, world, times, rng=np.random.default_rng(6), **options)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.valid, b.valid)
    assert not np.array_equal(a.valid, c.valid)


def test_dropout_everything_but_the_head() -> None:
    skeleton, world, times = synthetic(50)
    trace = trace_from_motion(skeleton, world, times, dropout=1.0, rng=np.random.default_rng(0))
    assert trace.valid[:, 0].all() and not trace.valid[:, 1:].any()


def test_single_frame() -> None:
    skeleton, world, times = synthetic(1)
    trace = trace_from_motion(
        skeleton, world, times, latency=0.1, dropout=0.5, rng=np.random.default_rng(0)
    )
    assert trace.frame_count == 1


def test_find_joint_names() -> None:
    cmu = bvh.read(WALK, scale=CMU_TO_METERS).skeleton
    assert [cmu.names[i] for i in head_and_hands(cmu)] == ["Head", "LeftWrist", "RightWrist"]
    human = humanoid_skeleton(1.75)
    assert [human.names[i] for i in head_and_hands(human)] == ["Head", "LeftHand", "RightHand"]
    names = ("mixamorig:Hips", "mixamorig:Head", "mixamorig:LeftHand", "mixamorig:RightHand")
    mixamo = Skeleton(names, np.array([-1, 0, 0, 0], dtype=np.int32), Pose.identity(4))
    assert head_and_hands(mixamo) == (1, 2, 3)
    assert find_joint(mixamo, "left") == 2


def test_find_joint_none_matches() -> None:
    skeleton = Skeleton(("root", "skull"), np.array([-1, 0], dtype=np.int32), Pose.identity(2))
    with pytest.raises(ValidationError, match=r"head: expected a joint named Head.*root, skull"):
        find_joint(skeleton, "head")


def test_find_joint_unknown_role() -> None:
    with pytest.raises(ValidationError, match="role: expected one of head, left, right"):
        find_joint(humanoid_skeleton(1.7), "hips")


def test_named_joint_unknown(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    with pytest.raises(ValidationError, match="left: expected a joint of the skeleton, got 'Paw'"):
        trace_from_motion(skeleton, world, times, left="Paw")


def test_named_joints_are_used(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    trace = trace_from_motion(skeleton, world, times, left="lhand", offsets=DeviceOffsets.zero())
    np.testing.assert_allclose(trace.positions[:, 1], world[:, 24, :3, 3], atol=1e-12)


def test_world_wrong_shape(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    with pytest.raises(ValidationError, match=r"world: expected shape \(994, 38, 4, 4\)"):
        trace_from_motion(skeleton, world[:, :5], times)


def test_times_wrong_shape(walk: tuple) -> None:
    skeleton, _pose, world, times = walk
    with pytest.raises(ValidationError, match="world: expected shape"):
        trace_from_motion(skeleton, world, times[:-1])


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("noise", -0.1),
        ("rotation_noise", np.nan),
        ("latency", -1.0),
        ("dropout", 1.5),
        ("burst", 0.0),
    ],
)
def test_bad_options(option: str, value: float) -> None:
    skeleton, world, times = synthetic(10)
    with pytest.raises(ValidationError, match=f"{option}: expected a number in"):
        trace_from_motion(skeleton, world, times, **{option: value})


def test_bad_rng() -> None:
    skeleton, world, times = synthetic(10)
    with pytest.raises(ValidationError, match="rng: expected a numpy Generator"):
        trace_from_motion(skeleton, world, times, rng=np.random.RandomState(0))  # type: ignore[arg-type]


def test_offsets_validation() -> None:
    with pytest.raises(ValidationError, match="hand: expected 3 finite numbers"):
        DeviceOffsets(hand=[0.0, 1.0])
    with pytest.raises(ValidationError, match="head_rotation: expected a unit quaternion"):
        DeviceOffsets(head_rotation=[0.0, 0.0, 0.0, 2.0])
    with pytest.raises(ValidationError, match="offsets: expected DeviceOffsets"):
        trace_from_motion(*synthetic(3), offsets=(0, 0, 0))  # type: ignore[arg-type]
