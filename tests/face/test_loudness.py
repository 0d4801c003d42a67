"""Jaw opening from loudness: tone bursts with closed-form levels, laws, and bad arguments.

A sine of amplitude ``a`` has mean square ``a**2 / 2``, so two bursts differ by exactly
``20 log10(a1 / a2)`` dB; with the loudest burst as the reference the jaw opens to
``1 + 20 log10(a / a_max) / range_db`` (clamped), which the tests check to 0.02.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.errors import ValidationError
from armatura.face.loudness import jaw_from_loudness

RATE = 16000


def bursts(spans: list[tuple[float, float, float]], duration: float, hz: float = 1000.0):
    """Silence with sine bursts ``(start, end, amplitude)``."""
    t = np.arange(int(duration * RATE)) / RATE
    x = np.zeros_like(t)
    for start, end, amp in spans:
        inside = (t >= start) & (t < end)
        x[inside] = amp * np.sin(2 * np.pi * hz * t[inside])
    return x


def test_silence_is_closed() -> None:
    tracks = jaw_from_loudness(np.zeros(RATE), RATE)
    assert tracks.names == ("jawOpen",)
    assert tracks.times.size == 31 and np.all(tracks.weights == 0)


def test_noise_below_gate_is_closed() -> None:
    noise = 1e-5 * np.random.default_rng(1).standard_normal(RATE)
    assert np.all(jaw_from_loudness(noise, RATE).weights == 0)


def test_empty_samples() -> None:
    tracks = jaw_from_loudness(np.zeros(0), RATE)
    assert tracks.times.tolist() == [0.0] and tracks.weights.tolist() == [[0.0]]


def test_tone_burst_timing() -> None:
    x = bursts([(0.5, 1.2, 0.3)], 2.0)
    tracks = jaw_from_loudness(x, RATE, attack=0.0, release=0.0)
    jaw, t = tracks.channel("jawOpen"), tracks.times
    frame = 1 / 30
    assert np.all(jaw[(t > 0.5 + 0.02) & (t < 1.2 - 0.02)] == pytest.approx(1.0, abs=1e-6))
    assert np.all(jaw[(t < 0.5 - 0.02 - frame) | (t > 1.2 + 0.02 + frame)] == 0)
    opened = t[jaw > 0.5]
    assert abs(opened[0] - 0.5) <= 2 * frame and abs(opened[-1] - 1.2) <= 2 * frame


def test_tone_burst_with_attack_and_release() -> None:
    x = bursts([(0.5, 1.2, 0.3)], 2.0)
    jaw = jaw_from_loudness(x, RATE, attack=0.1, release=0.2)
    t, w = jaw.times, jaw.channel("jawOpen")
    # opens ahead of the sound, no earlier than attack + half a window; closes after it
    assert w[np.searchsorted(t, 0.45)] > 0
    assert np.all(w[t < 0.5 - 0.1 - 0.02 - 1 / 30] == 0)
    assert w[np.searchsorted(t, 1.3)] > 0
    assert np.all(w[t > 1.2 + 0.2 + 0.02 + 1 / 30] == 0)


def test_louder_opens_wider_closed_form() -> None:
    amps = [0.05, 0.1, 0.3]
    x = bursts([(0.2, 0.7, amps[0]), (1.0, 1.5, amps[1]), (1.8, 2.3, amps[2])], 2.6)
    tracks = jaw_from_loudness(x, RATE, attack=0.0, release=0.0, range_db=30.0)
    mids = [tracks.channel("jawOpen")[np.searchsorted(tracks.times, c)] for c in (0.45, 1.25, 2.05)]
    expect = [1 + 20 * np.log10(a / amps[-1]) / 30 for a in amps]
    assert mids[0] < mids[1] < mids[2]
    np.testing.assert_allclose(mids, expect, atol=0.02)


@settings(max_examples=25, deadline=None)
@given(st.floats(0.25, 4.0))
def test_gain_invariance(gain: float) -> None:
    x = bursts([(0.1, 0.4, 0.3), (0.6, 0.8, 0.1)], 1.0, hz=700.0)
    base = jaw_from_loudness(x, RATE).weights
    np.testing.assert_allclose(jaw_from_loudness(gain * x, RATE).weights, base, atol=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.02, 0.3), st.floats(0.02, 0.3))
def test_attack_release_limit_rates(seed: int, attack: float, release: float) -> None:
    rng = np.random.default_rng(seed)
    envelope = np.repeat(rng.uniform(0, 1, 20) ** 3, RATE // 20)
    x = envelope * rng.standard_normal(envelope.size)
    raw = jaw_from_loudness(x, RATE, attack=0, release=0).channel("jawOpen")
    smooth = jaw_from_loudness(x, RATE, attack=attack, release=release).channel("jawOpen")
    step = np.diff(smooth)
    assert np.all(smooth >= raw - 1e-12)
    assert np.all(step <= 1 / (attack * 30) + 1e-9)
    assert np.all(-step <= 1 / (release * 30) + 1e-9)


def test_band_pass_removes_hum() -> None:
    t = np.arange(RATE) / RATE
    hum = 0.5 * np.sin(2 * np.pi * 50 * t)
    assert np.all(jaw_from_loudness(hum, RATE).weights == 0)
    assert jaw_from_loudness(hum, RATE, band=None).weights.max() == 1.0


def test_low_sample_rate_keeps_band_below_nyquist() -> None:
    x = bursts([(0.2, 0.6, 0.3)], 1.0, hz=1000.0)[::4]  # 4 kHz: the upper edge becomes 1.8 kHz
    tracks = jaw_from_loudness(x, RATE / 4)
    assert tracks.channel("jawOpen").max() == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"samples": np.zeros((10, 2))}, "samples: expected shape"),
        ({"samples": np.array([0.0, np.nan])}, "samples: expected finite"),
        ({"samples": "loud"}, "samples: expected an array"),
        ({"rate": 0.0}, "rate: expected a positive"),
        ({"fps": -30.0}, "fps: expected a positive"),
        ({"window": 0.0}, "window: expected a positive"),
        ({"range_db": float("inf")}, "range_db: expected a positive"),
        ({"attack": -0.1}, "attack: expected a number >= 0"),
        ({"release": float("nan")}, "release: expected a number >= 0"),
        ({"gate_db": float("nan")}, "gate_db: expected a finite"),
        ({"percentile": 0.0}, r"percentile: expected a number in \(0, 100\]"),
        ({"band": (3000.0, 300.0)}, "band: expected"),
        ({"band": (7500.0, 7900.0)}, "band: the low edge"),
    ],
    ids=lambda v: v if isinstance(v, str) else None,
)
def test_bad_arguments(kwargs: dict, message: str) -> None:
    args = {"samples": np.zeros(100), "rate": float(RATE)} | kwargs
    samples, rate = args.pop("samples"), args.pop("rate")
    with pytest.raises(ValidationError, match=message):
        jaw_from_loudness(samples, rate, **args)
