"""Tracks, interpolation and clip sampling against numpy / scipy references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation, Slerp

from armatura.anim import Channel, Clip, Track, evaluate, locate, sample, sample_weights, wrap_time
from armatura.errors import ValidationError
from armatura.skeleton import Skeleton

TIMES = np.array([0.0, 0.5, 1.25, 2.0])


def test_linear_matches_np_interp() -> None:
    rng = np.random.default_rng(1)
    values = rng.normal(size=(4, 3))
    t = np.linspace(-1, 3, 101)
    got = evaluate(Track(TIMES, values), t)
    want = np.stack([np.interp(t, TIMES, values[:, i]) for i in range(3)], axis=-1)
    np.testing.assert_allclose(got, want, atol=1e-15)


def test_step_holds_previous_key() -> None:
    values = np.array([[0.0], [1.0], [2.0], [3.0]])
    got = evaluate(Track(TIMES, values, "step"), [0.0, 0.49, 0.5, 1.3, 2.0, 5.0])[:, 0]
    np.testing.assert_array_equal(got, [0, 0, 1, 2, 3, 3])


def test_slerp_rotation_track_matches_scipy() -> None:
    rot = Rotation.random(4, random_state=3)
    t = np.linspace(0, 2, 57)
    got = evaluate(Track(TIMES, rot.as_quat()), t, rotation=True)
    want = Slerp(TIMES, rot)(t).as_quat()
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", got, want)), 1.0, atol=1e-12)


def test_cubicspline_matches_hermite_reference() -> None:
    rng = np.random.default_rng(2)
    values = rng.normal(size=(4, 2))
    slopes = rng.normal(size=(4, 2))
    keys = np.stack([slopes, values, slopes], axis=1)  # in-tangent == out-tangent
    t = np.linspace(0, 2, 41)
    got = evaluate(Track(TIMES, keys, "cubicspline"), t)
    np.testing.assert_allclose(got, CubicHermiteSpline(TIMES, values, slopes)(t), atol=1e-12)


def test_cubicspline_uses_out_then_in_tangent() -> None:
    # glTF: p(s) = h00 v0 + h10 dt b0 + h01 v1 + h11 dt a1, b0 = out-tangent of key 0
    keys = np.array([[[9.0], [0.0], [2.0]], [[-4.0], [1.0], [9.0]]])
    track = Track(np.array([1.0, 3.0]), keys, "cubicspline")
    s = 0.25
    h10, h01, h11 = s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    want = h10 * 2.0 * 2.0 + h01 * 1.0 + h11 * 2.0 * -4.0
    np.testing.assert_allclose(evaluate(track, [1.5])[0, 0], want, atol=1e-15)


def test_track_single_key() -> None:
    track = Track(np.array([0.7]), np.array([[1.0, 2.0, 3.0]]))
    np.testing.assert_array_equal(evaluate(track, [0.0, 0.7, 9.0]), [[1, 2, 3]] * 3)


def test_track_times_must_increase() -> None:
    with pytest.raises(ValidationError, match=r"key 2 at 0\.5 s is not after key 1"):
        Track(np.array([0.0, 0.5, 0.5]), np.zeros((3, 3)))
    with pytest.raises(ValidationError, match="key 1 is nan"):
        Track(np.array([0.0, np.nan]), np.zeros((2, 3)))


def test_track_value_count_and_shape() -> None:
    with pytest.raises(ValidationError, match="expected 3 keys"):
        Track(np.array([0.0, 1.0, 2.0]), np.zeros((2, 3)))
    with pytest.raises(ValidationError, match=r"cubicspline keys need shape \(K, 3, \.\.\.\)"):
        Track(np.array([0.0, 1.0]), np.zeros((2, 4)), "cubicspline")
    with pytest.raises(ValidationError, match="interpolation"):
        Track(np.array([0.0]), np.zeros((1, 3)), "smooth")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="finite"):
        Track(np.array([0.0]), np.array([[np.inf, 0, 0]]))


def test_locate_interval() -> None:
    k, a = locate(TIMES, [0.0, 0.25, 0.5, 2.0, 7.0, -1.0])
    np.testing.assert_array_equal(k, [0, 0, 1, 2, 2, 0])
    np.testing.assert_allclose(a, [0, 0.5, 0, 1, 1, 0])


def test_wrap_time_modes() -> None:
    t = np.array([-0.5, 0.0, 1.5, 2.0, 2.5, 4.5])
    np.testing.assert_allclose(wrap_time(t, 0.0, 2.0, "clamp"), [0, 0, 1.5, 2, 2, 2])
    np.testing.assert_allclose(wrap_time(t, 0.0, 2.0, "loop"), [1.5, 0, 1.5, 2, 0.5, 0.5])
    np.testing.assert_allclose(wrap_time(t, 0.0, 2.0, "pingpong"), [0.5, 0, 1.5, 2, 1.5, 0.5])
    with pytest.raises(ValidationError, match="extrapolation"):
        wrap_time(t, 0.0, 2.0, "bounce")  # type: ignore[arg-type]


def test_sample_clip_defaults_to_rest() -> None:
    skel = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, 1], np.eye(3))
    rot = Rotation.from_euler("y", [[0], [90]], degrees=True).as_quat()
    clip = Clip(
        "turn",
        (
            Channel("b", "rotation", Track(np.array([0.0, 1.0]), rot)),
            Channel("a", "translation", Track(np.array([0.0, 2.0]), [[0, 0, 0], [2, 0, 0]])),
        ),
    )
    assert clip.duration == 2.0
    pose = sample(clip, skel, [0.5, 3.0])
    assert pose.shape == (2,)
    np.testing.assert_allclose(pose.translation[:, 0], [[0.5, 0, 0], [2, 0, 0]])
    np.testing.assert_allclose(pose.translation[:, 1:], np.broadcast_to(np.eye(3)[1:], (2, 2, 3)))
    want = Rotation.from_euler("y", 45, degrees=True).as_quat()
    np.testing.assert_allclose(pose.rotation[0, 1], want, atol=1e-15)
    np.testing.assert_allclose(pose.rotation[:, 2], [[0, 0, 0, 1]] * 2)


def test_sample_unknown_target() -> None:
    skel = Skeleton.from_offsets(["a"], [-1], np.zeros((1, 3)))
    clip = Clip("x", (Channel("zz", "translation", Track(np.array([0.0]), np.zeros((1, 3)))),))
    with pytest.raises(ValidationError, match="'zz' is not a joint"):
        sample(clip, skel, [0.0])
    assert sample(clip, skel, [0.0], strict=False).shape == (1,)


def test_clip_duplicate_channel_and_shape() -> None:
    tr = Track(np.array([0.0]), np.zeros((1, 3)))
    with pytest.raises(ValidationError, match="animated twice"):
        Clip("x", (Channel("a", "translation", tr), Channel("a", "translation", tr)))
    with pytest.raises(ValidationError, match=r"expected values of shape \(4,\)"):
        Channel("a", "rotation", tr)


def test_sample_weights_of_morph_channels() -> None:
    weights = Track(np.array([0.0, 1.0, 2.0]), np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]]))
    clip = Clip(
        "face",
        (
            Channel("face", "weights", weights),
            Channel("jaw", "translation", Track(np.array([0.0]), np.zeros((1, 3)))),
        ),
    )
    got = sample_weights(clip, [0.5, 1.5, 9.0])
    assert set(got) == {"face"}
    np.testing.assert_allclose(got["face"], [[0.5, 0.5], [0.75, 0.25], [0.5, 0.5]])
    looped = sample_weights(clip, [2.5], extrapolation="loop")["face"]
    np.testing.assert_allclose(looped, [[0.5, 0.5]])
