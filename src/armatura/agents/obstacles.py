"""Static polygon obstacles for crowds, in RVO2's vertex-list form.

A polygon given counter-clockwise (positive signed area in the (x, z) plane) is a solid obstacle:
agents stay outside it. A clockwise polygon is a boundary: agents stay inside it (a room's walls).
Either way the free side of every edge ``vertices[i] -> vertices[next[i]]`` is on its right, which
is the convention of RVO2 (van den Berg et al., "Reciprocal n-body collision avoidance", 2011, and
its reference library), whose ORCA obstacle lines (:mod:`armatura.agents.orca`) use
``unit_directions`` and ``convex`` exactly as stored here.

Point queries (:meth:`Obstacles.contains`, :meth:`Obstacles.nearest`,
:meth:`Obstacles.nearest_free`) are vectorized over points and edges (cost N x V).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float
from armatura.agents import plane
from armatura.errors import ValidationError

__all__ = ["Obstacles"]

Index = NDArray[np.intp]


def _self_intersects(poly: Float) -> bool:
    """Whether two non-adjacent edges of ``poly (K, 2)`` cross or touch."""
    k = len(poly)
    a, b = poly, np.roll(poly, -1, axis=0)
    i, j = np.triu_indices(k, 2)
    keep = ~((i == 0) & (j == k - 1))  # first and last edges are adjacent
    i, j = i[keep], j[keep]
    if i.size == 0:
        return False
    p, r = a[i], b[i] - a[i]
    q, s = a[j], b[j] - a[j]
    d1 = plane.det(r, q - p)
    d2 = plane.det(r, q + s - p)
    d3 = plane.det(s, p - q)
    d4 = plane.det(s, p + r - q)
    return bool(np.any((d1 * d2 <= 0) & (d3 * d4 <= 0)))


@dataclass(frozen=True, slots=True)
class Obstacles:
    """Polygons flattened into vertex arrays (RVO2's layout).

    ``vertices (V, 2)``; ``next``, ``prev (V,)`` vertex indices within the same polygon;
    ``unit_directions (V, 2)`` of the edge leaving each vertex; ``convex (V,)`` whether the vertex
    is convex seen from the free side; ``polygon (V,)`` the polygon of each vertex;
    ``solid (P,)`` per polygon (True: counter-clockwise solid, False: clockwise boundary).
    Build with :meth:`from_polygons`.
    """

    vertices: Float
    next: Index
    prev: Index
    unit_directions: Float
    convex: NDArray[np.bool_]
    polygon: Index
    solid: NDArray[np.bool_]

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices, dtype=np.float64)
        if v.ndim != 2 or v.shape[1] != 2:
            raise ValidationError(f"vertices: expected shape (V, 2), got {v.shape}")
        for name in ("next", "prev", "unit_directions", "convex", "polygon"):
            if np.shape(getattr(self, name))[:1] != (len(v),):
                raise ValidationError(
                    f"{name}: expected {len(v)} rows, got {np.shape(getattr(self, name))}"
                )

    @classmethod
    def from_polygons(cls, polygons: Sequence[ArrayLike]) -> Obstacles:
        """Obstacles from ``polygons``, each ``(K, 2)`` with K >= 3 (not closed: the last vertex
        joins the first). Counter-clockwise: solid; clockwise: boundary."""
        if isinstance(polygons, np.ndarray) and polygons.ndim == 2:
            raise ValidationError(
                "polygons: expected a sequence of (K, 2) arrays, got one (K, 2) array"
            )
        verts: list[Float] = []
        nxt: list[Index] = []
        prv: list[Index] = []
        poly_id: list[Index] = []
        solid: list[bool] = []
        start = 0
        for pi, poly in enumerate(polygons):
            name = f"polygons[{pi}]"
            try:
                p = np.asarray(poly, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ValidationError(
                    f"{name}: expected an array of numbers, got {poly!r}"
                ) from exc
            if p.ndim != 2 or p.shape[1] != 2:
                raise ValidationError(f"{name}: expected shape (K, 2), got {p.shape}")
            if len(p) < 3:
                raise ValidationError(f"{name}: expected at least 3 vertices, got {len(p)}")
            if not np.all(np.isfinite(p)):
                raise ValidationError(f"{name}: expected finite vertices, got NaN or infinity")
            if len(p) > 3 and np.allclose(p[0], p[-1]):
                p = p[:-1]  # tolerate an explicitly closed ring
            edge = np.roll(p, -1, axis=0) - p
            if np.any(np.linalg.norm(edge, axis=1) <= 1e-9):
                raise ValidationError(
                    f"{name}: expected distinct consecutive vertices, got a zero-length edge"
                )
            area = 0.5 * float(np.sum(plane.det(p, np.roll(p, -1, axis=0))))
            if abs(area) <= 1e-9:
                raise ValidationError(
                    f"{name}: expected a polygon with non-zero area, got area {area}"
                )
            if _self_intersects(p):
                raise ValidationError(
                    f"{name}: expected a simple polygon, got self-intersecting edges"
                )
            k = len(p)
            local = np.arange(k)
            verts.append(p)
            nxt.append(start + (local + 1) % k)
            prv.append(start + (local - 1) % k)
            poly_id.append(np.full(k, pi))
            solid.append(area > 0)
            start += k
        if not verts:
            z = np.zeros(0, dtype=np.intp)
            return cls(
                np.zeros((0, 2)), z, z, np.zeros((0, 2)), np.zeros(0, bool), z, np.zeros(0, bool)
            )
        v = np.concatenate(verts)
        n_, p_ = np.concatenate(nxt), np.concatenate(prv)
        d = v[n_] - v
        unit = d / np.linalg.norm(d, axis=1)[:, None]
        # RVO2: convex when leftOf(prev, this, next) >= 0,
        # i.e. det(prev - next, this - prev) >= 0
        convex = plane.det(v[p_] - v[n_], v - v[p_]) >= 0
        return cls(v, n_, p_, unit, convex, np.concatenate(poly_id), np.array(solid, dtype=bool))

    @property
    def vertex_count(self) -> int:
        return int(self.vertices.shape[0])

    def _points(self, points: ArrayLike) -> Float:
        p = np.asarray(points, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2:
            raise ValidationError(f"points: expected shape (N, 2), got {p.shape}")
        return p

    def contains(self, points: ArrayLike) -> NDArray[np.bool_]:
        """``(N,)``: inside any solid obstacle or outside any boundary (not free space)."""
        p = self._points(points)
        if self.vertex_count == 0:
            return np.zeros(len(p), dtype=bool)
        a, b = self.vertices, self.vertices[self.next]
        x, z = p[:, 0:1], p[:, 1:2]
        straddle = (a[:, 1] > z) != (b[:, 1] > z)  # (N, V) even-odd rule along +x
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[:, 0] + (z - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
        crossing = straddle & (x < xc)
        starts = np.flatnonzero(np.r_[True, self.polygon[1:] != self.polygon[:-1]])
        inside = (np.add.reduceat(crossing.astype(np.int64), starts, axis=1) % 2).astype(bool)
        blocked = np.where(self.solid, inside, ~inside)
        return np.any(blocked, axis=1)

    def nearest(self, points: ArrayLike) -> tuple[Float, Float, Index]:
        """For each point: the nearest point on any edge ``(N, 2)``, its distance ``(N,)`` and
        the edge (its first vertex) ``(N,)``."""
        p = self._points(points)
        if self.vertex_count == 0:
            raise ValidationError("obstacles: expected at least one polygon, got none")
        a = self.vertices
        d = self.vertices[self.next] - a
        s = np.einsum("nvk,vk->nv", p[:, None, :] - a, d) / np.einsum("vk,vk->v", d, d)
        s = np.clip(s, 0.0, 1.0)
        q = a + s[..., None] * d  # (N, V, 2)
        dist2 = np.einsum("nvk,nvk->nv", p[:, None, :] - q, p[:, None, :] - q)
        edge = np.argmin(dist2, axis=1)
        rows = np.arange(len(p))
        return q[rows, edge], np.sqrt(dist2[rows, edge]), edge

    def nearest_free(self, points: ArrayLike, *, clearance: ArrayLike = 0.0) -> Float:
        """``points`` moved to free space with ``clearance`` meters from every edge: unchanged
        where already free and clear, else the nearest edge point pushed ``clearance`` to the
        edge's free side (an approximation at concave corners)."""
        p = self._points(points)
        if self.vertex_count == 0:
            return p.copy()
        c = np.broadcast_to(np.asarray(clearance, dtype=np.float64), (len(p),))
        q, dist, edge = self.nearest(p)
        bad = self.contains(p) | (dist < c - 1e-9)
        u = self.unit_directions[edge]
        normal = np.stack([u[:, 1], -u[:, 0]], axis=1)  # right of the edge: the free side
        away = p - q
        length = np.linalg.norm(away, axis=1)
        # outside a convex vertex the way out is along the offset; elsewhere the edge normal
        use_away = ~self.contains(p) & (length > 1e-9)
        direction = np.where(use_away[:, None], away / np.maximum(length, 1e-12)[:, None], normal)
        return np.where(bad[:, None], q + (c + 1e-6)[:, None] * direction, p)
