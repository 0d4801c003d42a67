"""Time warping for blending cycles: phase from markers, phase-synchronized times, playback
rates and events crossed between two times (with loop wrap).

Times are seconds (``docs/conventions.md``); a cycle is a looping clip of ``duration`` seconds.

- :func:`phase` maps clip times to a normalized phase in ``[0, 1)`` that is linear between
  consecutive markers (e.g. foot contacts), each marker interval taking an equal share.
- :func:`sync_times` gives two cycles of different lengths the same normalized time, over a
  cycle duration blended by ``weight``, so a walk and a run stay in step when mixed.
- :func:`playback` turns global times and a playback rate into clip times.
- :class:`Events` holds named event times and reports those crossed in ``(t0, t1]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, finite, positive
from armatura.errors import ValidationError

__all__ = ["Events", "phase", "playback", "sync_times"]


def _unit_interval(p: Float) -> Float:
    """Wrap to ``[0, 1)`` (``np.mod`` can round a tiny negative up to exactly 1)."""
    p = np.mod(p, 1.0)
    return np.asarray(np.where(p >= 1.0, 0.0, p), dtype=np.float64)


def phase(times: ArrayLike, markers: ArrayLike, duration: float) -> Float:
    """Normalized phase in ``[0, 1)`` of clip ``times`` in a cycle of ``duration`` seconds.

    ``markers`` are the times of the cycle's key events (e.g. foot contacts), taken modulo
    ``duration`` and sorted; the first (earliest) marker is phase 0 and each of the ``M``
    marker intervals (the last one wrapping round the loop) covers ``1 / M`` of the phase,
    linearly in time. With one marker the phase is ``(t - marker) / duration`` wrapped.
    """
    duration = positive(duration, "duration")
    t = finite(times, "times")
    m = np.sort(np.mod(finite(markers, "markers").ravel(), duration))
    if m.size == 0:
        raise ValidationError("markers: expected at least one marker time, got none")
    if np.any(np.diff(m) <= 0) or (m.size > 1 and m[0] + duration - m[-1] <= 0):
        raise ValidationError("markers: expected distinct times modulo duration")
    count = m.size
    # time since the first marker, in [0, duration)
    local = np.mod(t - m[0], duration)
    starts = m - m[0]
    ends = np.append(starts[1:], duration)
    k = np.clip(np.searchsorted(starts, local, side="right") - 1, 0, count - 1)
    frac = (local - starts[k]) / (ends[k] - starts[k])
    return _unit_interval((k + np.clip(frac, 0.0, 1.0)) / count)


def sync_times(
    clip_a_duration: float, clip_b_duration: float, t: ArrayLike, weight: ArrayLike
) -> tuple[Float, Float]:
    """Clip times ``(t_a, t_b)`` that keep two cycles in phase while blended by ``weight``.

    The blended cycle lasts ``D = (1 - w) da + w db``; the normalized time is ``t / D``
    wrapped to ``[0, 1)``, and ``t_a = phase * da``, ``t_b = phase * db`` (each in its clip's
    ``[0, duration)``). ``t`` and ``weight`` (in ``[0, 1]``) broadcast. For a weight that
    changes over time, integrate the blended rate instead (``playback(times, da / D)``).
    """
    da = positive(clip_a_duration, "clip_a_duration")
    db = positive(clip_b_duration, "clip_b_duration")
    tt = finite(t, "t")
    w = finite(weight, "weight")
    if np.any(w < 0) or np.any(w > 1):
        raise ValidationError("weight: expected weights in [0, 1]")
    cycle = (1.0 - w) * da + w * db
    p = _unit_interval(tt / cycle)
    return np.asarray(p * da, dtype=np.float64), np.asarray(p * db, dtype=np.float64)


def playback(times: ArrayLike, rate: ArrayLike, *, start: float = 0.0) -> Float:
    """Clip times for global ``times`` played at ``rate`` from clip time ``start``.

    A scalar ``rate`` gives ``start + rate * times``. A per-sample ``rate`` (the shape of 1-D,
    non-decreasing ``times``) is integrated with the trapezoid rule:
    ``out[0] = start + rate[0] * times[0]`` and
    ``out[k] = out[k-1] + (rate[k-1] + rate[k]) / 2 * (times[k] - times[k-1])``.
    """
    t = finite(times, "times")
    r = finite(rate, "rate")
    start = float(start)
    if not math.isfinite(start):
        raise ValidationError(f"start: expected a finite number, got {start}")
    if r.ndim == 0:
        return np.asarray(start + r * t, dtype=np.float64)
    if t.ndim != 1 or r.shape != t.shape:
        raise ValidationError(
            f"rate: expected a scalar or the shape of 1-D times {t.shape}, got {r.shape}"
        )
    if t.size == 0:
        return t.copy()
    dt = np.diff(t)
    if np.any(dt < 0):
        raise ValidationError("times: expected non-decreasing times for a per-sample rate")
    steps = 0.5 * (r[1:] + r[:-1]) * dt
    out = np.empty_like(t)
    out[0] = start + r[0] * t[0]
    out[1:] = out[0] + np.cumsum(steps)
    return out


@dataclass(frozen=True, slots=True)
class Events:
    """Named event times of a clip (``{"left_contact": (0.1, 0.6), ...}``), seconds.

    With ``duration`` the clip loops: event times are taken modulo ``duration`` and
    :meth:`between` counts every repetition.
    """

    times: Mapping[str, Sequence[float]]
    duration: float | None = None

    def __post_init__(self) -> None:
        if self.duration is not None:
            object.__setattr__(self, "duration", positive(self.duration, "duration"))
        clean: dict[str, tuple[float, ...]] = {}
        for name, values in dict(self.times).items():
            if not isinstance(name, str) or not name:
                raise ValidationError(f"times: event names must be non-empty strings, got {name!r}")
            arr = finite(values, f"times[{name!r}]").ravel()
            if self.duration is not None:
                arr = np.mod(arr, self.duration)
            clean[name] = tuple(float(v) for v in np.sort(arr))
        object.__setattr__(self, "times", clean)

    def between(self, t0: float, t1: float) -> tuple[tuple[str, float], ...]:
        """Events crossed going from ``t0`` to ``t1``: those at times in ``(t0, t1]``, as
        ``(name, time)`` pairs in the order they are crossed.

        For a looping clip a ``t1`` below ``t0`` means the playhead wrapped round the end once
        (``t1 + duration``); times past the end repeat every ``duration``, and the reported
        time is the event's own time in ``[0, duration)``.
        """
        a = float(t0)
        b = float(t1)
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ValidationError("between: expected finite times")
        found: list[tuple[float, str, float]] = []
        d = self.duration
        if d is None:
            if b < a:
                raise ValidationError(
                    f"between: expected t0 <= t1 for a clip that does not loop, got {a} > {b}"
                )
            for name, values in self.times.items():
                found.extend((v, name, v) for v in values if a < v <= b)
        else:
            if b < a:
                b += d
            for name, values in self.times.items():
                for v in values:
                    k = math.floor((a - v) / d) + 1  # first repetition after a
                    while v + (k - 1) * d > a:
                        k -= 1
                    while v + k * d <= a:
                        k += 1
                    while v + k * d <= b:
                        found.append((v + k * d, name, v))
                        k += 1
        found.sort(key=lambda item: item[0])
        return tuple((name, v) for _, name, v in found)
