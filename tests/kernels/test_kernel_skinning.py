"""Compiled skinning against the numpy path (1e-12), a per-vertex einsum reference and closed
forms (an identity palette returns the rest mesh; one influence is a rigid motion), for
positions and normals, rest and per-frame inputs, LBS and DQS (rigid and ``split``), and the
float32 output's bound: each component is the float64 result rounded once (``<= 2^-24``
relatively)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from kernel_helpers import Engines
from scipy.spatial.transform import Rotation

import armatura._kernels as _kernels
from armatura.errors import ValidationError
from armatura.skin import skin_dqs, skin_lbs

F32 = 2.0**-24  # float32's unit roundoff


def rig(
    rng: np.random.Generator, vertices: int = 900, frames: int = 40, joints: int = 17, *,
    rigid: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Positions, joints (V, 4), weights (some slots zero), palettes (F, J, 4, 4), normals."""
    positions = rng.normal(size=(vertices, 3))
    normals = rng.normal(size=(vertices, 3))
    index = rng.integers(0, joints, (vertices, 4)).astype(np.int32)
    weights = rng.uniform(0.0, 1.0, (vertices, 4)) * (rng.uniform(size=(vertices, 4)) < 0.8)
    weights[:, 0] += 0.05
    weights /= weights.sum(axis=1, keepdims=True)
    rotvec = rng.normal(scale=0.6, size=(frames * joints, 3))
    pal = np.zeros((frames * joints, 4, 4))
    pal[:, :3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    if not rigid:
        pal[:, :3, :3] = pal[:, :3, :3] @ (np.eye(3) + 0.2 * rng.uniform(-1, 1, (len(pal), 3, 3)))
    pal[:, :3, 3] = rng.normal(size=(frames * joints, 3))
    pal[:, 3, 3] = 1.0
    return positions, index, weights, pal.reshape(frames, joints, 4, 4), normals


def einsum_lbs(p: np.ndarray, joints: np.ndarray, w: np.ndarray, pal: np.ndarray) -> np.ndarray:
    blended = np.einsum("vi,fvipq->fvpq", w, pal[:, joints])
    return np.einsum("fvab,vb->fva", blended[..., :3, :3], p) + blended[..., :3, 3]


def test_lbs_positions_and_normals(engines: Engines, rng: np.random.Generator) -> None:
    p, j, w, pal, n = rig(rng, rigid=False)
    got = engines.compare(lambda: skin_lbs(p, j, w, pal))
    assert np.allclose(got, einsum_lbs(p, j, w, pal), atol=1e-12)
    points, normals = engines.compare(lambda: skin_lbs(p, j, w, pal, normals=n))
    assert np.array_equal(points, got)
    blended = np.einsum("vi,fvipq->fvpq", w, pal[:, j])[..., :3, :3]
    want = np.einsum("fvba,vb->fva", np.linalg.inv(blended), n)
    want /= np.linalg.norm(want, axis=-1, keepdims=True)
    assert np.allclose(normals, want, atol=1e-9)  # the blends are conditioned to ~1e3


@pytest.mark.parametrize(
    ("vertices", "frames", "slots"),
    [(1, 20, 4), (70, 1, 4), (33, 8, 3), (100, 9, 4), (65, 16, 8), (31, 17, 1), (97, 35, 6)],
)
def test_lbs_chunks_tiles_and_slots(
    engines: Engines, rng: np.random.Generator, vertices: int, frames: int, slots: int
) -> None:
    """The rest-mesh kernel's edges: frames in chunks of 8 (8 frames or fewer) or 16 with a
    short last chunk, tiles of 32 vertices with a short last one (and a split between
    threads), influence slots padded to fours (one group or two)."""
    p, _, _, pal, _ = rig(rng, vertices, frames)
    j = rng.integers(0, pal.shape[1], (vertices, slots)).astype(np.int32)
    w = rng.dirichlet(np.ones(slots), vertices)
    got = engines.compare(lambda: skin_lbs(p, j, w, pal))
    assert np.allclose(got, einsum_lbs(p, j, w, pal), atol=1e-12)


@pytest.mark.parametrize(("vertices", "frames"), [(1, 20), (100, 9), (97, 35), (33, 8)])
def test_lbs_streaming_stores(
    engines: Engines, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch,
    vertices: int, frames: int,
) -> None:  # fmt: skip
    """Outputs larger than the caches are written with streaming stores (every size here):
    the same numbers as ordinary stores, to the bit, float64 and float32, into ``out=``."""
    p, j, w, pal, _ = rig(rng, vertices, frames)
    plain = engines.compare(lambda: skin_lbs(p, j, w, pal))
    narrow = skin_lbs(p, j, w, pal, dtype=np.float32)
    monkeypatch.setattr(_kernels, "STREAM_BYTES", 0)
    assert np.array_equal(engines.compare(lambda: skin_lbs(p, j, w, pal)), plain)
    assert np.array_equal(skin_lbs(p, j, w, pal, dtype=np.float32), narrow)
    out = np.full(plain.shape, np.nan)
    assert np.array_equal(skin_lbs(p, j, w, pal, out=out), plain)
    assert np.allclose(plain, einsum_lbs(p, j, w, pal), atol=1e-12)
    monkeypatch.setattr(_kernels, "STREAM_BYTES", 1 << 62)  # the other kernels, plain first
    moving = p + rng.normal(scale=0.05, size=(frames, *p.shape))
    normals = rng.normal(size=p.shape)
    plain_moving = skin_lbs(moving, j, w, pal, normals=normals)
    plain_dqs = skin_dqs(moving, j, w, pal, normals=normals)
    monkeypatch.setattr(_kernels, "STREAM_BYTES", 0)
    for a, b in zip(
        (*engines.compare(lambda: skin_lbs(moving, j, w, pal, normals=normals)),
         *engines.compare(lambda: skin_dqs(moving, j, w, pal, normals=normals))),
        (*plain_moving, *plain_dqs),
        strict=True,
    ):  # fmt: skip
        assert np.array_equal(a, b)
    into = np.full(plain_dqs[0].shape, np.nan)
    assert skin_dqs(moving, j, w, pal, normals=normals, out=into)[0] is into
    assert np.array_equal(into, plain_dqs[0])


def test_lbs_per_frame_inputs(engines: Engines, rng: np.random.Generator) -> None:
    p, j, w, pal, n = rig(rng, frames=12)
    moving = p + rng.normal(scale=0.05, size=(12, *p.shape))
    bent = n + rng.normal(scale=0.2, size=(12, *n.shape))
    engines.compare(lambda: skin_lbs(moving, j, w, pal, normals=bent))
    engines.compare(lambda: skin_lbs(moving, j, w, pal[0], normals=bent))  # one palette
    engines.compare(lambda: skin_lbs(p, j, w, pal.reshape(3, 4, *pal.shape[1:])))  # batch (3, 4)
    engines.compare(lambda: skin_lbs(p[::2], j[::2], w[::2], pal))  # non-contiguous


def test_identity_palette_returns_the_rest_mesh(engines: Engines, rng: np.random.Generator) -> None:
    p, j, w, _, n = rig(rng)
    eye = np.broadcast_to(np.eye(4), (5, 17, 4, 4))
    points, normals = engines.compare(lambda: skin_lbs(p, j, w, eye, normals=n))
    assert np.allclose(points, p, atol=1e-14)
    assert np.allclose(normals, n / np.linalg.norm(n, axis=-1, keepdims=True), atol=1e-14)
    points = engines.compare(lambda: skin_dqs(p, j, w, eye))
    assert np.allclose(points, p, atol=1e-14)


def test_dqs(engines: Engines, rng: np.random.Generator) -> None:
    p, j, w, pal, n = rig(rng)
    engines.compare(lambda: skin_dqs(p, j, w, pal))
    engines.compare(lambda: skin_dqs(p, j, w, pal, normals=n))
    moving = p + rng.normal(scale=0.05, size=(40, *p.shape))
    engines.compare(lambda: skin_dqs(moving, j, w, pal, normals=n))
    engines.compare(lambda: skin_dqs(moving[:1], j, w, pal[:1]))
    # one influence per vertex: a rigid motion, whatever the blend
    single = np.zeros_like(w)
    single[:, 0] = 1.0
    points, normals = engines.compare(lambda: skin_dqs(p, j, single, pal, normals=n))
    rigid = pal[:, j[:, 0]]
    assert np.allclose(points, np.einsum("fvab,vb->fva", rigid[..., :3, :3], p) + rigid[..., :3, 3])
    unit = n / np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.allclose(normals, np.einsum("fvab,vb->fva", rigid[..., :3, :3], unit), atol=1e-12)


def test_dqs_antipodal_influences(engines: Engines, rng: np.random.Generator) -> None:
    """Influences whose rotations sit on opposite hemispheres of the pivot's: the flip."""
    p, j, w, pal, n = rig(rng, joints=6)
    turn = Rotation.from_rotvec([[0.0, 3.1, 0.0], [0.0, -3.1, 0.0]]).as_matrix()
    pal[:, :2, :3, :3] = turn  # joints 0 and 1: almost opposite half turns
    engines.compare(lambda: skin_dqs(p, j, w, pal, normals=n))


def test_dqs_split(engines: Engines, rng: np.random.Generator) -> None:
    p, j, w, pal, n = rig(rng, rigid=False)
    engines.compare(lambda: skin_dqs(p, j, w, pal, normals=n, scale="split"), atol=1e-11)


@pytest.mark.parametrize("function", ["lbs", "dqs"])
def test_float32_output_is_the_float64_one_rounded(
    engines: Engines, rng: np.random.Generator, function: str
) -> None:
    p, j, w, pal, n = rig(rng)
    skin = skin_lbs if function == "lbs" else skin_dqs
    wide = skin(p, j, w, pal, normals=n)
    narrow = engines.compare(lambda: skin(p, j, w, pal, normals=n, dtype=np.float32), atol=1e-6)
    for a, b in zip(narrow, wide, strict=True):
        assert a.dtype == np.float32
        # one rounding of a float64 within 1e-12 of numpy's: |error| <= 2^-24 |x| (+ that)
        assert np.all(np.abs(a - b) <= F32 * np.abs(b) + 1e-12)
    assert skin(p, j, w, pal, dtype="float32").dtype == np.float32


def test_float32_inputs_and_bad_dtype(rng: np.random.Generator) -> None:
    p, j, w, pal, _ = rig(rng)
    out = skin_lbs(p.astype(np.float32), j, w, pal, dtype=np.float32)
    assert out.dtype == np.float32
    with pytest.raises(ValidationError, match="dtype: expected float64 or float32"):
        skin_lbs(p, j, w, pal, dtype=np.int16)


def test_empty_batches(engines: Engines, rng: np.random.Generator) -> None:
    p, j, w, pal, _ = rig(rng)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert engines.compare(lambda: skin_lbs(p, j, w, pal[:0])).shape == (0, 900, 3)
        assert engines.compare(lambda: skin_dqs(p, j, w, pal[:0])).shape == (0, 900, 3)
