"""Up-axis detection and the Z-up -> Y-up turn, checked against scipy rotations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.anim import Channel, Clip, Track, sample
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.scene.up_axis import detect_up, rest_extents, to_y_up
from armatura.skeleton import Skeleton, local_to_model
from armatura.skeleton.pose import Pose
from assets import TEST_DATA

#: Y-up -> Z-up, the way Blender's axes relate to glTF's: +90 degrees about X
Y_TO_Z = Rotation.from_euler("x", 90, degrees=True)


def _z_up(skeleton: Skeleton, clip: Clip) -> tuple[Skeleton, Clip]:
    """A Y-up motion made Z-up by scipy: every translation turned, every rotation conjugated."""
    rest = skeleton.rest
    turned_rest = Pose(
        Y_TO_Z.apply(np.array(rest.translation)),
        (Y_TO_Z * Rotation.from_quat(rest.rotation) * Y_TO_Z.inv()).as_quat(),
        rest.scale,
    )
    channels = []
    for c in clip.channels:
        values = c.track.values
        if c.path == "translation":
            values = Y_TO_Z.apply(np.array(values))
        elif c.path == "rotation":
            values = (Y_TO_Z * Rotation.from_quat(values) * Y_TO_Z.inv()).as_quat()
        channels.append(Channel(c.target, c.path, Track(c.track.times, values)))
    return Skeleton(skeleton.names, skeleton.parents, turned_rest), Clip(clip.name, tuple(channels))


@pytest.fixture(scope="module")
def capture() -> bvh.Bvh:
    return bvh.read(TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh")


def test_a_cmu_capture_is_y_up_and_its_z_up_twin_is_z_up(capture: bvh.Bvh) -> None:
    skeleton, clip = capture.skeleton, capture.clip
    assert detect_up(skeleton) == "y"
    z_skeleton, _ = _z_up(skeleton, clip)
    assert detect_up(z_skeleton) == "z"
    np.testing.assert_allclose(rest_extents(z_skeleton)[[1, 2]], rest_extents(skeleton)[[2, 1]])


def test_to_y_up_turns_model_positions_back(capture: bvh.Bvh) -> None:
    skeleton, clip = capture.skeleton, capture.clip
    z_skeleton, z_clip = _z_up(skeleton, clip)
    y_skeleton, y_clip = to_y_up(z_skeleton, z_clip)
    assert y_clip is not None
    times = np.linspace(0.0, clip.duration, 25)
    want = local_to_model(skeleton, sample(clip, skeleton, times))
    got = local_to_model(y_skeleton, sample(y_clip, y_skeleton, times))
    np.testing.assert_allclose(got[..., :3, 3], want[..., :3, 3], atol=1e-9)
    np.testing.assert_allclose(got[..., :3, :3], want[..., :3, :3], atol=1e-9)
    # the rest rotations stay the identity: every joint's axes are the world's axes again
    np.testing.assert_allclose(np.abs(y_skeleton.rest.rotation[:, 3]), 1.0)


def test_to_y_up_is_the_minus_90_degree_turn_about_x() -> None:
    skeleton = Skeleton.from_offsets(["hips", "head"], [-1, 0], [[0, 0, 1], [0, 0.1, 0.7]])
    times = np.array([0.0, 1.0])
    rot = Rotation.from_euler("zx", [[30, 10], [-40, 20]], degrees=True).as_quat()
    values = np.array([[[0, 0, 0], [1, 2, 3], [0.5, 0, 0]], [[0, 0, 1], [2, 1, 0], [0, 0, 0]]])
    clip = Clip(
        "c",
        (
            Channel("hips", "translation", Track(times, values, interpolation="cubicspline")),
            Channel("hips", "rotation", Track(times, rot)),
            Channel("head", "scale", Track(times, [[1, 2, 3], [1, 1, 1]])),
        ),
    )
    turned, turned_clip = to_y_up(skeleton, clip)
    assert turned_clip is not None
    minus_90 = Rotation.from_euler("x", -90, degrees=True)
    at = np.linspace(0.0, 1.0, 7)
    want = local_to_model(skeleton, sample(clip, skeleton, at))
    got = local_to_model(turned, sample(turned_clip, turned, at))
    np.testing.assert_allclose(got[..., :3, 3], minus_90.apply(want[..., :3, 3].reshape(-1, 3))
                               .reshape(got[..., :3, 3].shape), atol=1e-12)  # fmt: skip
    scale = turned_clip.channel("head", "scale")
    assert scale is not None
    np.testing.assert_array_equal(scale.track.values[0], [1, 3, 2])


def test_bezier_tracks_are_refused() -> None:
    skeleton = Skeleton.from_offsets(["a"], [-1], [[0, 0, 0]])
    handles = np.zeros((2, 2, 2, 3))
    handles[:, :, 0] = np.array([[-0.3, 0.3], [0.7, 1.3]])[..., None]
    track = Track([0.0, 1.0], [[0, 0, 0], [0, 0, 1]], interpolation="bezier", handles=handles)
    with pytest.raises(ValidationError, match="bezier track"):
        to_y_up(skeleton, Clip("c", (Channel("a", "translation", track),)))
    with pytest.raises(ValidationError, match="expected a Skeleton"):
        to_y_up("a")  # type: ignore[arg-type]


def test_a_t_pose_standing_along_z_is_z_up() -> None:
    """Arms spread wider than the figure is tall lie along X: they do not decide up."""
    names = ["hips", "chest", "head", "arm_l", "arm_r", "foot"]
    offsets = [[0, 0, 1], [0, 0, 0.5], [0, 0, 0.3], [1.1, 0, 0], [-1.1, 0, 0], [0, 0.1, -1]]
    skeleton = Skeleton.from_offsets(names, [-1, 0, 1, 1, 1, 0], offsets)
    assert detect_up(skeleton) == "z"
    lying = Skeleton.from_offsets(names, [-1, 0, 1, 1, 1, 0], np.array(offsets)[:, [0, 2, 1]])
    assert detect_up(lying) == "y"
