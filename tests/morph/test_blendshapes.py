"""Morph targets: linearity, a naive weighted-sum reference, and baked skinned poses."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from armatura.errors import ArmaturaWarning, ValidationError
from armatura.math import transform
from armatura.morph import apply_morph, bake_pose, target_from_meshes
from armatura.skin import skin_lbs

finite = st.floats(-10.0, 10.0, allow_subnormal=False)


@st.composite
def morph_cases(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    v, m = draw(st.integers(1, 6)), draw(st.integers(1, 5))
    batch = draw(st.sampled_from([(), (3,), (2, 2)]))
    base = draw(hnp.arrays(np.float64, (v, 3), elements=finite))
    deltas = draw(hnp.arrays(np.float64, (m, v, 3), elements=finite))
    w1 = draw(hnp.arrays(np.float64, (*batch, m), elements=st.floats(-2, 2)))
    w2 = draw(hnp.arrays(np.float64, (*batch, m), elements=st.floats(-2, 2)))
    return base, deltas, w1, w2


@settings(max_examples=80, deadline=None)
@given(morph_cases())
def test_morph_is_linear(case: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> None:
    base, deltas, w1, w2 = case
    both = apply_morph(base, deltas, w1 + w2) - base
    apart = (apply_morph(base, deltas, w1) - base) + (apply_morph(base, deltas, w2) - base)
    np.testing.assert_allclose(both, apart, atol=1e-9)
    np.testing.assert_allclose(
        apply_morph(base, deltas, 0.0 * w1), np.broadcast_to(base, both.shape)
    )


def test_morph_matches_naive_sum() -> None:
    rng = np.random.default_rng(0)
    base, deltas = rng.normal(size=(8, 3)), rng.normal(size=(4, 8, 3))
    weights = rng.uniform(-0.5, 1.5, (6, 4))
    out = apply_morph(base, deltas, weights)
    assert out.shape == (6, 8, 3)
    for f in range(6):
        expected = base.copy()
        for m in range(4):
            expected += weights[f, m] * deltas[m]
        np.testing.assert_allclose(out[f], expected, atol=1e-12)


def test_targets_round_trip_one_hot_gives_the_sculpted_mesh() -> None:
    rng = np.random.default_rng(1)
    base = rng.normal(size=(10, 3))
    shaped = base + rng.normal(size=(3, 10, 3))
    deltas = target_from_meshes(base, shaped)
    np.testing.assert_allclose(apply_morph(base, deltas, np.eye(3)), shaped, atol=1e-12)
    assert target_from_meshes(base, shaped[0]).shape == (10, 3)


def test_morph_clamp() -> None:
    base, deltas = np.zeros((1, 3)), np.array([[[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]])
    np.testing.assert_allclose(apply_morph(base, deltas, [1.5, -0.5]), [[1.5, -0.5, 0.0]])
    np.testing.assert_allclose(apply_morph(base, deltas, [1.5, -0.5], clamp=True), [[1.0, 0, 0]])


def test_morph_normals_renormalized() -> None:
    normals = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    deltas = np.array([[[1.0, -1.0, 0.0], [-1.0, 0.0, 0.0]]])
    out = apply_morph(normals, deltas, [0.5], renormalize=True)
    np.testing.assert_allclose(out[0], [np.sqrt(0.5), np.sqrt(0.5), 0.0])
    with pytest.warns(ArmaturaWarning, match="1 morphed vectors have zero length"):
        out = apply_morph(normals, deltas, [1.0], renormalize=True)
    np.testing.assert_allclose(out, [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def test_morph_other_attributes_and_no_targets() -> None:
    uv = np.array([[0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(apply_morph(uv, np.ones((1, 2, 2)), [0.25]), uv + 0.25)
    np.testing.assert_allclose(apply_morph(uv, np.zeros((0, 2, 2)), np.zeros((4, 0))), [uv] * 4)


def test_morph_bad_inputs() -> None:
    base, deltas = np.zeros((4, 3)), np.zeros((2, 4, 3))
    with pytest.raises(ValidationError, match=r"deltas: expected shape \(M, 4, 3\)"):
        apply_morph(base, deltas[:, :3], [0.0, 0.0])
    with pytest.raises(ValidationError, match=r"weights: expected shape \(\.\.\., 2\)"):
        apply_morph(base, deltas, [0.0, 0.0, 0.0])
    with pytest.raises(ValidationError, match=r"base: expected shape \(V, C\)"):
        apply_morph(base[0], deltas, [0.0, 0.0])
    with pytest.raises(ValidationError, match="weights: expected finite"):
        apply_morph(base, deltas, [np.nan, 0.0])
    with pytest.raises(ValidationError, match="deltas: expected finite"):
        apply_morph(base, deltas + np.inf, [0.0, 0.0])
    with pytest.raises(ValidationError, match=r"shaped: expected shape \(\.\.\., 4, 3\)"):
        target_from_meshes(base, np.zeros((2, 5, 3)))


def _rig() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(2)
    rest = rng.normal(size=(12, 3))
    joints = rng.integers(0, 4, (12, 4))
    weights = rng.uniform(size=(12, 4))
    weights /= weights.sum(axis=1, keepdims=True)
    pal = np.zeros((5, 4, 4, 4))
    pal[..., :3, :] = rng.normal(size=(5, 4, 3, 4))
    pal[..., 3, 3] = 1.0
    return rest, joints, weights, pal


def test_bake_pose_is_the_skinned_offset() -> None:
    rest, joints, weights, pal = _rig()
    one = bake_pose(rest, joints, weights, pal[0])
    assert one.shape == (12, 3)
    # against armatura.skin and against a per-vertex loop
    np.testing.assert_allclose(one, skin_lbs(rest, joints, weights, pal[0]) - rest, atol=1e-12)
    for v in range(12):
        blended = sum(weights[v, i] * pal[0, joints[v, i]] for i in range(4))
        np.testing.assert_allclose(
            one[v], (blended @ np.append(rest[v], 1))[:3] - rest[v], atol=1e-12
        )
    # a pose library as morph targets: one-hot weights reproduce each skinned pose
    deltas = bake_pose(rest, joints, weights, pal)
    assert deltas.shape == (5, 12, 3)
    np.testing.assert_allclose(
        apply_morph(rest, deltas, np.eye(5)), skin_lbs(rest, joints, weights, pal), atol=1e-12
    )
    np.testing.assert_allclose(
        bake_pose(rest, joints, weights, transform.identity(4)), 0.0, atol=1e-12
    )


def test_bake_pose_bad_inputs() -> None:
    rest, joints, weights, pal = _rig()
    with pytest.raises(ValidationError, match=r"expected indices in \[0, 4\)"):
        bake_pose(rest, joints + 1, weights, pal[0])
    with pytest.raises(ValidationError, match="non-negative"):
        bake_pose(rest, joints, -weights, pal[0])
    with pytest.raises(ValidationError, match="joints: expected integers"):
        bake_pose(rest, joints.astype(float), weights, pal[0])
    with pytest.raises(ValidationError, match=r"weights: expected shape \(12, 4\)"):
        bake_pose(rest, joints, weights[:, :2], pal[0])
    with pytest.raises(ValidationError, match="palette: expected finite"):
        bake_pose(rest, joints, weights, pal[0] * np.nan)
    with pytest.raises(ValidationError, match=r"rest_positions: expected shape \(V, 3\)"):
        bake_pose(rest[:, :2], joints, weights, pal[0])
    with pytest.warns(ArmaturaWarning, match="do not sum to 1"):
        bake_pose(rest, joints, weights * 2, pal[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        bake_pose(rest, joints, weights, pal[0])
