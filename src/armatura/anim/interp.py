"""Evaluate a :class:`~armatura.anim.track.Track` at many times at once.

Rotation tracks (``rotation=True``) slerp on the short arc for ``linear`` and normalize after
``cubicspline`` and ``bezier``, as the glTF 2.0 specification defines for its modes.

Outside its keys a track extrapolates by ``extrapolation``:

- ``clamp``: hold the first / last key (glTF).
- ``linear``: continue with the slope at the end: the end segment's for ``linear``, the end
  tangent for ``cubicspline`` and ``rotation_spline``, the end handle's for ``bezier``
  (Blender's linear extrapolation), zero for ``step``. Rotations continue with the end
  angular velocity.
- ``loop``: cycle; ``pingpong``: cycle forwards and backwards.
- ``cycle_offset``: cycle, each repetition starting where the previous ended (a walk cycle that
  advances): ``value(t + n L) = value(t) + n (end - start)``; rotations compose the delta
  ``q_end q_start^-1`` ``n`` times.

``span`` sets the cycle (default: the track's own first and last key), so every track of a
clip can cycle with the clip's period.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

import armatura._kernels as _kernels
from armatura._checks import Float, as_float
from armatura.anim.polynomial import cubic_coefficients, evaluate_polynomial, linear_coefficients
from armatura.anim.track import Track, locate
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["EXTRAPOLATIONS", "Extrapolation", "evaluate", "wrap_time"]

Extrapolation = Literal["clamp", "linear", "loop", "pingpong", "cycle_offset"]
EXTRAPOLATIONS: tuple[str, ...] = ("clamp", "linear", "loop", "pingpong", "cycle_offset")


def _check_mode(mode: str) -> None:
    if mode not in EXTRAPOLATIONS:
        raise ValidationError(
            f"extrapolation: expected one of {', '.join(EXTRAPOLATIONS)}, got {mode!r}"
        )


def cycles(t: Float, start: float, end: float) -> tuple[Float, Float]:
    """``(u, n)``: ``t = u + n (end - start)`` with ``u`` in ``(start, end]`` (``[start, end]``
    for ``n == 0``), so the end of a positive cycle shows the last key, not the first."""
    length = end - start
    n = np.floor((t - start) / length)
    u = t - n * length
    at_start = (u <= start) & (n > 0)  # t exactly at the end of a cycle
    u = np.where(at_start, end, u)
    n = np.where(at_start, n - 1, n)
    return np.clip(u, start, end), n


def wrap_time(t: ArrayLike, start: float, end: float, mode: str = "clamp") -> Float:
    """Map absolute times into ``[start, end]``: clamp (also for ``linear``), loop (also for
    ``cycle_offset``) or ping-pong."""
    _check_mode(mode)
    t = as_float(t, "t")
    length = end - start
    if mode in ("clamp", "linear") or length <= 0:
        return np.clip(t, start, end)
    if mode in ("loop", "cycle_offset"):
        return cycles(t, start, end)[0]
    u = np.mod(t - start, 2.0 * length)
    return start + np.where(u > length, 2.0 * length - u, u)


def _ease(track: Track, k: np.ndarray, alpha: Float) -> Float:
    from armatura.anim.curves.easing import ease

    assert track.easing is not None  # checked by the caller
    names = np.array([n or "" for n in track.easing], dtype=object)[k]
    out = alpha.copy()
    for name in set(track.easing) - {None}:
        assert name is not None
        sel = names == name
        if np.any(sel):
            out[sel] = ease(name, alpha[sel])
    return out


def _interpolate(
    track: Track, t: Float, rotation: bool, located: tuple[np.ndarray, Float] | None
) -> Float:
    """Values at ``t`` clamped to the keys."""
    k, alpha = locate(track.times, t) if located is None else located
    v = track.values
    if track.key_count == 1:
        single = track.key_values[0]
        return np.broadcast_to(single, (*np.shape(k), *single.shape)).copy()
    mode = track.interpolation
    if mode == "step":
        return v[np.where(alpha >= 1.0, k + 1, k)].copy()
    if mode == "linear":
        if track.easing is not None:
            alpha = _ease(track, k, alpha)
        if rotation:
            return quat.slerp(v[k], v[k + 1], alpha)
        fast = _compiled(track, "linear", k, alpha)
        if fast is not None:
            return fast
        coefficients = linear_coefficients(track.times, v.reshape(track.key_count, -1))
        return _polynomial(track, coefficients, k, alpha)
    if mode == "cubicspline":
        # glTF cubic Hermite spline: tangents are time derivatives, scaled by the key interval
        out = _compiled(track, "hermite", k, alpha)
        if out is None:
            coefficients = cubic_coefficients(track.times, v.reshape(track.key_count, 3, -1))
            out = _polynomial(track, coefficients, k, alpha)
        return quat.normalize(out) if rotation else out
    if mode == "bezier":
        from armatura.anim.curves.bezier import evaluate_bezier

        assert track.handles is not None
        out = evaluate_bezier(track.times, v, track.handles, np.clip(t, track.start, track.end))
        return quat.normalize(out) if rotation else out
    from armatura.anim.curves.rotation_spline import control_rotvecs, evaluate_rotation_spline

    return evaluate_rotation_spline(track.times, v, k, alpha, control_rotvecs(track.times, v))


def _compiled(track: Track, kind: str, k: np.ndarray, alpha: Float) -> Float | None:
    """Linear or cubic Hermite values by the compiled kernel (straight from the keys), or
    None for the numpy path (small jobs, numba absent or switched off)."""
    channels = int(np.prod(track.element_shape, dtype=np.int64))
    work = k.size * channels
    if (family := _kernels.load("tracks", work)) is None:
        return None
    out = np.empty((*k.shape, *track.element_shape))
    keys = _kernels.flat(track.values)
    args = (_kernels.flat(k, np.int64), _kernels.flat(alpha), out.reshape(-1))
    if kind == "hermite":
        _kernels.run(family, "hermite", work, track.times, keys, *args, fresh=(out,))
    else:
        _kernels.run(family, "linear", work, keys, *args, fresh=(out,))
    return out


def _polynomial(track: Track, coefficients: Float, k: np.ndarray, alpha: Float) -> Float:
    dt = track.times[k + 1] - track.times[k]
    out = evaluate_polynomial(coefficients, k.reshape(-1), (alpha * dt).reshape(-1))
    return out.reshape(*k.shape, *track.element_shape)


def _end_slopes(track: Track, rotation: bool) -> tuple[Float, Float]:
    """Rate of change at the first and last key (per second; angular velocity for rotations)."""
    times, v = track.times, track.key_values
    zero = np.zeros(track.element_shape if not rotation else (3,))
    if track.key_count < 2 or track.interpolation == "step":
        return zero, zero
    if rotation:
        if track.interpolation == "rotation_spline":
            from armatura.anim.curves.rotation_spline import angular_velocities

            vel = angular_velocities(times, v)
            return vel[0], vel[-1]
        first = quat.as_rotvec(quat.multiply(quat.conjugate(v[0]), v[1])) / (times[1] - times[0])
        last = quat.as_rotvec(quat.multiply(quat.conjugate(v[-2]), v[-1])) / (times[-1] - times[-2])
        return first, last
    if track.interpolation == "cubicspline":
        return track.values[0, 0], track.values[-1, 2]
    if track.interpolation == "bezier":
        h = track.handles
        assert h is not None

        def slope(dv: Float, dt: Float) -> Float:
            return np.divide(dv, dt, out=np.zeros_like(dv), where=dt != 0)

        return (
            slope(v[0] - h[0, 0, 1], times[0] - h[0, 0, 0]),
            slope(h[-1, 1, 1] - v[-1], h[-1, 1, 0] - times[-1]),
        )
    return (v[1] - v[0]) / (times[1] - times[0]), (v[-1] - v[-2]) / (times[-1] - times[-2])


def _linear_extrapolate(track: Track, t: Float, values: Float, rotation: bool) -> Float:
    first, last = _end_slopes(track, rotation)
    before = np.minimum(t - track.start, 0.0)
    after = np.maximum(t - track.end, 0.0)
    if rotation:
        delta = before[..., None] * first + after[..., None] * last
        return quat.multiply(values, quat.from_rotvec(delta))  # body-frame velocity
    extra = (None,) * len(track.element_shape)
    return values + before[(..., *extra)] * first + after[(..., *extra)] * last


def _cycle_offset(track: Track, base: Float, n: Float, rotation: bool) -> Float:
    v = track.key_values
    if rotation:
        delta = quat.as_rotvec(quat.multiply(v[-1], quat.conjugate(v[0])))
        return quat.multiply(quat.from_rotvec(n[..., None] * delta), base)
    extra = (None,) * len(track.element_shape)
    return base + n[(..., *extra)] * (v[-1] - v[0])


def evaluate(
    track: Track,
    t: ArrayLike,
    *,
    rotation: bool = False,
    extrapolation: Extrapolation = "clamp",
    span: tuple[float, float] | None = None,
    located: tuple[np.ndarray, Float] | None = None,
) -> Float:
    """Values ``(*t.shape, *element_shape)`` of ``track`` at absolute times ``t``.

    ``located`` passes a precomputed ``locate(track.times, wrapped_t)`` so tracks that share key
    times share one interval search (the caller wraps ``t`` first, see :func:`wrap_time`).
    """
    _check_mode(extrapolation)
    if rotation and track.element_shape != (4,):
        raise ValidationError(
            f"rotation: expected a quaternion track (K, 4), got {track.element_shape}"
        )
    if track.interpolation == "rotation_spline" and not rotation:
        raise ValidationError("rotation_spline: only rotation channels use this interpolation")
    t = as_float(t, "t")
    start, end = (track.start, track.end) if span is None else span
    if extrapolation == "cycle_offset" and end > start:
        u, n = cycles(t, start, end)
        base = _interpolate(track, u, rotation, located)
        return _cycle_offset(track, base, n, rotation)
    wrapped = wrap_time(t, start, end, extrapolation)
    values = _interpolate(track, wrapped, rotation, located)
    if extrapolation == "linear":
        return _linear_extrapolate(track, t, values, rotation)
    return values
