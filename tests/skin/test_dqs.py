"""Dual-quaternion skinning against a per-vertex dual-quaternion reference and closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation
from skin_helpers import cylinder, naive_dqs, random_affine, random_influences

from armatura.errors import ValidationError
from armatura.math import transform
from armatura.skin import skin_dqs, skin_lbs


def twist(angle: float, axis: int = 0) -> np.ndarray:
    """A 4x4 rotation of ``angle`` about a coordinate axis through the origin."""
    rotvec = np.zeros(3)
    rotvec[axis] = angle
    m = np.eye(4)
    m[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    return m


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 7), st.integers(1, 8), st.integers(1, 5), st.integers(0, 2**31 - 1),
    st.sampled_from([(), (3,), (2, 2)]),
)  # fmt: skip
def test_dqs_matches_naive_dual_quaternions(
    v: int, i: int, j: int, seed: int, batch: tuple[int, ...]
) -> None:
    """Random rigid palettes: large rotations, so many influence pairs are antipodal."""
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(v, 3))
    joints, weights = random_influences(rng, v, i, j)
    pal = random_affine(rng, (*batch, j), rigid=True)
    out = skin_dqs(points, joints, weights, pal)
    assert out.shape == (*batch, v, 3)
    for idx in np.ndindex(*batch):
        np.testing.assert_allclose(
            out[idx], naive_dqs(points, joints, weights, pal[idx]), atol=1e-9
        )


def test_dqs_equals_lbs_for_single_influence() -> None:
    rng = np.random.default_rng(5)
    pal = random_affine(rng, (6, 4), rigid=True)
    points, normals = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    joints = rng.integers(0, 4, (20, 4))
    weights = np.zeros((20, 4))
    weights[np.arange(20), rng.integers(0, 4, 20)] = 1.0
    dq, dq_normals = skin_dqs(points, joints, weights, pal, normals=normals)
    lb, lb_normals = skin_lbs(points, joints, weights, pal, normals=normals)
    np.testing.assert_allclose(dq, lb, atol=1e-12)
    np.testing.assert_allclose(dq_normals, lb_normals, atol=1e-12)


def test_dqs_twist_closed_form() -> None:
    """Two rotations about one axis blend to a rotation about that axis by the angle of the
    normalized quaternion sum; the distance to the axis is kept."""
    a, b, w = 0.3, 2.1, 0.3
    pal = np.stack([twist(a), twist(b)])
    points = np.array([[0.5, 1.0, 0.0], [-1.0, 0.0, 2.0]])
    joints = np.array([[0, 1], [0, 1]])
    weights = np.array([[w, 1 - w], [w, 1 - w]])
    half = np.arctan2(
        w * np.sin(a / 2) + (1 - w) * np.sin(b / 2), w * np.cos(a / 2) + (1 - w) * np.cos(b / 2)
    )
    expected = points @ twist(2 * half)[:3, :3].T
    np.testing.assert_allclose(skin_dqs(points, joints, weights, pal), expected, atol=1e-12)


def test_dqs_antipodal_influences() -> None:
    """+170 and -170 degrees about z are 20 degrees apart: half-way is 180, not 0 (the sign
    flip into the pivot's hemisphere)."""
    pal = np.stack([twist(np.radians(170), 2), twist(np.radians(-170), 2)])
    out = skin_dqs([[1.0, 0.0, 0.0]], [[0, 1]], [[0.5, 0.5]], pal)
    np.testing.assert_allclose(out, [[-1.0, 0.0, 0.0]], atol=1e-12)
    # skewed weights: -170 enters as +190; nlerp of the half angles 85 and 95 degrees
    out = skin_dqs([[1.0, 0.0, 0.0]], [[1, 0]], [[0.25, 0.75]], pal)
    h0, h1 = np.radians(85), np.radians(95)
    half = np.arctan2(0.75 * np.sin(h0) + 0.25 * np.sin(h1), 0.75 * np.cos(h0) + 0.25 * np.cos(h1))
    np.testing.assert_allclose(out, [[np.cos(2 * half), np.sin(2 * half), 0.0]], atol=1e-12)


def test_candy_wrapper_dqs_keeps_radius_lbs_collapses() -> None:
    """Cylinder along x over two joints, the second twisted 170 degrees about x; the middle
    ring is blended 50/50."""
    points, x = cylinder(length=2.0, radius=0.5)
    w1 = np.clip(x - 0.5, 0.0, 1.0)
    joints = np.tile([0, 1], (len(points), 1))
    weights = np.stack([1 - w1, w1], axis=1)
    pal = np.stack([np.eye(4), twist(np.radians(170))])
    radius_dqs = np.linalg.norm(skin_dqs(points, joints, weights, pal)[:, 1:], axis=1)
    radius_lbs = np.linalg.norm(skin_lbs(points, joints, weights, pal)[:, 1:], axis=1)
    np.testing.assert_allclose(radius_dqs, 0.5, atol=1e-12)
    middle = np.isclose(x, 1.0)
    assert np.all(radius_lbs[middle] < 0.1 * 0.5)  # cos(85 degrees) = 0.087
    assert radius_lbs.min() < 0.05


def test_dqs_per_frame_positions_and_normals() -> None:
    rng = np.random.default_rng(6)
    joints, weights = random_influences(rng, 15, 4, 5)
    pal = random_affine(rng, (4, 5), rigid=True)
    points, normals = rng.normal(size=(4, 15, 3)), rng.normal(size=(4, 15, 3))
    out, skinned = skin_dqs(points, joints, weights, pal, normals=normals)
    for f in range(4):
        np.testing.assert_allclose(out[f], naive_dqs(points[f], joints, weights, pal[f]), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(skinned, axis=-1), 1.0, atol=1e-12)
    # a normal turns as a point offset from the vertex would, under the same rotation
    one = skin_dqs(points, joints, weights, pal, normals=normals)[1]
    np.testing.assert_array_equal(one, skinned)


def test_dqs_split_scale_single_influence_is_exact() -> None:
    rng = np.random.default_rng(7)
    pal = random_affine(rng, (3, 4), rigid=False)
    points, normals = rng.normal(size=(10, 3)), rng.normal(size=(10, 3))
    joints = rng.integers(0, 4, (10, 1))
    weights = np.ones((10, 1))
    dq, dq_normals = skin_dqs(points, joints, weights, pal, normals=normals, scale="split")
    lb, lb_normals = skin_lbs(points, joints, weights, pal, normals=normals)
    np.testing.assert_allclose(dq, lb, atol=1e-9)
    np.testing.assert_allclose(dq_normals, lb_normals, atol=1e-9)


def test_dqs_split_uniform_scale() -> None:
    """A uniform scale on every joint scales the twisted cylinder's radius exactly."""
    points, x = cylinder()
    w1 = np.clip(x - 0.5, 0.0, 1.0)
    joints = np.tile([0, 1], (len(points), 1))
    weights = np.stack([1 - w1, w1], axis=1)
    pal = np.stack([np.eye(4), twist(np.radians(120))])
    pal[:, :3, :3] *= 2.0
    out = skin_dqs(points, joints, weights, pal, scale="split")
    np.testing.assert_allclose(np.linalg.norm(out[:, 1:], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(out[:, 0], 2.0 * x, atol=1e-12)


def test_dqs_refuses_scaled_palette() -> None:
    pal = transform.identity(2)
    pal[1, :3, :3] *= 1.5
    with pytest.raises(ValidationError, match=r"palette: joint 1 is not rigid.*scale='split'"):
        skin_dqs([[0.0, 0.0, 0.0]], [[0, 1]], [[0.5, 0.5]], pal)
    framed = transform.identity((3, 2))
    framed[2, 0, 0, 1] = 0.2  # shear
    with pytest.raises(ValidationError, match=r"joint 0 at batch index \(2,\) is not rigid"):
        skin_dqs([[0.0, 0.0, 0.0]], [[0, 1]], [[0.5, 0.5]], framed)


@pytest.mark.parametrize("scale", ["error", "split"])
def test_dqs_refuses_mirror(scale: str) -> None:
    pal = transform.identity(2)
    pal[0, 0, 0] = -1.0
    with pytest.raises(ValidationError, match=r"determinant -1.*cannot mirror"):
        skin_dqs([[0.0, 0.0, 0.0]], [[0, 1]], [[0.5, 0.5]], pal, scale=scale)  # type: ignore[arg-type]


def test_dqs_bad_inputs() -> None:
    pal = transform.identity(2)
    with pytest.raises(ValidationError, match="vertex 1 has no non-zero weight"):
        skin_dqs(np.zeros((2, 3)), [[0, 1], [0, 1]], [[1.0, 0.0], [0.0, 0.0]], pal)
    with pytest.raises(ValidationError, match="scale: expected 'error' or 'split'"):
        skin_dqs(np.zeros((1, 3)), [[0]], [[1.0]], pal, scale="fallback")  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="rigid_tolerance"):
        skin_dqs(np.zeros((1, 3)), [[0]], [[1.0]], pal, rigid_tolerance=np.nan)
    with pytest.raises(ValidationError, match="expected indices < 2"):
        skin_dqs(np.zeros((1, 3)), [[2]], [[1.0]], pal)
    with pytest.raises(ValidationError, match="non-negative"):
        skin_dqs(np.zeros((1, 3)), [[0, 1]], [[1.5, -0.5]], pal)
    with pytest.raises(ValidationError, match="positions: expected finite"):
        skin_dqs(np.full((1, 3), np.nan), [[0]], [[1.0]], pal)


def test_dqs_out_receives_the_result() -> None:
    rng = np.random.default_rng(12)
    p = rng.normal(size=(30, 3))
    joints, weights = random_influences(rng, 30, 3, 4)
    weights[:, 0] += 0.1  # every vertex weighted
    weights /= weights.sum(axis=1, keepdims=True)
    pal = random_affine(rng, (5, 4), rigid=True)
    want = skin_dqs(p, joints, weights, pal)
    out = np.full((5, 30, 3), np.nan)
    assert skin_dqs(p, joints, weights, pal, out=out) is out
    assert np.array_equal(out, want)
    narrow = np.empty((5, 30, 3), dtype=np.float32)
    points, _ = skin_dqs(p, joints, weights, pal, normals=p, dtype=np.float32, out=narrow)
    assert points is narrow and np.array_equal(narrow, want.astype(np.float32))
    with pytest.raises(
        ValidationError, match=r"out: expected a float64 array of shape \(5, 30, 3\)"
    ):
        skin_dqs(p, joints, weights, pal, out=np.empty((30, 3)))
