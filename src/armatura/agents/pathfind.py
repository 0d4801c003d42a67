"""Routes across a walkable area: A* on the navigation grid, then string pulling.

The grid is a :class:`~armatura.agents.navigation.NavGrid` (cells whose centre keeps ``radius``
from every wall). Moves are 8-connected without cutting corners (a diagonal step needs both
orthogonal neighbours free), costing ``cell`` and ``cell * sqrt(2)``. :func:`plan_path` runs A*
(Hart, Nilsson and Raphael, "A formal basis for the heuristic determination of minimum cost
paths", 1968) with the octile-distance heuristic, which is consistent on this graph, so the path
is a shortest grid path. :func:`plan_paths` serves many agents with one Dijkstra run
(:func:`scipy.sparse.csgraph.dijkstra`) per distinct goal cell: the predecessor tree it returns
is a field every agent descends at once.

Smoothing is line-of-sight string pulling, the any-angle post-processing of Botea, Müller and
Schaeffer ("Near optimal hierarchical path-finding", 2004) and Nash et al. ("Theta*", 2007): from
an anchor, walk along the grid path while the straight segment from the anchor stays at least
``radius`` from every wall (exact segment-to-edge distance, vectorized over agents and edges); when
sight breaks, the last visible waypoint becomes the next anchor. Each replaced stretch is a chord
of the grid path, so the result is never longer (triangle inequality).

Snapping and reachability: a start outside the free space (outside the area, in a hole or
closer than ``radius`` to a wall) begins at the centre of the nearest free cell; a start inside it
begins at the start itself. A goal is reachable when it lies in the walkable area, a free cell lies
within ``radius + cell`` of it, and that cell is connected to the start's. Otherwise the path ends
at the free cell of the start's region nearest the goal and ``reachable`` is False: a result,
never an exception or a hang. A reachable goal with ``radius`` clearance ends the path exactly.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from armatura._checks import Float, as_float
from armatura.agents.navigation import NavGrid, Walkable, Waypoints
from armatura.errors import ValidationError
from armatura.limits import MAX_COORDINATE

__all__ = ["Route", "Routes", "plan_path", "plan_paths"]

Index = NDArray[np.intp]
_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True, slots=True)
class Route:
    """One agent's path: ``points (K, 2)``, whether the goal is ``reachable``, its ``length``."""

    points: Float
    reachable: bool
    length: float

    def __post_init__(self) -> None:
        p = as_float(self.points, "points", (2,))
        if p.ndim != 2 or len(p) < 1 or not np.all(np.isfinite(p)):
            raise ValidationError(f"points: expected finite shape (K, 2), K >= 1, got {p.shape}")
        if not (np.isfinite(self.length) and self.length >= 0):
            raise ValidationError(f"length: expected a non-negative length, got {self.length}")
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "reachable", bool(self.reachable))
        object.__setattr__(self, "length", float(self.length))


@dataclass(frozen=True, slots=True)
class Routes:
    """Many agents' paths: ``points (N, K, 2)`` padded with each agent's last point,
    ``counts (N,)``, ``reachable (N,)``, ``lengths (N,)``."""

    points: Float
    counts: Index
    reachable: NDArray[np.bool_]
    lengths: Float

    def __post_init__(self) -> None:
        p = as_float(self.points, "points", (2,))
        if p.ndim != 3 or p.shape[1] < 1:
            raise ValidationError(f"points: expected shape (N, K, 2), got {p.shape}")
        n = len(p)
        for name in ("counts", "reachable", "lengths"):
            if np.shape(getattr(self, name)) != (n,):
                raise ValidationError(
                    f"{name}: expected shape ({n},), got {np.shape(getattr(self, name))}"
                )
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "counts", np.asarray(self.counts, dtype=np.intp))
        object.__setattr__(self, "reachable", np.asarray(self.reachable, dtype=bool))
        object.__setattr__(self, "lengths", np.asarray(self.lengths, dtype=np.float64))

    def path(self, i: int) -> Route:
        """Agent ``i``'s path on its own."""
        return Route(
            self.points[i, : self.counts[i]], bool(self.reachable[i]), float(self.lengths[i])
        )

    def waypoints(self) -> Waypoints:
        """The following state for :func:`~armatura.agents.navigation.follow`, at waypoint 0."""
        return Waypoints(self.points, self.counts, np.zeros(len(self.points), dtype=np.intp))


def _grid(space: Walkable | NavGrid, radius: float | None, cell: float | None) -> NavGrid:
    if isinstance(space, NavGrid):
        for name, want, got in (("radius", space.radius, radius), ("cell", space.cell, cell)):
            if got is not None and got != want:
                raise ValidationError(f"{name}: expected the grid's {want}, got {got}")
        return space
    if isinstance(space, Walkable):
        return NavGrid.from_walkable(
            space, cell=0.1 if cell is None else cell, radius=0.25 if radius is None else radius
        )
    raise ValidationError(f"space: expected a Walkable or NavGrid, got {type(space).__name__}")


def _points(value: ArrayLike, name: str, n: int | None = None) -> Float:
    p = as_float(value, name, (2,))
    if p.ndim != 2 or (n is not None and len(p) != n) or not np.all(np.isfinite(p)):
        want = f"({'N' if n is None else n}, 2)"
        raise ValidationError(f"{name}: expected finite shape {want}, got {p.shape}")
    if np.any(np.abs(p) > MAX_COORDINATE):  # far points would make the nearest-cell search fail
        raise ValidationError(
            f"{name}: expected coordinates within {MAX_COORDINATE:,.0f} m "
            f"(armatura.limits.MAX_COORDINATE), got {float(np.max(np.abs(p))):g}"
        )
    return p


def _snap(grid: NavGrid, points: Float) -> Index:
    """Flat index of the free cell holding each point, else of the nearest free cell."""
    cells = grid.cell_of(points)
    free = grid.free.ravel()
    bad = ~free[cells]
    if np.any(bad):
        candidates = np.flatnonzero(free)
        _, k = cKDTree(grid.centres()[candidates]).query(points[bad])
        cells[bad] = candidates[k]
    return cells


def _targets(grid: NavGrid, starts: Index, goals: Float) -> tuple[Index, NDArray[np.bool_]]:
    """Cell each agent plans to, and whether that is its goal (see the module docstring)."""
    labels = ndimage.label(grid.free)[0].ravel()  # 4-connected = 8-connected without corner cuts
    centres = grid.centres()
    cells = _snap(grid, goals)
    near = np.linalg.norm(centres[cells] - goals, axis=1) <= grid.radius + grid.cell
    reachable = grid.walkable.contains(goals) & near & (labels[cells] == labels[starts])
    for label in np.unique(labels[starts[~reachable]]):
        agents = np.flatnonzero(~reachable & (labels[starts] == label))
        region = np.flatnonzero(labels == label)
        _, k = cKDTree(centres[region]).query(goals[agents])
        cells[agents] = region[k]
    return cells, reachable


def _astar(free: NDArray[np.bool_], start: int, goal: int) -> list[int]:
    """Cells of a shortest 8-connected path (no corner cutting), in units of one cell."""
    ni, nj = free.shape
    ok = free.ravel().tolist()
    gi, gj = divmod(goal, nj)
    moves = [(di, dj, _SQRT2 if di and dj else 1.0) for di in (-1, 0, 1) for dj in (-1, 0, 1)]
    moves.remove((0, 0, 1.0))

    def h(i: int, j: int) -> float:
        a, b = abs(i - gi), abs(j - gj)
        return max(a, b) + (_SQRT2 - 1.0) * min(a, b)

    g = [math.inf] * (ni * nj)
    parent = [-1] * (ni * nj)
    done = [False] * (ni * nj)
    g[start] = 0.0
    heap = [(h(*divmod(start, nj)), 0.0, start)]
    while heap:
        _, gu, u = heapq.heappop(heap)
        if done[u]:
            continue
        if u == goal:
            break
        done[u] = True
        ui, uj = divmod(u, nj)
        for di, dj, w in moves:
            vi, vj = ui + di, uj + dj
            if not (0 <= vi < ni and 0 <= vj < nj):
                continue
            v = vi * nj + vj
            if not ok[v] or (di and dj and not (ok[ui * nj + vj] and ok[vi * nj + uj])):
                continue
            gv = gu + w
            if gv < g[v]:
                g[v], parent[v] = gv, u
                heapq.heappush(heap, (gv + h(vi, vj), gv, v))
    path = [goal]
    while path[-1] != start:
        path.append(parent[path[-1]])
    return path[::-1]


def _graph(free: NDArray[np.bool_]) -> tuple[csr_matrix, Index]:
    """The grid graph over free cells (node ids ``ids (I * J,)``, -1 where blocked)."""
    ni, nj = free.shape
    ids = np.full(free.shape, -1, dtype=np.intp)
    ids[free] = np.arange(np.count_nonzero(free))
    pad = np.pad(free, 1)
    pad_ids = np.pad(ids, 1, constant_values=-1)
    src, dst, weight = [], [], []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        ok = free & pad[1 + di : ni + 1 + di, 1 + dj : nj + 1 + dj]
        if di and dj:
            ok &= pad[1 + di : ni + 1 + di, 1 : nj + 1] & pad[1 : ni + 1, 1 + dj : nj + 1 + dj]
        src.append(ids[ok])
        dst.append(pad_ids[1 + di : ni + 1 + di, 1 + dj : nj + 1 + dj][ok])
        weight.append(np.full(np.count_nonzero(ok), _SQRT2 if di and dj else 1.0))
    f = int(np.count_nonzero(free))
    graph = csr_matrix(
        (np.concatenate(weight), (np.concatenate(src), np.concatenate(dst))), shape=(f, f)
    )
    return graph, ids.ravel()


def _descend(grid: NavGrid, starts: Index, targets: Index) -> tuple[Float, Index]:
    """Per distinct target, one Dijkstra; every agent walks the predecessor tree at once.

    Returns cell-centre paths ``(N, K, 2)`` padded with the target and their ``counts (N,)``.
    """
    graph, ids = _graph(grid.free)
    centres = grid.centres()[grid.free.ravel()]
    blocks: list[tuple[Index, Index]] = []
    for target in np.unique(targets):
        agents = np.flatnonzero(targets == target)
        goal = ids[target]
        _, pred = dijkstra(graph, directed=False, indices=goal, return_predecessors=True)
        cur = ids[starts[agents]]
        trail = [cur]
        while np.any(cur != goal):  # one step along every agent's path per iteration
            cur = np.where(cur != goal, pred[cur], cur)
            trail.append(cur)
        blocks.append((agents, np.stack(trail, axis=1)))
    k = max(steps.shape[1] for _, steps in blocks)
    nodes = np.zeros((len(starts), k), dtype=np.intp)
    counts = np.zeros(len(starts), dtype=np.intp)
    for agents, steps in blocks:  # one block per distinct target
        nodes[agents] = np.pad(steps, ((0, 0), (0, k - steps.shape[1])), mode="edge")
        counts[agents] = np.argmax(steps == steps[:, -1:], axis=1) + 1
    return centres[nodes], counts


def _endpoints(
    grid: NavGrid,
    raw: Float,
    counts: Index,
    starts: Float,
    goals: Float,
    reachable: NDArray[np.bool_],
) -> tuple[Float, Index]:
    """Put the real start in front and the real goal at the end where they are free."""
    n, k = raw.shape[:2]
    rows = np.arange(n)
    clear = grid.walkable.clearance(np.concatenate([starts, goals])) >= grid.radius
    front = clear[:n] & (np.linalg.norm(starts - raw[:, 0], axis=1) > 1e-9)
    back = clear[n:] & reachable & (np.linalg.norm(goals - raw[rows, counts - 1], axis=1) > 1e-9)
    out = np.zeros((n, k + 2, 2))
    cols = np.arange(k)[None, :] + front[:, None].astype(np.intp)
    out[rows[:, None], cols] = raw
    out[front, 0] = starts[front]
    counts = counts + front
    out[rows[back], counts[back]] = goals[back]
    counts = counts + back
    keep = np.minimum(np.arange(k + 2)[None, :], counts[:, None] - 1)
    return np.take_along_axis(out, keep[..., None], axis=1), counts


def _string_pull(
    walkable: Walkable, pts: Float, counts: Index, radius: float
) -> tuple[Float, Index]:
    n, k = pts.shape[:2]
    out = pts.copy()
    m = np.ones(n, dtype=np.intp)
    anchor = pts[:, 0].copy()
    last = np.minimum(1, counts - 1)
    for j in range(2, k):  # iterations along the paths, vectorized over agents
        act = np.flatnonzero(j < counts)
        clear = walkable.segment_clearance(anchor[act], pts[act, j])
        cut = act[~((clear >= radius - 1e-9) & (clear > 0))]
        out[cut, m[cut]] = pts[cut, last[cut]]
        anchor[cut] = pts[cut, last[cut]]
        m[cut] += 1
        last[act] = j
    multi = np.flatnonzero(counts > 1)
    out[multi, m[multi]] = pts[multi, counts[multi] - 1]
    m[multi] += 1
    keep = np.minimum(np.arange(k)[None, :], m[:, None] - 1)
    return np.take_along_axis(out, keep[..., None], axis=1), m


def _finish(
    grid: NavGrid,
    raw: Float,
    counts: Index,
    starts: Float,
    goals: Float,
    reachable: NDArray[np.bool_],
    smooth: bool,
) -> Routes:
    pts, counts = _endpoints(grid, raw, counts, starts, goals, reachable)
    if smooth:
        pts, counts = _string_pull(grid.walkable, pts, counts, grid.radius)
    lengths = np.linalg.norm(np.diff(pts, axis=1), axis=-1).sum(axis=1)
    return Routes(pts, counts, reachable, lengths)


def plan_path(
    space: Walkable | NavGrid,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    radius: float | None = None,
    cell: float | None = None,
    smooth: bool = True,
) -> Route:
    """A* from ``start (2,)`` to ``goal (2,)``, then string pulling (``smooth=False``: grid path).

    ``radius`` (default 0.25 m) and ``cell`` (default 0.1 m) rasterize a Walkable; with a NavGrid
    they must match it or be left out. Snapping and reachability: see the module docstring.
    """
    grid = _grid(space, radius, cell)
    s = _points(np.reshape(as_float(start, "start"), (1, -1)), "start", 1)
    g = _points(np.reshape(as_float(goal, "goal"), (1, -1)), "goal", 1)
    if not np.any(grid.free):
        return Route(s, False, 0.0)
    s_cell = _snap(grid, s)
    t_cell, reachable = _targets(grid, s_cell, g)
    cells = _astar(grid.free, int(s_cell[0]), int(t_cell[0]))
    raw = grid.centres()[np.asarray(cells)][None]
    return _finish(grid, raw, np.array([len(cells)]), s, g, reachable, smooth).path(0)


def plan_paths(
    space: Walkable | NavGrid,
    starts: ArrayLike,
    goals: ArrayLike,
    *,
    radius: float | None = None,
    cell: float | None = None,
    smooth: bool = True,
) -> Routes:
    """Routes for ``N`` agents from ``starts (N, 2)`` to ``goals (N, 2)``.

    One Dijkstra per distinct goal cell (plus one per distinct fallback cell for unreachable
    goals); agents then descend the predecessor tree together. Options as in :func:`plan_path`.
    """
    grid = _grid(space, radius, cell)
    s = _points(starts, "starts")
    g = _points(goals, "goals", len(s))
    if len(s) == 0:
        return Routes(np.zeros((0, 1, 2)), np.zeros(0, np.intp), np.zeros(0, bool), np.zeros(0))
    if not np.any(grid.free):
        return Routes(
            s[:, None, :], np.ones(len(s), np.intp), np.zeros(len(s), bool), np.zeros(len(s))
        )
    s_cells = _snap(grid, s)
    t_cells, reachable = _targets(grid, s_cells, g)
    raw, counts = _descend(grid, s_cells, t_cells)
    return _finish(grid, raw, counts, s, g, reachable, smooth)
