"""Blend spaces: weights over sample poses placed on a line or a plane.

- :class:`BlendSpace1D`: samples at parameter values (e.g. speeds); a query gets weights on
  its two neighbours, linear between them, clamped to the end samples outside the range.
- :class:`BlendSpace2D`: samples at points (e.g. velocity x, z); a query gets barycentric
  weights in its triangle of the Delaunay triangulation (``scipy.spatial.Delaunay``); a query
  outside the convex hull is first moved to the closest point of the hull.

Weights are ``(..., N)`` in the samples' order, ``>= 0`` and summing to 1; feed them to
:func:`armatura.anim.blend.blend`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import Delaunay, QhullError

from armatura._checks import Float, finite
from armatura.errors import ValidationError

__all__ = ["BlendSpace1D", "BlendSpace2D"]


class BlendSpace1D:
    """Samples at distinct parameter values ``samples (N,)`` (any order)."""

    samples: Float

    def __init__(self, samples: Sequence[float] | ArrayLike) -> None:
        s = finite(samples, "samples")
        if s.ndim != 1 or s.size == 0:
            raise ValidationError(f"samples: expected shape (N,) with N >= 1, got {s.shape}")
        order = np.argsort(s, kind="stable")
        if np.any(np.diff(s[order]) <= 0):
            raise ValidationError("samples: expected distinct values")
        self.samples = s.copy()
        self.samples.setflags(write=False)
        self._order: NDArray[np.intp] = order
        self._sorted: Float = s[order]

    def __len__(self) -> int:
        return int(self.samples.size)

    def weights(self, x: ArrayLike) -> Float:
        """Weights ``(..., N)`` for queries ``x (...)``: linear between the two neighbouring
        samples, all weight on the nearest end sample outside ``[min, max]``."""
        q = finite(x, "x")
        n = self.samples.size
        out = np.zeros((*q.shape, n))
        if n == 1:
            out[..., 0] = 1.0
            return out
        s = self._sorted
        q = np.clip(q, s[0], s[-1])
        k = np.clip(np.searchsorted(s, q, side="right") - 1, 0, n - 2)
        a = (q - s[k]) / (s[k + 1] - s[k])
        lo = self._order[k]
        hi = self._order[k + 1]
        np.put_along_axis(out, lo[..., None], (1.0 - a)[..., None], axis=-1)
        np.put_along_axis(out, hi[..., None], a[..., None], axis=-1)
        return out


class BlendSpace2D:
    """Samples at distinct points ``points (N, 2)``, N >= 3, not all on one line."""

    points: Float

    def __init__(self, points: ArrayLike) -> None:
        p = finite(points, "points", (2,))
        if p.ndim != 2 or p.shape[0] < 3:
            raise ValidationError(f"points: expected shape (N, 2) with N >= 3, got {p.shape}")
        if len(np.unique(p, axis=0)) != len(p):
            raise ValidationError("points: expected distinct points")
        try:
            tri = Delaunay(p)
        except QhullError as exc:
            raise ValidationError("points: expected points not all on one line") from exc
        if len(tri.coplanar):
            raise ValidationError("points: some points were left out of the triangulation")
        self.points = p.copy()
        self.points.setflags(write=False)
        self._tri = tri
        self._edges: NDArray[np.intp] = np.asarray(tri.convex_hull, dtype=np.intp)  # (E, 2)

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def weights(self, xy: ArrayLike) -> Float:
        """Weights ``(..., N)`` for query points ``xy (..., 2)``: barycentric in the enclosing
        Delaunay triangle, or linear on the closest hull edge for a point outside the hull."""
        q = finite(xy, "xy", (2,))
        batch = q.shape[:-1]
        flat = q.reshape(-1, 2)
        n = self.points.shape[0]
        out = np.zeros((flat.shape[0], n))
        simplex = np.asarray(self._tri.find_simplex(flat))
        inside = simplex >= 0
        if np.any(inside):
            s = simplex[inside]
            transform = self._tri.transform[s]  # (Q, 3, 2)
            b = np.einsum("qij,qj->qi", transform[:, :2], flat[inside] - transform[:, 2])
            bary = np.concatenate([b, 1.0 - b.sum(axis=1, keepdims=True)], axis=1)
            bary = np.clip(bary, 0.0, None)
            bary /= bary.sum(axis=1, keepdims=True)
            rows = np.flatnonzero(inside)[:, None]
            out[rows, self._tri.simplices[s]] = bary
        if not np.all(inside):
            pts = flat[~inside]  # (Q, 2)
            a = self.points[self._edges[:, 0]]  # (E, 2)
            d = self.points[self._edges[:, 1]] - a
            rel = pts[:, None, :] - a[None]  # (Q, E, 2)
            u = np.clip(np.einsum("qei,ei->qe", rel, d) / np.einsum("ei,ei->e", d, d), 0.0, 1.0)
            gap = rel - u[..., None] * d[None]
            best = np.argmin(np.einsum("qei,qei->qe", gap, gap), axis=1)  # (Q,)
            ub = u[np.arange(len(pts)), best]
            rows = np.flatnonzero(~inside)
            edge = self._edges[best]
            out[rows, edge[:, 0]] += 1.0 - ub
            out[rows, edge[:, 1]] += ub
        return out.reshape(*batch, n)
