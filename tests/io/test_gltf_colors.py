"""COLOR_0 vertex colours: written as float32 with a plain material, read back, validated."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armatura.errors import ValidationError
from armatura.io.gltf.reader import read
from armatura.io.gltf.writer import encode, write
from armatura.scene.model import Asset, Mesh, Primitive
from armatura.skeleton import Skeleton

TRIANGLE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _asset(colors: np.ndarray) -> Asset:
    skeleton = Skeleton.from_offsets(["tri"], [-1], [[0.0, 0.0, 0.0]])
    prim = Primitive(TRIANGLE, indices=np.array([0, 1, 2]), colors=colors)
    return Asset("c", skeleton, np.array([0]), meshes=(Mesh("tri", (prim,)),), node_mesh=(0,))


@pytest.mark.parametrize("width", [3, 4])
def test_colors_round_trip_and_validate(width: int, tmp_path: Path, gltf_validator: Any) -> None:
    colors = np.linspace(0.0, 1.0, 3 * width).reshape(3, width)
    path = write(tmp_path / f"c{width}.glb", _asset(colors))
    got = read(path).meshes[0].primitives[0].colors
    assert got is not None
    np.testing.assert_allclose(got, colors, atol=1e-7)
    report = gltf_validator.reports([path])[path]
    assert gltf_validator.problems(report) == []


def test_colored_primitives_get_a_non_metallic_material() -> None:
    document, _, _ = encode(_asset(np.full((3, 3), 0.5)))
    assert document["meshes"][0]["primitives"][0]["material"] == 0
    assert document["materials"][0]["pbrMetallicRoughness"]["metallicFactor"] == 0.0


def test_uncoloured_meshes_have_no_material() -> None:
    skeleton = Skeleton.from_offsets(["tri"], [-1], [[0.0, 0.0, 0.0]])
    mesh = Mesh("tri", (Primitive(TRIANGLE),))
    document, _, _ = encode(Asset("c", skeleton, np.array([0]), meshes=(mesh,), node_mesh=(0,)))
    assert "materials" not in document and "material" not in document["meshes"][0]["primitives"][0]


@pytest.mark.parametrize("colors", [np.full((3, 3), 1.5), np.zeros((3, 2)), np.zeros((2, 3))])
def test_bad_colors(colors: np.ndarray) -> None:
    with pytest.raises(ValidationError, match="colors"):
        Primitive(TRIANGLE, colors=colors)
