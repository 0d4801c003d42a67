"""record: poses back into a clip; sampling it returns them (scipy Slerp between keys)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from armatura.anim import sample
from armatura.anim.record import record
from armatura.errors import ValidationError
from armatura.skeleton import Pose, Skeleton


def _skeleton() -> Skeleton:
    return Skeleton.from_offsets(["a", "b"], [-1, 0], [[0.0, 1.0, 0.0], [0.0, 0.5, 0.0]])


def test_record_then_sample_is_identity_and_slerps_between() -> None:
    rng = np.random.default_rng(3)
    times = np.array([0.0, 0.1, 0.3])
    rotation = Rotation.random(6, random_state=4).as_quat().reshape(3, 2, 4)
    pose = Pose.from_arrays(rng.normal(size=(3, 2, 3)), rotation)
    clip = record("c", _skeleton(), times, pose)
    got = sample(clip, _skeleton(), times)
    np.testing.assert_allclose(got.translation, pose.translation, atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(got.rotation * rotation, axis=-1)), 1.0, atol=1e-12)
    mid = sample(clip, _skeleton(), np.array([0.2])).rotation[0, 1]
    want = Slerp(times, Rotation.from_quat(rotation[:, 1]))([0.2]).as_quat()[0]
    assert abs(float(np.dot(mid, want))) == pytest.approx(1.0, abs=1e-12)


def test_single_pose_is_held() -> None:
    pose = Pose.from_arrays(np.zeros((1, 2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (1, 2, 1)))
    clip = record("one", _skeleton(), [0.0], pose)
    assert clip.duration == pytest.approx(1e-3)


def test_record_bad_shapes() -> None:
    pose = Pose.from_arrays(np.zeros((2, 2, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (2, 2, 1)))
    with pytest.raises(ValidationError, match="one per time and joint"):
        record("c", _skeleton(), [0.0, 0.1, 0.2], pose)
