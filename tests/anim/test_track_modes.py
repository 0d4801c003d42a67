"""Bezier and eased tracks through Track / evaluate / sample (the integration of the modules
that test_bezier.py and test_easing.py check against Blender)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.anim import Channel, Clip, Track, evaluate, sample
from armatura.anim.curves.bezier import auto_handles, evaluate_bezier
from armatura.anim.curves.easing import ease
from armatura.errors import ValidationError
from armatura.skeleton import Skeleton

TIMES = np.array([0.0, 0.5, 1.5, 2.0])
VALUES = np.array([[0.0, 1.0, 2.0], [1.0, 0.0, 2.5], [0.5, -1.0, 3.0], [2.0, 0.0, 1.0]])


def test_bezier_track_matches_module_and_passes_keys() -> None:
    handles = auto_handles(TIMES, VALUES, "auto_clamped")
    track = Track(TIMES, VALUES, "bezier", handles=handles)
    t = np.linspace(-0.5, 2.5, 97)
    np.testing.assert_allclose(evaluate(track, t), evaluate_bezier(TIMES, VALUES, handles, t))
    np.testing.assert_allclose(evaluate(track, TIMES), VALUES, atol=1e-12)


def test_bezier_linear_extrapolation_follows_end_handles() -> None:
    handles = auto_handles(TIMES, VALUES, "vector")
    track = Track(TIMES, VALUES, "bezier", handles=handles)
    slope_end = (handles[-1, 1, 1] - VALUES[-1]) / (handles[-1, 1, 0] - TIMES[-1])
    got = evaluate(track, [3.0], extrapolation="linear")[0]
    np.testing.assert_allclose(got, VALUES[-1] + 1.0 * slope_end, atol=1e-12)


def test_bezier_rotation_is_normalized() -> None:
    q = Rotation.from_euler("xyz", [[0, 0, 0], [30, 10, 0], [60, 40, 20], [90, 0, 0]], degrees=True)
    keys = q.as_quat()
    track = Track(TIMES, keys, "bezier", handles=auto_handles(TIMES, keys))
    out = evaluate(track, np.linspace(0, 2, 41), rotation=True)
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-12)


def test_bezier_needs_handles_of_the_right_shape() -> None:
    with pytest.raises(ValidationError, match="bezier tracks need handles"):
        Track(TIMES, VALUES, "bezier")
    with pytest.raises(ValidationError, match=r"handles: expected shape \(4, 2, 2, 3\)"):
        Track(TIMES, VALUES, "bezier", handles=np.zeros((4, 2, 2)))
    with pytest.raises(ValidationError, match="only bezier tracks take handles"):
        Track(TIMES, VALUES, "linear", handles=np.zeros((4, 2, 2, 3)))


def test_eased_segments() -> None:
    track = Track(TIMES, VALUES, easing=("sine_in_out", None, "bounce_out"))
    t = np.array([0.125, 1.0, 1.75])
    got = evaluate(track, t)
    a0 = ease("sine_in_out", 0.25)
    a2 = ease("bounce_out", 0.5)
    np.testing.assert_allclose(got[0], VALUES[0] + a0 * (VALUES[1] - VALUES[0]))
    np.testing.assert_allclose(got[1], VALUES[1] + 0.5 * (VALUES[2] - VALUES[1]))
    np.testing.assert_allclose(got[2], VALUES[2] + a2 * (VALUES[3] - VALUES[2]))


def test_easing_validation() -> None:
    with pytest.raises(ValidationError, match="one name"):
        Track(TIMES, VALUES, easing=("quad_in",))
    with pytest.raises(ValidationError, match="unknown easing 'wobble'"):
        Track(TIMES, VALUES, easing=("wobble", None, None))
    with pytest.raises(ValidationError, match="only linear tracks"):
        Track(TIMES, VALUES, "step", easing=(None, None, None))


def test_clip_with_mixed_modes_samples_all_joints() -> None:
    skel = Skeleton.from_offsets(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    rot = Rotation.from_euler("y", [[0], [20], [80], [90]], degrees=True).as_quat()
    clip = Clip(
        "mixed",
        (
            Channel(
                "a",
                "translation",
                Track(TIMES, VALUES, "bezier", handles=auto_handles(TIMES, VALUES)),
            ),
            Channel("b", "rotation", Track(TIMES, rot, "rotation_spline")),
        ),
    )
    pose = sample(clip, skel, np.linspace(0, 2, 9))
    assert pose.shape == (9,)
    np.testing.assert_allclose(pose.translation[0, 0], VALUES[0])
    np.testing.assert_allclose(np.abs(np.sum(pose.rotation[-1, 1] * rot[-1])), 1.0, atol=1e-12)
