"""Spline paths for cameras and flying objects: curves, arc length, timed motion, orientation.

``SplinePath(kind, points)`` is a centripetal Catmull-Rom (``alpha`` 0.5; 0 uniform, 1 chordal),
a uniform cubic B-spline (optionally clamped or closed) or a chain of cubic Bezier segments
through control points ``(..., K, 3)``; leading axes are a batch of paths (for example one per
frame for control points that move). Curve parameters ``u`` run over ``[0, path.segments]``.

- :func:`position`, :func:`tangent`, :func:`second_derivative` at curve parameters;
- :func:`length`, :func:`distance`, :func:`parameter_at_distance`, :func:`at_distance` by
  arc length (:class:`ArcLengthTable`);
- :func:`sample_motion` in time at a speed or over a duration, with a speed profile;
- :func:`orientation` as quaternions, parallel transport or look-ahead;
- :func:`path_clip` a :class:`~armatura.anim.clip.Clip` that flies a joint or camera along it.

Conventions: ``docs/conventions.md``; user guide: ``docs/paths.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.anim.clip import Channel, Clip
from armatura.anim.paths.arclength import (
    ArcLengthTable,
    arc_length_table,
    at_distance,
    check_path,
    distance,
    length,
    parameter_at_distance,
)
from armatura.anim.paths.curve import (
    KINDS,
    Kind,
    SplinePath,
    batch_broadcast,
    evaluate,
    parameter,
    position,
    second_derivative,
    tangent,
)
from armatura.anim.paths.frames import Forward, look_at_frames, transport_frames
from armatura.anim.paths.motion import (
    PROFILES,
    Motion,
    MotionExtrapolation,
    Profile,
    profile_distance,
    sample_motion,
)
from armatura.anim.track import Track
from armatura.errors import ValidationError

__all__ = [
    "KINDS",
    "PROFILES",
    "ArcLengthTable",
    "Forward",
    "Kind",
    "Motion",
    "Profile",
    "SplinePath",
    "arc_length_table",
    "at_distance",
    "distance",
    "length",
    "look_at_frames",
    "orientation",
    "parameter_at_distance",
    "path_clip",
    "position",
    "profile_distance",
    "sample_motion",
    "second_derivative",
    "tangent",
    "transport_frames",
]

Method = Literal["parallel", "look_ahead"]


def _aim(table: ArcLengthTable, u: Float, ahead: Float) -> Float:
    """Directions from the points at ``u`` to the points ``ahead`` further along the path.

    Open paths continue straight along the end tangent past their end; closed ones wrap.
    """
    path = table.path
    here = evaluate(path, u, 0)
    s = distance(table, u) + ahead
    total = table.total
    if path.closed:
        return at_distance(table, np.mod(s, total)) - here
    end_u = np.full(path.batch_shape, float(path.segments))
    end_t = evaluate(path, end_u, 1)
    chord = evaluate(path, end_u, 0) - at_distance(table, 0.999 * total)
    stuck = np.linalg.norm(end_t, axis=-1) <= 1e-12 * np.maximum(total, 1.0)
    end_t = np.where(stuck[..., None], chord, end_t)
    end_t = end_t / np.linalg.norm(end_t, axis=-1, keepdims=True)
    past = np.maximum(s - total, 0.0)
    target = at_distance(table, np.minimum(s, total)) + past[..., None] * end_t
    return target - here


def orientation(
    path: SplinePath,
    u: ArrayLike,
    *,
    method: Method = "parallel",
    up: ArrayLike = (0.0, 1.0, 0.0),
    ahead: float | None = None,
    forward: Forward = "+z",
) -> Float:
    """Frames ``(*R, 4)`` (x, y, z, w) at curve parameters ``u``, propagated along the last axis.

    ``R`` is the path batch shape broadcast with ``u.shape``; its last axis is the sample
    sequence (for a moving batch ``(T, K, 3)`` with ``u (T,)``, the frames over time).

    - ``parallel``: local forward is the unit tangent, local +Y starts as ``up`` and is
      parallel-transported (:func:`~armatura.anim.paths.frames.transport_frames`).
    - ``look_ahead``: local forward aims at the point ``ahead`` meters further along the path
      (default: a twentieth of its length), local +Y stays near ``up`` without flipping
      (:func:`~armatura.anim.paths.frames.look_at_frames`).

    ``forward='-z'`` makes local -Z the forward axis (glTF / three.js cameras).
    """
    path = check_path(path)
    if method not in ("parallel", "look_ahead"):
        raise ValidationError(f"method: expected 'parallel' or 'look_ahead', got {method!r}")
    u = parameter(path, u)
    shape = batch_broadcast(path, u.shape, "u")
    u = np.broadcast_to(u, shape)
    flat = u if shape else u.reshape(1)  # a single sample is a sequence of one
    if method == "parallel":
        x = evaluate(path, flat, 0)
        frames = transport_frames(x, evaluate(path, flat, 1), up=up, forward=forward)
        return frames.reshape(*shape, 4)
    table = arc_length_table(path)
    if ahead is None:
        step = table.total / 20.0
    else:
        step = as_float(ahead, "ahead")
        if step.ndim or not np.isfinite(step) or step <= 0:
            raise ValidationError(f"ahead: expected a positive distance (m), got {ahead!r}")
    aim = _aim(table, flat, step).reshape(*flat.shape, 3)
    frames = look_at_frames(aim, up=up, forward=forward)
    return frames.reshape(*shape, 4)


def path_clip(
    path: SplinePath,
    times: ArrayLike,
    *,
    target: str,
    speed: float | None = None,
    duration: float | None = None,
    profile: Profile | Callable[[Float], ArrayLike] = "linear",
    orientation: Method | None = "parallel",
    up: ArrayLike = (0.0, 1.0, 0.0),
    ahead: float | None = None,
    forward: Forward = "+z",
    extrapolation: MotionExtrapolation = "clamp",
    name: str = "path",
) -> Clip:
    """A clip that moves ``target`` (a joint or camera node name) along ``path``.

    Sampled at ``times (N,)`` (strictly increasing seconds, e.g. 60 Hz): a linear
    ``translation`` track of the positions and, unless ``orientation`` is None, a linear
    (slerped) ``rotation`` track of :func:`orientation` frames. ``path`` is one path, or a batch
    of ``N`` paths, one per time (moving control points). See :func:`sample_motion` for
    ``speed``, ``duration``, ``profile`` and ``extrapolation``.
    """
    path = check_path(path)
    if not isinstance(target, str) or not target:
        raise ValidationError(f"target: expected a joint or node name, got {target!r}")
    times = as_float(times, "times")
    if times.ndim != 1:
        raise ValidationError(f"times: expected a 1-D array of seconds, got shape {times.shape}")
    if path.batch_shape not in ((), times.shape):
        raise ValidationError(
            f"path: expected one path or one per time (batch shape {times.shape}), got batch "
            f"shape {path.batch_shape}"
        )
    if orientation not in ("parallel", "look_ahead", None):
        raise ValidationError(
            f"orientation: expected 'parallel', 'look_ahead' or None, got {orientation!r}"
        )
    motion = sample_motion(
        path, times, speed=speed, duration=duration, profile=profile, extrapolation=extrapolation
    )
    channels = [Channel(target, "translation", Track(times, motion.position, "linear"))]
    if orientation is not None:
        frames = _orient(path, motion.parameter, orientation, up, ahead, forward)
        channels.append(Channel(target, "rotation", Track(times, frames, "linear")))
    return Clip(name, tuple(channels))


def _orient(
    path: SplinePath, u: Float, method: Method, up: ArrayLike, ahead: float | None, forward: Forward
) -> Float:
    """:func:`orientation`, reachable from :func:`path_clip`, whose argument shadows the name."""
    return orientation(path, u, method=method, up=up, ahead=ahead, forward=forward)
