"""The foot-skating measure: closed forms, a plain per-frame loop, the CMU walk's figure."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armatura.anim import sample
from armatura.app.units import read_bvh_in_meters
from armatura.errors import ValidationError
from armatura.motion.skating import clip_foot_skating, foot_skating, toe_joints
from armatura.skeleton import local_to_model

H = 0.025
CMU_WALK = "tests/data/bvh/cmu_131_01_start_walk_stop.bvh"


def sliding_toe(speed: float, height: float, *, seconds: float = 2.0, fps: float = 30.0):
    """One toe sliding along a diagonal at ``speed`` m/s, ``height`` m up: times, (T, 1, 3)."""
    t = np.arange(round(seconds * fps) + 1) / fps
    direction = np.array([0.6, 0.0, 0.8])
    p = speed * t[:, None] * direction + np.array([0.3, height, -1.0])
    return t, p[:, None, :]


def loop_skating(p: np.ndarray, t: np.ndarray, ground: np.ndarray | float = 0.0) -> float:
    """The measure written plainly: per interval, per foot."""
    floor = np.broadcast_to(np.asarray(ground, dtype=float), (p.shape[1],))
    total, count = 0.0, 0
    for i in range(len(t) - 1):
        for f in range(p.shape[1]):
            a, b = p[i, f], p[i + 1, f]
            v = math.hypot(b[0] - a[0], b[2] - a[2]) / (t[i + 1] - t[i])
            h = (a[1] + b[1]) / 2 - floor[f]
            total += v * min(max(2 - 2 ** (h / H), 0.0), 1.0)
            count += 1
    return total / count


@pytest.mark.parametrize("speed", [0.1, 1.0, 2.5])
def test_sliding_on_the_ground_scores_its_speed(speed: float) -> None:
    t, p = sliding_toe(speed, 0.0)
    assert foot_skating(p, t) == pytest.approx(speed, rel=1e-12)
    assert foot_skating(p, t, rate=None) == pytest.approx(speed, rel=1e-12)
    raised = p + np.array([0.0, 0.4, 0.0])  # on a floor at y = 0.4
    assert foot_skating(raised, t, ground=0.4) == pytest.approx(speed, rel=1e-12)
    assert foot_skating(raised, t, ground="lowest") == pytest.approx(speed, rel=1e-12)
    below = p - np.array([0.0, 0.01, 0.0])  # below the ground: full weight, no more
    assert foot_skating(below, t) == pytest.approx(speed, rel=1e-12)


@pytest.mark.parametrize("height", [H, 1.5 * H, 0.3])
def test_at_or_above_the_threshold_scores_zero(height: float) -> None:
    t, p = sliding_toe(1.3, height)
    assert foot_skating(p, t) == 0.0


def test_half_the_threshold_weighs_two_minus_root_two() -> None:
    t, p = sliding_toe(1.0, H / 2)
    assert foot_skating(p, t) == pytest.approx(2 - math.sqrt(2), rel=1e-12)
    t, p = sliding_toe(1.0, 0.05)
    assert foot_skating(p, t, height_threshold=0.1) == pytest.approx(2 - math.sqrt(2), rel=1e-12)


def test_standing_still_scores_zero() -> None:
    t = np.linspace(0.0, 1.0, 31)
    p = np.zeros((31, 2, 3))
    assert foot_skating(p, t) == 0.0


def test_random_tracks_against_a_plain_loop() -> None:
    rng = np.random.default_rng(7)
    t = np.arange(61) / 30.0
    p = np.cumsum(rng.normal(0.0, 0.01, (61, 3, 3)), axis=0)
    p[..., 1] = np.abs(p[..., 1]) * 2.0
    ground = np.array([0.0, 0.01, -0.005])
    assert foot_skating(p, t, ground=ground) == pytest.approx(loop_skating(p, t, ground), rel=1e-12)
    lowest = p[..., 1].min(axis=0)
    assert foot_skating(p, t, ground="lowest") == pytest.approx(loop_skating(p, t, lowest))


def test_resampling_to_30_hz_against_a_plain_loop() -> None:
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 2.0, 300))
    t[0], t[-1] = 0.0, 2.0
    p = rng.normal(0.0, 0.02, (300, 2, 3))
    grid = np.arange(61) / 30.0
    resampled = np.zeros((grid.size, 2, 3))
    for f in range(2):
        for c in range(3):
            resampled[:, f, c] = np.interp(grid, t, p[:, f, c])
    assert foot_skating(p, t) == pytest.approx(loop_skating(resampled, grid), rel=1e-10)


def test_cmu_walk_against_per_frame_fk() -> None:
    data, _ = read_bvh_in_meters(CMU_WALK)
    skeleton, clip = data.skeleton, data.clip
    toes = toe_joints(skeleton)
    assert [skeleton.names[j] for j in toes] == ["LeftToe", "RightToe"]
    t = np.arange(0.0, clip.end + 1e-9, 1.0 / 30.0)
    frames = []
    for time in t:  # per frame, on purpose: the reference
        model = local_to_model(skeleton, sample(clip, skeleton, np.array([time])))[0]
        frames.append(model[toes, :3, 3])
    p = np.array(frames)
    expected = loop_skating(p, t, p[..., 1].min(axis=0))
    measured = clip_foot_skating(skeleton, clip, ground="lowest")
    assert measured == pytest.approx(expected, rel=1e-9)
    assert 100 * measured == pytest.approx(1.78, abs=0.01)  # the figure of docs/gait.md
    assert clip_foot_skating(skeleton, clip, ["LeftToe", "RightToe"], ground="lowest") == measured


def test_bad_input() -> None:
    t, p = sliding_toe(1.0, 0.0)
    with pytest.raises(ValidationError, match="positions: expected shape"):
        foot_skating(p[:, 0], t)
    with pytest.raises(ValidationError, match="positions: expected shape"):
        foot_skating(p[:1], t[:1])
    with pytest.raises(ValidationError, match="times: expected shape"):
        foot_skating(p, t[:-1])
    with pytest.raises(ValidationError, match="strictly increasing"):
        foot_skating(p, t[::-1])
    with pytest.raises(ValidationError, match="height_threshold"):
        foot_skating(p, t, height_threshold=0.0)
    with pytest.raises(ValidationError, match="rate"):
        foot_skating(p, t, rate=-30.0)
    with pytest.raises(ValidationError, match="ground: expected a height or 'lowest'"):
        foot_skating(p, t, ground="floor")
    with pytest.raises(ValidationError, match="ground: expected a number or shape"):
        foot_skating(p, t, ground=[0.0, 0.0])
    with pytest.raises(ValidationError, match="finite"):
        foot_skating(p * np.nan, t)
    with pytest.raises(ValidationError, match="at least two samples"):
        foot_skating(p[:2], np.array([0.0, 0.01]))
    data, _ = read_bvh_in_meters(CMU_WALK)
    with pytest.raises(ValidationError, match="toes"):
        clip_foot_skating(data.skeleton, data.clip, toes=[])
