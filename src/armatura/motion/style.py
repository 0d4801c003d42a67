"""Emotional style: posture, amplitude, tempo, jerkiness and bounce as data and transforms.

Presets follow the usual findings on emotional gait (Montepare 1987, Roether 2009, Gross
2012): sad is slow, collapsed (head and trunk flexed) and small; angry fast, wide and heavy;
happy bouncy and upright; afraid tense (shoulders raised), withdrawn and small. See
``docs/gait.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from armatura._checks import Float
from armatura.anim import Channel, ChannelPath, Clip, Track, sample, sample_weights
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.motion.gait import GaitParams
from armatura.motion.humanoid import joints_named, pre_rotate
from armatura.skeleton import Skeleton, model_positions

__all__ = ["EMOTIONS", "Emotion", "apply_style", "blend_emotions", "styled_gait_params"]

_X = np.array([1.0, 0.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])
_NUMERIC = (
    "head_flexion",
    "spine_flexion",
    "shoulder_raise",
    "arm_swing",
    "stride_scale",
    "amplitude",
    "tempo",
    "jerkiness",
    "bounce",
)


@dataclass(frozen=True, slots=True)
class Emotion:
    """A style: posture offsets (radians: ``head_flexion`` and ``spine_flexion`` forward,
    ``shoulder_raise``), scales (``arm_swing``, ``stride_scale``, ``amplitude`` of rotations
    about the mean pose, ``tempo`` > 1 faster, ``bounce`` of the vertical root motion) and
    ``jerkiness`` in ``[0, 1]`` (0 smooth, 1 hold-and-snap easing)."""

    name: str = "neutral"
    head_flexion: float = 0.0
    spine_flexion: float = 0.0
    shoulder_raise: float = 0.0
    arm_swing: float = 1.0
    stride_scale: float = 1.0
    amplitude: float = 1.0
    tempo: float = 1.0
    jerkiness: float = 0.0
    bounce: float = 1.0

    def __post_init__(self) -> None:
        for f in _NUMERIC:
            if not np.isfinite(getattr(self, f)):
                raise ValidationError(f"{f}: expected a finite number, got {getattr(self, f)}")
        for f in ("arm_swing", "stride_scale", "amplitude", "bounce"):
            if getattr(self, f) < 0.0:
                raise ValidationError(f"{f}: expected a scale >= 0, got {getattr(self, f)}")
        if self.tempo <= 0.0:
            raise ValidationError(f"tempo: expected a positive number, got {self.tempo}")
        if not 0.0 <= self.jerkiness <= 1.0:
            raise ValidationError(f"jerkiness: expected a number in [0, 1], got {self.jerkiness}")

    def scaled(self, intensity: float) -> Emotion:
        """``neutral + intensity * (self - neutral)``; ``intensity`` in ``[0, 1]`` or beyond."""
        return blend_emotions({self: intensity})


NEUTRAL = Emotion()
EMOTIONS: dict[str, Emotion] = {
    "neutral": NEUTRAL,
    "sad": Emotion("sad", 0.40, 0.22, -0.05, 0.45, 0.80, 0.70, 0.78, 0.0, 0.5),
    "angry": Emotion("angry", 0.08, 0.10, 0.06, 1.45, 1.15, 1.35, 1.22, 0.55, 1.25),
    "happy": Emotion("happy", -0.12, -0.08, 0.0, 1.25, 1.10, 1.15, 1.10, 0.1, 1.7),
    "afraid": Emotion("afraid", 0.15, 0.12, 0.30, 0.50, 0.80, 0.70, 1.05, 0.4, 0.7),
}
"""The presets by name."""

EmotionLike = Emotion | str | Mapping[str | Emotion, float]


def _emotion(e: Emotion | str) -> Emotion:
    if isinstance(e, Emotion):
        return e
    if e not in EMOTIONS:
        raise ValidationError(f"emotion: expected one of {', '.join(EMOTIONS)}, got {e!r}")
    return EMOTIONS[e]


def blend_emotions(weights: Mapping[str | Emotion, float], *, intensity: float = 1.0) -> Emotion:
    """``neutral + intensity * sum_i w_i (e_i - neutral)``: ``{'sad': 0.7}`` is sad at 70%.

    Keys are preset names or :class:`Emotion` values; weights are >= 0.
    """
    if not np.isfinite(intensity) or intensity < 0.0:
        raise ValidationError(f"intensity: expected a number >= 0, got {intensity}")
    values = {f: getattr(NEUTRAL, f) for f in _NUMERIC}
    names = []
    for key, w in weights.items():
        if not np.isfinite(w) or w < 0.0:
            raise ValidationError(f"weights: expected numbers >= 0, got {w} for {key!r}")
        e = _emotion(key)
        names.append(f"{e.name}:{w:g}")
        for f in _NUMERIC:
            values[f] += intensity * w * (getattr(e, f) - getattr(NEUTRAL, f))
    values["tempo"] = max(values["tempo"], 0.05)
    values["jerkiness"] = float(np.clip(values["jerkiness"], 0.0, 1.0))
    for f in ("arm_swing", "stride_scale", "amplitude", "bounce"):
        values[f] = max(values[f], 0.0)
    return Emotion("+".join(names) or "neutral", **values)


def _resolve(emotion: EmotionLike, intensity: float) -> Emotion:
    if isinstance(emotion, Mapping):
        return blend_emotions(emotion, intensity=intensity)
    return blend_emotions({_emotion(emotion): 1.0}, intensity=intensity)


def styled_gait_params(
    params: GaitParams, emotion: EmotionLike, intensity: float = 1.0, *, leg_length: float = 0.9
) -> GaitParams:
    """``params`` restyled: cadence times ``tempo``, stride times ``stride_scale`` (so speed
    changes by both), arm swing, bounce and posture from ``emotion`` at ``intensity``.
    ``leg_length`` (m, hip to ground) resolves the defaults of ``params``."""
    e = _resolve(emotion, intensity)
    g = params.resolve(leg_length)
    stride = g.stride_length * e.stride_scale
    cadence = g.cadence * e.tempo
    return replace(
        params,
        speed=stride * cadence / 2.0,
        stride_length=stride,
        cadence=None,
        step_height=g.step_height * e.stride_scale,
        arm_swing=params.arm_swing * e.arm_swing,
        torso_lean=g.torso_lean + e.spine_flexion,
        bounce=g.bounce * e.bounce,
        head_flexion=params.head_flexion + e.head_flexion,
        shoulder_raise=params.shoulder_raise + e.shoulder_raise,
    )


def _mean_rotation(q: Float) -> Float:
    """A normalized sign-aligned average of rotations ``(T, 4)``."""
    aligned = np.where((q @ q[0] < 0.0)[:, None], -q, q)
    return quat.normalize(aligned.mean(axis=0))


def _warp(u: Float, start: float, end: float, jerkiness: float) -> Float:
    """Source times: within windows of about 0.15 s, ease between keys (hold, then snap)."""
    if jerkiness <= 0.0 or end <= start:
        return u
    count = max(round((end - start) / 0.15), 1)
    width = (end - start) / count
    x = (u - start) / width
    k = np.minimum(np.floor(x), count - 1)
    f = x - k
    eased = f * f * f * (f * (6.0 * f - 15.0) + 10.0)
    return start + width * (k + (1.0 - jerkiness) * f + jerkiness * eased)


def apply_style(
    clip: Clip,
    skeleton: Skeleton,
    emotion: EmotionLike,
    intensity: float = 1.0,
    *,
    fps: float = 60.0,
) -> Clip:
    """``clip`` with ``emotion`` at ``intensity``, resampled at ``fps`` (linear keys).

    Rotations of non-root joints scale about the clip's mean rotation by ``amplitude`` (arm
    joints also by ``arm_swing``); the root's vertical motion about its mean by ``bounce``;
    spine, neck, head and shoulder joints (found by name) get posture offsets; ``jerkiness``
    eases time within short windows; ``tempo`` divides every key time. Channels of joints not
    in ``skeleton`` are dropped; morph weights are resampled and retimed.
    """
    e = _resolve(emotion, intensity)
    if not np.isfinite(fps) or fps <= 0.0:
        raise ValidationError(f"fps: expected a positive number, got {fps}")
    start, end = clip.start, clip.end
    n = max(int(np.ceil((end - start) * fps - 1e-9)), 1)
    u = np.linspace(start, end, n + 1)
    src = _warp(u, start, end, e.jerkiness)
    pose = sample(clip, skeleton, src, strict=False)
    rot, translation = pose.rotation, pose.translation
    animated = {(c.target, c.path) for c in clip.channels}
    roots = {int(r) for r in skeleton.roots}
    arms = set(joints_named(skeleton, "arm"))
    for j, joint in enumerate(skeleton.names):
        if j in roots or (joint, "rotation") not in animated:
            continue
        scale = e.amplitude * (e.arm_swing if j in arms else 1.0)
        mean = _mean_rotation(rot[:, j])
        delta = quat.log(quat.multiply(quat.conjugate(mean), rot[:, j]))
        rot[:, j] = quat.multiply(mean, quat.exp(scale * delta))
    for j in roots:
        y = translation[:, j, 1]
        translation[:, j, 1] = y.mean() + e.bounce * (y - y.mean())
    touched = _posture(skeleton, rot, e)
    times = start + (u - start) / e.tempo
    channels = []
    arrays: tuple[tuple[ChannelPath, Float], ...] = (
        ("translation", translation),
        ("rotation", rot),
    )
    for j, joint in enumerate(skeleton.names):
        for path, values in arrays:
            if (joint, path) in animated or (path == "rotation" and j in touched):
                channels.append(Channel(joint, path, Track(times, values[:, j])))
        if (joint, "scale") in animated:
            channels.append(Channel(joint, "scale", Track(times, pose.scale[:, j])))
    for target, w in sample_weights(clip, src).items():
        channels.append(Channel(target, "weights", Track(times, w)))
    return Clip(f"{clip.name}:{e.name}", tuple(channels))


def _posture(skeleton: Skeleton, rot: Float, e: Emotion) -> set[int]:
    """Posture offsets in place on ``rot (T, J, 4)``; returns the joints changed."""
    touched: set[int] = set()
    ones = np.ones(rot.shape[0])
    rest_x = model_positions(skeleton)[:, 0]  # the left side is +X
    spine = joints_named(skeleton, "spine", "chest")
    for j in spine:
        pre_rotate(skeleton, rot, j, _X, e.spine_flexion / len(spine) * ones)
        touched.add(j)
    neck_head = joints_named(skeleton, "neck") + joints_named(skeleton, "head")
    for j in neck_head:
        pre_rotate(skeleton, rot, j, _X, e.head_flexion / len(neck_head) * ones)
        touched.add(j)
    for j in joints_named(skeleton, "shoulder", "clavicle"):
        side = 1.0 if rest_x[j] >= 0.0 else -1.0
        pre_rotate(skeleton, rot, j, _Z, side * e.shoulder_raise * ones)
        touched.add(j)
    return touched
