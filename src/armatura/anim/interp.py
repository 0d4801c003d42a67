"""Evaluate a :class:`~armatura.anim.track.Track` at many times at once.

Rotation tracks (``rotation=True``) slerp on the short arc for ``linear`` and normalize after
``cubicspline``, as the glTF 2.0 specification defines.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura.anim.track import Track, locate
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.math._checks import Float, as_float

__all__ = ["Extrapolation", "evaluate", "wrap_time"]

Extrapolation = Literal["clamp", "loop", "pingpong"]


def wrap_time(t: ArrayLike, start: float, end: float, mode: Extrapolation = "clamp") -> Float:
    """Map absolute times into ``[start, end]``: clamp, loop (cycle) or ping-pong."""
    t = as_float(t, "t")
    length = end - start
    if mode == "clamp" or length <= 0:
        if mode not in ("clamp", "loop", "pingpong"):
            raise ValidationError(f"mode: expected clamp, loop or pingpong, got {mode!r}")
        return np.clip(t, start, end)
    if mode == "loop":
        u = np.mod(t - start, length)
        # the end of a positive cycle shows the last key, not the first
        u = np.where((u == 0) & (t > start), length, u)
        return start + u
    if mode == "pingpong":
        u = np.mod(t - start, 2.0 * length)
        return start + np.where(u > length, 2.0 * length - u, u)
    raise ValidationError(f"mode: expected clamp, loop or pingpong, got {mode!r}")


def evaluate(
    track: Track,
    t: ArrayLike,
    *,
    rotation: bool = False,
    located: tuple[np.ndarray, Float] | None = None,
) -> Float:
    """Values ``(*t.shape, *element_shape)`` of ``track`` at times ``t`` (clamped to its keys).

    ``located`` passes a precomputed ``locate(track.times, t)`` so tracks that share key times
    share one interval search.
    """
    k, alpha = locate(track.times, t) if located is None else located
    v = track.values
    if track.key_count == 1:
        single = v[0, 1] if track.interpolation == "cubicspline" else v[0]
        return np.broadcast_to(single, (*np.shape(k), *single.shape)).copy()
    extra = (None,) * (v.ndim - (2 if track.interpolation == "cubicspline" else 1))
    a = alpha[(..., *extra)]
    if track.interpolation == "step":
        return v[np.where(alpha >= 1.0, k + 1, k)].copy()
    if track.interpolation == "linear":
        if rotation:
            return quat.slerp(v[k], v[k + 1], alpha)
        return v[k] + a * (v[k + 1] - v[k])
    # glTF cubic Hermite spline: tangents are scaled by the key interval
    dt = (track.times[k + 1] - track.times[k])[(..., *extra)]
    a2 = a * a
    a3 = a2 * a
    p0, m0 = v[k, 1], v[k, 2] * dt
    p1, m1 = v[k + 1, 1], v[k + 1, 0] * dt
    out = (
        (2 * a3 - 3 * a2 + 1) * p0
        + (a3 - 2 * a2 + a) * m0
        + (-2 * a3 + 3 * a2) * p1
        + (a3 - a2) * m1
    )
    if rotation:
        out = quat.normalize(out)
    return out
