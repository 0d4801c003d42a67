"""Blender F-curve Bezier keys: exact evaluation and Blender's automatic handles.

Layout: ``times (K,)`` strictly increasing (seconds), ``values (K, *element)`` and
``handles (K, 2, 2, *element)``: ``handles[k, 0]`` is key ``k``'s left handle, ``handles[k, 1]``
its right one, ``handles[k, h, 0]`` the handle's time and ``handles[k, h, 1]`` its value. Every
component of ``element`` is an independent scalar F-curve, as Blender's curves are scalar.
Blender works in frames; convert ``time = frame / fps`` for times and handle times (values are
unchanged). See ``docs/conventions.md``.

:func:`evaluate_bezier` is Blender's ``fcurve_eval_keyframes`` between two keys:

1. Handle times sit on their key's side (``FCurve.update()``, ``sort_time_fcurve``): a left
   handle after its key and a right handle before it are swapped, a single crossing handle has
   its time clamped to the key's.
2. Between keys ``k`` and ``k + 1`` the curve is the 2-D cubic Bezier through ``(key k, right
   handle k, left handle k+1, key k+1)``. A handle reaching further in time than the other key
   is shrunk towards its key to exactly that distance (``BKE_fcurve_correct_bezpart``), which
   keeps time monotonic in the curve parameter.
3. ``x(u) = t`` is solved for ``u`` to machine precision (safeguarded Newton with bisection,
   vectorized) and ``y(u)`` is returned. Segments whose keys and handles agree to float32
   epsilon are flat (Blender's shortcut).

Before the first key and after the last the value is held (extrapolation lives in
:mod:`armatura.anim.interp`); a single key is constant. Blender snaps times within 1e-4 frames
of a key to the key's value and computes in float32; this module does neither.

:func:`auto_handles` is ``BKE_fcurve_handles_recalc`` with ``calchandleNurb_intern`` for the
modes ``auto``, ``auto_clamped`` (Blender's default for new keys) and ``vector``:

- ``auto``: the handle direction is the mean of the slopes to the neighbouring keys; each
  handle's time length is its own interval / 2.5614, with an interval taken as at most 5 times
  the other one (so very uneven spacing does not make giant handles).
- ``auto_clamped``: as ``auto``, but a key that is a local extremum (or equal to a neighbour)
  gets flat handles, and a handle whose value would pass the neighbouring key's value is
  clamped to it, the opposite handle realigned so the tangent stays continuous. No overshoot.
- ``vector``: each handle points a third of the way to its neighbouring key.
- ``aligned`` and ``free``: the user places the handles (pass them as ``handles=``);
  Blender re-aligns ``aligned`` handles when editing, this module keeps them as given.
- End keys: the missing neighbour is mirrored through the key, and auto / auto-clamped end
  keys get flat handles unless ``extrapolation`` is ``linear``. ``loop`` and ``cycle_offset``
  stand for a Cycles modifier (on a curve with constant extend, Blender's default): when both
  end keys are auto, the curve is smoothed through the cycle instead, the neighbour across the
  seam being the key one period away, offset by the value change over the cycle; if
  auto-clamping flattened either end, both ends are flat. ``pingpong`` (Cycles' mirror mode)
  and ``clamp`` are Blender's constant extrapolation.

Blender's default "auto handle smoothing" for new F-curves since 2.80 is *Continuous
Acceleration*, a global solve over runs of auto keys; this module computes the classic
per-key handles, Blender's ``auto_smoothing = 'NONE'``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["HANDLE_MODES", "HandleMode", "auto_handles", "evaluate_bezier"]

HandleMode = Literal["auto_clamped", "auto", "vector", "aligned", "free"]
HANDLE_MODES: tuple[str, ...] = get_args(HandleMode)
HandleExtrapolation = Literal["clamp", "linear", "loop", "pingpong", "cycle_offset"]
_EXTRAPOLATIONS: tuple[str, ...] = get_args(HandleExtrapolation)

_AUTO_LENGTH = 2.5614  # Blender's auto handle: time length = interval / 2.5614
_MAX_RATIO = 5.0  # an interval counts as at most 5x its neighbour
_FLAT = float(np.finfo(np.float32).eps)  # Blender's FLT_EPSILON flat-segment test
_TOLERANCE = 1e-15  # parameter accuracy of the time solve
_MAX_ITERATIONS = 200


def _check_keys(times: ArrayLike, values: ArrayLike) -> tuple[Float, Float]:
    times = as_float(times, "times")
    if times.ndim != 1 or times.size == 0:
        raise ValidationError(f"times: expected a non-empty 1-D array, got shape {times.shape}")
    if not np.all(np.isfinite(times)):
        raise ValidationError("times: expected finite numbers, got NaN or inf")
    step = np.diff(times)
    if np.any(step <= 0):
        k = int(np.flatnonzero(step <= 0)[0]) + 1
        raise ValidationError(
            f"times: expected strictly increasing, got key {k} at {times[k]!r} s "
            f"not after key {k - 1} at {times[k - 1]!r} s"
        )
    values = as_float(values, "values")
    if values.ndim == 0 or values.shape[0] != times.size:
        raise ValidationError(
            f"values: expected shape ({times.size}, ...) (one row per key), got {values.shape}"
        )
    if not np.all(np.isfinite(values)):
        raise ValidationError("values: expected finite numbers, got NaN or inf")
    return times, values


def _check_handles(handles: ArrayLike, times: Float, values: Float) -> Float:
    handles = as_float(handles, "handles")
    want = (times.size, 2, 2, *values.shape[1:])
    if handles.shape != want:
        raise ValidationError(
            f"handles: expected shape {want} (key, left/right, time/value, *element), "
            f"got {handles.shape}"
        )
    if not np.all(np.isfinite(handles)):
        raise ValidationError("handles: expected finite numbers, got NaN or inf")
    return handles


def _per_key(times: Float, ndim: int) -> Float:
    """``times (K,)`` shaped to broadcast against ``(K, *element)``."""
    return times.reshape((-1,) + (1,) * (ndim - 1))


def _sanitize(times: Float, handles: Float) -> Float:
    """Handle times on their key's side, as Blender's ``FCurve.update()`` leaves them."""
    key = _per_key(times, handles.ndim - 2)
    left, right = handles[:, 0], handles[:, 1]
    crossed = ((left[:, 0] > key) & (right[:, 0] < key))[:, None]
    left, right = np.where(crossed, right, left), np.where(crossed, left, right)
    left[:, 0] = np.minimum(left[:, 0], key)
    right[:, 0] = np.maximum(right[:, 0], key)
    return np.stack([left, right], axis=1)


def _shrink(key_t: Float, key_v: Float, handle: Float, span: Float) -> tuple[Float, Float]:
    """``BKE_fcurve_correct_bezpart``: a handle longer in time than ``span`` shrinks to it."""
    length = np.abs(handle[:, 0] - key_t)
    fac = np.minimum(np.divide(span, length, out=np.ones_like(length), where=length > span), 1.0)
    return key_t + fac * (handle[:, 0] - key_t), key_v + fac * (handle[:, 1] - key_v)


def _solve_parameter(a: Float, b: Float, s: Float) -> Float:
    """``u`` in [0, 1] with ``x(u) = s`` for ``x = 3a u(1-u)^2 + 3b u^2(1-u) + u^3``.

    ``a, b`` in [0, 1] make ``x`` non-decreasing (zero slope at most at one point), so the root
    is unique; safeguarded Newton (bisection whenever Newton leaves the bracket or fails to
    halve its step, as Numerical Recipes' ``rtsafe``) converges to full precision. Converged
    entries leave the working set, so the few slow ones (near a zero slope) cost little.
    """
    shape = np.broadcast_shapes(np.shape(a), np.shape(b), np.shape(s))
    a, b, s = (np.array(x).ravel() for x in np.broadcast_arrays(a, b, s))
    out = s.copy()
    todo = np.arange(s.size)
    u, lo, hi, last = s.copy(), np.zeros(s.size), np.ones(s.size), np.ones(s.size)
    for _ in range(_MAX_ITERATIONS):
        w = 1 - u
        f = 3 * u * w * (a * w + b * u) + u**3 - s
        lo = np.where(f < 0, u, lo)
        hi = np.where(f > 0, u, hi)
        slope = 3 * a + u * (6 * (b - 2 * a) + 3 * (1 + 3 * a - 3 * b) * u)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = f / slope
        guess = u - newton
        tiny = (f == 0) | (np.abs(newton) <= _TOLERANCE)
        bisect = ~tiny & (~((guess >= lo) & (guess <= hi)) | (np.abs(2 * newton) > last))
        new = np.where(tiny, u, np.where(bisect, 0.5 * (lo + hi), guess))
        last = np.abs(new - u)
        u = new
        done = tiny | (last <= _TOLERANCE)
        count = int(done.sum())
        if count == done.size:
            break
        if count > done.size // 8:  # shrink the working set (converged entries stay put)
            out[todo[done]] = u[done]
            keep = ~done
            todo, a, b, s, u, lo, hi, last = (x[keep] for x in (todo, a, b, s, u, lo, hi, last))
    out[todo] = u
    return out.reshape(shape)


def evaluate_bezier(times: ArrayLike, values: ArrayLike, handles: ArrayLike, t: ArrayLike) -> Float:
    """Values ``(*t.shape, *element)`` of the Bezier F-curves at times ``t`` (seconds), held
    constant outside ``[times[0], times[-1]]``."""
    times, values = _check_keys(times, values)
    handles = _check_handles(handles, times, values)
    t = as_float(t, "t")
    if not np.all(np.isfinite(t)):
        raise ValidationError("t: expected finite times, got NaN or inf")
    element = values.shape[1:]
    if times.size == 1:
        return np.broadcast_to(values[0], (*t.shape, *element)).copy()
    h = _sanitize(times, handles)
    key_t = _per_key(times, values.ndim)
    x0, x3, y0, y3 = key_t[:-1], key_t[1:], values[:-1], values[1:]
    right, left = h[:-1, 1], h[1:, 0]
    flat = (
        (np.abs(y0 - y3) < _FLAT)
        & (np.abs(right[:, 1] - left[:, 1]) < _FLAT)
        & (np.abs(left[:, 1] - y3) < _FLAT)
    )
    span = x3 - x0
    x1, y1 = _shrink(x0, y0, right, span)
    x2, y2 = _shrink(x3, y3, left, span)
    a, b = (x1 - x0) / span, (x2 - x0) / span

    tc = np.clip(t, times[0], times[-1])
    k = np.clip(np.searchsorted(times, tc, side="right") - 1, 0, times.size - 2)
    s = ((tc - times[k]) / (times[k + 1] - times[k]))[(..., *((None,) * len(element)))]
    u = _solve_parameter(a[k], b[k], s)
    w = 1 - u
    y = w**3 * y0[k] + 3 * u * w * (w * y1[k] + u * y2[k]) + u**3 * y3[k]
    # Blender's flat shortcut; at a key Blender returns the key itself
    return np.where(flat[k] & (s < 1), y0[k], y)


def _check_modes(mode: str | Sequence[str], count: int) -> tuple[str, ...]:
    modes = (mode,) * count if isinstance(mode, str) else tuple(mode)
    if len(modes) != count:
        raise ValidationError(
            f"mode: expected one mode or one per key ({count}), got {len(modes)} modes"
        )
    for k, m in enumerate(modes):
        if m not in HANDLE_MODES:
            raise ValidationError(
                f"mode: expected one of {', '.join(HANDLE_MODES)}, got {m!r} for key {k}"
            )
    return modes


def auto_handles(
    times: ArrayLike,
    values: ArrayLike,
    mode: HandleMode | Sequence[HandleMode] = "auto_clamped",
    *,
    handles: ArrayLike | None = None,
    extrapolation: HandleExtrapolation = "clamp",
) -> Float:
    """Blender's handles ``(K, 2, 2, *element)`` for keys in ``mode`` (one mode, or one per key).

    Keys in ``free`` or ``aligned`` mode keep their rows of ``handles`` (required then).
    ``extrapolation`` is the curve's (see the module docstring). A single key gets flat
    zero-length handles.
    """
    times, values = _check_keys(times, values)
    modes = _check_modes(mode, times.size)
    if extrapolation not in _EXTRAPOLATIONS:
        raise ValidationError(
            f"extrapolation: expected one of {', '.join(_EXTRAPOLATIONS)}, got {extrapolation!r}"
        )
    manual = np.array([m in ("free", "aligned") for m in modes])
    if handles is None:
        if np.any(manual):
            k = int(np.flatnonzero(manual)[0])
            raise ValidationError(
                f"handles: key {k} is {modes[k]!r}; expected handles (K, 2, 2, ...) to take "
                "its handles from, got None"
            )
        given = None
    else:
        given = _check_handles(handles, times, values)
    count, nd = times.size, values.ndim
    key_t = np.broadcast_to(_per_key(times, nd), values.shape)
    if count == 1:
        out = np.stack([np.stack([key_t, values], axis=1)] * 2, axis=1)
        return given.copy() if given is not None and manual[0] else out

    def per_key(flags: list[bool]) -> np.ndarray:
        return _per_key(np.array(flags), nd)

    is_auto = [m in ("auto", "auto_clamped") for m in modes]
    clamped = per_key([m == "auto_clamped" for m in modes])
    cycle = extrapolation in ("loop", "cycle_offset") and is_auto[0] and is_auto[-1]
    # neighbours: mirrored through the end keys, or across the seam of a cycle
    prev_t, next_t = np.empty(count), np.empty(count)
    prev_t[1:], next_t[:-1] = times[:-1], times[1:]
    prev_v, next_v = np.empty_like(values), np.empty_like(values)
    prev_v[1:], next_v[:-1] = values[:-1], values[1:]
    if cycle:
        period, rise = times[-1] - times[0], values[-1] - values[0]
        prev_t[0], prev_v[0] = times[-2] - period, values[-2] - rise
        next_t[-1], next_v[-1] = times[1] + period, values[1] + rise
    else:
        prev_t[0], prev_v[0] = 2 * times[0] - times[1], 2 * values[0] - values[1]
        next_t[-1], next_v[-1] = 2 * times[-1] - times[-2], 2 * values[-1] - values[-2]
    has_both = per_key([cycle or 0 < k < count - 1 for k in range(count)])
    dxa, dxb = times - prev_t, next_t - times
    dya, dyb = values - prev_v, next_v - values

    # auto: direction (2, slope sum), time lengths interval / 2.5614, intervals capped at 5x
    slope = dyb / _per_key(dxb, nd) + dya / _per_key(dxa, nd)
    la = _per_key(np.minimum(dxa, _MAX_RATIO * dxb) / (2 * _AUTO_LENGTH), nd)
    lb = _per_key(np.minimum(dxb, _MAX_RATIO * dxa) / (2 * _AUTO_LENGTH), nd)
    left_t, right_t = key_t - 2 * la, key_t + 2 * lb
    left_v, right_v = values - slope * la, values + slope * lb
    # auto clamped: flat at extrema, no handle past its neighbour's value
    up, down = prev_v - values, next_v - values
    extremum = ((up <= 0) & (down <= 0)) | ((up >= 0) & (down >= 0))
    check = clamped & has_both
    flat = check & extremum
    rising = up <= 0
    left_bad = check & ~extremum & np.where(rising, prev_v > left_v, prev_v < left_v)
    right_bad = check & ~extremum & np.where(rising, next_v < right_v, next_v > right_v)
    left_v = np.where(flat, values, np.where(left_bad, prev_v, left_v))
    right_v = np.where(flat, values, np.where(right_bad, next_v, right_v))
    h1, h2 = left_t - key_t, key_t - right_t
    right_v = np.where(left_bad, values + (values - left_v) / h1 * h2, right_v)
    left_v = np.where(~left_bad & right_bad, values + (values - right_v) / h2 * h1, left_v)
    ends = per_key([a and k in (0, count - 1) for k, a in enumerate(is_auto)])
    if cycle:
        locked = flat[0] | flat[-1]  # Blender keeps the two ends of a cycle symmetric
        ends = ends & locked[None]
    if cycle or extrapolation != "linear":
        left_v = np.where(ends, values, left_v)
        right_v = np.where(ends, values, right_v)
    auto = np.stack([np.stack([left_t, left_v], 1), np.stack([right_t, right_v], 1)], 1)

    vector_left = np.stack([key_t - _per_key(dxa, nd) / 3, values - dya / 3], axis=1)
    vector_right = np.stack([key_t + _per_key(dxb, nd) / 3, values + dyb / 3], axis=1)
    vector = np.stack([vector_left, vector_right], axis=1)

    is_vector = _per_key(np.array([m == "vector" for m in modes]), nd + 2)
    out = np.where(is_vector, vector, auto)
    if given is not None:
        out = np.where(_per_key(manual, nd + 2), given, out)
    return out
