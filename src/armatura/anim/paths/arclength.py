"""Arc length of a :class:`~armatura.anim.paths.curve.SplinePath`: a quadrature table and
its inverse.

The table splits the curve parameter range into pieces (8 per segment, halved adaptively where
needed) and integrates the speed ``|dp/du|`` over each with 8-point Gauss-Legendre quadrature,
giving cumulative distances at the piece boundaries. ``distance(u)`` adds one more quadrature
from the piece start to ``u``; the inverse brackets ``s`` by a vectorized bisection over the
table and refines with safeguarded Newton steps (``d distance / du = |dp/du|``), falling back
to bisection where the speed vanishes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.anim.paths.curve import SplinePath, batch_broadcast, evaluate, parameter
from armatura.errors import ValidationError

__all__ = [
    "ArcLengthTable",
    "arc_length_table",
    "at_distance",
    "distance",
    "length",
    "parameter_at_distance",
]

_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(8)
_NEWTON_STEPS = 12
_MAX_HALVINGS = 40


@dataclass(frozen=True, slots=True)
class ArcLengthTable:
    """Cumulative arc length ``distances (..., M + 1)`` at curve parameters ``parameters (M + 1,)``.

    ``parameters`` are the quadrature piece boundaries, increasing from 0 to ``path.segments``
    and shared by every path of the batch; every segment boundary is one of them.
    """

    path: SplinePath
    parameters: Float
    distances: Float

    def __post_init__(self) -> None:
        if not isinstance(self.path, SplinePath):
            raise ValidationError(f"path: expected a SplinePath, got {type(self.path).__name__}")
        knots = np.asarray(self.parameters)
        m = knots.shape[0] - 1 if knots.ndim == 1 else -1
        want = (*self.path.batch_shape, m + 1)
        if m < 1 or np.shape(self.distances) != want:
            raise ValidationError(
                f"distances: expected shape (*batch, M + 1) = {want} for parameters of shape "
                f"{knots.shape}, got {np.shape(self.distances)}"
            )
        if knots[0] != 0.0 or knots[-1] != self.path.segments or np.any(np.diff(knots) <= 0):
            raise ValidationError(
                f"parameters: expected increasing values from 0 to {self.path.segments}, got "
                f"{knots[0]} to {knots[-1]}"
            )

    @property
    def total(self) -> Float:
        """Length of each path of the batch: shape ``path.batch_shape``."""
        return self.distances[..., -1]


def _speed(path: SplinePath, u: Float) -> Float:
    return np.linalg.norm(evaluate(path, u, 1), axis=-1)


def _integral(path: SplinePath, a: Float, b: Float) -> Float:
    """Gauss-Legendre integral of ``|dp/du|`` from ``a`` to ``b`` (same piece, ``a <= b``)."""
    half = 0.5 * (b - a)
    # the node axis goes first so that the trailing axes still line up with the path batch
    x = _NODES.reshape(-1, *(1,) * half.ndim)
    w = _WEIGHTS.reshape(-1, *(1,) * half.ndim)
    return half * np.sum(_speed(path, (a + half) + half * x) * w, axis=0)


def _pieces(path: SplinePath, a: Float, b: Float) -> Float:
    """Integrals over pieces ``[a[i], b[i]]`` for every path: shape ``(*batch, P)``."""
    tail = (1,) * len(path.batch_shape)
    shape = (a.size, *path.batch_shape)
    aa = np.broadcast_to(a.reshape(-1, *tail), shape)
    bb = np.broadcast_to(b.reshape(-1, *tail), shape)
    return np.moveaxis(_integral(path, aa, bb), 0, -1)


def arc_length_table(path: SplinePath, *, tolerance: float = 1e-12) -> ArcLengthTable:
    """Tabulate the arc length of ``path`` by adaptive Gauss-Legendre quadrature.

    Each segment starts as 8 pieces; a piece is halved until 8-point quadrature over it agrees
    with the sum over its halves to ``tolerance`` times the path length (the worst path of the
    batch decides, so all share one set of pieces). Near-cusps, where the speed almost vanishes,
    are refined most.
    """
    if not isinstance(path, SplinePath):
        raise ValidationError(f"path: expected a SplinePath, got {type(path).__name__}")
    tol = float(tolerance)
    if not (np.isfinite(tol) and tol > 0):
        raise ValidationError(f"tolerance: expected a positive number, got {tolerance!r}")
    knots = np.arange(8 * path.segments + 1) / 8.0
    a, b = knots[:-1], knots[1:]
    whole = _pieces(path, a, b)
    scale = tol * float(np.max(np.sum(whole, axis=-1)))
    done_a, done_b, done_v = [], [], []
    for _ in range(_MAX_HALVINGS):
        mid = 0.5 * (a + b)
        left, right = _pieces(path, a, mid), _pieces(path, mid, b)
        fine = left + right
        err = np.abs(fine - whole).reshape(-1, a.size).max(axis=0)
        ok = err <= scale
        done_a.append(a[ok])
        done_b.append(b[ok])
        done_v.append(fine[..., ok])
        if np.all(ok):
            break
        a = np.concatenate([a[~ok], mid[~ok]])
        b = np.concatenate([mid[~ok], b[~ok]])
        whole = np.concatenate([left[..., ~ok], right[..., ~ok]], axis=-1)
    else:  # keep what the last halving gave (a true cusp converges slowly but surely)
        done_a.append(a)
        done_b.append(b)
        done_v.append(whole)
    starts = np.concatenate(done_a)
    order = np.argsort(starts, kind="stable")
    values = np.concatenate(done_v, axis=-1)[..., order]
    parameters = np.concatenate([starts[order], [float(path.segments)]])
    distances = np.concatenate(
        [np.zeros((*path.batch_shape, 1)), np.cumsum(values, axis=-1)], axis=-1
    )
    parameters.setflags(write=False)
    distances.setflags(write=False)
    return ArcLengthTable(path, parameters, distances)


def _table(path: SplinePath | ArcLengthTable) -> ArcLengthTable:
    if isinstance(path, ArcLengthTable):
        return path
    if isinstance(path, SplinePath):
        return arc_length_table(path)
    raise ValidationError(
        f"path: expected a SplinePath or ArcLengthTable, got {type(path).__name__}"
    )


def _rows(table: ArcLengthTable, shape: tuple[int, ...]) -> Float:
    """The table's distances broadcast to ``(*shape, M + 1)``."""
    d = table.distances
    lead = (1,) * (len(shape) - (d.ndim - 1))
    return np.broadcast_to(d.reshape(*lead, *d.shape), (*shape, d.shape[-1]))


def _pick(rows: Float, index: np.ndarray) -> Float:
    return np.take_along_axis(rows, index[..., None], axis=-1)[..., 0]


def _shape(table: ArcLengthTable, x: Float, name: str) -> tuple[int, ...]:
    return batch_broadcast(table.path, x.shape, name)


def length(path: SplinePath | ArcLengthTable) -> Float:
    """Arc length of each path: an array of shape ``path.batch_shape`` (``()`` for one path)."""
    return _table(path).total.copy()


def distance(path: SplinePath | ArcLengthTable, u: ArrayLike) -> Float:
    """Arc length from the start to curve parameter ``u`` (clamped, or wrapped when closed)."""
    table = _table(path)
    u = parameter(table.path, u)
    shape = _shape(table, u, "u")
    u = np.broadcast_to(u, shape)
    m = table.parameters.size - 1
    j = np.clip(np.searchsorted(table.parameters, u, side="right") - 1, 0, m - 1)
    start = table.parameters[j]
    return _pick(_rows(table, shape), j) + _integral(table.path, start, u)


def parameter_at_distance(path: SplinePath | ArcLengthTable, s: ArrayLike) -> Float:
    """Curve parameter ``u`` at arc length ``s`` (clamped to ``[0, length]``; wrapped if closed).

    Where the path stands still (coincident control points) every ``u`` of the still part has
    the same distance; the last one is returned.
    """
    table = _table(path)
    given = as_float(s, "s")
    if not np.all(np.isfinite(given)):
        raise ValidationError("s: expected finite distances, got NaN or inf")
    shape = _shape(table, given, "s")
    rows = _rows(table, shape)
    total = rows[..., -1]
    goal = np.broadcast_to(given, shape)
    if table.path.closed:
        w = np.mod(goal, total)
        goal = np.where((w == 0.0) & (goal > 0.0), total, w)
    else:
        goal = np.clip(goal, 0.0, total)
    m = table.parameters.size - 1
    # vectorized bisection: the last boundary j with distances[j] <= s (capped at M - 1)
    lo = np.zeros(shape, dtype=np.intp)
    hi = np.full(shape, m, dtype=np.intp)
    while np.any(hi - lo > 1):
        mid = (lo + hi) // 2
        below = _pick(rows, mid) <= goal
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    d0, d1 = _pick(rows, lo), _pick(rows, lo + 1)
    a, b = table.parameters[lo], table.parameters[lo + 1]
    span = d1 - d0
    frac = np.where(span > 0, (goal - d0) / np.where(span > 0, span, 1.0), 0.0)
    u = a + np.clip(frac, 0.0, 1.0) * (b - a)
    low, high = a.copy(), b.copy()
    tol = 1e-14 * np.maximum(total, 1e-300)
    for _ in range(_NEWTON_STEPS):
        f = d0 + _integral(table.path, a, u) - goal
        if np.all(np.abs(f) <= tol):
            break
        low = np.where(f < 0, u, low)
        high = np.where(f > 0, u, high)
        speed = _speed(table.path, u)
        ok = speed > 0
        step = u - f / np.where(ok, speed, 1.0)
        inside = ok & (step > low) & (step < high)
        u = np.where(np.abs(f) <= tol, u, np.where(inside, step, 0.5 * (low + high)))
    u = np.where(goal >= total, float(table.path.segments), np.where(goal <= 0.0, 0.0, u))
    return u


def at_distance(path: SplinePath | ArcLengthTable, s: ArrayLike) -> Float:
    """Points ``(*R, 3)`` at arc lengths ``s`` from the start (``R``: batch broadcast with s)."""
    table = _table(path)
    return evaluate(table.path, parameter_at_distance(table, s), 0)


def check_path(path: object) -> SplinePath:
    """``path`` if it is a SplinePath (the door check shared by the path modules)."""
    if not isinstance(path, SplinePath):
        raise ValidationError(f"path: expected a SplinePath, got {type(path).__name__}")
    return path
