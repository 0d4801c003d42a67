"""Skin weights: glTF normalization, influence limits, automatic weights."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from armatura.errors import ArmaturaWarning, ValidationError
from armatura.skin import automatic_weights, limit_influences, normalize_weights

weight_rows = hnp.arrays(
    np.float64,
    st.tuples(st.integers(1, 20), st.integers(1, 8)),
    elements=st.floats(0.0, 10.0, allow_subnormal=False),
).filter(lambda w: bool(np.all(w.sum(axis=1) > 1e-3)))


def test_normalize_weights_warns_and_fixes() -> None:
    w = np.array([[0.5, 0.25, 0.0, 0.0], [0.7, 0.3, 0.0, 0.0], [2.0, 2.0, 4.0, 0.0]])
    with pytest.warns(ArmaturaWarning, match="2 of 3 vertices do not sum to 1.*normalized"):
        out = normalize_weights(w)
    np.testing.assert_allclose(out, [[2 / 3, 1 / 3, 0, 0], [0.7, 0.3, 0, 0], [0.25, 0.25, 0.5, 0]])


def test_normalize_weights_gltf_tolerance_is_per_nonzero_weight() -> None:
    one = np.array([[1.0 - 1.5e-7, 0.0, 0.0, 0.0]])  # one weight: allowed 2e-7
    four = np.array([[0.25, 0.25, 0.25, 0.25 - 7e-7]])  # four weights: allowed 8e-7
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.testing.assert_allclose(normalize_weights(one).sum(), 1.0, atol=1e-15)
        normalize_weights(four)
    with pytest.warns(ArmaturaWarning):
        normalize_weights(np.array([[1.0 - 3e-7, 0.0, 0.0, 0.0]]))
    with pytest.warns(ArmaturaWarning):
        normalize_weights(four, tolerance=1e-7)


@settings(max_examples=60, deadline=None)
@given(weight_rows)
def test_normalize_weights_rows_sum_to_one(w: np.ndarray) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ArmaturaWarning)
        out = normalize_weights(w)
    np.testing.assert_allclose(out.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(out * w.sum(axis=1, keepdims=True), w, rtol=1e-12, atol=1e-300)


def test_normalize_weights_bad_inputs() -> None:
    with pytest.raises(ValidationError, match="non-negative weights"):
        normalize_weights([[0.5, -0.1, 0.6]])
    with pytest.raises(ValidationError, match="expected finite"):
        normalize_weights([[0.5, np.nan]])
    with pytest.raises(ValidationError, match=r"row \(1,\) has no non-zero weight"):
        normalize_weights([[1.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValidationError, match=r"expected shape \(\.\.\., I\)"):
        normalize_weights(1.0)
    with pytest.raises(ValidationError, match="tolerance"):
        normalize_weights([[1.0]], tolerance=-1.0)


def test_limit_influences_keeps_the_top_ones() -> None:
    joints = np.array([[3, 1, 4, 1, 5, 9, 2, 6], [0, 1, 2, 3, 4, 5, 6, 7]])
    weights = np.array(
        [[0.1, 0.3, 0.05, 0.0, 0.2, 0.15, 0.12, 0.08], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.6, 0.4]]
    )
    j, w = limit_influences(joints, weights, max_influences=4)
    assert j.dtype == np.int32 and j.shape == w.shape == (2, 4)
    np.testing.assert_array_equal(j[0], [1, 5, 9, 2])
    np.testing.assert_allclose(w[0], np.array([0.3, 0.2, 0.15, 0.12]) / 0.77)
    np.testing.assert_array_equal(j[1], [6, 7, 0, 0])  # unused slots name joint 0 (glTF)
    np.testing.assert_allclose(w[1], [0.6, 0.4, 0.0, 0.0])


@settings(max_examples=60, deadline=None)
@given(weight_rows, st.sampled_from([1, 2, 4, 8]), st.integers(0, 2**31 - 1))
def test_limit_influences_against_sorted_reference(w: np.ndarray, k: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    joints = np.stack([rng.permutation(16)[: w.shape[1]] for _ in range(w.shape[0])])
    j, out = limit_influences(joints, w, max_influences=k)
    assert out.shape == (w.shape[0], k)
    np.testing.assert_allclose(out.sum(axis=1), 1.0, atol=1e-12)
    for v in range(w.shape[0]):
        order = sorted(range(w.shape[1]), key=lambda s: (-w[v, s], s))[:k]
        kept = w[v, order]
        np.testing.assert_allclose(out[v, : len(order)], kept / kept.sum(), atol=1e-12)
        live = kept > 0
        np.testing.assert_array_equal(j[v, : len(order)][live], joints[v, order][live])


def test_limit_influences_merges_duplicate_joints() -> None:
    with pytest.warns(ArmaturaWarning, match="1 duplicate joint entries"):
        j, w = limit_influences([[2, 5, 2, 7]], [[0.3, 0.3, 0.3, 0.1]], max_influences=2)
    np.testing.assert_array_equal(j, [[2, 5]])
    np.testing.assert_allclose(w, [[0.6 / 0.9, 0.3 / 0.9]])


def test_limit_influences_bad_inputs() -> None:
    with pytest.raises(ValidationError, match="max_influences: expected >= 1"):
        limit_influences([[0]], [[1.0]], max_influences=0)
    with pytest.raises(ValidationError, match="max_influences: expected an int"):
        limit_influences([[0]], [[1.0]], max_influences=2.5)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="vertex 1 has no non-zero weight"):
        limit_influences([[0, 1], [0, 1]], [[1.0, 0.0], [0.0, 0.0]])
    with pytest.raises(ValidationError, match="non-negative"):
        limit_influences([[0, 1]], [[1.0, -1.0]])
    with pytest.raises(ValidationError, match=r"weights: expected shape \(1, 2\)"):
        limit_influences([[0, 1]], [[1.0]])
    with pytest.raises(ValidationError, match="joints: expected an integer array"):
        limit_influences([[0.0, 1.0]], [[1.0, 0.0]])


# an arm: shoulder -> elbow -> wrist -> hand tip, plus a second branch from the shoulder
ARM = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.3, 0.0, 0.0], [0, 1.0, 0]])
ARM_PARENTS = np.array([-1, 0, 1, 2, 0])


def test_automatic_weights_vertex_on_a_bone() -> None:
    """On the segment shoulder->elbow the shoulder joint (whose rotation swings it) has weight
    1; at the elbow the two bones meeting there share it."""
    vertices = np.array([[0.5, 0.0, 0.0], [1.5, 0.0, 0.0], [1.0, 0.0, 0.0], [2.3, 0.0, 0.0]])
    j, w = automatic_weights(vertices, ARM, ARM_PARENTS)
    assert j.shape == w.shape == (4, 4)
    assert (j[0, 0], w[0, 0]) == (0, pytest.approx(1.0))
    assert (j[1, 0], w[1, 0]) == (1, pytest.approx(1.0))
    assert set(j[2, :2]) == {0, 1} and w[2, :2] == pytest.approx([0.5, 0.5])
    # a vertex at the tip of the wrist's bone touches the tip joint's point as well
    assert set(j[3, :2]) == {2, 3} and w[3, :2] == pytest.approx([0.5, 0.5])
    near = automatic_weights([[0.5, 0.05, 0.0]], ARM, ARM_PARENTS)
    assert near[0][0, 0] == 0 and near[1][0, 0] > 0.95


@settings(max_examples=40, deadline=None)
@given(
    hnp.arrays(np.float64, (25, 3), elements=st.floats(-3.0, 3.0, allow_subnormal=False)),
    st.sampled_from([1, 2, 4, 8]),
)
def test_automatic_weights_rows_sum_to_one(vertices: np.ndarray, k: int) -> None:
    j, w = automatic_weights(vertices, ARM, ARM_PARENTS, max_influences=k)
    assert j.shape == (25, k) and j.dtype == np.int32
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(w >= 0) and np.all((j >= 0) & (j < len(ARM)))
    assert np.all(np.diff(w, axis=1) <= 1e-15)  # heaviest first


def _dense(joints: np.ndarray, weights: np.ndarray, joint_count: int) -> np.ndarray:
    out = np.zeros((joints.shape[0], joint_count))
    np.add.at(out, (np.arange(joints.shape[0])[:, None], joints), weights)
    return out


def test_automatic_weights_are_smooth() -> None:
    """A line of closely spaced vertices along a 10-joint spine, near enough to many bones
    that the 4-influence cut is active: neighbours never jump."""
    spine = np.stack([np.zeros(10), np.linspace(0.0, 1.0, 10), np.zeros(10)], axis=1)
    parents = np.arange(-1, 9)
    step = 1e-3
    y = np.arange(-0.2, 1.2, step)
    line = np.stack([np.full_like(y, 0.15), y, np.full_like(y, 0.05)], axis=1)
    j, w = automatic_weights(line, spine, parents, max_influences=4)
    dense = _dense(j, w, 10)
    assert np.count_nonzero(dense, axis=1).max() == 4  # the cut is active
    assert np.abs(np.diff(dense, axis=0)).max() < 10 * step  # about 0.004 per step here
    # a hard cut (limit_influences) of all the weights does jump where the 5th overtakes the 4th
    hard = _dense(
        *limit_influences(*automatic_weights(line, spine, parents, max_influences=10)), 10
    )
    assert np.abs(np.diff(hard, axis=0)).max() > 0.05


def test_automatic_weights_scale_free() -> None:
    rng = np.random.default_rng(8)
    vertices = rng.uniform(-1, 3, (50, 3))
    j, w = automatic_weights(vertices, ARM, ARM_PARENTS, falloff=6.0)
    j2, w2 = automatic_weights(vertices * 39.37, ARM * 39.37, ARM_PARENTS, falloff=6.0)
    np.testing.assert_allclose(_dense(j, w, 5), _dense(j2, w2, 5), atol=1e-12)


def test_automatic_weights_single_joint_and_padding() -> None:
    j, w = automatic_weights([[0.0, 1.0, 0.0], [2.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [-1])
    np.testing.assert_array_equal(j, 0)
    np.testing.assert_allclose(w, [[1.0, 0, 0, 0], [1.0, 0, 0, 0]])


def test_automatic_weights_bad_inputs() -> None:
    with pytest.raises(ValidationError, match="parents: expected 5 entries"):
        automatic_weights(np.zeros((2, 3)), ARM, [-1, 0, 1])
    with pytest.raises(ValidationError, match="parents: joint 1 has parent 3"):
        automatic_weights(np.zeros((2, 3)), ARM, [-1, 3, 1, 2, 0])
    with pytest.raises(ValidationError, match=r"vertices: expected shape \(V, 3\)"):
        automatic_weights(np.zeros((2, 2, 3)), ARM, ARM_PARENTS)
    with pytest.raises(ValidationError, match="vertices: expected finite"):
        automatic_weights(np.full((2, 3), np.nan), ARM, ARM_PARENTS)
    with pytest.raises(ValidationError, match="falloff"):
        automatic_weights(np.zeros((2, 3)), ARM, ARM_PARENTS, falloff=0.0)
    with pytest.raises(ValidationError, match="max_influences"):
        automatic_weights(np.zeros((2, 3)), ARM, ARM_PARENTS, max_influences=0)
    with pytest.raises(ValidationError, match="at least one joint"):
        automatic_weights(np.zeros((2, 3)), np.zeros((0, 3)), np.zeros(0, dtype=int))
