"""Baking tracks glTF cannot hold into LINEAR keys (internal to :mod:`armatura.io.gltf.writer`).

glTF samplers interpolate STEP, LINEAR (slerp for rotations) or CUBICSPLINE; armatura tracks of
those modes are written as they are. ``bezier`` and ``rotation_spline`` tracks, and ``linear``
tracks with per-segment easing, are resampled: every original key time plus a uniform grid at
``rate`` keys per second (grid points closer than a quarter step to a key are dropped), the
values evaluated exactly there, written as LINEAR. Between the samples the written curve is the
straight (slerped) line, which is what "baked" means: say so to the user (the notes).
"""

from __future__ import annotations

import math

import numpy as np

from armatura.anim.clip import Channel, Clip
from armatura.anim.interp import evaluate
from armatura.anim.track import Track
from armatura.errors import ValidationError

__all__ = ["bake_clip", "check_rate", "needs_baking"]

_LISTED = 4  # channels named per mode in a note


def check_rate(rate: object) -> float:
    """``rate`` (keys per second) as a positive finite float."""
    if isinstance(rate, bool) or not isinstance(rate, int | float | np.integer | np.floating):
        raise ValidationError(f"bake_rate: expected keys per second, got {rate!r}")
    value = float(rate)
    if not (math.isfinite(value) and 0.0 < value <= 10_000.0):
        raise ValidationError(f"bake_rate: expected a rate in (0, 10000] keys/s, got {value}")
    return value


def needs_baking(track: Track) -> bool:
    """True for interpolations glTF has no sampler mode for."""
    if track.interpolation in ("bezier", "rotation_spline"):
        return True
    return track.easing is not None and any(e is not None for e in track.easing)


def _mode(track: Track) -> str:
    return "eased linear" if track.interpolation == "linear" else track.interpolation


def bake_track(track: Track, *, rotation: bool, rate: float) -> Track:
    """``track`` resampled at its keys and ``rate`` keys/s, as a ``linear`` track."""
    if track.key_count == 1:
        return Track(track.times, track.key_values, "linear")
    count = math.floor((track.end - track.start) * rate + 1e-9) + 1
    grid = track.start + np.arange(count) / rate
    grid = grid[grid < track.end]
    k = np.clip(np.searchsorted(track.times, grid), 1, track.key_count - 1)
    nearest = np.minimum(np.abs(grid - track.times[k - 1]), np.abs(track.times[k] - grid))
    times = np.union1d(track.times, grid[nearest > 0.25 / rate])
    return Track(times, evaluate(track, times, rotation=rotation), "linear")


def bake_clip(clip: Clip, *, rate: float) -> tuple[Clip, tuple[str, ...]]:
    """``clip`` with every track glTF cannot hold baked (see the module docstring) and one
    note per mode that was baked."""
    channels: list[Channel] = []
    baked: dict[str, list[str]] = {}
    for c in clip.channels:
        if needs_baking(c.track):
            track = bake_track(c.track, rotation=c.path == "rotation", rate=rate)
            channels.append(Channel(c.target, c.path, track))
            baked.setdefault(_mode(c.track), []).append(f"{c.target}.{c.path}")
        else:
            channels.append(c)
    if not baked:
        return clip, ()
    notes = []
    for mode, names in baked.items():
        listed = ", ".join(names[:_LISTED]) + (", ..." if len(names) > _LISTED else "")
        notes.append(
            f"clip {clip.name!r}: {len(names)} {mode} track(s) baked to LINEAR at {rate:g} "
            f"keys/s plus the original keys ({listed})"
        )
    return Clip(clip.name, tuple(channels)), tuple(notes)
