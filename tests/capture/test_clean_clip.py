"""Cleaning clips: a CMU capture with added noise comes back nearer the capture (MPJPE) and
smoother (jerk); tracks keep their key times; uneven keys; bad input."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from armatura.anim import sample
from armatura.anim.clip import Channel, Clip
from armatura.anim.record import record
from armatura.anim.track import Track
from armatura.app.units import read_bvh_in_meters
from armatura.capture.clean_clip import clean_clip
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton import Pose
from armatura.skeleton.fk import model_positions

WALK = Path(__file__).parents[1] / "data" / "bvh" / "cmu_131_01_start_walk_stop.bvh"


def _noisy_walk(seed: int = 0):  # type: ignore[no-untyped-def]
    """The walk's skeleton, key times, clean poses and a clip of them with 2 degrees of rotation
    noise on every joint and 5 mm on the root's translation."""
    data = read_bvh_in_meters(WALK)[0]
    times = np.arange(data.frame_count) * data.frame_time
    pose = sample(data.clip, data.skeleton, times)
    rng = np.random.default_rng(seed)
    jitter = quat.from_rotvec(
        rng.normal(scale=np.radians(2.0), size=(*pose.rotation.shape[:-1], 3))
    )
    translation = pose.translation.copy()
    translation[:, 0] += rng.normal(scale=0.005, size=translation[:, 0].shape)
    noisy = Pose(translation, quat.multiply(jitter, pose.rotation), pose.scale)
    return data.skeleton, times, pose, record("noisy", data.skeleton, times, noisy)


def _jerk(p: np.ndarray, dt: float) -> float:
    """Mean magnitude of the third difference of positions (m/s^3), per joint and frame."""
    return float(np.mean(np.linalg.norm(np.diff(p, 3, axis=0), axis=-1)) / dt**3)


@pytest.mark.parametrize(
    "options",
    [dict(method="butterworth", cutoff=6.0), dict(method="savgol", window=0.2, order=3)],
    ids=["butterworth", "savgol"],
)
def test_cleaning_a_noisy_capture_brings_it_nearer(options: dict) -> None:  # type: ignore[type-arg]
    skeleton, times, pose, noisy = _noisy_walk()
    cleaned = clean_clip(noisy, skeleton, **options)
    dt = float(times[1] - times[0])
    truth = model_positions(skeleton, pose)
    before = model_positions(skeleton, sample(noisy, skeleton, times))
    after = model_positions(skeleton, sample(cleaned, skeleton, times))
    mpjpe_before = np.mean(np.linalg.norm(before - truth, axis=-1))
    mpjpe_after = np.mean(np.linalg.norm(after - truth, axis=-1))
    jerk_truth, jerk_before, jerk_after = _jerk(truth, dt), _jerk(before, dt), _jerk(after, dt)
    print(f"{options['method']}: MPJPE {1e3 * mpjpe_before:.1f} -> {1e3 * mpjpe_after:.1f} mm, "
          f"jerk {jerk_before:.0f} -> {jerk_after:.0f} m/s^3 "
          f"(capture {jerk_truth:.0f})")  # fmt: skip
    assert mpjpe_after < 0.6 * mpjpe_before
    assert jerk_after < 0.2 * jerk_before
    for a, b in zip(noisy.channels, cleaned.channels, strict=True):
        np.testing.assert_array_equal(a.track.times, b.track.times)
        if b.path == "rotation":
            np.testing.assert_allclose(np.linalg.norm(b.track.values, axis=-1), 1.0)


def test_uneven_keys_are_filtered_on_an_even_grid() -> None:
    t = np.sort(np.concatenate([np.arange(0, 4, 1 / 60), [0.51, 1.72, 2.33]]))
    x = np.stack([np.sin(t), np.zeros_like(t), np.cos(0.5 * t)], axis=-1)
    noise = np.random.default_rng(1).normal(scale=0.01, size=x.shape)
    skeleton = read_bvh_in_meters(WALK)[0].skeleton
    clip = Clip("c", (Channel(skeleton.names[0], "translation", Track(t, x + noise)),))
    out = clean_clip(clip, skeleton, cutoff=3.0).channels[0].track
    np.testing.assert_array_equal(out.times, t)
    assert np.sqrt(np.mean((out.values - x)[20:-20] ** 2)) < 0.4 * 0.01


def test_bad_input() -> None:
    skeleton, _, _, noisy = _noisy_walk()
    with pytest.raises(ValidationError, match="method"):
        clean_clip(noisy, skeleton, method="median")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="Nyquist"):
        clean_clip(noisy, skeleton, cutoff=100.0)
    stray = dataclasses.replace(noisy, channels=(Channel("nobody", "translation",
                                                         noisy.channels[0].track),))  # fmt: skip
    with pytest.raises(ValidationError, match="not a joint"):
        clean_clip(stray, skeleton)
