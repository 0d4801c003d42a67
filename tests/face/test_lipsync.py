"""Lip sync: dominant viseme at midpoints, step bound, closed-form ramps, errors."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.errors import ValidationError
from armatura.face.lipsync import (
    MAX_STEP,
    MIN_DOMINANT_DURATION,
    TAU_MIN,
    lipsync,
    step_bound,
    viseme_weights,
)
from armatura.face.timings import Timings
from armatura.face.tracks import frame_times
from armatura.face.visemes import ARPABET, PHONEME_VISEME, VISEME_SETS

SETS = ("oculus", "rhubarb", "preston_blair")
L = 0.07  # the documented default smoothing window
G = 0.1  # the documented default coarticulation weight


def _timings(segments: list[tuple[str, float, float]], alphabet: str = "arpabet") -> Timings:
    """Intervals from (label, duration, gap before it)."""
    labels, starts, ends, t = [], [], [], 0.0
    for label, duration, gap in segments:
        t += gap
        labels.append(label)
        starts.append(t)
        t += duration
        ends.append(t)
    return Timings.from_arrays(labels, starts, ends, alphabet)  # type: ignore[arg-type]


def _channel(viseme_set: str, name: str) -> int:
    return VISEME_SETS[viseme_set].index(name)


segment_lists = st.lists(
    st.tuples(
        st.sampled_from((*ARPABET, "sil")),
        st.floats(0.040, 0.4),
        st.one_of(st.just(0.0), st.floats(0.0, 0.2)),
    ),
    min_size=1,
    max_size=12,
)


@settings(max_examples=60, deadline=None)
@given(segments=segment_lists, viseme_set=st.sampled_from(SETS))
def test_dominant_viseme_at_every_midpoint(segments, viseme_set) -> None:
    timings = _timings(segments)
    weights = viseme_weights(timings, timings.midpoints, viseme_set=viseme_set)
    names = VISEME_SETS[viseme_set]
    for row, label in zip(weights, timings.labels, strict=True):
        assert names[int(np.argmax(row))] == PHONEME_VISEME[viseme_set][label], (label, row)


def test_threshold_is_below_40ms() -> None:
    assert MIN_DOMINANT_DURATION == pytest.approx(L / (2 * (1 - G)))
    assert MIN_DOMINANT_DURATION < 0.040


def test_weak_phoneme_just_above_threshold_wins_against_strong_neighbours() -> None:
    d = MIN_DOMINANT_DURATION + 0.0005
    timings = _timings([("P", 1.0, 0.0), ("HH", d, 0.0), ("P", 1.0, 0.0)])
    row = viseme_weights(timings, timings.midpoints[1:2])[0]
    assert np.argmax(row) == _channel("oculus", "kk")


def test_phoneme_below_threshold_can_lose_closed_form() -> None:
    # coarticulation 0, no anticipation: the weight at the midpoint is d / L exactly
    timings = _timings([("P", 1.0, 0.0), ("HH", 0.02, 0.0), ("P", 1.0, 0.0)])
    row = viseme_weights(timings, timings.midpoints[1:2], coarticulation=0.0, anticipation=0.0)[0]
    assert row[_channel("oculus", "kk")] == pytest.approx(0.02 / L)
    assert row[_channel("oculus", "PP")] == pytest.approx(1 - 0.02 / L)


def test_cross_fade_is_linear_ramp_of_window_width() -> None:
    # one vowel from 0.2 to 0.6 s: its weight ramps linearly over L around each edge
    timings = _timings([("AA", 0.4, 0.2)])
    t = np.linspace(0.0, 0.8, 161)
    w = viseme_weights(timings, t, coarticulation=0.0, anticipation=0.0)
    expected = np.clip((t - (0.2 - L / 2)) / L, 0, 1) * np.clip(((0.6 + L / 2) - t) / L, 0, 1)
    np.testing.assert_allclose(w[:, _channel("oculus", "aa")], expected, atol=1e-12)
    np.testing.assert_allclose(w[:, _channel("oculus", "sil")], 1 - expected, atol=1e-12)


def test_dominance_term_matches_cohen_massaro_by_hand() -> None:
    # coarticulation 1: pure normalized dominance D = alpha * exp(-distance / tau)
    timings = _timings([("AA", 0.2, 0.0), ("P", 0.1, 0.0)])
    t = 0.1  # inside AA
    w = viseme_weights(timings, [t], coarticulation=1.0, anticipation=0.0)[0]
    d_aa = 1.0
    d_p = 3.0 * np.exp(-0.1 / TAU_MIN)
    d_sil = 2.0 * np.exp(-0.1 / 0.05) + 2.0 * np.exp(-0.2 / 0.05)  # before and after
    total = d_aa + d_p + d_sil
    assert w[_channel("oculus", "aa")] == pytest.approx(d_aa / total)
    assert w[_channel("oculus", "PP")] == pytest.approx(d_p / total)
    assert w[_channel("oculus", "sil")] == pytest.approx(d_sil / total)


def test_lip_closer_dominates_a_tongue_consonant_at_the_boundary() -> None:
    closing = _timings([("AA", 0.3, 0.0), ("P", 0.1, 0.0), ("AA", 0.3, 0.0)])
    tongue = _timings([("AA", 0.3, 0.0), ("K", 0.1, 0.0), ("AA", 0.3, 0.0)])
    w_p = viseme_weights(closing, [0.3], anticipation=0.0)[0, _channel("oculus", "PP")]
    w_k = viseme_weights(tongue, [0.3], anticipation=0.0)[0, _channel("oculus", "kk")]
    assert w_p > w_k


@pytest.mark.parametrize("viseme_set", SETS)
def test_lipsync_short_bilabial_closes(viseme_set) -> None:
    timings = _timings([("AA", 0.15, 0.1), ("P", 0.05, 0.0), ("AA", 0.15, 0.0)])
    row = viseme_weights(timings, timings.midpoints[1:2], viseme_set=viseme_set)[0]
    closed = PHONEME_VISEME[viseme_set]["P"]
    assert VISEME_SETS[viseme_set][int(np.argmax(row))] == closed
    assert row[_channel(viseme_set, closed)] > 0.5


@settings(max_examples=40, deadline=None)
@given(
    segments=st.lists(
        st.tuples(
            st.sampled_from((*ARPABET, "sil")),
            st.floats(0.001, 0.3),
            st.one_of(st.just(0.0), st.floats(0.0, 0.1)),
        ),
        min_size=1,
        max_size=15,
    ),
    fps=st.sampled_from((24.0, 30.0, 60.0)),
)
def test_step_bound_any_timings(segments, fps) -> None:
    timings = _timings(segments)
    tracks = lipsync(timings, fps=fps)
    steps = np.abs(np.diff(tracks.weights, axis=0))
    assert steps.max(initial=0.0) <= step_bound(fps) + 1e-12
    if fps == 30.0:
        assert steps.max(initial=0.0) <= MAX_STEP


def test_step_bound_value() -> None:
    assert step_bound(30.0) == pytest.approx(((1 - G) / L + G / (2 * TAU_MIN)) / 30)
    assert step_bound(30.0) <= MAX_STEP == 0.5


def test_step_bound_is_nearly_reached() -> None:
    # silence -> long vowel at coarticulation 0: the ramp rises 1/(L fps) per frame
    timings = _timings([("AA", 1.0, 0.5)])
    tracks = lipsync(timings, coarticulation=0.0, anticipation=0.0)
    assert np.abs(np.diff(tracks.weights, axis=0)).max() == pytest.approx(1 / (L * 30))


@settings(max_examples=30, deadline=None)
@given(segments=segment_lists, strength=st.floats(0.0, 1.0))
def test_weights_in_unit_interval_and_sum_to_one(segments, strength) -> None:
    tracks = lipsync(_timings(segments), strength=strength)
    assert tracks.weights.min() >= 0.0
    assert tracks.weights.max() <= 1.0
    np.testing.assert_allclose(tracks.weights.sum(axis=1), 1.0, atol=1e-12)


def test_strength_scales_non_silence_and_silence_takes_the_rest() -> None:
    timings = _timings([("HH", 0.08, 0.1), ("EH", 0.1, 0.0), ("L", 0.06, 0.0), ("OW", 0.2, 0.0)])
    t = np.linspace(0, 0.7, 50)
    full = viseme_weights(timings, t)
    half = viseme_weights(timings, t, strength=0.5)
    sil = _channel("oculus", "sil")
    others = [c for c in range(full.shape[1]) if c != sil]
    np.testing.assert_allclose(half[:, others], 0.5 * full[:, others], atol=1e-12)
    np.testing.assert_allclose(half[:, sil], 1 - 0.5 * (1 - full[:, sil]), atol=1e-12)
    mids = viseme_weights(timings, timings.midpoints, strength=0.3)
    got = [VISEME_SETS["oculus"][others[int(np.argmax(r[others]))]] for r in mids]
    assert got == ["kk", "E", "nn", "oh"]


def test_anticipation_is_a_time_shift() -> None:
    timings = _timings([("M", 0.1, 0.1), ("AA", 0.2, 0.0)])
    t = np.linspace(0, 0.5, 40)
    shifted = viseme_weights(timings, t, anticipation=0.02)
    plain = viseme_weights(timings, t + 0.02, anticipation=0.0)
    np.testing.assert_allclose(shifted, plain, atol=1e-12)


def test_silence_at_start_and_end() -> None:
    timings = _timings([("sil", 0.3, 0.0), ("B", 0.08, 0.0), ("AY", 0.25, 0.0)])
    tracks = lipsync(timings, tail=0.3)
    sil = _channel("oculus", "sil")
    assert np.argmax(tracks.weights[0]) == sil
    assert np.argmax(tracks.weights[-1]) == sil
    assert tracks.weights[0, sil] == pytest.approx(1.0, abs=1e-3)
    assert tracks.weights[-1, sil] == pytest.approx(1.0, abs=1e-3)


def test_gap_between_intervals_is_silence() -> None:
    timings = _timings([("AA", 0.2, 0.0), ("AA", 0.2, 0.4)])
    row = viseme_weights(timings, [0.4])[0]
    assert np.argmax(row) == _channel("oculus", "sil")


def test_lipsync_channels_and_frames() -> None:
    timings = _timings([("HH", 0.1, 0.0), ("AY", 0.2, 0.0)])
    for viseme_set in SETS:
        tracks = lipsync(timings, viseme_set=viseme_set, fps=24.0, tail=0.25)
        assert tracks.names == VISEME_SETS[viseme_set]
        np.testing.assert_array_equal(tracks.times, frame_times(0.3 + 0.25, 24.0))
        np.testing.assert_allclose(
            tracks.weights, viseme_weights(timings, tracks.times, viseme_set=viseme_set)
        )


def test_empty_timings_are_all_silence() -> None:
    tracks = lipsync(Timings.from_arrays([], [], []))
    assert tracks.times.size == 4  # 0 .. 0.1 s at 30 fps
    np.testing.assert_allclose(tracks.channel("sil"), 1.0)


def test_zero_length_interval_is_accepted() -> None:
    timings = _timings([("AA", 0.2, 0.0), ("T", 0.0, 0.0), ("AA", 0.2, 0.0)])
    w = viseme_weights(timings, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(w.sum(axis=1), 1.0)


@pytest.mark.parametrize(
    ("shape", "oculus"), [("X", "sil"), ("A", "PP"), ("D", "aa"), ("F", "ou"), ("G", "FF")]
)
def test_rhubarb_timings(shape, oculus) -> None:
    timings = _timings([("X", 0.2, 0.0), (shape, 0.12, 0.0), ("C", 0.1, 0.0)], "rhubarb")
    row = viseme_weights(timings, timings.midpoints[1:2])[0]
    assert VISEME_SETS["oculus"][int(np.argmax(row))] == oculus
    same = viseme_weights(timings, timings.midpoints, viseme_set="rhubarb")
    assert [VISEME_SETS["rhubarb"][int(np.argmax(r))] for r in same] == ["X", shape, "C"]


def test_unknown_arpabet_label_names_label_and_index() -> None:
    timings = _timings([("AA", 0.1, 0.0), ("QQ", 0.1, 0.0)])
    with pytest.raises(ValidationError, match=r"labels\[1\].*'QQ'"):
        lipsync(timings)


def test_unknown_rhubarb_label_names_label_and_index() -> None:
    timings = _timings([("A", 0.1, 0.0), ("B", 0.1, 0.0), ("Q", 0.1, 0.0)], "rhubarb")
    with pytest.raises(ValidationError, match=r"labels\[2\].*'Q'"):
        viseme_weights(timings, [0.0])


_GOOD = _timings([("AA", 0.1, 0.0)])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"viseme_set": "disney"}, "viseme_set"),
        ({"strength": 1.5}, "strength"),
        ({"strength": float("nan")}, "strength"),
        ({"anticipation": -0.01}, "anticipation"),
        ({"anticipation": 0.05}, "anticipation"),
        ({"smoothing": 0.0}, "smoothing"),
        ({"smoothing": float("inf")}, "smoothing"),
        ({"coarticulation": 2.0}, "coarticulation"),
    ],
)
def test_bad_options(kwargs, message) -> None:
    with pytest.raises(ValidationError, match=message):
        viseme_weights(_GOOD, [0.0], **kwargs)
    with pytest.raises(ValidationError, match=message):
        lipsync(_GOOD, **kwargs)


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan")])
def test_bad_fps(fps) -> None:
    with pytest.raises(ValidationError, match="fps"):
        lipsync(_GOOD, fps=fps)


def test_bad_tail() -> None:
    with pytest.raises(ValidationError, match="tail"):
        lipsync(_GOOD, tail=-0.1)


def test_bad_times() -> None:
    with pytest.raises(ValidationError, match="times"):
        viseme_weights(_GOOD, [[0.0, 0.1]])
    with pytest.raises(ValidationError, match="times"):
        viseme_weights(_GOOD, [0.0, float("nan")])


def test_not_timings() -> None:
    with pytest.raises(ValidationError, match="timings"):
        lipsync(["AA"])  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="timings"):
        viseme_weights(None, [0.0])  # type: ignore[arg-type]


def _dense_reference(timings: Timings, t: np.ndarray) -> np.ndarray:
    """The module docstring's formula over every segment (no locality), oculus set."""
    from armatura.face.lipsync import DOMINANCE
    from armatura.face.visemes import VOWELS

    def klass(p: str) -> str:
        if p == "sil":
            return "silence"
        if p in {"P", "B", "M", "F", "V"}:
            return "labial"
        if p in {"W", "R", "SH", "ZH", "CH", "JH"}:
            return "rounding"
        return "vowel" if p in VOWELS else "tongue"

    segs = [(-np.inf, float(timings.starts[0]), "sil")]
    for i, p in enumerate(timings.labels):
        segs.append((float(timings.starts[i]), float(timings.ends[i]), p))
        nxt = float(timings.starts[i + 1]) if i + 1 < len(timings) else np.inf
        if nxt > timings.ends[i]:
            segs.append((float(timings.ends[i]), nxt, "sil"))
    names = VISEME_SETS["oculus"]
    out = np.zeros((t.size, len(names)))
    dom_sum = np.zeros(t.size)
    dom = np.zeros((t.size, len(names)))
    u = t + 0.01  # default anticipation
    for a, b, p in segs:
        k = names.index(PHONEME_VISEME["oculus"][p])
        alpha, growth, cap = DOMINANCE[klass(p)]
        tau = (
            min(TAU_MIN + growth * (b - a), max(cap, TAU_MIN))
            if np.isfinite(b - a)
            else max(cap, TAU_MIN)
        )
        out[:, k] += (
            (1 - G) * np.clip(np.minimum(b, u + L / 2) - np.maximum(a, u - L / 2), 0, None) / L
        )
        d = alpha * np.exp(-np.maximum(np.maximum(a - u, u - b), 0.0) / tau)
        dom[:, k] += d
        dom_sum += d
    return out + G * dom / dom_sum[:, None]


def test_long_lines_match_the_dense_formula() -> None:
    rng = np.random.default_rng(7)
    count = 3000  # about four minutes of speech
    durations = rng.uniform(0.03, 0.2, count)
    gaps = np.where(rng.uniform(size=count) < 0.1, rng.uniform(0.0, 0.5, count), 0.0)
    ends = np.cumsum(durations + gaps)
    labels = [str(p) for p in rng.choice(np.array([*ARPABET, "sil"]), count)]
    timings = Timings.from_arrays(labels, ends - durations, ends)
    t = np.sort(rng.uniform(-1.0, float(ends[-1]) + 1.0, 400))
    np.testing.assert_allclose(viseme_weights(timings, t), _dense_reference(timings, t), atol=1e-12)
