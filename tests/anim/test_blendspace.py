"""Blend-space weights: 1-D piecewise linear, 2-D barycentric over a Delaunay triangulation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from armatura.anim.blendspace import BlendSpace1D, BlendSpace2D
from armatura.errors import ValidationError

SAMPLES = [1.5, 0.0, 4.0, 3.0]  # deliberately unsorted
POINTS = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [2.0, 2.0], [1.0, 1.2], [3.0, 1.0]])

coord = st.floats(-5.0, 5.0, allow_nan=False, allow_subnormal=False)


@settings(max_examples=100, deadline=None)
@given(x=st.lists(coord, min_size=1, max_size=8))
def test_1d_weights_reproduce_the_query(x: list[float]) -> None:
    space = BlendSpace1D(SAMPLES)
    w = space.weights(x)
    assert w.shape == (len(x), 4)
    assert np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=-1), 1.0, atol=1e-12)
    assert np.all(np.count_nonzero(w, axis=-1) <= 2)
    np.testing.assert_allclose(w @ np.array(SAMPLES), np.clip(x, 0.0, 4.0), atol=1e-12)


def test_1d_samples_get_all_the_weight() -> None:
    space = BlendSpace1D(SAMPLES)
    np.testing.assert_array_equal(space.weights(SAMPLES), np.eye(4))
    np.testing.assert_array_equal(BlendSpace1D([2.0]).weights([[0.0, 5.0]]), [[[1.0], [1.0]]])
    assert space.weights(2.0).shape == (4,)
    with pytest.raises(ValidationError):
        BlendSpace1D([1.0, 1.0])
    with pytest.raises(ValidationError):
        BlendSpace1D([])
    with pytest.raises(ValidationError):
        space.weights(np.nan)


@settings(max_examples=100, deadline=None)
@given(xy=st.lists(st.tuples(coord, coord), min_size=1, max_size=8))
def test_2d_weights_are_convex(xy: list[tuple[float, float]]) -> None:
    space = BlendSpace2D(POINTS)
    q = np.array(xy)
    w = space.weights(q)
    assert w.shape == (len(xy), len(POINTS))
    assert np.all(w >= 0)
    np.testing.assert_allclose(w.sum(axis=-1), 1.0, atol=1e-12)
    hull = ConvexHull(POINTS)
    inside = np.all(q @ hull.equations[:, :2].T + hull.equations[:, 2] <= -1e-9, axis=1)
    np.testing.assert_allclose((w @ POINTS)[inside], q[inside], atol=1e-9)


def test_2d_outside_projects_to_the_closest_hull_point() -> None:
    space = BlendSpace2D(POINTS)
    w = space.weights([[1.0, -3.0], [-1.0, -1.0], [5.0, 1.0]])
    np.testing.assert_allclose(w @ POINTS, [[1.0, 0.0], [0.0, 0.0], [3.0, 1.0]], atol=1e-12)
    np.testing.assert_allclose(w[1], np.eye(len(POINTS))[0], atol=1e-12)


def test_2d_samples_and_batch_shape() -> None:
    space = BlendSpace2D(POINTS)
    np.testing.assert_allclose(space.weights(POINTS), np.eye(len(POINTS)), atol=1e-12)
    grid = np.stack(np.meshgrid(np.linspace(-1, 4, 5), np.linspace(-1, 3, 3)), axis=-1)
    w = space.weights(grid)
    assert w.shape == (3, 5, len(POINTS))
    assert space.weights([1.0, 1.0]).shape == (len(POINTS),)


def test_2d_bad_points() -> None:
    with pytest.raises(ValidationError):
        BlendSpace2D([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    with pytest.raises(ValidationError):
        BlendSpace2D([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ValidationError):
        BlendSpace2D([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    with pytest.raises(ValidationError):
        BlendSpace2D(POINTS).weights([1.0, 2.0, 3.0])
