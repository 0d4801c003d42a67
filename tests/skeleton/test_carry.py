"""carry_motion_to: the hips take the motion of the nodes above them (checked with scipy)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.skeleton.carry import carry_motion_to

NAMES = ("Armature", "Hips", "Spine", "Face")  # Face: a mesh node hung from the armature
PARENTS = (-1, 0, 1, 0)


def matrix(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(q).as_matrix() * s
    m[:3, 3] = t
    return m


def skeleton() -> Skeleton:
    """An FBX-style armature: scaled 0.01 and turned -90 degrees about x above the hips."""
    q = np.tile([0.0, 0.0, 0.0, 1.0], (4, 1))
    q[0] = Rotation.from_euler("x", -90, degrees=True).as_quat()
    s = np.ones((4, 3))
    s[0] = 0.01
    t = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 95.0], [0.0, 0.0, 10.0], [0.0, 0.0, 160.0]])
    return Skeleton(NAMES, PARENTS, Pose(t, q, s))


def test_the_hips_carry_the_armature_motion() -> None:
    rng = np.random.default_rng(4)
    sk = skeleton()
    frames = 5
    t = np.broadcast_to(sk.rest.translation, (frames, 4, 3)).copy()
    q = np.broadcast_to(sk.rest.rotation, (frames, 4, 4)).copy()
    s = np.broadcast_to(sk.rest.scale, (frames, 4, 3)).copy()
    t[:, 0] = rng.normal(size=(frames, 3))  # travel on the armature node
    q[:, 0] = (
        Rotation.from_euler("y", rng.uniform(-3, 3, (frames, 1))) * Rotation.from_quat(q[0, 0])
    ).as_quat()
    q[:, 1:3] = Rotation.random(frames * 2, random_state=5).as_quat().reshape(frames, 2, 4)
    pose = Pose(t, q, s)
    out = carry_motion_to(sk, pose, "Hips")
    before, after = local_to_model(sk, pose), local_to_model(sk, out)
    np.testing.assert_allclose(after[:, 1:3], before[:, 1:3], atol=1e-12)  # hips, spine
    for name in ("translation", "rotation", "scale"):
        rest = getattr(sk.rest, name)[0]
        np.testing.assert_allclose(
            getattr(out, name)[:, 0], np.broadcast_to(rest, (frames, rest.size))
        )
    np.testing.assert_array_equal(out.translation[:, 3], pose.translation[:, 3])  # face
    rest_armature = matrix(sk.rest.translation[0], sk.rest.rotation[0], sk.rest.scale[0])
    for k in range(frames):
        world_hips = matrix(t[k, 0], q[k, 0], s[k, 0]) @ matrix(
            t[k, 1], q[k, 1], s[k, 1]
        )  # scipy's, not armatura's, composition
        want = np.linalg.inv(rest_armature) @ world_hips
        got = matrix(out.translation[k, 1], out.rotation[k, 1], out.scale[k, 1])
        np.testing.assert_allclose(got, want, atol=1e-12)
    # the face mesh stays where the armature stands at rest
    np.testing.assert_allclose(after[:, 3], np.broadcast_to(local_to_model(sk)[3], (frames, 4, 4)))


def test_a_root_joint_is_returned_as_it_is() -> None:
    sk = skeleton()
    assert carry_motion_to(sk, sk.rest, "Armature") is sk.rest


def test_bad_arguments() -> None:
    sk = skeleton()
    with pytest.raises(ValidationError, match=r"^pose: expected a Pose"):
        carry_motion_to(sk, "pose", 1)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match=r"^skeleton: expected a Skeleton"):
        carry_motion_to("sk", sk.rest, 1)  # type: ignore[arg-type]
