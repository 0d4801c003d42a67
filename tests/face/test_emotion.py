"""Emotion presets against hand-written FACS prototypes; blends, ramps and parsing."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from armatura.errors import ValidationError
from armatura.face.arkit import ARKIT_BLENDSHAPES, mirror_name
from armatura.face.emotion import (
    EMOTION_CHANNELS,
    EMOTIONS,
    au_weights,
    emotion_tracks,
    emotion_weights,
    parse_emotion,
)


def _both(stem: str) -> set[str]:
    return {stem + "Left", stem + "Right"}


# Ekman & Friesen's EMFACS prototypes spelled out by hand, AU by AU, in ARKit names
EXPECTED = {
    "joy": _both("cheekSquint") | _both("mouthSmile"),  # AU6 + AU12
    "sadness": {"browInnerUp"} | _both("browDown") | _both("mouthFrown"),  # AU1 + 4 + 15
    "surprise": {"browInnerUp", "jawOpen"} | _both("browOuterUp") | _both("eyeWide"),
    "fear": {"browInnerUp", "jawOpen"}
    | _both("browOuterUp")
    | _both("browDown")
    | _both("eyeWide")
    | _both("eyeSquint")
    | _both("mouthStretch"),  # AU1 + 2 + 4 + 5 + 7 + 20 + 26
    "anger": _both("browDown") | _both("eyeWide") | _both("eyeSquint") | _both("mouthPress"),
    "disgust": _both("noseSneer") | _both("mouthFrown") | _both("mouthLowerDown"),
    "neutral": set(),
}

names = st.sampled_from([e for e in EMOTIONS if e != "neutral"])


def _vector(weights: dict[str, float]) -> np.ndarray:
    return np.array([weights[c] for c in EMOTION_CHANNELS])


def test_emotion_names() -> None:
    assert set(EMOTIONS) == set(EXPECTED)


@pytest.mark.parametrize("emotion", sorted(EXPECTED))
def test_preset_drives_exactly_its_action_units(emotion: str) -> None:
    weights = emotion_weights(emotion)
    active = {n for n, w in weights.items() if w > 0}
    assert active == EXPECTED[emotion]
    assert set(weights) <= set(ARKIT_BLENDSHAPES)
    assert all(0.0 <= w <= 1.0 for w in weights.values())


@pytest.mark.parametrize("emotion", sorted(EXPECTED))
def test_preset_is_symmetric(emotion: str) -> None:
    weights = emotion_weights(emotion)
    for name, w in weights.items():
        assert weights.get(mirror_name(name), 0.0) == w


def test_neutral_is_all_zero() -> None:
    assert set(emotion_weights("neutral").values()) == {0.0}


def test_surprise_upper_lid_is_intensity_b() -> None:
    # FACS intensity B ("slight") is 0.4 on our A..E = 0.2..1.0 scale
    assert emotion_weights("surprise")["eyeWideLeft"] == pytest.approx(0.4)


def test_au_weights() -> None:
    assert au_weights({12: 0.5}) == {"mouthSmileLeft": 0.5, "mouthSmileRight": 0.5}
    assert au_weights({1: 0.7, 26: 2.0}) == {"jawOpen": 1.0, "browInnerUp": 0.7}
    with pytest.raises(ValidationError, match="AU"):
        au_weights({12: -1.0})
    with pytest.raises(ValidationError, match="action units"):
        au_weights({99: 1.0})


@given(names, names, st.floats(0.0, 0.5), st.floats(0.0, 0.5))
def test_blend_is_linear(a: str, b: str, x: float, y: float) -> None:
    assume(a != b)  # a mapping holds each name once
    blended = _vector(emotion_weights({a: x, b: y}))
    expected = x * _vector(emotion_weights(a)) + y * _vector(emotion_weights(b))
    assert blended == pytest.approx(expected, abs=1e-12)


def test_blend_clamps() -> None:
    w = emotion_weights("joy:2+surprise:1")
    assert max(w.values()) == 1.0
    assert w["mouthSmileLeft"] == 1.0 and w["cheekSquintLeft"] == 1.0


def test_spec_forms_agree() -> None:
    assert emotion_weights("joy") == emotion_weights({"joy": 1.0})
    assert emotion_weights("joy:0.6+surprise:0.4") == emotion_weights({"joy": 0.6, "surprise": 0.4})
    assert emotion_weights("happy") == emotion_weights("joy")  # motion.style's name
    assert emotion_weights(" Sad : 0.5 ") == emotion_weights({"sadness": 0.5})


def test_parse_emotion() -> None:
    assert parse_emotion("joy") == {"joy": 1.0}
    assert parse_emotion("joy:0.6+surprise:0.4") == {"joy": 0.6, "surprise": 0.4}
    assert parse_emotion("anger:0.25+angry:0.25") == {"anger": 0.5}
    assert parse_emotion("fear:0") == {"fear": 0.0}
    assert emotion_weights("joy:0.3+joy:0.2") == emotion_weights("joy:0.5")


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("glee", "expected one of neutral, joy, sadness"),
        ("joy:abc", "number"),
        ("joy:", "number"),
        ("joy:-0.5", ">= 0"),
        ("joy:nan", ">= 0"),
        ("joy:inf", ">= 0"),
        ("", "name"),
        ("joy+", "name"),
        (":0.5", "name"),
    ],
)
def test_parse_emotion_rejects(spec: str, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        parse_emotion(spec)


def test_parse_emotion_rejects_non_string() -> None:
    with pytest.raises(ValidationError, match="string"):
        parse_emotion(3)  # type: ignore[arg-type]


def test_emotion_weights_rejects_bad_mapping() -> None:
    with pytest.raises(ValidationError, match="expected one of"):
        emotion_weights({"glee": 1.0})
    with pytest.raises(ValidationError, match=">= 0"):
        emotion_weights({"joy": -1.0})
    with pytest.raises(ValidationError, match="mapping"):
        emotion_weights(["joy"])  # type: ignore[arg-type]


def test_intensity_zero_gives_zeros() -> None:
    times = np.linspace(0.0, 2.0, 21)
    assert np.all(emotion_tracks(times, "anger", intensity=0.0).weights == 0.0)
    assert np.all(emotion_tracks(times, "joy:0").weights == 0.0)
    assert np.all(emotion_tracks(times, "neutral").weights == 0.0)


def test_constant_intensity_ramps_in_and_out() -> None:
    times = np.linspace(0.0, 3.0, 601)  # 5 ms steps: 0.075 s is frame 15
    tracks = emotion_tracks(times, "joy", intensity=0.8, attack=0.3, release=0.5)
    assert tracks.names == EMOTION_CHANNELS
    smile = tracks.channel("mouthSmileLeft")  # preset weight 1.0
    assert smile[0] == 0.0 and smile[-1] == pytest.approx(0.0, abs=1e-12)
    # smoothstep 3u^2 - 2u^3 at u = 0.25 and 0.5 of the attack, hand-computed
    assert smile[15] == pytest.approx(0.8 * 0.15625)
    assert smile[30] == pytest.approx(0.4)
    assert np.allclose(smile[(times >= 0.3) & (times <= 2.5)], 0.8)
    assert np.all(np.diff(smile[times <= 0.3]) >= 0)
    assert np.all(np.diff(smile[times >= 2.5]) <= 0)
    cheek = tracks.channel("cheekSquintLeft")
    assert np.allclose(cheek, 0.6 * smile)  # AU6 at 0.6 of AU12


def test_short_clip_shrinks_ramps() -> None:
    times = np.linspace(0.0, 0.4, 401)  # shorter than attack + release = 0.8
    smile = emotion_tracks(times, "joy").channel("mouthSmileLeft")
    assert smile.max() == pytest.approx(1.0, abs=1e-6)
    assert int(np.argmax(smile)) == 150  # peak where the attack (0.15 s after scaling) ends
    assert smile[0] == 0.0 and smile[-1] == pytest.approx(0.0, abs=1e-12)


def test_single_frame() -> None:
    tracks = emotion_tracks([1.0], "disgust")
    assert tracks.weights[0] == pytest.approx(_vector(emotion_weights("disgust")))


def test_no_ramps_equals_weights() -> None:
    tracks = emotion_tracks(np.linspace(0, 1, 5), "fear:0.7", attack=0.0, release=0.0)
    assert np.allclose(tracks.weights, _vector(emotion_weights("fear:0.7")))


def test_array_intensity() -> None:
    times = np.linspace(0.0, 1.0, 11)
    intensity = np.linspace(0.0, 2.0, 11)
    tracks = emotion_tracks(times, "sadness", intensity=intensity)
    preset = _vector(emotion_weights("sadness"))
    assert np.allclose(tracks.weights, np.clip(intensity[:, None] * preset, 0.0, 1.0))


def test_keyframe_intensity() -> None:
    times = np.linspace(0.0, 4.0, 401)
    keys = [(1.0, 0.0), (2.0, 1.0), (3.0, 0.5)]
    brow = emotion_tracks(times, "surprise", intensity=keys).channel("browInnerUp")  # AU1 1.0
    at = {round(t, 2): w for t, w in zip(times, brow, strict=True)}
    assert at[0.0] == 0.0 and at[1.0] == 0.0
    assert at[1.5] == pytest.approx(0.5)  # smoothstep midpoint
    assert at[2.0] == pytest.approx(1.0)
    assert at[2.5] == pytest.approx(0.75)
    assert at[3.0] == pytest.approx(0.5) and at[4.0] == pytest.approx(0.5)


def test_single_keyframe_is_constant() -> None:
    brow = emotion_tracks([0.0, 1.0], "surprise", intensity=[(0.5, 0.3)]).channel("browInnerUp")
    assert brow == pytest.approx([0.3, 0.3])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"intensity": -1.0}, ">= 0"),
        ({"intensity": np.ones(3)}, r"shape \(T=5,\)"),
        ({"intensity": [(1.0, 0.5), (0.5, 0.2)]}, "increasing"),
        ({"intensity": np.ones((2, 3))}, "keyframes"),
        ({"intensity": "loud"}, "intensity"),
        ({"attack": -0.1}, "attack"),
        ({"release": float("nan")}, "release"),
    ],
)
def test_emotion_tracks_rejects(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        emotion_tracks(np.linspace(0, 1, 5), "joy", **kwargs)  # type: ignore[arg-type]


def test_emotion_tracks_rejects_2d_times() -> None:
    with pytest.raises(ValidationError, match="times"):
        emotion_tracks(np.zeros((2, 2)), "joy")
