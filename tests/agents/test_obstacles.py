"""Obstacles: orientation, point queries against shapely, and validation."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.agents.obstacles import Obstacles
from armatura.errors import ValidationError

shapely = pytest.importorskip("shapely")

SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])  # counter-clockwise
L_SHAPE = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0], [1.0, 1.0], [1.0, 3.0], [0.0, 3.0]])


def test_orientation_solid_and_boundary() -> None:
    obs = Obstacles.from_polygons([SQUARE, SQUARE[::-1] * 5 - 1])
    np.testing.assert_array_equal(obs.solid, [True, False])
    assert obs.vertex_count == 8
    assert obs.convex[:4].all()  # a solid square: every corner convex from outside
    assert not obs.convex[4:].any()  # a room seen from inside: every corner concave


def test_concave_vertex_flagged() -> None:
    obs = Obstacles.from_polygons([L_SHAPE])
    np.testing.assert_array_equal(obs.convex, [True, True, True, False, True, True])


def test_next_prev_and_unit_directions() -> None:
    obs = Obstacles.from_polygons([SQUARE, L_SHAPE])
    np.testing.assert_array_equal(obs.next[obs.prev], np.arange(10))
    np.testing.assert_allclose(obs.unit_directions[0], [1.0, 0.0])
    np.testing.assert_allclose(np.linalg.norm(obs.unit_directions, axis=1), 1.0)


def test_contains_matches_shapely() -> None:
    rng = np.random.default_rng(0)
    room = np.array([[-4.0, -4.0], [-4.0, 4.0], [4.0, 4.0], [4.0, -4.0]])  # clockwise
    obs = Obstacles.from_polygons([L_SHAPE, room])
    pts = rng.uniform(-5, 5, (2000, 2))
    solid = shapely.Polygon(L_SHAPE)
    inside_room = shapely.Polygon(room)
    ref = np.array(
        [
            solid.contains(shapely.Point(p)) or not inside_room.contains(shapely.Point(p))
            for p in pts
        ]
    )
    np.testing.assert_array_equal(obs.contains(pts), ref)


def test_nearest_matches_shapely() -> None:
    rng = np.random.default_rng(1)
    obs = Obstacles.from_polygons([L_SHAPE, SQUARE + 5.0])
    pts = rng.uniform(-2, 8, (300, 2))
    q, dist, _ = obs.nearest(pts)
    rings = shapely.MultiLineString(
        [shapely.LinearRing(L_SHAPE).coords, shapely.LinearRing(SQUARE + 5.0).coords]
    )
    ref = np.array([rings.distance(shapely.Point(p)) for p in pts])
    np.testing.assert_allclose(dist, ref, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(q - pts, axis=1), ref, atol=1e-9)


def test_nearest_free_clears_obstacles() -> None:
    obs = Obstacles.from_polygons([SQUARE])
    pts = np.array([[1.0, 0.3], [-0.1, 1.0], [5.0, 5.0]])
    out = obs.nearest_free(pts, clearance=0.25)
    np.testing.assert_allclose(out[0], [1.0, -0.25], atol=1e-5)
    np.testing.assert_allclose(out[1], [-0.25, 1.0], atol=1e-5)
    np.testing.assert_array_equal(out[2], pts[2])
    assert not obs.contains(out).any()


def test_empty_obstacles() -> None:
    obs = Obstacles.from_polygons([])
    assert obs.vertex_count == 0
    assert not obs.contains(np.zeros((3, 2))).any()


def test_closed_ring_is_accepted() -> None:
    obs = Obstacles.from_polygons([np.vstack([SQUARE, SQUARE[:1]])])
    assert obs.vertex_count == 4


def test_rejects_too_few_vertices() -> None:
    with pytest.raises(ValidationError, match=r"polygons\[0\]: expected at least 3 vertices"):
        Obstacles.from_polygons([SQUARE[:2]])


def test_rejects_zero_area() -> None:
    with pytest.raises(ValidationError, match="non-zero area"):
        Obstacles.from_polygons([[[0, 0], [1, 1], [2, 2]]])


def test_rejects_self_intersecting() -> None:
    bowtie = [[0, 0], [4, 2], [4, 0], [0, 3]]
    with pytest.raises(ValidationError, match=r"polygons\[1\]: expected a simple polygon"):
        Obstacles.from_polygons([SQUARE, bowtie])


def test_rejects_zero_length_edge() -> None:
    with pytest.raises(ValidationError, match="zero-length edge"):
        Obstacles.from_polygons([[[0, 0], [1, 0], [1, 0], [0, 1]]])


def test_rejects_nan_vertices() -> None:
    with pytest.raises(ValidationError, match="finite"):
        Obstacles.from_polygons([[[0, 0], [1, np.nan], [0, 1]]])


def test_rejects_wrong_shape() -> None:
    with pytest.raises(ValidationError, match=r"expected shape \(K, 2\)"):
        Obstacles.from_polygons([np.zeros((4, 3))])


def test_rejects_single_array() -> None:
    with pytest.raises(ValidationError, match="sequence of"):
        Obstacles.from_polygons(SQUARE)  # type: ignore[arg-type]


def test_rejects_bad_points() -> None:
    with pytest.raises(ValidationError, match="points: expected shape"):
        Obstacles.from_polygons([SQUARE]).contains(np.zeros(3))
