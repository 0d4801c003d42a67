"""Piecewise cubic curves through 3-D control points: the :class:`SplinePath` and its evaluation.

Every kind is stored the same way, as power-basis coefficients ``(..., S, 4, 3)`` of one cubic
per segment, ``p(t) = c0 + c1 t + c2 t^2 + c3 t^3`` with ``t`` in ``[0, 1]``. The curve parameter
``u`` runs over ``[0, S]``: segment ``floor(u)``, local ``t = u - floor(u)``. Derivatives are with
respect to ``u``. See ``docs/paths.md`` and ``docs/conventions.md``.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError

__all__ = ["KINDS", "Kind", "SplinePath", "position", "second_derivative", "tangent"]

Kind = Literal["catmull_rom", "bspline", "bezier"]
KINDS: tuple[str, ...] = get_args(Kind)

# power-basis coefficients (rows c0..c3) from four control points (columns)
_BSPLINE = np.array([[1, 4, 1, 0], [-3, 0, 3, 0], [3, -6, 3, 0], [-1, 3, -3, 1]]) / 6.0
_BEZIER = np.array([[1, 0, 0, 0], [-3, 3, 0, 0], [3, -6, 3, 0], [-1, 3, -3, 1]], dtype=float)


@dataclass(frozen=True, slots=True)
class SplinePath:
    """A curve through control points ``points (..., K, 3)``; leading axes are a batch of paths.

    - ``catmull_rom``: interpolating, through every point. ``alpha`` picks the knot spacing
      ``|P[i+1] - P[i]| ** alpha``: 0.5 centripetal (default, no cusps or self-loops within a
      segment, Yuksel et al. 2011), 0 uniform, 1 chordal. Open paths have ``K - 1`` segments
      (ends extended with reflected phantom points), closed ones ``K``; needs 2 points (3 closed).
    - ``bspline``: uniform cubic B-spline, approximating (C2). ``K - 3`` segments, needs 4 points;
      ``clamped=True`` adds reflected phantom points ``2 P[0] - P[1]`` so it starts at ``P[0]``
      heading to ``P[1]`` and ends at ``P[-1]`` (``K - 1`` segments, needs 2); ``closed=True``
      loops (``K`` segments, needs 3).
    - ``bezier``: a chain of cubic Bezier segments sharing end points, ``K = 3 n + 1``.

    ``coefficients (..., S, 4, 3)`` holds the power-basis cubic of each segment.
    """

    kind: Kind
    points: Float
    _: KW_ONLY
    alpha: float = 0.5
    closed: bool = False
    clamped: bool = False
    coefficients: Float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValidationError(f"kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        points = as_float(self.points, "points", (3,))
        if points.ndim < 2:
            raise ValidationError(f"points: expected shape (..., K, 3), got {points.shape}")
        if not np.all(np.isfinite(points)):
            bad = np.argwhere(~np.isfinite(points))[0]
            raise ValidationError(
                f"points: expected finite numbers, got {points[tuple(bad)]} at index "
                f"{tuple(int(i) for i in bad)}"
            )
        try:
            alpha = float(self.alpha)
        except (TypeError, ValueError):
            alpha = np.nan
        if not (0.0 <= alpha <= 1.0):
            raise ValidationError(f"alpha: expected a number in [0, 1], got {self.alpha!r}")
        if self.closed and self.clamped:
            raise ValidationError("clamped: expected closed=False (a closed path has no ends)")
        if self.clamped and self.kind != "bspline":
            raise ValidationError(
                f"clamped: applies to kind 'bspline' only, got kind {self.kind!r} "
                "(catmull_rom and bezier already pass through their end points)"
            )
        if self.closed and self.kind == "bezier":
            raise ValidationError(
                "closed: expected closed=False for 'bezier' (repeat the first point as the last "
                "to close a chain), got closed=True"
            )
        _check_count(self.kind, points.shape[-2], self.closed, self.clamped)
        _check_extent(points)
        points.setflags(write=False)
        coefficients = _coefficients(self.kind, points, alpha, self.closed, self.clamped)
        coefficients.setflags(write=False)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "alpha", alpha)
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "clamped", bool(self.clamped))
        object.__setattr__(self, "coefficients", coefficients)

    @property
    def segments(self) -> int:
        """Number of cubic segments ``S``; the curve parameter runs over ``[0, S]``."""
        return int(self.coefficients.shape[-3])

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return tuple(self.points.shape[:-2])


def _check_count(kind: str, k: int, closed: bool, clamped: bool) -> None:
    if kind == "bezier":
        if k < 4 or (k - 1) % 3:
            raise ValidationError(
                f"points: a bezier chain needs 3 n + 1 control points (4, 7, 10, ...), got {k}"
            )
        return
    if closed:
        need, what = 3, f"a closed {kind}"
    elif kind == "catmull_rom":
        need, what = 2, "an open catmull_rom"
    elif clamped:
        need, what = 2, "a clamped bspline"
    else:
        need, what = 4, "an open bspline"
    if k < need:
        raise ValidationError(f"points: {what} needs at least {need} control points, got {k}")


def _check_extent(points: Float) -> None:
    """Reject batch items whose control points all coincide (a path of zero length)."""
    spread = np.max(np.abs(points - points[..., :1, :]), axis=(-2, -1))
    scale = np.maximum(1.0, np.max(np.abs(points), axis=(-2, -1)))
    flat = spread <= 1e-12 * scale
    if np.any(flat):
        where = tuple(int(i) for i in np.argwhere(flat)[0]) if flat.ndim else ()
        at = points[(*where, 0)]
        raise ValidationError(
            f"points: expected a path of non-zero length, got all {points.shape[-2]} control "
            f"points at {at.tolist()}" + (f" in batch item {where}" if where else "")
        )


def _extended(points: Float, closed: bool) -> Float:
    """Points with one neighbour added at each end: wrapped (closed) or reflected (open)."""
    if closed:
        return np.concatenate([points[..., -1:, :], points, points[..., :2, :]], axis=-2)
    first = 2.0 * points[..., :1, :] - points[..., 1:2, :]
    last = 2.0 * points[..., -1:, :] - points[..., -2:-1, :]
    return np.concatenate([first, points, last], axis=-2)


def _windows(points: Float, segments: int, step: int) -> Float:
    """Four consecutive control points per segment: ``(..., S, 4, 3)``."""
    index = step * np.arange(segments)[:, None] + np.arange(4)[None, :]
    return points[..., index, :]


def _safe_div(x: Float, d: Float) -> Float:
    """``x / d`` per segment with ``0`` where ``d == 0`` (then ``x`` is zero as well)."""
    ok = d > 0
    return np.where(ok[..., None], x / np.where(ok, d, 1.0)[..., None], 0.0)


def _catmull_rom(windows: Float, alpha: float) -> Float:
    """Hermite form of the Barry-Goldman pyramid with knot spacing ``|dP| ** alpha``.

    Coincident points give zero spacing; the 0/0 terms are replaced by their limit 0, so the
    curve stays finite and a segment between two coincident points is a constant.
    """
    p0, p1, p2, p3 = (windows[..., i, :] for i in range(4))
    d01, d12, d23 = p1 - p0, p2 - p1, p3 - p2
    dt0, dt1, dt2 = (np.linalg.norm(d, axis=-1) ** alpha for d in (d01, d12, d23))
    if alpha == 0.0:  # 0 ** 0 is 1: uniform spacing even for coincident points
        dt0 = dt1 = dt2 = np.ones_like(dt0)
    m1 = _safe_div(d01, dt0) - _safe_div(p2 - p0, dt0 + dt1) + _safe_div(d12, dt1)
    m2 = _safe_div(d12, dt1) - _safe_div(p3 - p1, dt1 + dt2) + _safe_div(d23, dt2)
    m1 = m1 * dt1[..., None]
    m2 = m2 * dt1[..., None]
    c0 = p1
    c1 = m1
    c2 = -3.0 * p1 - 2.0 * m1 + 3.0 * p2 - m2
    c3 = 2.0 * p1 + m1 - 2.0 * p2 + m2
    return np.stack([c0, c1, c2, c3], axis=-2)


def _coefficients(kind: str, points: Float, alpha: float, closed: bool, clamped: bool) -> Float:
    k = points.shape[-2]
    if kind == "bezier":
        return np.einsum("rc,...scd->...srd", _BEZIER, _windows(points, (k - 1) // 3, 3))
    if kind == "catmull_rom":
        ext = _extended(points, closed)
        return _catmull_rom(_windows(ext, k if closed else k - 1, 1), alpha)
    if closed or clamped:
        ext = _extended(points, closed)
        return np.einsum("rc,...scd->...srd", _BSPLINE, _windows(ext, k if closed else k - 1, 1))
    return np.einsum("rc,...scd->...srd", _BSPLINE, _windows(points, k - 3, 1))


def parameter(path: SplinePath, u: ArrayLike) -> Float:
    """``u`` as float64, checked finite, clamped to ``[0, S]`` (open) or wrapped (closed)."""
    u = as_float(u, "u")
    if not np.all(np.isfinite(u)):
        raise ValidationError("u: expected finite curve parameters, got NaN or inf")
    s = float(path.segments)
    if path.closed:
        w = np.mod(u, s)
        return np.where((w == 0.0) & (u > 0.0), s, w)
    return np.clip(u, 0.0, s)


def batch_broadcast(path: SplinePath, shape: tuple[int, ...], name: str) -> tuple[int, ...]:
    """The path batch shape broadcast with ``shape`` (numpy rules), or ValidationError."""
    try:
        return tuple(np.broadcast_shapes(path.batch_shape, shape))
    except ValueError:
        raise ValidationError(
            f"{name}: expected a shape that broadcasts with the path batch shape "
            f"{path.batch_shape}, got {shape}"
        ) from None


def segment_coefficients(path: SplinePath, u: Float) -> tuple[Float, Float]:
    """Coefficients ``(*R, 4, 3)`` of the segment holding each ``u`` and the local ``t (*R,)``.

    ``R`` is the broadcast of the path's batch shape with ``u.shape`` (numpy rules). ``u`` must
    already be in ``[0, S]``.
    """
    shape = batch_broadcast(path, u.shape, "u")
    index = np.minimum(np.floor(u), path.segments - 1).astype(np.intp)
    t = u - index
    coeff = path.coefficients
    if not path.batch_shape:
        return coeff[index], np.broadcast_to(t, shape)
    lead = (1,) * (len(shape) - len(path.batch_shape))
    flat = coeff.reshape(*lead, *path.batch_shape, path.segments, 12)
    flat = np.broadcast_to(flat, (*shape, path.segments, 12))
    index = np.broadcast_to(index, shape)[..., None, None]
    picked = np.take_along_axis(flat, index, axis=-2)[..., 0, :]
    return picked.reshape(*shape, 4, 3), np.broadcast_to(t, shape)


def evaluate(path: SplinePath, u: Float, order: int) -> Float:
    """Derivative ``order`` (0, 1, 2) at clamped/wrapped parameters ``u``: ``(*R, 3)``."""
    c, t = segment_coefficients(path, u)
    t = t[..., None]
    if order == 0:
        return ((c[..., 3, :] * t + c[..., 2, :]) * t + c[..., 1, :]) * t + c[..., 0, :]
    if order == 1:
        return (3.0 * c[..., 3, :] * t + 2.0 * c[..., 2, :]) * t + c[..., 1, :]
    return 6.0 * c[..., 3, :] * t + 2.0 * c[..., 2, :]


def position(path: SplinePath, u: ArrayLike) -> Float:
    """Points ``(*R, 3)`` at curve parameters ``u`` in ``[0, S]`` (clamped; wrapped if closed).

    ``R`` is the broadcast of ``path.batch_shape`` with ``u.shape``: one path at many ``u``
    (``(N,)``), one ``u`` per path of a moving batch (``(T,)`` with ``(T, K, 3)`` points), or
    every path at every ``u`` (points ``(T, 1, K, 3)`` with ``u (N,)`` gives ``(T, N, 3)``).
    """
    return evaluate(path, parameter(path, u), 0)


def tangent(path: SplinePath, u: ArrayLike) -> Float:
    """First derivative ``dp/du (*R, 3)`` (not normalized; its norm is the speed in ``u``)."""
    return evaluate(path, parameter(path, u), 1)


def second_derivative(path: SplinePath, u: ArrayLike) -> Float:
    """Second derivative ``d2p/du2 (*R, 3)``; it jumps at segment joins except for bspline."""
    return evaluate(path, parameter(path, u), 2)
