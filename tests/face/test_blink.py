"""Blinks: onset statistics against scipy's gamma, curve timing against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import integrate, optimize, stats

from armatura.errors import ValidationError
from armatura.face.blink import BLINK_CHANNELS, blink_curve, blink_times, blinks
from armatura.face.tracks import frame_times


def _crossing(t: np.ndarray, w: np.ndarray, level: float) -> float:
    return float(t[np.argmax(w >= level)])


def test_intervals_within_limits() -> None:
    for seed, (low, high) in enumerate([(1.0, 12.0), (2.0, 10.0), (0.5, 6.0)]):
        onsets = blink_times(
            600.0, rng=np.random.default_rng(seed), min_interval=low, max_interval=high
        )
        gaps = np.diff(onsets)
        assert gaps.min() >= low - 1e-12
        assert gaps.max() <= high + 1e-12
        assert onsets.min() >= 0.0 and onsets.max() < 600.0


def test_mean_rate_over_600_s() -> None:
    for mean in (3.0, 4.0, 6.0):
        rates = [
            blink_times(600.0, rng=np.random.default_rng(s), mean_interval=mean).size / 600.0
            for s in range(5)
        ]
        assert np.mean(rates) == pytest.approx(1.0 / mean, rel=0.05)


def test_default_rate_is_literature_resting_rate() -> None:
    onsets = blink_times(3600.0, rng=np.random.default_rng(3))
    per_minute = onsets.size / 60.0
    assert 13.0 <= per_minute <= 20.0  # Bentivoglio et al. 1997: ~17/min at rest


def test_intervals_follow_truncated_gamma() -> None:
    # independent reference: scale solved by numerical integration of scipy's gamma pdf
    shape, low, high, mean = 3.0, 1.0, 12.0, 4.0

    def truncated_mean(scale: float) -> float:
        g = stats.gamma(shape, scale=scale)
        mass = g.cdf(high) - g.cdf(low)
        return integrate.quad(lambda x: x * g.pdf(x), low, high)[0] / mass

    scale = optimize.brentq(lambda s: truncated_mean(s) - mean, 0.05, 50.0)
    ref = stats.gamma(shape, scale=scale)
    gaps = np.diff(blink_times(40000.0, rng=np.random.default_rng(7), shape=shape))

    def cdf(x: np.ndarray) -> np.ndarray:
        return (ref.cdf(x) - ref.cdf(low)) / (ref.cdf(high) - ref.cdf(low))

    assert stats.kstest(gaps, cdf).pvalue > 1e-3
    assert gaps.mean() == pytest.approx(mean, rel=0.02)


def test_closing_time_10_to_90_percent() -> None:
    t = np.arange(0.0, 1.0, 1e-5)
    w = blink_curve(t)
    closing = _crossing(t, w, 0.9) - _crossing(t, w, 0.1)
    assert 0.100 <= closing <= 0.150
    # raised cosine over 0.2 s: 10% at acos(0.8)/pi, 90% at acos(-0.8)/pi of the ramp
    assert closing == pytest.approx(0.2 * (np.arccos(-0.8) - np.arccos(0.8)) / np.pi, abs=2e-5)


def test_opening_slower_than_closing() -> None:
    t = np.arange(0.0, 1.0, 1e-5)
    w = blink_curve(t)
    peak = int(np.argmax(w >= 1.0))
    closing = _crossing(t, w, 0.9) - _crossing(t, w, 0.1)
    tail_t, tail_w = t[peak:], w[peak:]
    opening = float(tail_t[np.argmax(tail_w <= 0.1)] - tail_t[np.argmax(tail_w <= 0.9)])
    assert opening > 1.3 * closing
    assert 0.150 <= opening <= 0.250


def test_curve_values() -> None:
    t = np.array([-0.1, 0.0, 0.1, 0.2, 0.215, 0.23, 0.38, 0.53, 1.0])
    w = blink_curve(t)
    assert w == pytest.approx([0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.5, 0.0, 0.0], abs=1e-12)


@given(st.floats(-2.0, 2.0, allow_nan=False))
def test_curve_in_unit_interval(t: float) -> None:
    w = float(blink_curve(t))
    assert 0.0 <= w <= 1.0


@given(st.floats(0.0, 0.2), st.floats(0.0, 0.2))
def test_curve_closing_is_monotone(a: float, b: float) -> None:
    lo, hi = sorted((a, b))
    assert blink_curve(lo) <= blink_curve(hi)


def test_curve_keeps_shape() -> None:
    assert blink_curve(np.zeros((2, 3))).shape == (2, 3)


def test_blinks_tracks() -> None:
    tracks = blinks(60.0, fps=100.0, rng=np.random.default_rng(0))
    assert tracks.names == BLINK_CHANNELS
    assert np.array_equal(tracks.times, frame_times(60.0, 100.0))
    w = tracks.weights
    assert w.min() >= 0.0 and w.max() <= 1.0
    assert w.max() == pytest.approx(1.0, abs=1e-3)
    assert np.array_equal(w[:, 0], w[:, 1])  # both eyes together by default
    onsets = blink_times(60.0, rng=np.random.default_rng(0))
    closed = tracks.at(onsets + 0.2 + 0.015)
    assert closed == pytest.approx(1.0, abs=1e-3)
    # away from every blink the eyes are open
    open_times = onsets[:-1] + 0.8
    assert tracks.at(open_times) == pytest.approx(0.0, abs=1e-12)


def test_eye_offset_delays_right_eye() -> None:
    rng = np.random.default_rng(4)
    tracks = blinks(30.0, fps=1000.0, rng=rng, eye_offset=0.01)
    left, right = tracks.weights[:, 0], tracks.weights[:, 1]
    assert np.allclose(right[10:], left[:-10], atol=1e-9)


def test_same_seed_same_blinks() -> None:
    a = blinks(30.0, rng=np.random.default_rng(11))
    b = blinks(30.0, rng=np.random.default_rng(11))
    c = blinks(30.0, rng=np.random.default_rng(12))
    assert np.array_equal(a.weights, b.weights)
    assert not np.array_equal(a.weights, c.weights)


def test_blinks_zero_duration() -> None:
    tracks = blinks(0.0, rng=np.random.default_rng(0))
    assert tracks.weights.shape == (1, 2)
    assert blink_times(0.0, rng=np.random.default_rng(0)).size == 0


def test_overlapping_blinks_take_the_larger_closure() -> None:
    tracks = blinks(20.0, fps=200.0, rng=np.random.default_rng(2), min_interval=0.3,
                    max_interval=0.9, mean_interval=0.5)  # fmt: skip
    assert tracks.weights.max() <= 1.0 and tracks.weights.min() >= 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration": -1.0}, "duration"),
        ({"duration": float("nan")}, "duration"),
        ({"min_interval": 0.0}, "min_interval"),
        ({"min_interval": 5.0, "max_interval": 3.0}, "max_interval"),
        ({"mean_interval": 0.5}, "mean_interval"),
        ({"mean_interval": 13.0}, "mean_interval"),
        ({"mean_interval": 11.9}, "reachable"),
        ({"shape": 0.0}, "shape"),
    ],
)
def test_blink_times_rejects(kwargs: dict[str, float], match: str) -> None:
    args = {"duration": 10.0, **kwargs}
    duration = args.pop("duration")
    with pytest.raises(ValidationError, match=match):
        blink_times(duration, rng=np.random.default_rng(0), **args)


def test_blink_times_rejects_legacy_rng() -> None:
    with pytest.raises(ValidationError, match="rng"):
        blink_times(10.0, rng=np.random.RandomState(0))  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"fps": 0.0}, "fps"),
        ({"eye_offset": 0.2}, "eye_offset"),
        ({"eye_offset": -0.01}, "eye_offset"),
        ({"closing": 0.0}, "closing"),
        ({"opening": -0.1}, "opening"),
        ({"hold": -0.1}, "hold"),
    ],
)
def test_blinks_rejects(kwargs: dict[str, float], match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        blinks(10.0, rng=np.random.default_rng(0), **kwargs)  # type: ignore[arg-type]


def test_blink_curve_rejects_text() -> None:
    with pytest.raises(ValidationError, match="t_since_onset"):
        blink_curve("soon")  # type: ignore[arg-type]
