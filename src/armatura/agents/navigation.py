"""Walkable areas, their navigation grid, and agents following waypoints.

A :class:`Walkable` is a polygon with holes on the ground plane ((x, z) in meters). It is stored
with the free space on the left of every edge: the outer ring counter-clockwise (positive signed
area in the (x, z) plane), the holes clockwise, whatever orientation the caller gave.
:meth:`Walkable.obstacle_polygons` hands the same rings to
:meth:`armatura.agents.obstacles.Obstacles.from_polygons` in its convention (outer ring clockwise =
a boundary agents stay inside, holes counter-clockwise = solid).

A :class:`NavGrid` rasterizes the area at a cell size and erodes it by the agent radius: a cell is
free when its centre lies inside the area at least ``radius`` from every wall. The clearance is
the exact distance from the cell centre to the polygon edges (not a distance transform of the
raster, so it does not lose half a cell at walls). Planning on the grid lives in
:mod:`armatura.agents.pathfind`; the local part (other agents, the player) is ORCA's, with the
current waypoint of :func:`follow` as each agent's goal.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.agents import plane
from armatura.errors import ValidationError
from armatura.limits import MAX_GRID_CELLS

__all__ = ["NavGrid", "Walkable", "Waypoints", "follow"]

_CHUNK = 1 << 20  # points x edges per vectorized block


def _signed_area(ring: Float) -> float:
    return 0.5 * float(np.sum(plane.det(ring, np.roll(ring, -1, axis=0))))


def _ring(value: ArrayLike, name: str) -> Float:
    ring = as_float(value, name, (2,))
    if ring.ndim != 2:
        raise ValidationError(f"{name}: expected shape (K, 2), got {ring.shape}")
    if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]  # a closed ring given with its first vertex repeated
    if len(ring) < 3:
        raise ValidationError(f"{name}: expected at least 3 vertices, got {len(ring)}")
    if not np.all(np.isfinite(ring)):
        raise ValidationError(f"{name}: expected finite coordinates, got NaN or inf")
    edges = np.linalg.norm(np.roll(ring, -1, axis=0) - ring, axis=1)
    if np.any(edges == 0.0):
        raise ValidationError(f"{name}: expected distinct consecutive vertices, got a repeat")
    scale = float(np.ptp(ring, axis=0).max())
    if abs(_signed_area(ring)) <= 1e-12 * scale * scale:
        raise ValidationError(f"{name}: expected a polygon with area, got a degenerate one")
    return ring


def _edges_cross(a: Float, b: Float, ring_of: NDArray[np.intp], index: NDArray[np.intp]) -> bool:
    """Whether two edges ``a[i] -> b[i]`` that are not neighbours in one ring cross or touch."""
    i, j = np.triu_indices(len(a), 1)
    size = np.bincount(ring_of)[ring_of[i]]
    same = ring_of[i] == ring_of[j]
    gap = np.abs(index[i] - index[j])
    keep = ~(same & ((gap == 1) | (gap == size - 1)))
    i, j = i[keep], j[keep]
    p, r, q, s = a[i], b[i] - a[i], a[j], b[j] - a[j]
    d1, d2 = plane.det(r, q - p), plane.det(r, q + s - p)
    d3, d4 = plane.det(s, p - q), plane.det(s, p + r - q)
    return bool(np.any((d1 * d2 <= 0) & (d3 * d4 <= 0) & _boxes_meet(p, p + r, q, q + s)))


def _boxes_meet(p0: Float, p1: Float, q0: Float, q1: Float) -> NDArray[np.bool_]:
    """Bounding boxes of segments p and q overlap (rules out collinear disjoint segments)."""
    lo = np.maximum(np.minimum(p0, p1), np.minimum(q0, q1))
    hi = np.minimum(np.maximum(p0, p1), np.maximum(q0, q1))
    return np.all(lo <= hi, axis=-1)


def _point_segment_distance(points: Float, a: Float, b: Float) -> Float:
    """``(M, E)`` distances from ``points (M, 2)`` to segments ``a (E, 2) -> b (E, 2)``."""
    return np.sqrt(_point_segment_sq(points[:, None, :], a[None], b[None]))


def _point_segment_sq(p: Float, a: Float, b: Float) -> Float:
    """Squared distance from points ``p`` to segments ``a -> b`` (broadcasting, last axis 2)."""
    abx, abz = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    apx, apz = p[..., 0] - a[..., 0], p[..., 1] - a[..., 1]
    den = abx * abx + abz * abz
    t = np.clip((apx * abx + apz * abz) / np.where(den > 0, den, 1.0), 0.0, 1.0)
    dx, dz = apx - t * abx, apz - t * abz
    return dx * dx + dz * dz


@dataclass(frozen=True, slots=True)
class Walkable:
    """A walkable area: ``outer (K, 2)`` ring and ``holes`` (tuple of ``(K, 2)`` rings), (x, z).

    Rings are validated (at least 3 distinct vertices, finite, non-zero area, no two edges
    crossing or touching, holes inside the outer ring and outside each other) and reoriented:
    outer counter-clockwise, holes clockwise. A repeated closing vertex is dropped.
    """

    outer: Float
    holes: tuple[Float, ...] = ()

    def __post_init__(self) -> None:
        outer = _ring(self.outer, "outer")
        if isinstance(self.holes, np.ndarray) and self.holes.ndim == 2:
            raise ValidationError("holes: expected a sequence of (K, 2) rings, got one array")
        holes = [_ring(h, f"holes[{i}]") for i, h in enumerate(self.holes)]
        if _signed_area(outer) < 0:
            outer = outer[::-1]
        holes = [h[::-1] if _signed_area(h) > 0 else h for h in holes]
        rings = [outer, *holes]
        a = np.concatenate(rings)
        b = np.concatenate([np.roll(r, -1, axis=0) for r in rings])
        ring_of = np.repeat(np.arange(len(rings)), [len(r) for r in rings])
        index = np.concatenate([np.arange(len(r)) for r in rings])
        if _edges_cross(a, b, ring_of, index):
            raise ValidationError("Walkable: expected simple rings, got crossing or touching edges")
        for i, h in enumerate(holes):
            if not _even_odd(h[:1], outer, np.roll(outer, -1, axis=0))[0]:
                raise ValidationError(f"holes[{i}]: expected inside the outer ring, got outside")
            for k, other in enumerate(holes):
                if k != i and _even_odd(h[:1], other, np.roll(other, -1, axis=0))[0]:
                    raise ValidationError(f"holes[{i}]: expected outside holes[{k}], got inside")
        object.__setattr__(self, "outer", outer)
        object.__setattr__(self, "holes", tuple(holes))

    @classmethod
    def rectangle(
        cls, lo: ArrayLike, hi: ArrayLike, *, holes: Sequence[ArrayLike] = ()
    ) -> Walkable:
        """The axis-aligned rectangle ``lo (2,)`` to ``hi (2,)`` with optional holes."""
        (x0, z0), (x1, z1) = as_float(lo, "lo", (2,)), as_float(hi, "hi", (2,))
        return cls(
            np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]]),
            tuple(as_float(h, "holes") for h in holes),
        )

    def edges(self) -> tuple[Float, Float]:
        """Every ring's edges as ``(a (E, 2), b (E, 2))``, free space on the left of ``a -> b``."""
        rings = (self.outer, *self.holes)
        return np.concatenate(rings), np.concatenate([np.roll(r, -1, axis=0) for r in rings])

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """``(N,)`` whether each of ``points (N, 2)`` lies inside the outer ring and no hole."""
        p = _points(points, "points")
        a, b = self.edges()
        return _even_odd(p, a, b)

    def clearance(self, points: ArrayLike) -> Float:
        """``(N,)`` signed distance to the nearest wall: positive inside, negative outside."""
        p = _points(points, "points")
        a, b = self.edges()
        dist = _blocked(lambda q: _point_segment_distance(q, a, b).min(axis=1), p, len(a))
        return np.where(_even_odd(p, a, b), dist, -dist)

    def segment_clearance(self, start: ArrayLike, end: ArrayLike) -> Float:
        """``(M,)`` smallest distance between segments ``start -> end (M, 2)`` and any wall.

        Zero where a segment crosses or touches a wall.
        """
        p, q = _points(start, "start"), _points(end, "end")
        if p.shape != q.shape:
            raise ValidationError(f"end: expected shape {p.shape}, got {q.shape}")
        a, b = self.edges()

        def block(rows: Float) -> Float:
            s, e = rows[:, :2], rows[:, 2:]
            r, t = (e - s)[:, None, :], (b - a)[None]
            d1, d2 = plane.det(r, a[None] - s[:, None]), plane.det(r, b[None] - s[:, None])
            d3, d4 = plane.det(t, s[:, None] - a[None]), plane.det(t, e[:, None] - a[None])
            hit = (d1 * d2 <= 0) & (d3 * d4 <= 0)
            hit &= _boxes_meet(s[:, None], e[:, None], a[None], b[None])
            s3, e3, a3, b3 = s[:, None], e[:, None], a[None], b[None]
            sq = np.minimum(
                np.minimum(_point_segment_sq(s3, a3, b3), _point_segment_sq(e3, a3, b3)),
                np.minimum(_point_segment_sq(a3, s3, e3), _point_segment_sq(b3, s3, e3)),
            )
            return np.sqrt(np.where(hit, 0.0, sq).min(axis=1))

        return _blocked(block, np.concatenate([p, q], axis=1), len(a))

    def obstacle_polygons(self) -> tuple[Float, ...]:
        """Rings for ``Obstacles.from_polygons``: outer clockwise (boundary), holes CCW (solid)."""
        return tuple(ring[::-1].copy() for ring in (self.outer, *self.holes))


def _points(value: ArrayLike, name: str) -> Float:
    p = as_float(value, name, (2,))
    if p.ndim != 2:
        raise ValidationError(f"{name}: expected shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValidationError(f"{name}: expected finite coordinates, got NaN or inf")
    return p


def _blocked(fn: Callable[[Float], NDArray[Any]], rows: Float, edges: int) -> NDArray[Any]:
    """``fn`` applied to blocks of ``rows`` so that each block holds about _CHUNK pairs."""
    step = max(1, _CHUNK // max(edges, 1))
    parts = [fn(rows[i : i + step]) for i in range(0, len(rows), step)]
    return np.concatenate(parts) if parts else np.zeros(0)


def _even_odd(points: Float, a: Float, b: Float) -> NDArray[np.bool_]:
    """Even-odd rule over edges ``a -> b``: crossings of a ray toward +x from each point."""

    def block(p: Float) -> NDArray[np.bool_]:
        x, z = p[:, :1], p[:, 1:]
        straddle = (a[None, :, 1] > z) != (b[None, :, 1] > z)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (z - a[None, :, 1]) / (b[None, :, 1] - a[None, :, 1])
        cross = straddle & (x < a[None, :, 0] + t * (b[None, :, 0] - a[None, :, 0]))
        return np.count_nonzero(cross, axis=1) % 2 == 1

    return _blocked(block, points, len(a)).astype(bool)


@dataclass(frozen=True, slots=True)
class NavGrid:
    """A walkable area rasterized at ``cell`` meters and eroded by ``radius``.

    Cell ``(i, j)`` has its centre at ``origin + (i, j) * cell``; ``clearance (I, J)`` is the
    signed distance from each centre to the nearest wall (negative outside the area) and
    ``free (I, J)`` marks centres at least ``radius`` inside. Build with :meth:`from_walkable`.
    """

    walkable: Walkable
    cell: float
    radius: float
    origin: Float
    clearance: Float
    free: NDArray[np.bool_]

    def __post_init__(self) -> None:
        if not isinstance(self.walkable, Walkable):
            raise ValidationError(f"walkable: expected a Walkable, got {type(self.walkable)}")
        if not (np.isfinite(self.cell) and self.cell > 0):
            raise ValidationError(f"cell: expected a positive size, got {self.cell}")
        if not (np.isfinite(self.radius) and self.radius >= 0):
            raise ValidationError(f"radius: expected a non-negative radius, got {self.radius}")
        origin = as_float(self.origin, "origin", (2,))
        clearance = as_float(self.clearance, "clearance")
        free = np.asarray(self.free, dtype=bool)
        if origin.shape != (2,):
            raise ValidationError(f"origin: expected shape (2,), got {origin.shape}")
        if clearance.ndim != 2 or free.shape != clearance.shape:
            raise ValidationError(
                f"free: expected the 2-D shape of clearance {clearance.shape}, got {free.shape}"
            )
        object.__setattr__(self, "cell", float(self.cell))
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "clearance", clearance)
        object.__setattr__(self, "free", free)

    @classmethod
    def from_walkable(
        cls, walkable: Walkable, *, cell: float = 0.1, radius: float = 0.25
    ) -> NavGrid:
        """Rasterize ``walkable``; ValidationError for a bad cell or radius or over 4M cells."""
        if not isinstance(walkable, Walkable):
            raise ValidationError(f"walkable: expected a Walkable, got {type(walkable).__name__}")
        if not (np.isfinite(cell) and cell > 0):
            raise ValidationError(f"cell: expected a positive size, got {cell}")
        if not (np.isfinite(radius) and radius >= 0):
            raise ValidationError(f"radius: expected a non-negative radius, got {radius}")
        lo, hi = walkable.outer.min(axis=0), walkable.outer.max(axis=0)
        shape = np.maximum(np.ceil((hi - lo) / cell).astype(np.int64), 1)
        if int(shape[0]) * int(shape[1]) > MAX_GRID_CELLS:
            raise ValidationError(
                f"cell: expected at most {MAX_GRID_CELLS} cells, got {int(shape[0] * shape[1])}"
            )
        origin = lo + 0.5 * cell
        i, j = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
        centres = origin + cell * np.stack([i.ravel(), j.ravel()], axis=1)
        clearance = walkable.clearance(centres).reshape(tuple(shape))
        return cls(walkable, cell, radius, origin, clearance, clearance >= radius)

    @property
    def shape(self) -> tuple[int, int]:
        return (int(self.free.shape[0]), int(self.free.shape[1]))

    def centres(self) -> Float:
        """``(I * J, 2)`` cell centres in flat (row-major) order."""
        i, j = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        return self.origin + self.cell * np.stack([i.ravel(), j.ravel()], axis=1)

    def cell_of(self, points: ArrayLike) -> NDArray[np.intp]:
        """``(N,)`` flat index of the cell containing each point (clamped to the grid)."""
        p = _points(points, "points")
        ij = np.rint((p - self.origin) / self.cell).astype(np.intp)
        ij = np.clip(ij, 0, np.array(self.shape) - 1)
        return ij[:, 0] * self.shape[1] + ij[:, 1]


@dataclass(frozen=True, slots=True)
class Waypoints:
    """Per-agent waypoints: ``points (N, K, 2)`` padded with each agent's last point,
    ``counts (N,)`` waypoints per agent (at least 1), ``index (N,)`` the current waypoint."""

    points: Float
    counts: NDArray[np.intp]
    index: NDArray[np.intp]

    def __post_init__(self) -> None:
        points = as_float(self.points, "points", (2,))
        if points.ndim != 3 or points.shape[1] < 1:
            raise ValidationError(
                f"points: expected shape (N, K, 2) with K >= 1, got {points.shape}"
            )
        n, k = points.shape[:2]
        counts = np.asarray(self.counts)
        index = np.asarray(self.index)
        for name, arr in (("counts", counts), ("index", index)):
            if arr.shape != (n,) or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
                raise ValidationError(f"{name}: expected integers of shape ({n},), got {arr.shape}")
        if np.any((counts < 1) | (counts > k)):
            raise ValidationError(f"counts: expected values in [1, {k}], got {counts}")
        if np.any((index < 0) | (index >= counts)):
            raise ValidationError(f"index: expected values in [0, counts), got {index}")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "counts", counts.astype(np.intp))
        object.__setattr__(self, "index", index.astype(np.intp))

    @property
    def current(self) -> Float:
        """``(N, 2)`` the current waypoint of each agent."""
        return self.points[np.arange(len(self.points)), self.index]

    @property
    def final(self) -> NDArray[np.bool_]:
        """``(N,)`` whether each agent is heading for its last waypoint."""
        return self.index == self.counts - 1


def follow(
    waypoints: Waypoints, positions: ArrayLike, *, reach: float = 0.5
) -> tuple[Waypoints, Float]:
    """Advance each agent past the waypoints it is within ``reach`` of (never past the last).

    Returns the new state and ``(N, 2)`` goals (the current waypoints) to feed ORCA as
    ``CrowdState.goals``. An agent skips every consecutive reached waypoint in one call.
    """
    p = _points(positions, "positions")
    n, k = waypoints.points.shape[:2]
    if p.shape != (n, 2):
        raise ValidationError(f"positions: expected shape ({n}, 2), got {p.shape}")
    if not (np.isfinite(reach) and reach >= 0):
        raise ValidationError(f"reach: expected a non-negative distance, got {reach}")
    dist = np.linalg.norm(waypoints.points - p[:, None, :], axis=-1)
    ks = np.arange(k)[None, :]
    stop = (ks >= waypoints.index[:, None]) & (
        (dist >= reach) | (ks >= waypoints.counts[:, None] - 1)
    )
    state = Waypoints(waypoints.points, waypoints.counts, np.argmax(stop, axis=1))
    return state, state.current
