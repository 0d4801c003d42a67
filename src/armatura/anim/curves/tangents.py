"""Cubic Hermite tracks from explicit tangents, Catmull-Rom, cardinal and Kochanek-Bartels keys.

Every one becomes a glTF ``cubicspline`` :class:`~armatura.anim.track.Track` (in-tangent,
value, out-tangent per key, tangents as time derivatives), so it samples, exports and
round-trips like any glTF spline.

Kochanek-Bartels (1984) with tension ``T``, continuity ``C`` and bias ``B`` per key, for the
differences ``a = p_k - p_{k-1}`` and ``b = p_{k+1} - p_k``:

    out_k = (1-T)(1+C)(1+B)/2 a + (1-T)(1-C)(1-B)/2 b
    in_k  = (1-T)(1-C)(1+B)/2 a + (1-T)(1+C)(1-B)/2 b

are tangents per unit parameter for uniform keys; for keys at any times they become time
derivatives through the paper's spacing adjustment, ``* 2 / (dt_{k-1} + dt_k)``. ``T = C = B = 0``
is Catmull-Rom, ``C = B = 0`` the cardinal spline with tension ``T``. The end keys take the
one-sided difference ``(1 - T) (p_1 - p_0) / dt_0`` (and likewise at the last key).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.anim.track import Track
from armatura.errors import ValidationError

__all__ = [
    "align_hemispheres",
    "cardinal",
    "catmull_rom",
    "hermite",
    "kochanek_bartels",
    "kochanek_bartels_tangents",
]


def align_hemispheres(q: ArrayLike) -> Float:
    """Flip quaternion keys so each is on the same hemisphere as the previous one."""
    q = as_float(q, "values", (4,))
    if q.shape[0] < 2:
        return q.copy()
    sign = np.where(np.einsum("...i,...i->...", q[1:], q[:-1]) < 0, -1.0, 1.0)
    turns: Float = np.cumprod(sign, axis=0, dtype=np.float64)
    flips = np.concatenate([np.ones((1, *sign.shape[1:])), turns])
    return q * flips[..., None]


def hermite(
    times: ArrayLike,
    values: ArrayLike,
    in_tangents: ArrayLike,
    out_tangents: ArrayLike | None = None,
) -> Track:
    """A cubic Hermite track with explicit tangents (time derivatives, value units per second).

    ``out_tangents`` defaults to ``in_tangents`` (a C1 curve).
    """
    v = as_float(values, "values")
    tin = as_float(in_tangents, "in_tangents")
    tout = tin if out_tangents is None else as_float(out_tangents, "out_tangents")
    for name, arr in (("in_tangents", tin), ("out_tangents", tout)):
        if arr.shape != v.shape:
            raise ValidationError(f"{name}: expected shape {v.shape} (as values), got {arr.shape}")
    return Track(as_float(times, "times"), np.stack([tin, v, tout], axis=1), "cubicspline")


def _per_key(x: ArrayLike, k: int, name: str) -> Float:
    arr = np.broadcast_to(as_float(x, name), (k,)) if np.ndim(x) == 0 else as_float(x, name)
    if arr.shape != (k,):
        raise ValidationError(f"{name}: expected a number or one per key ({k},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite numbers")
    return np.asarray(arr, dtype=np.float64)


def kochanek_bartels_tangents(
    times: ArrayLike,
    values: ArrayLike,
    *,
    tension: ArrayLike = 0.0,
    continuity: ArrayLike = 0.0,
    bias: ArrayLike = 0.0,
) -> tuple[Float, Float]:
    """``(in_tangents, out_tangents)`` as time derivatives, shaped like ``values``."""
    t = as_float(times, "times")
    p = as_float(values, "values")
    if t.ndim != 1 or p.ndim == 0 or p.shape[0] != t.size:
        raise ValidationError(
            f"values: expected {t.size} keys along the first axis, got shape {p.shape}"
        )
    k = t.size
    tin = np.zeros_like(p)
    tout = np.zeros_like(p)
    if k < 2:
        return tin, tout
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ValidationError("times: expected strictly increasing key times")
    tt = _per_key(tension, k, "tension")
    cc = _per_key(continuity, k, "continuity")
    bb = _per_key(bias, k, "bias")
    extra = (None,) * (p.ndim - 1)
    diff = np.diff(p, axis=0)
    if k > 2:
        a, b = diff[:-1], diff[1:]
        T, C, B = (x[1:-1][(..., *extra)] for x in (tt, cc, bb))
        scale = (2.0 / (dt[:-1] + dt[1:]))[(..., *extra)]
        tout[1:-1] = (
            (1 - T) * (1 + C) * (1 + B) / 2 * a + (1 - T) * (1 - C) * (1 - B) / 2 * b
        ) * scale
        tin[1:-1] = (
            (1 - T) * (1 - C) * (1 + B) / 2 * a + (1 - T) * (1 + C) * (1 - B) / 2 * b
        ) * scale
    tin[0] = tout[0] = (1 - tt[0]) * diff[0] / dt[0]
    tin[-1] = tout[-1] = (1 - tt[-1]) * diff[-1] / dt[-1]
    return tin, tout


def kochanek_bartels(
    times: ArrayLike,
    values: ArrayLike,
    *,
    tension: ArrayLike = 0.0,
    continuity: ArrayLike = 0.0,
    bias: ArrayLike = 0.0,
    rotation: bool = False,
) -> Track:
    """A Kochanek-Bartels (TCB) spline track; ``rotation=True`` aligns quaternion hemispheres
    first (sample it with ``rotation=True``, which normalizes)."""
    v = align_hemispheres(values) if rotation else as_float(values, "values")
    tin, tout = kochanek_bartels_tangents(
        times, v, tension=tension, continuity=continuity, bias=bias
    )
    return hermite(times, v, tin, tout)


def cardinal(
    times: ArrayLike, values: ArrayLike, *, tension: float = 0.0, rotation: bool = False
) -> Track:
    """A cardinal spline track (tension 0: Catmull-Rom; 1: zero tangents)."""
    return kochanek_bartels(times, values, tension=tension, rotation=rotation)


def catmull_rom(times: ArrayLike, values: ArrayLike, *, rotation: bool = False) -> Track:
    """A Catmull-Rom spline track through the keys (non-uniform spacing handled)."""
    return kochanek_bartels(times, values, rotation=rotation)
