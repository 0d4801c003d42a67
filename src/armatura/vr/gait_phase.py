"""Gait phase from the head alone: when a walking body is in double support.

A VR headset sees no feet, but walking moves the head: the body's centre of mass, and with it
the pelvis and head, is lowest at double support (both feet down, the trailing foot about to
lift) and highest at mid-stance, so the head bobs by a few centimetres twice per stride
(Perry & Burnfield, *Gait Analysis*, 2010, ch. 2; Whittle, *Gait Analysis*, 2007, sec. 2.6;
Hirasaki et al., "Effects of walking velocity on vertical head and body movements during
locomotion", *Exp Brain Res* 127, 1999: 2-5 cm vertical amplitude, in phase with the steps).
On the CMU walks the minima of the derived pelvis height lie within ~0.05 s of a real foot
lift-off.

:func:`bob_cues` marks those minima **causally**: the height is low-passed by a first-order
filter (time constant ``smoothing``), and a frame ``i`` is a minimum when it is below every
frame of the ``lookback`` before it, by at least ``min_depth`` under that window's highest
point, and not above any of the ``confirm`` frames after it; the cue is raised on frame
``i + confirm``, the first frame where that is known, and only while the body moves faster than
``min_speed`` (standing sway is not walking). Latency: ``confirm`` frames (2 by default,
22 ms at 90 Hz) plus the low-pass's lag (about ``smoothing``, 20 ms).

:func:`cue_interval` gives, for every frame, the time between the last two cues at or before
it: the current step period (half a stride), from which the stepper sets the swing time.

All frames are handled at once with numpy (a causal minimum test over shifted copies).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import lfilter

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["bob_cues", "cue_interval"]


def _check(times: ArrayLike, values: ArrayLike, name: str) -> tuple[Float, Float]:
    t = as_float(times, "times")
    if t.ndim != 1:
        raise ValidationError(f"times: expected shape (T,), got {t.shape}")
    v = as_float(values, name)
    if v.shape != t.shape:
        raise ValidationError(f"{name}: expected shape {t.shape}, got {v.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
        raise ValidationError(f"{name}: expected finite values, got NaN or infinity")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise ValidationError("times: expected strictly increasing values")
    return t, v


def bob_cues(
    times: ArrayLike,
    height: ArrayLike,
    speed: ArrayLike,
    *,
    smoothing: float = 0.02,
    lookback: float = 0.15,
    confirm: int = 2,
    min_depth: float = 0.003,
    min_speed: float = 0.3,
) -> NDArray[np.bool_]:
    """Double-support cues ``(T,)`` bool from the pelvis (or head) ``height (T,)`` and the
    horizontal ``speed (T,)`` at ``times (T,)`` (see the module docstring); a cue sits on the
    frame where the minimum ``confirm`` frames earlier becomes known."""
    t, h = _check(times, height, "height")
    _, v = _check(times, speed, "speed")
    if isinstance(confirm, bool) or not isinstance(confirm, int | np.integer) or confirm < 1:
        raise ValidationError(f"confirm: expected an integer >= 1, got {confirm!r}")
    for name, value in (("smoothing", smoothing), ("lookback", lookback),
                        ("min_depth", min_depth), ("min_speed", min_speed)):  # fmt: skip
        if not np.isfinite(value) or value < 0:
            raise ValidationError(f"{name}: expected a finite number >= 0, got {value}")
    count = t.size
    cues = np.zeros(count, dtype=bool)
    if count < confirm + 2:
        return cues
    dt = float(np.median(np.diff(t)))
    if smoothing > 0:
        a = 1.0 - np.exp(-dt / smoothing)
        h = lfilter([a], [1.0, a - 1.0], h - h[0]) + h[0]
    back = max(1, round(lookback / dt))
    is_min = np.zeros(count, dtype=bool)
    is_min[1 : count - confirm] = True
    highest = np.full(count, -np.inf)
    for k in range(1, back + 1):  # strictly below the trailing window (frames i-k >= 0)
        earlier = np.full(count, np.inf)
        earlier[k:] = h[:-k]
        is_min &= h < earlier
        highest[k:] = np.maximum(highest[k:], h[:-k])
    for k in range(1, confirm + 1):  # not above the confirmation frames
        later = np.full(count, -np.inf)
        later[:-k] = h[k:]
        is_min &= h <= later
    is_min &= (highest - h >= min_depth) & (v > min_speed)
    cues[confirm:] = is_min[:-confirm]
    return cues


def cue_interval(times: ArrayLike, cues: ArrayLike) -> Float:
    """Seconds between the last two cues at or before each frame ``(T,)`` (NaN before the
    second cue): the current step period, known causally."""
    t = as_float(times, "times")
    c = np.asarray(cues)
    if c.shape != t.shape or c.dtype != np.bool_:
        raise ValidationError(f"cues: expected a bool array of shape {t.shape}, got {c.shape}")
    index = np.flatnonzero(c)
    out = np.full(t.shape, np.nan)
    if index.size < 2:
        return out
    gaps = np.diff(t[index])  # gaps[m] ends at cue m + 1
    last = np.searchsorted(index, np.arange(t.size), side="right") - 1  # last cue <= frame
    ok = last >= 1
    out[ok] = gaps[last[ok] - 1]
    return out
