"""Emotional styles, measured from FK positions: posture, tempo, amplitude and bounce."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.anim import Clip, sample
from armatura.errors import ValidationError
from armatura.motion import (
    EMOTIONS,
    GaitParams,
    apply_style,
    blend_emotions,
    generate_gait,
    humanoid_skeleton,
    styled_gait_params,
)
from armatura.skeleton import Skeleton, local_to_model


def positions(clip: Clip, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(clip.start, clip.end + 1e-9, 1.0 / 60.0)
    return t, local_to_model(skeleton, sample(clip, skeleton, t))[..., :3, 3]


def measure(clip: Clip, skeleton: Skeleton) -> dict[str, float]:
    """Posture, tempo, amplitude and bounce figures of a walk, all from FK positions."""
    t, p = positions(clip, skeleton)
    j = {n: p[:, skeleton.index(n)] for n in skeleton.names}
    toes = j["LeftToes"]
    down = np.flatnonzero(toes[:, 1] <= toes[:, 1].min() + 5e-4)
    onsets = down[np.flatnonzero(np.diff(down, prepend=-10) > 1)]
    onsets = onsets[onsets > 0]
    return {
        "head_height": float(np.mean(j["Head"][:, 1] - j["Hips"][:, 1])),
        "head_forward": float(np.mean(j["Head"][:, 2] - j["Hips"][:, 2])),
        "shoulder_height": float(np.mean(j["LeftUpperArm"][:, 1] - j["Chest"][:, 1])),
        "cycle": float(np.mean(np.diff(t[onsets]))),
        "arm_range": float(np.ptp(j["LeftHand"][:, 2] - j["Hips"][:, 2])),
        "bounce": float(np.ptp(j["Hips"][:, 1])),
    }


@pytest.fixture(scope="module")
def skeleton() -> Skeleton:
    return humanoid_skeleton()


@pytest.fixture(scope="module")
def base(skeleton: Skeleton) -> Clip:
    return generate_gait(skeleton, GaitParams(speed=1.3), duration=3.0)


@pytest.fixture(scope="module")
def neutral(base: Clip, skeleton: Skeleton) -> dict[str, float]:
    return measure(base, skeleton)


def styled(base: Clip, skeleton: Skeleton, name: str) -> dict[str, float]:
    return measure(apply_style(base, skeleton, name, 1.0), skeleton)


def test_sad_is_lower_more_flexed_and_slower(
    base: Clip, skeleton: Skeleton, neutral: dict[str, float]
) -> None:
    m = styled(base, skeleton, "sad")
    assert m["head_height"] < neutral["head_height"] - 0.01
    assert m["head_forward"] > neutral["head_forward"] + 0.02
    assert m["cycle"] > 1.15 * neutral["cycle"]
    assert m["arm_range"] < neutral["arm_range"]


def test_angry_is_faster_and_larger(
    base: Clip, skeleton: Skeleton, neutral: dict[str, float]
) -> None:
    m = styled(base, skeleton, "angry")
    assert m["cycle"] < 0.9 * neutral["cycle"]
    assert m["arm_range"] > 1.2 * neutral["arm_range"]


def test_happy_is_upright_and_bouncier(
    base: Clip, skeleton: Skeleton, neutral: dict[str, float]
) -> None:
    m = styled(base, skeleton, "happy")
    assert m["head_height"] > neutral["head_height"]
    assert m["head_forward"] < neutral["head_forward"]
    assert m["bounce"] > 1.3 * neutral["bounce"]


def test_afraid_raises_the_shoulders_and_shrinks(
    base: Clip, skeleton: Skeleton, neutral: dict[str, float]
) -> None:
    m = styled(base, skeleton, "afraid")
    assert m["shoulder_height"] > neutral["shoulder_height"] + 0.01
    assert m["arm_range"] < 0.8 * neutral["arm_range"]


def test_intensity_zero_and_neutral_keep_the_motion(base: Clip, skeleton: Skeleton) -> None:
    _, p = positions(base, skeleton)
    for emotion, intensity in (("sad", 0.0), ("neutral", 1.0)):
        _, q = positions(apply_style(base, skeleton, emotion, intensity), skeleton)
        assert np.abs(q - p).max() < 1e-6


def test_intensity_is_graded(base: Clip, skeleton: Skeleton, neutral: dict[str, float]) -> None:
    half = measure(apply_style(base, skeleton, {"sad": 0.5}), skeleton)
    full = measure(apply_style(base, skeleton, "sad"), skeleton)
    assert full["head_height"] < half["head_height"] < neutral["head_height"]
    assert apply_style(base, skeleton, "sad").end == pytest.approx(base.end / EMOTIONS["sad"].tempo)


def test_blend_emotions() -> None:
    sad = EMOTIONS["sad"]
    b = blend_emotions({"sad": 0.7})
    assert b.tempo == pytest.approx(1.0 + 0.7 * (sad.tempo - 1.0))
    assert b.head_flexion == pytest.approx(0.7 * sad.head_flexion)
    mix = blend_emotions({"sad": 0.5, "happy": 0.5})
    assert mix.bounce == pytest.approx(
        1.0 + 0.5 * (sad.bounce - 1) + 0.5 * (EMOTIONS["happy"].bounce - 1)
    )
    assert sad.scaled(1.0).tempo == pytest.approx(sad.tempo)
    with pytest.raises(ValidationError):
        blend_emotions({"bored": 1.0})
    with pytest.raises(ValidationError):
        blend_emotions({"sad": -1.0})


def test_styled_gait_params_drive_the_generator(skeleton: Skeleton) -> None:
    params = GaitParams(speed=1.3)
    sad = styled_gait_params(params, "sad")
    angry = styled_gait_params(params, "angry")
    assert sad.speed < params.speed < angry.speed
    base = measure(generate_gait(skeleton, params, duration=3.0), skeleton)
    m_sad = measure(generate_gait(skeleton, sad, duration=3.0), skeleton)
    m_angry = measure(generate_gait(skeleton, angry, duration=3.0), skeleton)
    m_afraid = measure(
        generate_gait(skeleton, styled_gait_params(params, "afraid"), duration=3.0), skeleton
    )
    assert m_sad["cycle"] > base["cycle"] > m_angry["cycle"]
    assert m_sad["head_height"] < base["head_height"]
    assert m_angry["arm_range"] > base["arm_range"] > m_sad["arm_range"]
    assert m_afraid["shoulder_height"] > base["shoulder_height"]
