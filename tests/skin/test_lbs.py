"""Linear blend skinning and skinning matrices against naive per-vertex references."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from skin_helpers import (
    naive_lbs,
    naive_lbs_normals,
    random_affine,
    random_influences,
)

from armatura.errors import ArmaturaWarning, ValidationError
from armatura.math import transform
from armatura.skin import palette, skin_dqs, skin_lbs

sizes = st.tuples(
    st.integers(1, 7),  # vertices
    st.integers(1, 8),  # influence slots
    st.integers(1, 5),  # joints
    st.integers(0, 2**31 - 1),  # seed
)


@settings(max_examples=60, deadline=None)
@given(sizes, st.sampled_from([(), (1,), (3,), (2, 2)]))
def test_lbs_matches_naive_loop(size: tuple[int, int, int, int], batch: tuple[int, ...]) -> None:
    v, i, j, seed = size
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(v, 3))
    joints, weights = random_influences(rng, v, i, j)
    pal = random_affine(rng, (*batch, j), rigid=False)
    out = skin_lbs(points, joints, weights, pal)
    assert out.shape == (*batch, v, 3)
    for idx in np.ndindex(*batch):
        np.testing.assert_allclose(
            out[idx], naive_lbs(points, joints, weights, pal[idx]), atol=1e-12
        )


@settings(max_examples=40, deadline=None)
@given(sizes, st.sampled_from([(), (3,), (2, 2)]), st.booleans())
def test_lbs_normals_match_inverse_transpose(
    size: tuple[int, int, int, int], batch: tuple[int, ...], per_frame: bool
) -> None:
    v, i, j, seed = size
    rng = np.random.default_rng(seed)
    joints, weights = random_influences(rng, v, i, j)
    pal = random_affine(rng, (*batch, j), rigid=False)
    shape = (*batch, v, 3) if per_frame else (v, 3)
    points, normals = rng.normal(size=shape), rng.normal(size=shape)
    out, skinned = skin_lbs(points, joints, weights, pal, normals=normals)
    assert skinned.shape == out.shape == (*batch, v, 3)
    for idx in np.ndindex(*batch):
        n = normals[idx] if per_frame else normals
        p = points[idx] if per_frame else points
        np.testing.assert_allclose(
            skinned[idx], naive_lbs_normals(n, joints, weights, pal[idx]), atol=1e-9
        )
        np.testing.assert_allclose(out[idx], naive_lbs(p, joints, weights, pal[idx]), atol=1e-12)


def test_lbs_morphed_positions_per_frame() -> None:
    """Positions with the palette's batch axes: frame f skins positions[f] with palette[f]."""
    rng = np.random.default_rng(1)
    joints, weights = random_influences(rng, 30, 4, 6)
    pal = random_affine(rng, (5, 6), rigid=True)
    points = rng.normal(size=(5, 30, 3))
    out = skin_lbs(points, joints, weights, pal)
    for f in range(5):
        np.testing.assert_allclose(
            out[f], naive_lbs(points[f], joints, weights, pal[f]), atol=1e-12
        )
    # one palette, many position sets broadcast the other way
    out = skin_lbs(points, joints, weights, pal[0])
    assert out.shape == (5, 30, 3)
    np.testing.assert_allclose(out[3], naive_lbs(points[3], joints, weights, pal[0]), atol=1e-12)


@pytest.mark.parametrize("skin", ["lbs", "dqs"])
@pytest.mark.parametrize("batched", ["positions", "normals", "palette"])
def test_batch_from_any_argument(skin: str, batched: str) -> None:
    """The output batch is the broadcast of all three arguments' batch axes."""
    rng = np.random.default_rng(9)
    joints, weights = random_influences(rng, 5, 2, 3)
    pal = random_affine(rng, (3,), rigid=True)
    points, normals = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    args = {"positions": points, "normals": normals, "palette": pal}
    args[batched] = np.stack([args[batched]] * 4)
    fn = skin_lbs if skin == "lbs" else skin_dqs
    out, turned = fn(args["positions"], joints, weights, args["palette"], normals=args["normals"])
    assert out.shape == turned.shape == (4, 5, 3)
    single, single_normals = fn(points, joints, weights, pal, normals=normals)
    np.testing.assert_allclose(out, np.broadcast_to(single, out.shape), atol=1e-12)
    np.testing.assert_allclose(turned, np.broadcast_to(single_normals, out.shape), atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(sizes, st.sampled_from([(), (4,)]))
def test_identity_palette_returns_rest_mesh(
    size: tuple[int, int, int, int], batch: tuple[int, ...]
) -> None:
    v, i, j, seed = size
    rng = np.random.default_rng(seed)
    points, normals = rng.normal(size=(v, 3)), rng.normal(size=(v, 3))
    joints, weights = random_influences(rng, v, i, j)
    out, skinned = skin_lbs(
        points, joints, weights, transform.identity((*batch, j)), normals=normals
    )
    np.testing.assert_allclose(out, np.broadcast_to(points, out.shape), atol=1e-12)
    unit = normals / np.linalg.norm(normals, axis=-1, keepdims=True)
    np.testing.assert_allclose(skinned, np.broadcast_to(unit, out.shape), atol=1e-12)


def test_rigid_single_influence_moves_rigidly() -> None:
    """Each vertex fully bound to one joint moves by that joint's 4x4, applied directly."""
    rng = np.random.default_rng(2)
    pal = random_affine(rng, (7, 3), rigid=True)
    points = rng.normal(size=(12, 3))
    joints = rng.integers(0, 3, (12, 4))
    weights = np.zeros((12, 4))
    weights[:, 0] = 1.0
    out = skin_lbs(points, joints, weights, pal)
    homogeneous = np.concatenate([points, np.ones((12, 1))], axis=1)
    for f in range(7):
        expected = np.stack([pal[f, joints[v, 0]] @ homogeneous[v] for v in range(12)])[:, :3]
        np.testing.assert_allclose(out[f], expected, atol=1e-12)
    # distances between vertices of one joint are kept
    same = joints[:, 0] == joints[0, 0]
    before = np.linalg.norm(points[same][:, None] - points[same][None], axis=-1)
    after = np.linalg.norm(out[3][same][:, None] - out[3][same][None], axis=-1)
    np.testing.assert_allclose(after, before, atol=1e-12)


def test_palette_is_world_times_inverse_bind() -> None:
    rng = np.random.default_rng(3)
    world = random_affine(rng, (4, 5), rigid=False)
    bind = random_affine(rng, (5,), rigid=False)
    inverse_bind = np.linalg.inv(bind)
    inverse_bind[:, 3] = [0.0, 0.0, 0.0, 1.0]
    pal = palette(world, inverse_bind)
    assert pal.shape == (4, 5, 4, 4)
    for f in range(4):
        for j in range(5):
            np.testing.assert_allclose(pal[f, j], world[f, j] @ inverse_bind[j], atol=1e-12)
    # at the bind pose the palette is the identity and the mesh stays put
    np.testing.assert_allclose(palette(bind, inverse_bind), transform.identity(5), atol=1e-9)


def test_palette_bad_inputs() -> None:
    world = transform.identity((2, 3))
    with pytest.raises(ValidationError, match="inverse_bind: expected 3 matrices"):
        palette(world, transform.identity(4))
    bad = transform.identity(3)
    bad[1, 3, 0] = 0.5
    with pytest.raises(ValidationError, match=r"last row \[0, 0, 0, 1\]"):
        palette(world, bad)
    with pytest.raises(ValidationError, match=r"joint_model: expected shape \(\.\.\., J, 4, 4\)"):
        palette(np.eye(4), transform.identity(1))
    nan = transform.identity((2, 3))
    nan[0, 0, 0, 0] = np.nan
    with pytest.raises(ValidationError, match="joint_model: expected finite"):
        palette(nan, transform.identity(3))


def _rig() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(4)
    joints, weights = random_influences(rng, 6, 4, 3)
    return rng.normal(size=(6, 3)), joints, weights, transform.identity((2, 3))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda p, j, w, m: (p[:, :2], j, w, m), r"positions: expected shape \(\.\.\., 3\)"),
        (lambda p, j, w, m: (p[0], j, w, m), r"positions: expected shape \(\.\.\., V, 3\)"),
        (lambda p, j, w, m: (p[:5], j, w, m), "joints: expected 5 rows"),
        (lambda p, j, w, m: (p, j.astype(float), w, m), "joints: expected an integer array"),
        (lambda p, j, w, m: (p, j[:, :0], w[:, :0], m), "at least one influence"),
        (lambda p, j, w, m: (p, j, w[:, :3], m), r"weights: expected shape \(6, 4\)"),
        (lambda p, j, w, m: (p, j + 3, w, m), r"expected indices < 3 \(the palette's joints\)"),
        (lambda p, j, w, m: (p, j - 10, w, m), "expected indices >= 0"),
        (lambda p, j, w, m: (p, j, -w, m), "non-negative weights"),
        (lambda p, j, w, m: (p, j, np.where(w > 0.3, np.nan, w), m), "weights: expected finite"),
        (lambda p, j, w, m: (np.full_like(p, np.inf), j, w, m), "positions: expected finite"),
        (lambda p, j, w, m: (p, j, w, m * np.nan), "palette: expected finite"),
        (lambda p, j, w, m: (p, j, w, np.swapaxes(m + 1.0, -1, -2)), "palette: expected affine"),
        (lambda p, j, w, m: (p, j, w, m[0, 0]), r"palette: expected shape \(\.\.\., J, 4, 4\)"),
        (lambda p, j, w, m: (np.ones((3, 6, 3)), j, w, m), "batch shapes do not broadcast"),
    ],
)
def test_lbs_bad_inputs(change: object, message: str) -> None:
    args = change(*_rig())  # type: ignore[operator]
    with pytest.raises(ValidationError, match=message):
        skin_lbs(*args)


def test_lbs_bad_normals() -> None:
    p, j, w, m = _rig()
    with pytest.raises(ValidationError, match="normals: expected 6 vertices"):
        skin_lbs(p, j, w, m, normals=p[:4])
    with pytest.raises(ValidationError, match="normals: expected finite"):
        skin_lbs(p, j, w, m, normals=p * np.nan)


def test_lbs_weights_not_summing_to_one_warn_and_are_used_as_given() -> None:
    p, j, w, m = _rig()
    w = w.copy()
    w[2] *= 0.5
    w[4] = 0.0
    with pytest.warns(ArmaturaWarning, match="2 of 6 vertices do not sum to 1.*1 with no weight"):
        out = skin_lbs(p, j, w, m[0])
    np.testing.assert_allclose(out[2], 0.5 * p[2], atol=1e-12)  # as a GPU would
    np.testing.assert_allclose(out[4], 0.0, atol=1e-12)


def test_lbs_weights_within_gltf_tolerance_do_not_warn() -> None:
    p, j, w, m = _rig()
    w = w.astype(np.float32).astype(np.float64)  # float32 rounding, as read from glTF
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        skin_lbs(p, j, w, m)


def test_lbs_accepts_gltf_index_dtypes() -> None:
    p, j, w, m = _rig()
    expected = skin_lbs(p, j, w, m)
    for dtype in (np.uint8, np.uint16, np.int64):
        np.testing.assert_array_equal(skin_lbs(p, j.astype(dtype), w, m), expected)


def test_lbs_out_receives_the_result() -> None:
    """``out=`` is filled with what the call would have returned, and returned; float32 and
    batch shapes too, with normals (the positions go to ``out``)."""
    rng = np.random.default_rng(8)
    p = rng.normal(size=(40, 3))
    joints, weights = random_influences(rng, 40, 4, 5)
    pal = random_affine(rng, (2, 3, 5), rigid=False)
    want = skin_lbs(p, joints, weights, pal)
    out = np.full((2, 3, 40, 3), np.nan)
    assert skin_lbs(p, joints, weights, pal, out=out) is out
    assert np.array_equal(out, want)
    narrow = np.empty((2, 3, 40, 3), dtype=np.float32)
    assert skin_lbs(p, joints, weights, pal, dtype=np.float32, out=narrow) is narrow
    assert np.array_equal(narrow, want.astype(np.float32))
    normals = rng.normal(size=(40, 3))
    points, bent = skin_lbs(p, joints, weights, pal, normals=normals, out=out)
    assert points is out and bent.shape == out.shape
    assert np.array_equal(out, want)


def test_lbs_bad_out() -> None:
    p, j, w, m = _rig()  # result (2, 6, 3)
    cases = [
        ([[0.0] * 3] * 6, "out: expected a numpy array, got list"),
        (
            np.empty((6, 3)),
            r"out: expected a float64 array of shape \(2, 6, 3\), got float64 \(6, 3\)",
        ),
        (np.empty((2, 6, 3), np.float32), "got float32"),
        (np.empty((2, 3, 6)).transpose(0, 2, 1), "C-contiguous, writeable"),
        (np.broadcast_to(np.empty(3), (2, 6, 3)), "C-contiguous, writeable"),
    ]
    for out, message in cases:
        with pytest.raises(ValidationError, match=message):
            skin_lbs(p, j, w, m, out=out)  # type: ignore[arg-type]
    batch = np.broadcast_to(p, (2, 6, 3)).copy()
    with pytest.raises(ValidationError, match="overlaps one"):
        skin_lbs(batch, j, w, m, out=batch)  # in place would read what it had overwritten
