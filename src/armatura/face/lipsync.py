"""Viseme weight tracks from phoneme (or Rhubarb mouth-shape) timings, with coarticulation.

Every interval of the timings is a *segment* with a viseme; gaps, the time before the first
and after the last interval are silence. The weight of viseme ``k`` at time ``t`` is

``W_k(t) = (1 - g) * B_k(t + a) + g * C_k(t + a)``

- ``B_k`` (the *articulation* term) is the fraction of the window ``[t - L/2, t + L/2]``
  (``L = smoothing``, default 0.07 s) that segments of viseme ``k`` occupy: each segment's
  target, cross-faded linearly over ``L`` around its edges, in closed form.
- ``C_k`` (the *coarticulation* term, weight ``g = coarticulation``, default 0.1) is
  normalized dominance after Cohen & Massaro (1993, "Modeling coarticulation in synthetic
  visual speech"): segment ``i`` has dominance ``D_i(t) = alpha_i * exp(-dist_i(t) / tau_i)``,
  flat (``alpha_i``) over the segment and falling off exponentially (their ``c = 1``) with
  the distance ``dist_i`` to it, and ``C_k = sum(D_i, viseme k) / sum(D_i)``. Lip closers
  (P B M F V, ``alpha = 3``) and silence (2) dominate, lip-rounding consonants (W R SH ZH
  CH JH, 1.5) less, vowels (1) spread into their neighbours with ``tau = 25 ms + 0.3 d``
  (capped at 60 ms, ``d`` the duration) and tongue consonants (0.7) yield to them.
- ``a = anticipation`` (default 0.01 s) moves the mouth that much ahead of the sound.

The weights lie in [0, 1] and sum to 1 at every time (both terms partition unity).
``strength`` ``s`` scales every non-silence weight; the silence viseme takes the rest, so
the sum stays 1.

Two bounds follow from this form and are tested:

- **Step bound.** ``|dB/dt| <= 1/L`` (a box average of values in [0, 1]) and
  ``|dC/dt| <= 2 C (1 - C) / tau_min <= 1 / (2 tau_min)`` (``tau_min = 25 ms``: each
  ``log D_i`` changes at most ``1/tau_min`` per second), so between frames ``1/fps`` apart no
  weight moves more than :func:`step_bound` ``= ((1 - g)/L + g/(2 tau_min)) / fps``: 0.495 at
  the defaults and 30 fps, stated as :data:`MAX_STEP` ``= 0.5`` (0.62 at 24 fps), for any
  timings, however short their segments.
- **Dominance at midpoints.** At the midpoint of a segment of duration ``d`` the window
  covers ``min(d, L)`` of it, so its viseme outweighs every other by at least
  ``(1 - g)(2 min(d, L) - L)/L - g``: it is the largest weight whenever
  ``d > L / (2 (1 - g))`` (:data:`MIN_DOMINANT_DURATION`, 38.9 ms at the defaults) and
  ``0 <= a <= (L - L/(2(1 - g)))/2`` (15.6 ms), at ``strength = 1``, for any neighbours. At a
  lower strength the largest *non-silence* weight is still that viseme's.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, positive
from armatura.errors import ValidationError
from armatura.face.timings import SILENCE, Timings
from armatura.face.tracks import FaceTracks, frame_times
from armatura.face.visemes import (
    PHONEME_VISEME,
    REPRESENTATIVE,
    VISEME_SETS,
    VOWELS,
    VisemeSet,
    convert,
)
from armatura.limits import MAX_FRAMES, check_max_frames

__all__ = [
    "DOMINANCE",
    "MAX_STEP",
    "MIN_DOMINANT_DURATION",
    "TAU_MIN",
    "lipsync",
    "step_bound",
    "viseme_weights",
]

SMOOTHING = 0.07  # s, default cross-fade window L
COARTICULATION = 0.1  # default weight g of the dominance term
ANTICIPATION = 0.01  # s, default lead of the mouth over the sound
TAU_MIN = 0.025  # s, shortest dominance fall-off time constant
MAX_STEP = 0.5  # stated per-frame bound at the defaults and 30 fps (exact: 0.4952)
MIN_DOMINANT_DURATION = SMOOTHING / (2 * (1 - COARTICULATION))  # 0.0389 s
_SILENCE_VISEME = {"oculus": "sil", "rhubarb": "X", "preston_blair": "rest"}
_CHUNK = 1 << 21  # (times x segments) entries evaluated at once, at most
_BLOCK = 2.0  # s of times evaluated together
_REACH = 40 * 0.06  # s: 40 of the longest dominance time constants

# (alpha, growth of tau with duration, tau cap in s) per phoneme class
_LABIAL = frozenset({"P", "B", "M", "F", "V"})
_ROUNDING = frozenset({"W", "R", "SH", "ZH", "CH", "JH"})
DOMINANCE: MappingProxyType[str, tuple[float, float, float]] = MappingProxyType(
    {
        "silence": (2.0, 0.2, 0.05),
        "labial": (3.0, 0.0, TAU_MIN),
        "rounding": (1.5, 0.1, 0.04),
        "vowel": (1.0, 0.3, 0.06),
        "tongue": (0.7, 0.1, 0.04),
    }
)


def _phoneme_class(phoneme: str) -> str:
    if phoneme == SILENCE:
        return "silence"
    if phoneme in _LABIAL:
        return "labial"
    if phoneme in _ROUNDING:
        return "rounding"
    return "vowel" if phoneme in VOWELS else "tongue"


def step_bound(
    fps: float = 30.0,
    *,
    smoothing: float = SMOOTHING,
    coarticulation: float = COARTICULATION,
) -> float:
    """Largest change of any weight between frames ``1/fps`` apart (see module docstring)."""
    positive(fps, "fps")
    positive(smoothing, "smoothing")
    g = _unit(coarticulation, "coarticulation")
    return float(((1 - g) / smoothing + g / (2 * TAU_MIN)) / fps)


def _unit(value: float, name: str) -> float:
    x = float(value)
    if not (np.isfinite(x) and 0 <= x <= 1):
        raise ValidationError(f"{name}: expected a number in [0, 1], got {value}")
    return x


def _segments(
    timings: Timings, viseme_set: VisemeSet
) -> tuple[Float, Float, np.ndarray, Float, Float, Float]:
    """Tiled segments over the whole line: starts, ends, channel, alpha, growth, cap."""
    if not isinstance(timings, Timings):
        raise ValidationError(f"timings: expected Timings, got {type(timings).__name__}")
    names = VISEME_SETS[viseme_set]
    phonemes: list[str] = []
    channels: list[int] = []
    for i, label in enumerate(timings.labels):
        if timings.alphabet == "rhubarb":
            if label not in VISEME_SETS["rhubarb"]:
                raise ValidationError(
                    f"timings.labels[{i}]: expected a Rhubarb mouth shape "
                    f"{' '.join(VISEME_SETS['rhubarb'])}, got {label!r}"
                )
            phonemes.append(REPRESENTATIVE["rhubarb"][label])
            channels.append(names.index(convert(label, "rhubarb", viseme_set)))
        else:
            table = PHONEME_VISEME[viseme_set]
            if label not in table:
                raise ValidationError(
                    f"timings.labels[{i}]: expected an ARPAbet phoneme or 'sil', got {label!r}"
                )
            phonemes.append(label)
            channels.append(names.index(table[label]))
    silence = names.index(_SILENCE_VISEME[viseme_set])
    # silence before, between (in the gaps) and after the intervals
    starts = np.concatenate([[-np.inf], timings.starts, timings.ends])
    ends = np.concatenate([timings.starts[:1], timings.ends, timings.starts[1:], [np.inf]])
    if not len(timings):
        starts, ends = np.array([-np.inf]), np.array([np.inf])
    chan = np.concatenate([[silence], channels, np.full(len(timings), silence)]).astype(np.int64)
    classes = ["silence", *[_phoneme_class(p) for p in phonemes], *["silence"] * len(timings)]
    keep = (ends > starts) | (np.arange(starts.size) <= len(timings))  # drop empty gaps
    params = np.array([DOMINANCE[c] for c in classes], dtype=np.float64).reshape(-1, 3)
    p = params[keep]
    return starts[keep], ends[keep], chan[keep], p[:, 0], p[:, 1], p[:, 2]


def viseme_weights(
    timings: Timings,
    times: ArrayLike,
    *,
    viseme_set: VisemeSet = "oculus",
    strength: float = 1.0,
    anticipation: float = ANTICIPATION,
    smoothing: float = SMOOTHING,
    coarticulation: float = COARTICULATION,
) -> Float:
    """Weights ``(len(times), C)`` of the set's visemes (``VISEME_SETS[viseme_set]`` order)."""
    if viseme_set not in VISEME_SETS:
        raise ValidationError(
            f"viseme_set: expected one of {', '.join(VISEME_SETS)}, got {viseme_set!r}"
        )
    t = as_float(times, "times")
    if t.ndim > 1:
        raise ValidationError(f"times: expected shape (T,), got {t.shape}")
    t = t.reshape(-1)
    if not np.all(np.isfinite(t)):
        raise ValidationError("times: expected finite times, got NaN or inf")
    s = _unit(strength, "strength")
    width = positive(smoothing, "smoothing")
    g = _unit(coarticulation, "coarticulation")
    lead = float(anticipation)
    if not (np.isfinite(lead) and 0 <= lead <= width / 2):
        raise ValidationError(
            f"anticipation: expected seconds in [0, smoothing/2 = {width / 2:g}], "
            f"got {anticipation}"
        )
    starts, ends, chan, alpha, growth, cap = _segments(timings, viseme_set)
    names = VISEME_SETS[viseme_set]
    onehot = np.zeros((starts.size, len(names)))
    onehot[np.arange(starts.size), chan] = 1.0
    finite = np.isfinite(starts) & np.isfinite(ends)
    duration = np.where(finite, ends - starts, np.inf)
    tau = np.minimum(TAU_MIN + growth * duration, np.maximum(cap, TAU_MIN))
    # Segments tile the line, so sorted by start they are sorted by end too. A segment farther
    # than _REACH from a time adds under exp(-40) of the dominance of the segment under that
    # time (tau <= 60 ms) and nothing to the box term, so each block of times only needs the
    # segments within _REACH of it: the cost grows with the length of the line, not its square.
    order = np.argsort(starts, kind="stable")
    starts, ends, onehot = starts[order], ends[order], onehot[order]
    alpha, tau = alpha[order], tau[order]
    by_time = np.argsort(t, kind="stable")
    u_all = t[by_time] + lead
    out = np.empty((t.size, len(names)))
    lo = 0
    while lo < u_all.size:  # blocks of about _BLOCK seconds (and _CHUNK entries at most)
        hi = int(np.searchsorted(u_all, u_all[lo] + _BLOCK, side="right"))
        first = int(np.searchsorted(ends, u_all[lo] - _REACH, side="right"))
        last = int(np.searchsorted(starts, u_all[hi - 1] + _REACH, side="left"))
        first, last = min(first, starts.size - 1), max(last, first + 1)
        hi = min(hi, lo + max(1, _CHUNK // (last - first)))
        u = u_all[lo:hi, None]
        seg = slice(first, last)
        cover = np.clip(
            np.minimum(ends[seg], u + width / 2) - np.maximum(starts[seg], u - width / 2), 0, None
        )
        box = cover @ onehot[seg] / width
        dist = np.maximum(np.maximum(starts[seg] - u, u - ends[seg]), 0.0)
        dominance = alpha[seg] * np.exp(-dist / tau[seg])
        coart = dominance @ onehot[seg] / dominance.sum(axis=1, keepdims=True)
        out[by_time[lo:hi]] = (1 - g) * box + g * coart
        lo = hi
    silence = names.index(_SILENCE_VISEME[viseme_set])
    if s < 1:
        out *= s
        out[:, silence] = 0.0
        out[:, silence] = 1.0 - out.sum(axis=1)
    return np.clip(out, 0.0, 1.0)


def lipsync(
    timings: Timings,
    *,
    viseme_set: VisemeSet = "oculus",
    fps: float = 30.0,
    tail: float = 0.1,
    strength: float = 1.0,
    anticipation: float = ANTICIPATION,
    smoothing: float = SMOOTHING,
    coarticulation: float = COARTICULATION,
    max_frames: int = MAX_FRAMES,
) -> FaceTracks:
    """Viseme tracks for ``timings`` at ``fps``, over ``timings.duration + tail`` seconds.

    Channels are all of ``VISEME_SETS[viseme_set]`` (silence included); the weights are
    :func:`viseme_weights` at :func:`~armatura.face.tracks.frame_times` (at most ``max_frames``
    frames, :mod:`armatura.limits`).
    """
    max_frames = check_max_frames(max_frames)
    rate = positive(fps, "fps")
    extra = float(tail)
    if not (np.isfinite(extra) and extra >= 0):
        raise ValidationError(f"tail: expected a finite number of seconds >= 0, got {tail}")
    if not isinstance(timings, Timings):
        raise ValidationError(f"timings: expected Timings, got {type(timings).__name__}")
    times = frame_times(timings.duration + extra, rate, max_frames=max_frames)
    weights = viseme_weights(
        timings,
        times,
        viseme_set=viseme_set,
        strength=strength,
        anticipation=anticipation,
        smoothing=smoothing,
        coarticulation=coarticulation,
    )
    return FaceTracks(times, VISEME_SETS[viseme_set], weights)
