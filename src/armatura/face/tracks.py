"""Named weight channels over time: what every face generator returns.

:class:`FaceTracks` holds ``weights (T, C)`` sampled at ``times (T,)`` for the channels
``names`` (viseme names, ARKit blendshape names, ``jawOpen``...). Generators (lip sync,
blinks, emotions) each return one; :func:`combine` merges them on a shared time grid and
:func:`frame_times` builds that grid from a frame rate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.limits import MAX_FRAMES, check_frames

__all__ = ["FaceTracks", "combine", "frame_times"]


def frame_times(duration: float, fps: float, *, max_frames: int = MAX_FRAMES) -> Float:
    """``0, 1/fps, ...`` up to and including the frame at or just past ``duration``;
    ValidationError when that is more than ``max_frames`` frames (:mod:`armatura.limits`)."""
    if not (np.isfinite(fps) and fps > 0):
        raise ValidationError(f"fps: expected a positive number, got {fps}")
    if not (np.isfinite(duration) and duration >= 0):
        raise ValidationError(f"duration: expected a number >= 0, got {duration}")
    count = check_frames(float(duration), float(fps), name="duration", max_frames=max_frames)
    return np.arange(count, dtype=np.float64) / fps


@dataclass(frozen=True, slots=True)
class FaceTracks:
    """``weights[t, c]`` of channel ``names[c]`` at ``times[t]`` seconds."""

    times: Float
    names: tuple[str, ...]
    weights: Float

    def __post_init__(self) -> None:
        times = as_float(self.times, "times").reshape(-1)
        names = tuple(str(n) for n in self.names)
        weights = as_float(self.weights, "weights")
        if weights.shape != (times.size, len(names)):
            raise ValidationError(
                f"weights: expected shape (T={times.size}, C={len(names)}), got {weights.shape}"
            )
        if len(set(names)) != len(names):
            raise ValidationError(f"names: expected unique channel names, got {names}")
        if not (np.all(np.isfinite(times)) and np.all(np.isfinite(weights))):
            raise ValidationError("face tracks: expected finite times and weights")
        if times.size > 1 and np.any(np.diff(times) <= 0):
            raise ValidationError("times: expected strictly increasing times")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "weights", weights)

    def channel(self, name: str) -> Float:
        """The ``(T,)`` weights of one channel (zeros if absent)."""
        if name not in self.names:
            return np.zeros(self.times.size)
        return self.weights[:, self.names.index(name)]

    def at(self, times: Float) -> Float:
        """Weights ``(len(times), C)`` linearly interpolated (held at the ends)."""
        t = as_float(times, "times").reshape(-1)
        if self.times.size == 0:
            return np.zeros((t.size, len(self.names)))
        i = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self.times.size - 1)
        j = np.minimum(i + 1, self.times.size - 1)
        span = self.times[j] - self.times[i]
        u = np.where(span > 0, (t - self.times[i]) / np.where(span > 0, span, 1.0), 0.0)
        u = np.clip(u, 0.0, 1.0)[:, None]
        return (1 - u) * self.weights[i] + u * self.weights[j]


def combine(
    tracks: Sequence[FaceTracks],
    *,
    times: Float | None = None,
    mode: Literal["add", "max"] = "add",
    clamp: bool = True,
) -> FaceTracks:
    """One :class:`FaceTracks` with the union of the channels (first-seen order).

    Each input is resampled onto ``times`` (default: the first input's) with
    :meth:`FaceTracks.at`; channels present in several inputs are summed (``"add"``) or take
    the larger weight (``"max"``), then clamped to [0, 1] unless ``clamp=False``.
    """
    if not tracks:
        raise ValidationError("tracks: expected at least one FaceTracks")
    if mode not in ("add", "max"):
        raise ValidationError(f"mode: expected 'add' or 'max', got {mode!r}")
    grid = tracks[0].times if times is None else as_float(times, "times").reshape(-1)
    names = tuple(dict.fromkeys(n for t in tracks for n in t.names))
    out = np.zeros((grid.size, len(names)))
    for track in tracks:
        cols = [names.index(n) for n in track.names]
        values = track.at(grid)
        if mode == "add":
            out[:, cols] += values
        else:
            out[:, cols] = np.maximum(out[:, cols], values)
    if clamp:
        np.clip(out, 0.0, 1.0, out=out)
    return FaceTracks(grid, names, out)
