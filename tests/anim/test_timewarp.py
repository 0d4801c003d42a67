"""Time warping: phase, synchronized cycles, playback rates and events."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.anim.timewarp import Events, phase, playback, sync_times
from armatura.errors import ValidationError


def test_phase_single_marker_is_wrapped_normalized_time() -> None:
    t = np.array([0.0, 0.25, 0.5, 1.0, 1.2, -0.3])
    np.testing.assert_allclose(phase(t, [0.2], 1.0), [0.8, 0.05, 0.3, 0.8, 0.0, 0.5], atol=1e-12)


def test_phase_multiple_markers_share_the_cycle() -> None:
    # contacts at 0.1 and 0.4 in a 1 s cycle: each interval covers half the phase
    p = phase([0.1, 0.25, 0.4, 0.7, 1.0, 1.1], [0.4, 0.1], 1.0)
    # the second interval runs 0.4 -> 1.1 (0.7 s, wrapping round the end)
    want = [0.0, 0.25, 0.5, 0.5 + 0.5 * 0.3 / 0.7, 0.5 + 0.5 * 0.6 / 0.7, 0.0]
    np.testing.assert_allclose(p, want, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(t=st.floats(-100, 100, allow_nan=False), d=st.floats(0.1, 10))
def test_phase_is_in_unit_interval(t: float, d: float) -> None:
    p = phase(t, [0.0, 0.3 * d, 0.55 * d], d)
    assert 0.0 <= float(p) < 1.0


def test_phase_checks() -> None:
    with pytest.raises(ValidationError):
        phase(0.0, [], 1.0)
    with pytest.raises(ValidationError):
        phase(0.0, [0.25, 1.25], 1.0)
    with pytest.raises(ValidationError):
        phase(0.0, [0.2], 0.0)


@settings(max_examples=100, deadline=None)
@given(
    t=st.floats(0, 50, allow_nan=False),
    w=st.floats(0, 1),
    da=st.floats(0.2, 3),
    db=st.floats(0.2, 3),
)
def test_sync_times_share_the_phase(t: float, w: float, da: float, db: float) -> None:
    ta, tb = sync_times(da, db, t, w)
    assert 0.0 <= float(ta) < da + 1e-12
    assert 0.0 <= float(tb) < db + 1e-12
    np.testing.assert_allclose(ta / da, tb / db, atol=1e-12)


def test_sync_times_ends_follow_each_clip() -> None:
    t = np.linspace(0.0, 0.99, 7)
    ta, tb = sync_times(1.0, 2.0, t, 0.0)
    np.testing.assert_allclose(ta, t, atol=1e-12)
    np.testing.assert_allclose(tb, 2 * t, atol=1e-12)
    ta, tb = sync_times(1.0, 2.0, 2 * t, 1.0)
    np.testing.assert_allclose(tb, 2 * t, atol=1e-12)
    # halfway: a 1.5 s cycle
    ta, tb = sync_times(1.0, 2.0, 0.75, 0.5)
    np.testing.assert_allclose([ta, tb], [0.5, 1.0])
    with pytest.raises(ValidationError):
        sync_times(1.0, 2.0, 0.5, 1.5)


def test_playback() -> None:
    t = np.linspace(0.0, 2.0, 9)
    np.testing.assert_allclose(playback(t, 1.5, start=0.5), 0.5 + 1.5 * t)
    np.testing.assert_allclose(playback(t, np.full(9, 1.5), start=0.5), 0.5 + 1.5 * t)
    # a rate ramp from 0 to 2 over 2 s integrates to t^2 / 2
    np.testing.assert_allclose(playback(t, t), t**2 / 2, atol=1e-12)
    with pytest.raises(ValidationError):
        playback(t, np.ones(3))
    with pytest.raises(ValidationError):
        playback(t[::-1], np.ones(9))


def test_events_between() -> None:
    events = Events({"left": [0.1, 0.6], "right": (0.35,)})
    assert events.between(0.0, 0.4) == (("left", 0.1), ("right", 0.35))
    assert events.between(0.1, 0.6) == (("right", 0.35), ("left", 0.6))
    assert events.between(0.7, 0.9) == ()
    with pytest.raises(ValidationError):
        events.between(0.5, 0.2)


def test_events_loop_wrap() -> None:
    events = Events({"left": [0.1, 0.6], "right": (1.375,)}, duration=1.0)
    assert events.times["right"] == (0.375,)
    assert events.between(0.9, 0.2) == (("left", 0.1),)
    assert events.between(0.5, 2.2) == (
        ("left", 0.6),
        ("left", 0.1),
        ("right", 0.375),
        ("left", 0.6),
        ("left", 0.1),
    )
    assert events.between(0.3, 0.3) == ()
    with pytest.raises(ValidationError):
        Events({"x": [0.0]}, duration=-1.0)
    with pytest.raises(AttributeError):
        events.duration = 2.0
