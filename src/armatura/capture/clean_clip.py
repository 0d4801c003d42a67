"""Cleaning a captured clip channel by channel: rotations on the rotation group, translations
as vectors, every track rebuilt at its own key times.

:func:`filter_clip` runs a pair of filters, ``vectors(values (K, 3), times (K,))`` and
``rotations(q (K, 4), times (K,))``, over the values at each channel's keys (the middle entry
of glTF cubic-spline triplets); translation channels go through ``vectors``, rotation channels
through ``rotations``, scale and morph-weight channels are kept. Keys evenly spaced (within
0.1 % of a step, what a BVH or a sampled glTF has) are filtered as they are; otherwise the
track is sampled on an even grid at its median key spacing, filtered there and read back at
its keys (linear, slerp for rotations). A track keeps its interpolation when it is step,
linear or rotation_spline; cubic-spline and Bezier tracks come back linear (their tangents
belong to the noisy curve). Tracks with fewer keys than ``min_keys`` are kept, and for
Savitzky-Golay the tracks shorter than its window.

:func:`clean_clip` is that with the filters of :mod:`.clean`: ``method="butterworth"``
(``cutoff`` Hz, ``order`` 4) or ``"savgol"`` (``window`` s, ``order`` 3). The one-euro filter is
in :mod:`armatura.vr.filters`; the ``armatura clean`` job passes it to :func:`filter_clip`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal

import numpy as np

from armatura._checks import Float
from armatura.anim.clip import Channel, Clip
from armatura.anim.interp import evaluate
from armatura.anim.track import Track
from armatura.capture.clean import (
    _SPACING,
    butterworth,
    butterworth_quat,
    savitzky_golay,
    savitzky_golay_quat,
)
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skeleton.skeleton import Skeleton

__all__ = ["Method", "clean_clip", "filter_clip"]

Method = Literal["butterworth", "savgol"]
Filter = Callable[[Float, Float], Float]


def _even(times: Float) -> bool:
    step = np.diff(times)
    mean = (times[-1] - times[0]) / (times.size - 1)
    return bool(np.max(np.abs(step - mean)) <= _SPACING * mean)


def _filtered(track: Track, rotation: bool, filt: Filter) -> Float:
    """The filtered values at ``track``'s keys."""
    times = track.times
    if _even(times):
        return filt(track.key_values, times)
    step = float(np.median(np.diff(times)))
    grid = times[0] + np.arange(int(np.floor((times[-1] - times[0]) / step)) + 1) * step
    grid = np.append(grid, times[-1]) if grid[-1] < times[-1] - 1e-9 * step else grid
    even = grid[0] + np.arange(grid.size) * (grid[-1] - grid[0]) / (grid.size - 1)
    out = filt(evaluate(track, even, rotation=rotation), even)
    back = Track(even, quat.normalize(out) if rotation else out)
    return evaluate(back, times, rotation=rotation)


def _rebuilt(track: Track, values: Float) -> Track:
    if track.interpolation in ("step", "linear", "rotation_spline"):
        return dataclasses.replace(track, values=values)
    return Track(track.times, values, "linear")


def filter_clip(
    clip: Clip,
    skeleton: Skeleton,
    *,
    vectors: Filter,
    rotations: Filter,
    min_keys: int = 2,
) -> Clip:
    """``clip`` with each translation channel through ``vectors`` and each rotation channel
    through ``rotations`` (see the module docstring); a channel whose target is not a joint of
    ``skeleton`` is an error."""
    if not isinstance(clip, Clip):
        raise ValidationError(f"clip: expected a Clip, got {type(clip).__name__}")
    joints = set(skeleton.names)
    channels: list[Channel] = []
    for c in clip.channels:  # a loop over channels (joints); the frames are an array axis
        if c.target not in joints:
            raise ValidationError(
                f"clip {clip.name!r}: channel target {c.target!r} is not a joint of the skeleton"
            )
        if c.path not in ("translation", "rotation") or c.track.key_count < max(min_keys, 2):
            channels.append(c)
            continue
        rotation = c.path == "rotation"
        values = _filtered(c.track, rotation, rotations if rotation else vectors)
        channels.append(Channel(c.target, c.path, _rebuilt(c.track, values)))
    return Clip(clip.name, tuple(channels))


def clean_clip(
    clip: Clip,
    skeleton: Skeleton,
    *,
    method: Method = "butterworth",
    cutoff: float = 6.0,
    window: float = 0.25,
    order: int | None = None,
) -> Clip:
    """``clip`` filtered by zero-phase Butterworth (``cutoff`` Hz, ``order`` default 4) or
    Savitzky-Golay (``window`` s, ``order`` default 3), rotations in the tangent space
    (:mod:`.clean`), translations as vectors, at the same key times."""
    if method == "butterworth":
        n = 4 if order is None else order

        def vec(v: Float, t: Float) -> Float:
            return butterworth(v, t, cutoff=cutoff, order=n)

        def rot(q: Float, t: Float) -> Float:
            return butterworth_quat(q, t, cutoff=cutoff, order=n)

        return filter_clip(clip, skeleton, vectors=vec, rotations=rot)
    if method == "savgol":
        n = 3 if order is None else order

        def fits(t: Float) -> bool:  # a track shorter than the window is kept
            return round(window * (t.size - 1) / (t[-1] - t[0])) | 1 <= t.size

        def vec_sg(v: Float, t: Float) -> Float:
            return savitzky_golay(v, t, window=window, order=n) if fits(t) else v

        def rot_sg(q: Float, t: Float) -> Float:
            return savitzky_golay_quat(q, t, window=window, order=n) if fits(t) else q

        return filter_clip(clip, skeleton, vectors=vec_sg, rotations=rot_sg)
    raise ValidationError(f"method: expected 'butterworth' or 'savgol', got {method!r}")
