"""Walkable areas, navigation grids, A*, string pulling and waypoint following.

References: matplotlib's point-in-polygon, scipy.sparse.csgraph.shortest_path on a grid graph
built here, closed-form distances and the closed-form shortest path around a square.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path as MplPath
from scipy.sparse import lil_matrix
from scipy.sparse.csgraph import shortest_path

import armatura.agents.pathfind as pathfind
from armatura.agents.navigation import NavGrid, Walkable, Waypoints, follow
from armatura.agents.pathfind import Route, plan_path, plan_paths
from armatura.errors import ValidationError

SQUARE = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
ROOM = Walkable.rectangle([-5, -5], [5, 5], holes=[SQUARE])
# an L-shaped (non-convex) room with two holes
L_SHAPE = np.array([[0, 0], [8, 0], [8, 3], [3, 3], [3, 8], [0, 8]], dtype=float)
L_HOLES = (
    np.array([[1, 1], [2, 1], [2, 2], [1, 2]], dtype=float),
    np.array([[5, 1], [6.5, 1.5], [5.5, 2.2]], dtype=float),
)


def signed_area(ring: np.ndarray) -> float:
    x, z = ring[:, 0], ring[:, 1]
    return 0.5 * float(np.sum(x * np.roll(z, -1) - np.roll(x, -1) * z))


def sample_segments(points: np.ndarray, step: float = 0.01) -> np.ndarray:
    out = [points[:1]]
    for a, b in itertools.pairwise(points):
        k = max(2, int(np.ceil(np.linalg.norm(b - a) / step)) + 1)
        out.append(a + np.linspace(0, 1, k)[:, None] * (b - a))
    return np.concatenate(out)


def test_contains_matches_matplotlib() -> None:
    w = Walkable(L_SHAPE, L_HOLES)
    pts = np.random.default_rng(1).uniform(-1, 9, (4000, 2))
    pts = pts[np.abs(w.clearance(pts)) > 1e-6]  # boundary points are ambiguous for both
    want = MplPath(L_SHAPE).contains_points(pts)
    for hole in L_HOLES:
        want &= ~MplPath(hole).contains_points(pts)
    np.testing.assert_array_equal(w.contains(pts), want)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.3, 3.0), min_size=3, max_size=12), st.integers(0, 2**31))
def test_contains_star_polygon_matches_matplotlib(radii: list[float], seed: int) -> None:
    angles = np.linspace(0, 2 * np.pi, len(radii), endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1) * np.array(radii)[:, None]
    w = Walkable(ring)
    pts = np.random.default_rng(seed).uniform(-3.5, 3.5, (300, 2))
    pts = pts[np.abs(w.clearance(pts)) > 1e-7]
    np.testing.assert_array_equal(w.contains(pts), MplPath(ring).contains_points(pts))


def test_contains_hand_cases() -> None:
    inside = ROOM.contains([[3, 3], [0, 0], [6, 0], [-4.9, 4.9], [0, 1.5]])
    np.testing.assert_array_equal(inside, [True, False, False, True, True])


def test_orientation_normalized_and_obstacle_polygons() -> None:
    w = Walkable(L_SHAPE[::-1], (L_HOLES[0], L_HOLES[1][::-1]))  # outer clockwise, holes mixed
    assert signed_area(w.outer) > 0
    assert all(signed_area(h) < 0 for h in w.holes)
    outer, *holes = w.obstacle_polygons()
    assert signed_area(outer) < 0  # clockwise: a boundary agents stay inside
    assert all(signed_area(h) > 0 for h in holes)  # counter-clockwise: solid
    assert {tuple(map(tuple, outer))} == {tuple(map(tuple, w.outer[::-1]))}


def test_obstacle_polygons_feed_obstacles() -> None:
    from armatura.agents.obstacles import Obstacles

    obstacles = Obstacles.from_polygons(ROOM.obstacle_polygons())
    pts = np.random.default_rng(2).uniform(-6, 6, (500, 2))
    pts = pts[np.abs(ROOM.clearance(pts)) > 1e-6]
    np.testing.assert_array_equal(obstacles.contains(pts), ~ROOM.contains(pts))


def test_closing_vertex_dropped() -> None:
    w = Walkable(np.concatenate([SQUARE, SQUARE[:1]]))
    assert w.outer.shape == (4, 2)


def test_clearance_closed_form() -> None:
    box = Walkable.rectangle([0, 0], [4, 2])
    pts = np.random.default_rng(3).uniform(-1, 5, (300, 2))
    x, z = pts[:, 0], pts[:, 1]
    inside = (x > 0) & (x < 4) & (z > 0) & (z < 2)
    inner = np.minimum.reduce([x, 4 - x, z, 2 - z])
    dx, dz = np.maximum.reduce([-x, x - 4, 0 * x]), np.maximum.reduce([-z, z - 2, 0 * z])
    want = np.where(inside, inner, -np.hypot(dx, dz))
    np.testing.assert_allclose(box.clearance(pts), want, atol=1e-12)


@pytest.mark.parametrize(
    ("outer", "holes", "match"),
    [
        (SQUARE[:2], (), "at least 3"),
        (np.array([[0, 0], [1, 0], [np.nan, 1]]), (), "finite"),
        (np.array([[0, 0], [1, 0], [2, 0]]), (), "degenerate"),
        (np.array([[0, 0], [1, 0], [1, 0], [0, 1]]), (), "distinct"),
        (np.array([[0, 0], [2, 2], [2, 0], [0, 3]]), (), "crossing"),
        (np.zeros((4, 3)), (), "shape"),
        (4 * SQUARE, (SQUARE + 10,), "inside the outer"),
        (4 * SQUARE, (SQUARE + 3.5,), "crossing"),
        (4 * SQUARE, (SQUARE, SQUARE + np.array([0.5, 0.0])), "crossing"),
    ],
    ids=[
        "two_vertices",
        "nan",
        "zero_area",
        "repeated_vertex",
        "bowtie",
        "three_columns",
        "hole_outside",
        "hole_crossing_outer",
        "overlapping_holes",
    ],
)
def test_walkable_validation(outer: np.ndarray, holes: tuple, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        Walkable(outer, holes)


def test_nested_hole_inside_hole_rejected() -> None:
    with pytest.raises(ValidationError, match="outside holes"):
        Walkable(4 * SQUARE, (2 * SQUARE, 0.5 * SQUARE))


def test_navgrid_free_cells_closed_form() -> None:
    grid = NavGrid.from_walkable(Walkable.rectangle([0, 0], [4, 2]), cell=0.2, radius=0.3)
    c = grid.centres()
    inner = np.minimum.reduce([c[:, 0], 4 - c[:, 0], c[:, 1], 2 - c[:, 1]])
    np.testing.assert_array_equal(grid.free.ravel(), inner >= 0.3)
    assert grid.shape == (20, 10)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"cell": 0.0}, "cell"), ({"cell": 1e-4}, "cells"), ({"radius": -1.0}, "radius")],
    ids=["zero_cell", "too_many_cells", "negative_radius"],
)
def test_navgrid_validation(kwargs: dict, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        NavGrid.from_walkable(ROOM, **kwargs)


def grid_graph_lengths(grid: NavGrid, source: int) -> np.ndarray:
    """8-connected, no corner cutting, built cell by cell (independent of pathfind)."""
    ni, nj = grid.shape
    free = grid.free
    graph = lil_matrix((ni * nj, ni * nj))
    for i in range(ni):
        for j in range(nj):
            if not free[i, j]:
                continue
            for di in (-1, 0, 1):
                for dj in (-1, 0, 1):
                    a, b = i + di, j + dj
                    if (di, dj) == (0, 0) or not (0 <= a < ni and 0 <= b < nj) or not free[a, b]:
                        continue
                    if di and dj and not (free[i, b] and free[a, j]):
                        continue
                    graph[i * nj + j, a * nj + b] = grid.cell * math.hypot(di, dj)
    return shortest_path(graph.tocsr(), indices=source)


def test_astar_length_equals_scipy_shortest_path() -> None:
    grid = NavGrid.from_walkable(Walkable(L_SHAPE, L_HOLES), cell=0.25, radius=0.2)
    centres = grid.centres()
    free = np.flatnonzero(grid.free.ravel())
    rng = np.random.default_rng(4)
    source = int(free[0])
    lengths = grid_graph_lengths(grid, source)
    for goal in rng.choice(free, 12, replace=False):
        path = plan_path(grid, centres[source], centres[goal], smooth=False)
        assert path.reachable
        assert path.length == pytest.approx(lengths[goal], abs=1e-9)
        steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
        assert np.all(np.isclose(steps, 0.25) | np.isclose(steps, 0.25 * math.sqrt(2)))
        assert np.all(grid.free.ravel()[grid.cell_of(path.points)])


def test_smoothed_path_shorter_and_clear() -> None:
    w = Walkable(L_SHAPE, L_HOLES)
    grid = NavGrid.from_walkable(w, cell=0.1, radius=0.25)
    for start, goal in (
        ([0.5, 0.5], [7.5, 2.5]),
        ([2.5, 7.5], [7.6, 0.4]),
        ([1.5, 0.4], [1.5, 2.6]),
    ):
        raw = plan_path(grid, start, goal, smooth=False)
        smooth = plan_path(grid, start, goal)
        assert smooth.reachable and raw.reachable
        assert smooth.length <= raw.length + 1e-9
        np.testing.assert_allclose(smooth.points[[0, -1]], [start, goal])
        dense = sample_segments(smooth.points)
        assert np.all(w.contains(dense))
        assert w.clearance(dense).min() >= 0.25 - 1e-6
        assert len(smooth.points) < len(raw.points)


def test_empty_square_straight_line() -> None:
    path = plan_path(Walkable.rectangle([0, 0], [10, 10]), [1.3, 2.1], [8.7, 6.9])
    np.testing.assert_allclose(path.points, [[1.3, 2.1], [8.7, 6.9]])
    assert path.length == pytest.approx(math.hypot(7.4, 4.8))
    assert path.reachable


def around_square_closed_form(start: np.ndarray, half: float, r: float) -> float:
    """Shortest path from start = (-s, 0) to (s, 0) around [-half, half]^2 inflated by r."""
    corner = np.array([-half, half])
    d = np.linalg.norm(start - corner)
    tangent = math.sqrt(d * d - r * r)
    # angle at the corner between the tangent point and the top of the rounded corner
    to_start = math.atan2(*(start - corner)[::-1])
    touch = to_start - math.acos(r / d)  # the tangent point on the upper side
    arc = (math.pi / 2 - touch) % (2 * math.pi)
    arc = min(arc, 2 * math.pi - arc)
    return 2 * (tangent + r * arc) + 2 * half


def test_square_hole_closed_form_length() -> None:
    path = plan_path(ROOM, [-3, 0], [3, 0], radius=0.25, cell=0.1)
    want = around_square_closed_form(np.array([-3.0, 0.0]), 1.0, 0.25)
    assert path.reachable
    assert want - 1e-9 <= path.length <= want + 0.1


def test_unreachable_goal_inside_hole() -> None:
    grid = NavGrid.from_walkable(ROOM, cell=0.1, radius=0.25)
    path = plan_path(grid, [-3, -3], [0.2, 0.1])
    assert not path.reachable
    assert np.all(np.isfinite(path.points)) and np.isfinite(path.length)
    free = grid.centres()[grid.free.ravel()]
    nearest = np.linalg.norm(free - [0.2, 0.1], axis=1).min()
    assert np.linalg.norm(path.points[-1] - [0.2, 0.1]) == pytest.approx(nearest)


DUMBBELL = np.array(
    [
        [0, 0],
        [3, 0],
        [3, 1.3],
        [5, 1.3],
        [5, 0],
        [8, 0],
        [8, 3],
        [5, 3],
        [5, 1.6],
        [3, 1.6],
        [3, 3],
        [0, 3],
    ],
    dtype=float,
)  # two rooms joined by a corridor 0.3 m wide


def test_unreachable_goal_in_disconnected_region() -> None:
    w = Walkable(DUMBBELL)
    path = plan_path(w, [1, 1.5], [7, 1.5], radius=0.25)
    assert not path.reachable and np.isfinite(path.length)
    assert path.points[-1][0] < 3.0  # stopped in the start's room, at the corridor's mouth
    assert path.points[-1][0] == pytest.approx(3.0 - 0.25, abs=0.1)
    assert plan_path(w, [1, 1.5], [7, 1.5], radius=0.1).reachable


def test_goal_outside_area_unreachable() -> None:
    path = plan_path(ROOM, [-3, -3], [7, 0])
    assert not path.reachable
    assert path.points[-1][0] == pytest.approx(5 - 0.25, abs=0.1)


def test_start_outside_snapped_to_nearest_free_cell() -> None:
    grid = NavGrid.from_walkable(ROOM, cell=0.1, radius=0.25)
    path = plan_path(grid, [-7, 0.03], [3, 0])
    assert path.reachable
    free = grid.centres()[grid.free.ravel()]
    assert np.linalg.norm(path.points[0] - [-7, 0.03]) == pytest.approx(
        np.linalg.norm(free - [-7, 0.03], axis=1).min()
    )


def test_start_equals_goal() -> None:
    path = plan_path(ROOM, [3, 3], [3, 3])
    assert path.reachable and path.length == 0.0


def test_no_free_space_is_a_result() -> None:
    path = plan_path(Walkable.rectangle([0, 0], [0.4, 0.4]), [0.2, 0.2], [0.3, 0.3], radius=0.25)
    assert not path.reachable and path.length == 0.0
    paths = plan_paths(Walkable.rectangle([0, 0], [0.4, 0.4]), [[0.2, 0.2]], [[0.3, 0.3]])
    assert not paths.reachable[0]


def test_plan_paths_match_per_agent_astar(monkeypatch: pytest.MonkeyPatch) -> None:
    grid = NavGrid.from_walkable(Walkable(L_SHAPE, L_HOLES), cell=0.1, radius=0.25)
    rng = np.random.default_rng(5)
    starts = np.concatenate(
        [rng.uniform(0.3, 2.7, (20, 2)), rng.uniform([3.5, 0.3], [7.7, 2.7], (20, 2))]
    )
    goals = np.repeat([[7.5, 2.5], [2.5, 7.5], [1.5, 1.5]], [15, 15, 10], axis=0)  # last: in a hole
    calls = []
    real = pathfind.dijkstra
    monkeypatch.setattr(pathfind, "dijkstra", lambda *a, **k: calls.append(1) or real(*a, **k))
    raw = plan_paths(grid, starts, goals, smooth=False)
    assert len(calls) == 3  # one run per distinct goal cell
    smooth = plan_paths(grid, starts, goals)
    for i in range(len(starts)):
        single = plan_path(grid, starts[i], goals[i], smooth=False)
        assert raw.lengths[i] == pytest.approx(single.length, abs=1e-9)
        assert raw.reachable[i] == single.reachable
        assert smooth.lengths[i] <= raw.lengths[i] + 1e-9
    np.testing.assert_array_equal(raw.reachable, np.arange(40) < 30)
    dense = np.concatenate([sample_segments(smooth.path(i).points) for i in range(40)])
    assert grid.walkable.clearance(dense).min() >= 0.25 - 1e-6


def test_plan_paths_to_waypoints_and_follow() -> None:
    paths = plan_paths(ROOM, [[-3, 0], [3, 3]], [[3, 0], [3, 3.1]])
    way = paths.waypoints()
    np.testing.assert_array_equal(way.index, [0, 0])
    way, goals = follow(way, paths.points[:, 0])
    np.testing.assert_array_equal(way.index, [1, 1])
    np.testing.assert_allclose(goals[1], [3, 3.1])
    assert way.final[1] and not way.final[0]


def test_follow_advances_past_reached_waypoints() -> None:
    pts = np.array(
        [[[0, 0], [1, 0], [1.2, 0], [3, 0]], [[0, 0], [0, 2], [0, 2], [0, 2]], [[5, 5]] * 4],
        dtype=float,
    )
    way = Waypoints(pts, np.array([4, 2, 1]), np.array([1, 0, 0]))
    way, goals = follow(way, [[1.1, 0.1], [0, 0.1], [5, 5]], reach=0.5)
    np.testing.assert_array_equal(way.index, [3, 1, 0])  # skipped (1,0) and (1.2,0)
    np.testing.assert_allclose(goals, [[3, 0], [0, 2], [5, 5]])
    way, _ = follow(way, [[3, 0], [0, 2], [5, 5]])
    np.testing.assert_array_equal(way.index, [3, 1, 0])  # never past the last waypoint
    way2, _ = follow(Waypoints(pts, np.array([4, 2, 1]), np.array([0, 0, 0])), [[1.1, 0]] * 3)
    np.testing.assert_array_equal(way2.index, [0, 0, 0])  # the current one not reached: stay


def test_waypoints_validation() -> None:
    pts = np.zeros((2, 3, 2))
    with pytest.raises(ValidationError, match="counts"):
        Waypoints(pts, np.array([0, 3]), np.array([0, 0]))
    with pytest.raises(ValidationError, match="index"):
        Waypoints(pts, np.array([2, 3]), np.array([2, 0]))
    with pytest.raises(ValidationError, match="points"):
        Waypoints(np.zeros((2, 2)), np.array([1, 1]), np.array([0, 0]))
    way = Waypoints(pts, np.array([2, 3]), np.array([0, 0]))
    with pytest.raises(ValidationError, match="positions"):
        follow(way, np.zeros((3, 2)))
    with pytest.raises(ValidationError, match="reach"):
        follow(way, np.zeros((2, 2)), reach=-1.0)


def test_plan_path_validation() -> None:
    grid = NavGrid.from_walkable(ROOM, cell=0.2, radius=0.25)
    with pytest.raises(ValidationError, match="radius"):
        plan_path(grid, [-3, 0], [3, 0], radius=0.5)
    with pytest.raises(ValidationError, match="cell"):
        plan_path(grid, [-3, 0], [3, 0], cell=0.1)
    with pytest.raises(ValidationError, match="space"):
        plan_path(SQUARE, [-3, 0], [3, 0])  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="start"):
        plan_path(grid, [np.nan, 0], [3, 0])
    with pytest.raises(ValidationError, match="goals"):
        plan_paths(grid, np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(ValidationError, match="length"):
        Route(np.zeros((2, 2)), True, -1.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        grid.cell = 1.0  # type: ignore[misc]


def test_agent_follows_waypoints_around_hole_with_orca() -> None:
    from armatura.agents.crowd import CrowdState, step
    from armatura.agents.obstacles import Obstacles

    obstacles = Obstacles.from_polygons(ROOM.obstacle_polygons())
    starts, goals = np.array([[-3.0, 0.2], [3.0, -0.2]]), np.array([[3.0, 0.0], [-3.0, 0.0]])
    way = plan_paths(ROOM, starts, goals).waypoints()
    state = CrowdState.create(starts, goals)
    closest = np.inf
    for _ in range(150):
        way, current = follow(way, state.positions)
        state = step(dataclasses.replace(state, goals=current), 0.1, obstacles=obstacles)
        closest = min(closest, float(ROOM.clearance(state.positions).min()))
    np.testing.assert_allclose(state.positions, goals, atol=0.1)
    assert closest > 0.25 - 0.01  # bodies never entered the hole or a wall


ROOM_GRID = NavGrid.from_walkable(ROOM, cell=0.2, radius=0.25)
_coord = st.floats(-4.7, 4.7, allow_nan=False)


@settings(max_examples=25, deadline=None)
@given(st.tuples(_coord, _coord), st.tuples(_coord, _coord))
def test_smoothing_law_random_endpoints(start: tuple, goal: tuple) -> None:
    raw = plan_path(ROOM_GRID, start, goal, smooth=False)
    smooth = plan_path(ROOM_GRID, start, goal)
    assert smooth.reachable == raw.reachable
    assert smooth.length <= raw.length + 1e-9
    assert smooth.length >= np.linalg.norm(smooth.points[-1] - smooth.points[0]) - 1e-9
    clear = ROOM.clearance(sample_segments(smooth.points))
    assert clear.min() >= 0.25 - 0.2  # within a cell where start/goal hug a wall or corner
    inner = sample_segments(smooth.points[1:-1]) if len(smooth.points) > 3 else None
    if inner is not None:
        assert ROOM.clearance(inner).min() >= 0.25 - 1e-6


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**31))
def test_follow_index_never_decreases(seed: int) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-2, 2, (6, 5, 2))
    counts = rng.integers(1, 6, 6)
    way = Waypoints(pts, counts, np.zeros(6, dtype=np.intp))
    for _ in range(5):
        new, goals = follow(way, rng.uniform(-2, 2, (6, 2)), reach=1.0)
        assert np.all(new.index >= way.index) and np.all(new.index < counts)
        np.testing.assert_array_equal(goals, pts[np.arange(6), new.index])
        way = new
