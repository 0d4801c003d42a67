"""Morph targets that move few vertices are written as sparse accessors (glTF 2.0 section
3.6.2.3): zeros, then the moved rows with their indices."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from armatura.io.gltf.reader import read
from armatura.io.gltf.writer import encode, write
from armatura.scene.model import Asset, Mesh, MorphTarget, Primitive
from armatura.skeleton import Skeleton


def _asset(targets: list[np.ndarray]) -> Asset:
    rng = np.random.default_rng(0)
    positions = rng.normal(size=(300, 3))
    normals = positions / np.linalg.norm(positions, axis=1, keepdims=True)
    prim = Primitive(
        positions, normals=normals, targets=tuple(MorphTarget(t, t * 0.5) for t in targets)
    )
    mesh = Mesh("m", (prim,), np.zeros(len(targets)), tuple(f"t{k}" for k in range(len(targets))))
    skeleton = Skeleton.from_offsets(["m"], [-1], [[0.0, 0.0, 0.0]])
    return Asset("s", skeleton, np.array([0]), meshes=(mesh,), node_mesh=(0,))


def _targets() -> list[np.ndarray]:
    local = np.zeros((300, 3))
    local[[3, 50, 299]] = [[0.1, 0.0, 0.0], [0.0, -0.2, 0.0], [0.0, 0.0, 0.3]]
    dense = np.random.default_rng(1).normal(size=(300, 3))
    return [local, dense, np.zeros((300, 3))]


def test_sparse_targets_in_the_document() -> None:
    document, _, _ = encode(_asset(_targets()))
    local, dense, empty = (document["accessors"][t["POSITION"]]
                           for t in document["meshes"][0]["primitives"][0]["targets"])  # fmt: skip
    assert "bufferView" not in local and local["sparse"]["count"] == 3
    np.testing.assert_allclose(local["min"], [0.0, -0.2, 0.0], atol=1e-7)
    np.testing.assert_allclose(local["max"], [0.1, 0.0, 0.3], atol=1e-7)
    assert "bufferView" in dense and "sparse" not in dense  # dense data stays dense
    assert "bufferView" not in empty and "sparse" not in empty  # all zeros: nothing stored


def test_sparse_round_trip_and_validator(tmp_path: Path, gltf_validator: Any) -> None:
    targets = _targets()
    path = write(tmp_path / "sparse.glb", _asset(targets))
    got = read(path).meshes[0].primitives[0].targets
    for want, target in zip(targets, got, strict=True):
        np.testing.assert_allclose(target.positions, want, atol=1e-7)
        assert target.normals is not None
        np.testing.assert_allclose(target.normals, want * 0.5, atol=1e-7)
    assert gltf_validator.problems(gltf_validator.reports([path])[path]) == []
