"""Double-support cues from the head bob, against closed forms (a sinusoidal bob's minima)."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.vr.gait_phase import bob_cues, cue_interval

RATE = 90.0


def bob(period: float = 0.55, amplitude: float = 0.02, seconds: float = 4.0):
    t = np.arange(round(seconds * RATE)) / RATE
    # minima of 1 - cos at t = k * period (k >= 1 inside the clip)
    return t, 1.6 - amplitude * np.cos(2 * np.pi * t / period)


def test_cues_follow_the_minima_with_the_stated_delay() -> None:
    t, h = bob()
    cues = bob_cues(t, h, np.full(t.size, 1.2), smoothing=0.0, confirm=2)
    found = t[cues]
    expected = np.arange(1, 8) * 0.55
    # each true minimum is confirmed 2 frames later (to within the frame quantization)
    assert found.size == expected.size
    np.testing.assert_allclose(found - 2 / RATE, expected, atol=0.5 / RATE + 1e-9)


def test_low_pass_lag_is_about_its_time_constant() -> None:
    t, h = bob()
    found = t[bob_cues(t, h, np.full(t.size, 1.2), smoothing=0.02)]
    lag = found - 2 / RATE - np.arange(1, 1 + found.size) * 0.55
    # first-order low-pass phase lag at frequency f: atan(2 pi f tau) / (2 pi f)
    f = 1 / 0.55
    assert np.all(np.abs(lag - np.arctan(2 * np.pi * f * 0.02) / (2 * np.pi * f)) < 1.5 / RATE)


def test_standing_sway_is_not_walking() -> None:
    t, h = bob()
    assert not bob_cues(t, h, np.full(t.size, 0.1)).any()


def test_shallow_noise_gives_no_cues() -> None:
    t, _ = bob()
    h = 1.6 + np.random.default_rng(3).normal(0, 0.0003, t.size)
    assert not bob_cues(t, h, np.full(t.size, 1.2)).any()


def test_short_and_flat_inputs() -> None:
    assert not bob_cues(np.arange(2) / RATE, np.zeros(2), np.ones(2)).any()
    t = np.arange(100) / RATE
    assert not bob_cues(t, np.full(100, 1.6), np.ones(100)).any()


def test_cue_interval() -> None:
    t = np.arange(10) * 0.1
    cues = np.zeros(10, dtype=bool)
    cues[[2, 5, 9]] = True
    out = cue_interval(t, cues)
    assert np.all(np.isnan(out[:5]))
    np.testing.assert_allclose(out[5:9], 0.3)
    np.testing.assert_allclose(out[9], 0.4)
    assert np.all(np.isnan(cue_interval(t, np.zeros(10, dtype=bool))))


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"height": np.zeros(4)}, r"height: expected shape \(5,\)"),
        ({"speed": np.full(5, np.nan)}, "speed: expected finite"),
        ({"times": np.array([0.0, 0.1, 0.1, 0.2, 0.3])}, "strictly increasing"),
        ({"confirm": 0}, "confirm: expected an integer >= 1"),
        ({"confirm": True}, "confirm: expected an integer >= 1"),
        ({"min_depth": -1.0}, "min_depth: expected a finite number >= 0"),
    ],
)
def test_bob_cues_rejects(kw: dict, message: str) -> None:
    args = {"times": np.arange(5) / RATE, "height": np.zeros(5), "speed": np.zeros(5)}
    args.update(kw)
    with pytest.raises(ValidationError, match=message):
        bob_cues(args.pop("times"), args.pop("height"), args.pop("speed"), **args)


def test_cue_interval_rejects_non_bool() -> None:
    with pytest.raises(ValidationError, match="cues: expected a bool array"):
        cue_interval(np.arange(3.0), np.array([0, 1, 0]))
