"""Compiled forward kinematics against the numpy path (1e-12) and against a plain matrix
product per joint: clips with and without scale, several roots, batch shapes, the chain
form with and without root frames."""

from __future__ import annotations

import numpy as np
import pytest
from kernel_helpers import Engines

import armatura._kernels as _kernels
from armatura.math import quat, transform
from armatura.skeleton import Pose, Skeleton, chain_to_model, local_to_model, model_rotations


def random_tree(rng: np.random.Generator, joints: int, roots: int = 1) -> Skeleton:
    """Depth-first: each joint hangs off one on the current path (or starts a new root)."""
    parents: list[int] = []
    path: list[int] = []
    starts = set(np.linspace(0, joints, roots, endpoint=False).astype(int).tolist())
    for j in range(joints):
        if j in starts:
            path = []
        else:
            del path[int(rng.integers(1, len(path) + 1)) :]
        parents.append(path[-1] if path else -1)
        path.append(j)
    offsets = rng.normal(scale=0.2, size=(joints, 3))
    return Skeleton.from_offsets([f"j{j}" for j in range(joints)], parents, offsets)


def random_pose(rng: np.random.Generator, skeleton: Skeleton, shape: tuple[int, ...]) -> Pose:
    j = len(skeleton)
    rotation = rng.normal(size=(*shape, j, 4))
    rotation /= np.linalg.norm(rotation, axis=-1, keepdims=True)
    translation = skeleton.rest.translation + rng.normal(scale=0.1, size=(*shape, j, 3))
    scale = rng.uniform(0.5, 2.0, (*shape, j, 3))
    return Pose(translation, rotation, scale)


def matrix_product_fk(skeleton: Skeleton, pose: Pose) -> np.ndarray:
    """``model[j] = model[parent] @ T R S``, one joint at a time with 4x4 products."""
    local = transform.from_trs(pose.translation, pose.rotation, pose.scale)
    model = np.empty_like(local)
    for j, p in enumerate(skeleton.parents.tolist()):
        model[..., j, :, :] = (
            local[..., j, :, :] if p < 0 else model[..., p, :, :] @ local[..., j, :, :]
        )
    return model


def test_local_to_model_matches_numpy_and_matrix_products(
    engines: Engines, rng: np.random.Generator
) -> None:
    skeleton = random_tree(rng, 31, roots=2)
    pose = random_pose(rng, skeleton, (700,))
    got = engines.compare(lambda: local_to_model(skeleton, pose))
    assert np.allclose(got, matrix_product_fk(skeleton, pose), atol=1e-12)
    unit = Pose(pose.translation, pose.rotation, np.ones_like(pose.scale))
    engines.compare(lambda: local_to_model(skeleton, unit))  # the unit-scale kernel path
    batched = random_pose(rng, skeleton, (7, 30))
    got = engines.compare(lambda: local_to_model(skeleton, batched))
    assert got.shape == (7, 30, 31, 4, 4)
    engines.compare(lambda: local_to_model(skeleton))  # the rest pose, no batch


def test_local_to_model_into_out(engines: Engines, rng: np.random.Generator) -> None:
    """``out=`` receives what the call returns without it, under each engine, and is returned
    (the caller's buffer is not prefaulted: only a result allocated by the call is)."""
    skeleton = random_tree(rng, 31, roots=2)
    pose = random_pose(rng, skeleton, (3, 250))

    def into() -> np.ndarray:
        out = np.full((3, 250, 31, 4, 4), np.nan)
        assert local_to_model(skeleton, pose, out=out) is out
        return out

    got = engines.compare(into)
    assert np.array_equal(got, local_to_model(skeleton, pose))


def test_local_to_model_streaming_stores(
    engines: Engines, rng: np.random.Generator, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Outputs larger than the caches are written with streaming stores (every size here,
    with and without scale, into ``out=``): the same numbers as ordinary stores, to the bit,
    and the product of matrices still."""
    skeleton = random_tree(rng, 31, roots=2)
    pose = random_pose(rng, skeleton, (333,))
    unit = Pose(pose.translation, pose.rotation, np.ones_like(pose.scale))
    plain = [local_to_model(skeleton, x) for x in (pose, unit)]
    monkeypatch.setattr(_kernels, "STREAM_BYTES", 0)
    for x, want in zip((pose, unit), plain, strict=True):
        assert np.array_equal(engines.compare(lambda x=x: local_to_model(skeleton, x)), want)
        out = np.full(want.shape, np.nan)
        assert np.array_equal(local_to_model(skeleton, x, out=out), want)
    assert np.allclose(plain[0], matrix_product_fk(skeleton, pose), atol=1e-12)


def test_model_rotations(engines: Engines, rng: np.random.Generator) -> None:
    skeleton = random_tree(rng, 25, roots=3)
    rotation = random_pose(rng, skeleton, (400,)).rotation
    got = engines.compare(lambda: model_rotations(skeleton, rotation))
    unit = Pose(np.zeros_like(rotation[..., :3]), rotation, np.ones_like(rotation[..., :3]))
    reference = quat.from_matrix(local_to_model(skeleton, unit)[..., :3, :3])
    assert np.allclose(np.abs(np.sum(got * reference, axis=-1)), 1.0, atol=1e-12)
    engines.compare(lambda: model_rotations(skeleton, rotation[::3]))  # strided


def test_chain_to_model(engines: Engines, rng: np.random.Generator) -> None:
    parents = np.array([-1, 0, 1, 2, 1, -1, 5])
    count = len(parents)
    rotation = rng.normal(size=(900, count, 4))
    rotation /= np.linalg.norm(rotation, axis=-1, keepdims=True)
    offsets = rng.normal(size=(900, count, 3))
    root_rotation = rng.normal(size=(900, count, 4))
    root_rotation /= np.linalg.norm(root_rotation, axis=-1, keepdims=True)
    root_position = rng.normal(size=(900, count, 3))
    rot, pos = engines.compare(lambda: chain_to_model(parents, rotation, offsets))
    engines.compare(lambda: chain_to_model(parents, rotation, offsets, root_rotation=root_rotation))
    engines.compare(lambda: chain_to_model(parents, rotation, offsets, root_position=root_position))
    engines.compare(
        lambda: chain_to_model(
            parents, rotation, offsets, root_rotation=root_rotation, root_position=root_position
        )
    )
    # broadcast: one set of offsets and root frames for every frame
    engines.compare(
        lambda: chain_to_model(parents, rotation, offsets[0], root_rotation=root_rotation[0])
    )
    # against matrices: the chain is a skeleton whose local translations are the offsets
    skeleton = Skeleton.from_offsets([f"c{k}" for k in range(count)], parents, offsets[0])
    pose = Pose(offsets, rotation, np.ones_like(offsets))
    model = matrix_product_fk(skeleton, pose)
    assert np.allclose(pos, model[..., :3, 3], atol=1e-12)
    assert np.allclose(quat.as_matrix(rot), model[..., :3, :3], atol=1e-12)


def test_empty_clip(engines: Engines, rng: np.random.Generator) -> None:
    skeleton = random_tree(rng, 5)
    pose = random_pose(rng, skeleton, (0,))
    assert engines.compare(lambda: local_to_model(skeleton, pose)).shape == (0, 5, 4, 4)
