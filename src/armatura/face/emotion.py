"""Facial expressions of the basic emotions as ARKit blendshape weights, from FACS action units.

**Prototypes.** Each emotion is the EMFACS prototype of Ekman & Friesen (Friesen & Ekman 1983,
*EMFACS-7*; Ekman, Friesen & Hager 2002, *FACS Investigator's Guide*, table 10-1), written as
action units (AUs) with a weight in [0, 1]:

============  =================================  =======================================
emotion       action units                       weights
============  =================================  =======================================
joy           6 + 12                             6: 0.6, 12: 1.0
sadness       1 + 4 + 15                         1: 0.8, 4: 0.5, 15: 0.7
surprise      1 + 2 + 5B + 26                    1: 1.0, 2: 1.0, 5: 0.4, 26: 0.5
fear          1 + 2 + 4 + 5 + 7 + 20 + 26        1: 0.8, 2: 0.6, 4: 0.5, 5: 0.8, 7: 0.4,
                                                 20: 0.7, 26: 0.3
anger         4 + 5 + 7 + 23                     4: 1.0, 5: 0.5, 7: 0.7, 23: 0.7
disgust       9 + 15 + 16                        9: 0.9, 15: 0.5, 16: 0.4
neutral       (none)
============  =================================  =======================================

FACS intensity letters map to weights A 0.2, B 0.4, C 0.6, D 0.8, E 1.0 (so surprise's "5B"
is 0.4); where the prototype gives no letter the weight is our choice, marked to read well on
ARKit rigs.

**AU -> ARKit** (:data:`AU_ARKIT`): 1 browInnerUp; 2 browOuterUp L/R; 4 browDown L/R;
5 eyeWide L/R; 6 cheekSquint L/R; 7 eyeSquint L/R; 9 noseSneer L/R; 10 mouthUpperUp L/R;
12 mouthSmile L/R; 14 mouthDimple L/R; 15 mouthFrown L/R; 16 mouthLowerDown L/R;
17 mouthShrugLower; 18 mouthPucker; 20 mouthStretch L/R; 22 mouthFunnel; 23 mouthPress L/R;
26 jawOpen; 28 mouthRollLower + mouthRollUpper; 43 / 45 eyeBlink L/R. Bilateral AUs drive both
sides equally, so every preset is left/right symmetric.

**Blends.** ``"joy:0.6+surprise:0.4"`` (or ``{"joy": 0.6, "surprise": 0.4}``) is the weighted
sum of the presets, clamped to [0, 1] per channel: linear while nothing saturates, the usual
reading of compound expressions (joy + surprise is delight, Du, Tao & Martinez 2014, *PNAS*
111:E1454). The body-motion style names of ``armatura.motion.style`` (``happy``, ``sad``,
``angry``, ``afraid``) are accepted as aliases, as are ``surprised`` and ``disgusted``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.face.arkit import ARKIT_BLENDSHAPES
from armatura.face.tracks import FaceTracks
from armatura.motion.mix import intensity, parse_mix

__all__ = [
    "AU_ARKIT",
    "EMOTIONS",
    "EMOTION_AUS",
    "EMOTION_CHANNELS",
    "au_weights",
    "emotion_tracks",
    "emotion_weights",
    "parse_emotion",
]


def _sides(stem: str) -> tuple[str, ...]:
    return (f"{stem}Left", f"{stem}Right")


AU_ARKIT: MappingProxyType[int, tuple[str, ...]] = MappingProxyType(
    {
        1: ("browInnerUp",),
        2: _sides("browOuterUp"),
        4: _sides("browDown"),
        5: _sides("eyeWide"),
        6: _sides("cheekSquint"),
        7: _sides("eyeSquint"),
        9: _sides("noseSneer"),
        10: _sides("mouthUpperUp"),
        12: _sides("mouthSmile"),
        14: _sides("mouthDimple"),
        15: _sides("mouthFrown"),
        16: _sides("mouthLowerDown"),
        17: ("mouthShrugLower",),
        18: ("mouthPucker",),
        20: _sides("mouthStretch"),
        22: ("mouthFunnel",),
        23: _sides("mouthPress"),
        26: ("jawOpen",),
        28: ("mouthRollLower", "mouthRollUpper"),
        43: _sides("eyeBlink"),
        45: _sides("eyeBlink"),
    }
)
"""FACS action unit number -> the ARKit blendshapes it drives (all at the AU's weight)."""

EMOTION_AUS: MappingProxyType[str, MappingProxyType[int, float]] = MappingProxyType(
    {
        name: MappingProxyType(aus)
        for name, aus in {
            "neutral": {},
            "joy": {6: 0.6, 12: 1.0},
            "sadness": {1: 0.8, 4: 0.5, 15: 0.7},
            "surprise": {1: 1.0, 2: 1.0, 5: 0.4, 26: 0.5},
            "fear": {1: 0.8, 2: 0.6, 4: 0.5, 5: 0.8, 7: 0.4, 20: 0.7, 26: 0.3},
            "anger": {4: 1.0, 5: 0.5, 7: 0.7, 23: 0.7},
            "disgust": {9: 0.9, 15: 0.5, 16: 0.4},
        }.items()
    }
)
"""Each emotion's EMFACS prototype as ``{AU: weight}``."""

EMOTIONS: tuple[str, ...] = tuple(EMOTION_AUS)
_ALIASES = {
    "happy": "joy",
    "happiness": "joy",
    "sad": "sadness",
    "angry": "anger",
    "afraid": "fear",
    "surprised": "surprise",
    "disgusted": "disgust",
}


def au_weights(aus: Mapping[int, float]) -> dict[str, float]:
    """ARKit weights ``{name: weight}`` of action units ``{AU: weight}`` (sum, clamped to [0,1])."""
    out: dict[str, float] = {}
    for au, weight in aus.items():
        if au not in AU_ARKIT:
            known = ", ".join(str(a) for a in AU_ARKIT)
            raise ValidationError(f"aus: expected action units among {known}, got {au!r}")
        w = float(weight)
        if not (np.isfinite(w) and w >= 0.0):
            raise ValidationError(f"aus: expected weights >= 0, got {weight} for AU{au}")
        for name in AU_ARKIT[au]:
            out[name] = out.get(name, 0.0) + w
    return {n: min(out[n], 1.0) for n in ARKIT_BLENDSHAPES if n in out}


_PRESETS = {name: au_weights(aus) for name, aus in EMOTION_AUS.items()}
EMOTION_CHANNELS: tuple[str, ...] = tuple(
    n for n in ARKIT_BLENDSHAPES if any(n in p for p in _PRESETS.values())
)
"""Every channel some preset drives, in ARKit order: the channels of :func:`emotion_tracks`."""


def _canonical(name: str) -> str:
    key = name.strip().lower()
    key = _ALIASES.get(key, key)
    if key not in EMOTION_AUS:
        aliases = ", ".join(_ALIASES)
        raise ValidationError(
            f"emotion: expected one of {', '.join(EMOTIONS)} (or {aliases}), got {name!r}"
        )
    return key


def _intensity(value: object, where: str) -> float:
    return intensity(value, where)


def parse_emotion(spec: str, *, names: Mapping[str, str] | None = None) -> dict[str, float]:
    """``"joy"``, ``"joy:0.6"``, ``"joy:0.6+surprise:0.4"`` or ``"joy:0.6,surprise:0.4"`` as
    ``{emotion: intensity}``: the one emotion syntax of the library and the command line.

    Names are case-insensitive and may be aliases; an omitted intensity is 1; a repeated name
    adds up. ``names`` maps the accepted names (lower case) to the keys returned, for another
    vocabulary (the gait styles of ``armatura.motion.style``); by default the facial emotions
    and their aliases.
    """
    return parse_mix(spec, key=None if names is not None else _canonical, names=names)


def _mix(emotion: str | Mapping[str, float]) -> dict[str, float]:
    if isinstance(emotion, str):
        return parse_emotion(emotion)
    if not isinstance(emotion, Mapping):
        raise ValidationError(
            f"emotion: expected a string or a mapping of names to intensities, "
            f"got {type(emotion).__name__}"
        )
    out: dict[str, float] = {}
    for name, value in emotion.items():
        key = _canonical(str(name))
        out[key] = out.get(key, 0.0) + _intensity(value, key)
    return out


def _raw(emotion: str | Mapping[str, float]) -> Float:
    """The unclamped weighted sum of presets over :data:`EMOTION_CHANNELS`."""
    total = np.zeros(len(EMOTION_CHANNELS))
    for name, share in _mix(emotion).items():
        preset = _PRESETS[name]
        total += share * np.array([preset.get(c, 0.0) for c in EMOTION_CHANNELS])
    return total


def emotion_weights(emotion: str | Mapping[str, float]) -> dict[str, float]:
    """``{channel: weight}`` over :data:`EMOTION_CHANNELS` (zeros included) for an emotion
    name, a ``"a:x+b:y"`` spec or a mapping: the weighted sum of presets clamped to [0, 1]."""
    return dict(zip(EMOTION_CHANNELS, np.clip(_raw(emotion), 0.0, 1.0).tolist(), strict=True))


def _smoothstep(u: Float) -> Float:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _keyframes(keys: Float, times: Float) -> Float:
    order = keys[:, 0]
    if np.any(np.diff(order) <= 0):
        raise ValidationError("intensity: expected keyframes with strictly increasing times")
    if keys.shape[0] == 1:
        return np.full(times.shape, keys[0, 1])
    i = np.clip(np.searchsorted(order, times, side="right") - 1, 0, order.size - 2)
    u = (times - order[i]) / (order[i + 1] - order[i])
    return keys[i, 1] + _smoothstep(u) * (keys[i + 1, 1] - keys[i, 1])


def _envelope(
    times: Float,
    intensity: float | ArrayLike | Sequence[tuple[float, float]],
    attack: float,
    release: float,
) -> Float:
    values = as_float(intensity, "intensity")
    if not np.all(np.isfinite(values)) or np.any(values < 0.0):
        raise ValidationError("intensity: expected finite values >= 0")
    if values.ndim == 0:
        t0, t1 = (times[0], times[-1]) if times.size else (0.0, 0.0)
        span = t1 - t0
        if attack + release > span:  # a short clip: shrink both ramps in proportion
            scale = span / (attack + release) if attack + release > 0 else 0.0
            attack, release = attack * scale, release * scale
        env = np.ones(times.shape)
        if attack > 0:
            env *= _smoothstep((times - t0) / attack)
        if release > 0:
            env *= _smoothstep((t1 - times) / release)
        return float(values) * env
    if values.ndim == 1 and values.shape == times.shape:
        return values
    if values.ndim == 2 and values.shape[1] == 2 and values.shape[0] >= 1:
        return _keyframes(values, times)
    raise ValidationError(
        f"intensity: expected a number, an array of shape (T={times.size},) or keyframes "
        f"[(t, value), ...] of shape (K, 2), got shape {values.shape}"
    )


def emotion_tracks(
    times: ArrayLike,
    emotion: str | Mapping[str, float],
    *,
    intensity: float | ArrayLike | Sequence[tuple[float, float]] = 1.0,
    attack: float = 0.3,
    release: float = 0.5,
) -> FaceTracks:
    """The expression over ``times`` as :data:`EMOTION_CHANNELS` weights.

    ``weights(t) = clip(intensity(t) * sum_e w_e preset_e, 0, 1)``. ``intensity`` is

    - a number: held, eased in from 0 over ``attack`` s after ``times[0]`` and out to 0 over
      ``release`` s before ``times[-1]`` (smoothstep ramps; both shrink in proportion when the
      clip is shorter than ``attack + release``);
    - an array ``(T,)``: the intensity at each time, used as is;
    - keyframes ``[(t, value), ...]``: smoothstep-eased between keys, held beyond the ends
      (``attack`` and ``release`` do not apply).
    """
    grid = as_float(times, "times")
    if grid.ndim != 1:
        raise ValidationError(f"times: expected shape (T,), got {grid.shape}")
    for value, name in ((attack, "attack"), (release, "release")):
        if not (np.isfinite(value) and value >= 0.0):
            raise ValidationError(f"{name}: expected a number >= 0, got {value}")
    raw = _raw(emotion)
    env = _envelope(grid, intensity, float(attack), float(release))
    weights = np.clip(env[:, None] * raw[None, :], 0.0, 1.0)
    return FaceTracks(grid, EMOTION_CHANNELS, weights)
