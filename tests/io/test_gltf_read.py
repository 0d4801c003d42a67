"""Reading glTF: accessors (every component type, normalized integers, strides, sparse,
matrix padding), the node hierarchy, meshes, skins and clips, on the real assets and on
small files written byte by byte in the tests."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gltf_fixtures.builder import Builder, glb_bytes, small, write_gltf
from gltf_fixtures.reference import Raw, node_local
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.errors import ArmaturaWarning
from armatura.io.gltf.accessors import (
    FLOAT,
    INDEX,
    Accessors,
)
from armatura.io.gltf.buffers import load_buffers, load_views
from armatura.io.gltf.document import Ref
from armatura.io.gltf.reader import read
from armatura.math import transform
from assets import TEST_DATA

DATA = TEST_DATA / "gltf"
ASSETS = sorted(p for p in DATA.glob("*/*") if p.suffix in (".gltf", ".glb"))
ALL_KINDS = frozenset((c, n) for c in (5120, 5121, 5122, 5123, 5125, 5126) for n in (False, True))


def _accessors(builder: Builder) -> tuple[Accessors, Ref]:
    doc, payload = builder.finish()
    ref = Ref("test.gltf", "", doc)
    return Accessors(ref, load_views(ref, load_buffers(ref, Path("."), payload))), ref


def _read(acc: Accessors, ref: Ref, index: int, kind: str) -> np.ndarray:
    return acc.read(index, ref, "use", types=(kind,), kinds=ALL_KINDS)


# ---------------------------------------------------------------------------- accessors


@pytest.mark.parametrize(
    ("component", "dtype", "raw", "expected"),
    [  # the specification's formulas, written out: signed max(c / (2^(n-1) - 1), -1)
        (5120, "<i1", [-128, -127, 0, 64, 127], [-1.0, -1.0, 0.0, 64 / 127, 1.0]),
        (5121, "<u1", [0, 51, 255, 128], [0.0, 0.2, 1.0, 128 / 255]),
        (5122, "<i2", [-32768, -32767, 0, 32767], [-1.0, -1.0, 0.0, 1.0]),
        (5123, "<u2", [0, 65535, 13107], [0.0, 1.0, 0.2]),
    ],
)
def test_normalized_integers(component: int, dtype: str, raw: list[int], expected: list[float]):
    b = Builder()
    plain = b.accessor(np.array(raw, dtype=dtype), component, "SCALAR")
    scaled = b.accessor(np.array(raw, dtype=dtype), component, "SCALAR", normalized=True)
    acc, ref = _accessors(b)
    np.testing.assert_array_equal(_read(acc, ref, plain, "SCALAR"), raw)
    assert _read(acc, ref, plain, "SCALAR").dtype == np.int64
    out = _read(acc, ref, scaled, "SCALAR")
    assert out.dtype == np.float64
    np.testing.assert_allclose(out, expected, rtol=0, atol=1e-15)


def test_unsigned_int_and_float() -> None:
    b = Builder()
    u = b.accessor(np.array([0, 70000, 2**32 - 1], dtype="<u4"), 5125, "SCALAR")
    f = b.floats([[0.1, -2.5, 1e30]], "VEC3")
    acc, ref = _accessors(b)
    np.testing.assert_array_equal(_read(acc, ref, u, "SCALAR"), [0, 70000, 2**32 - 1])
    np.testing.assert_array_equal(
        _read(acc, ref, f, "VEC3"), [np.float32([0.1, -2.5, 1e30]).astype(float)]
    )


def test_interleaved_stride_and_offsets() -> None:
    """POSITION and NORMAL interleaved in one view (stride 24), the view itself at an offset."""
    b = Builder()
    b.view(b"\0" * 8)  # something before, so the interleaved view starts at byte 8
    pos = np.arange(12, dtype="<f4").reshape(4, 3)
    nrm = -np.arange(12, dtype="<f4").reshape(4, 3)
    view = b.view(np.concatenate([pos, nrm], axis=1).tobytes(), stride=24)
    a = b.accessor(pos, 5126, "VEC3", view=view)
    n = b.accessor(nrm, 5126, "VEC3", view=view, offset=12)
    tail = b.accessor(pos, 5126, "VEC3", view=view, offset=12 + 24, count=3)
    acc, ref = _accessors(b)
    np.testing.assert_array_equal(_read(acc, ref, a, "VEC3"), pos)
    np.testing.assert_array_equal(_read(acc, ref, n, "VEC3"), nrm)
    np.testing.assert_array_equal(_read(acc, ref, tail, "VEC3"), nrm[1:])


def test_byte_vectors_with_stride() -> None:
    """VEC3 of bytes (3 bytes each) padded to a 4-byte stride, as vertex attributes must be."""
    b = Builder()
    raw = np.array([[1, 2, 3, 0], [4, 5, 6, 0]], dtype=np.uint8)
    view = b.view(raw.tobytes(), stride=4)
    a = b.accessor(raw[:, :3], 5121, "VEC3", view=view)
    acc, ref = _accessors(b)
    np.testing.assert_array_equal(_read(acc, ref, a, "VEC3"), raw[:, :3])


def test_matrix_layouts() -> None:
    """MAT4 floats are column-major; MAT2 of bytes and MAT3 of shorts pad each column to 4 bytes."""
    b = Builder()
    m4 = np.arange(16.0).reshape(4, 4)
    a4 = b.floats(m4.T[None], "MAT4")  # column-major storage
    mat2 = np.array([[1, 2], [3, 4]], dtype=np.uint8)  # m[r, c]
    col2 = np.zeros((2, 4), dtype=np.uint8)
    col2[:, :2] = mat2.T  # column c holds (m[0, c], m[1, c]) then 2 padding bytes
    a2 = b.accessor(col2, 5121, "MAT2", count=1)
    mat3 = np.arange(9, dtype="<i2").reshape(3, 3) - 4
    col3 = np.zeros((3, 4), dtype="<i2")
    col3[:, :3] = mat3.T  # 3 shorts = 6 bytes, padded to 8
    a3 = b.accessor(col3, 5122, "MAT3", count=1)
    acc, ref = _accessors(b)
    np.testing.assert_array_equal(_read(acc, ref, a4, "MAT4")[0], m4)
    np.testing.assert_array_equal(_read(acc, ref, a2, "MAT2")[0], mat2)
    np.testing.assert_array_equal(_read(acc, ref, a3, "MAT3")[0], mat3)


def _sparse(b: Builder, base_view: int | None, count: int) -> int:
    idx = b.view(np.array([1, 3], dtype="<u1").tobytes())
    val = b.view(np.array([[7, 8, 9], [-1, -2, -3]], dtype="<f4").tobytes())
    acc: dict[str, Any] = {
        "componentType": 5126,
        "count": count,
        "type": "VEC3",
        "sparse": {
            "count": 2,
            "indices": {"bufferView": idx, "componentType": 5121},
            "values": {"bufferView": val},
        },
    }
    if base_view is not None:
        acc["bufferView"] = base_view
    b.doc["accessors"].append(acc)
    return len(b.doc["accessors"]) - 1


def test_sparse_over_zeros_and_over_a_view() -> None:
    b = Builder()
    base = np.arange(15, dtype="<f4").reshape(5, 3)
    view = b.view(base.tobytes())
    zeros = _sparse(b, None, 4)
    over = _sparse(b, view, 5)
    acc, ref = _accessors(b)
    expected = np.zeros((4, 3))
    expected[1], expected[3] = [7, 8, 9], [-1, -2, -3]
    np.testing.assert_array_equal(_read(acc, ref, zeros, "VEC3"), expected)
    expected = base.astype(float)
    expected[1], expected[3] = [7, 8, 9], [-1, -2, -3]
    np.testing.assert_array_equal(_read(acc, ref, over, "VEC3"), expected)


def test_accessor_use_checks_type_and_kind() -> None:
    b = Builder()
    a = b.floats([1.0, 2.0], "SCALAR")
    acc, ref = _accessors(b)
    np.testing.assert_array_equal(acc.read(a, ref, "x", types=("SCALAR",), kinds=FLOAT), [1, 2])
    with pytest.raises(Exception, match=r"^test.gltf:/x: accessor 0 is FLOAT SCALAR, expected"):
        acc.read(a, ref, "x", types=("SCALAR",), kinds=INDEX)


def test_normalized_rotation_keys(tmp_path: Path) -> None:
    """A rotation track stored as normalized BYTE quaternions (the spec allows it)."""
    doc, payload = small()
    b = Builder()
    b.doc, b.bin = doc, bytearray(payload)
    quats = np.array([[0, 0, 0, 127], [0, 0, 90, 90], [0, 0, 127, 0]], dtype=np.int8)
    b.accessor(quats, 5120, "VEC4", normalized=True)
    doc, payload = b.finish()
    doc["animations"][0]["samplers"][1]["output"] = len(doc["accessors"]) - 1
    asset = read(write_gltf(tmp_path / "q.gltf", doc, payload))
    track = asset.clips[0].channels[1].track
    raw = np.maximum(quats / 127.0, -1.0)
    np.testing.assert_allclose(track.values, raw / np.linalg.norm(raw, axis=1, keepdims=True))


# ---------------------------------------------------------------------------- containers


def test_gltf_glb_and_data_uri_agree(tmp_path: Path) -> None:
    doc, payload = small()
    external = read(write_gltf(tmp_path / "a.gltf", doc, payload))
    embedded = read(write_gltf(tmp_path / "b.gltf", doc, payload, embed=True))
    (tmp_path / "c.glb").write_bytes(glb_bytes(doc, payload))
    binary = read(tmp_path / "c.glb")
    for other in (embedded, binary):
        for p, q in zip(external.meshes[0].primitives, other.meshes[0].primitives, strict=True):
            np.testing.assert_array_equal(p.positions, q.positions)
            np.testing.assert_array_equal(p.weights, q.weights)
        np.testing.assert_array_equal(external.skins[0].inverse_bind, other.skins[0].inverse_bind)


def test_uri_is_percent_decoded(tmp_path: Path) -> None:
    doc, payload = small()
    (tmp_path / "my data.bin").write_bytes(payload)
    doc["buffers"][0]["uri"] = "my%20data.bin"
    (tmp_path / "x.gltf").write_text(json.dumps(doc))
    assert read(tmp_path / "x.gltf").node_count == 3


# ---------------------------------------------------------------------------- real assets


@pytest.mark.parametrize("path", ASSETS, ids=[p.name for p in ASSETS])
def test_every_asset_loads(path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", ArmaturaWarning)
        asset = read(path)
    raw = Raw(path).json
    assert asset.node_count == len(raw.get("nodes", []))
    assert len(asset.meshes) == len(raw.get("meshes", []))
    assert len(asset.skins) == len(raw.get("skins", []))
    assert len(asset.clips) == len(raw.get("animations", []))
    for i, node in enumerate(raw.get("nodes", [])):
        assert asset.node_names[i] == node.get("name")
        for child in node.get("children", []):
            assert asset.node_parent(child) == i
    for clip, anim in zip(asset.clips, raw.get("animations", []), strict=True):
        inputs = [raw["accessors"][s["input"]]["max"][0] for s in anim["samplers"]]
        assert clip.duration == pytest.approx(max(inputs), abs=1e-6)  # max input time


def test_fox() -> None:
    asset = read(DATA / "Fox" / "Fox.glb")
    assert [c.name for c in asset.clips] == ["Survey", "Walk", "Run"]
    assert asset.skins[0].joints.size == 24 and asset.node_count == 26
    prim = asset.meshes[0].primitives[0]
    assert prim.vertex_count == 1728 and prim.joints is not None and prim.joints.shape == (1728, 4)
    assert asset.node_skin[1] == 0 and asset.node_mesh[1] == 0
    assert asset.skins[0].skeleton == 2


def test_matrix_node_decomposes() -> None:
    path = DATA / "RiggedFigure" / "RiggedFigure.gltf"
    raw = Raw(path).json
    asset = read(path)
    (i,) = [k for k, n in enumerate(raw["nodes"]) if "matrix" in n]
    j = asset.joint_of_node[i]
    rest = asset.skeleton.rest
    m = transform.from_trs(rest.translation[j], rest.rotation[j], rest.scale[j])
    np.testing.assert_allclose(m, node_local(raw["nodes"][i]), atol=1e-6)


def test_morph_primitives_defaults() -> None:
    asset = read(DATA / "MorphPrimitivesTest" / "MorphPrimitivesTest.gltf")
    mesh = asset.meshes[0]
    assert len(mesh.primitives) == 2 and mesh.target_count == 1
    np.testing.assert_array_equal(mesh.weights, [0.5])


def test_target_names_from_extras() -> None:
    asset = read(DATA / "MorphStressTest" / "MorphStressTest.gltf")
    assert asset.meshes[0].target_names == tuple(f"Key {k}" for k in range(1, 9))


def test_unnamed_and_repeated_names(tmp_path: Path) -> None:
    doc, payload = small()
    doc["nodes"][0].pop("name")
    doc["nodes"][2]["name"] = "root"
    asset = read(write_gltf(tmp_path / "n.gltf", doc, payload))
    assert asset.node_names == (None, "root", "root")
    names = [asset.skeleton.names[asset.joint_of_node[i]] for i in range(3)]
    assert names == ["node0", "root", "root.2"]
    assert [c.target for c in asset.clips[0].channels] == ["root", "root.2", "node0"]


def test_children_before_parents_are_reordered(tmp_path: Path) -> None:
    """glTF allows any node order; the skeleton is depth-first, node indices stay glTF's."""
    doc, payload = small()
    doc["nodes"] = [doc["nodes"][2], doc["nodes"][1], doc["nodes"][0]]  # tip, root, mesh
    doc["nodes"][1]["children"] = [0]
    doc["scenes"][0]["nodes"] = [2, 1]
    doc["skins"][0]["joints"] = [1, 0]
    for channel, node in zip(doc["animations"][0]["channels"], [1, 0, 2], strict=True):
        channel["target"]["node"] = node
    asset = read(write_gltf(tmp_path / "o.gltf", doc, payload))
    assert asset.node_parent(0) == 1 and asset.node_parent(1) == -1
    assert asset.skeleton.parents.tolist() == [-1, 0, -1]
    assert asset.node_mesh == (None, None, 0)


def test_second_joint_set(tmp_path: Path) -> None:
    doc, payload = small()
    b = Builder()
    b.doc, b.bin = doc, bytearray(payload)
    j1 = b.accessor(np.array([[1, 0, 0, 0]] * 4, dtype=np.uint16), 5123, "VEC4")
    w1 = b.floats([[0.5, 0, 0, 0]] * 4, "VEC4")
    doc, payload = b.finish()
    doc["meshes"][0]["primitives"][0]["attributes"].update({"JOINTS_1": j1, "WEIGHTS_1": w1})
    prim = read(write_gltf(tmp_path / "j.gltf", doc, payload)).meshes[0].primitives[0]
    assert prim.joints is not None and prim.weights is not None
    assert prim.joints.shape == (4, 8)
    np.testing.assert_array_equal(prim.joints[:, 4], 1)
    np.testing.assert_array_equal(prim.weights[:, 4], 0.5)


def test_shear_matrix_warns(tmp_path: Path) -> None:
    doc, payload = small()
    m = np.eye(4)
    m[0, 1] = 0.5  # shear
    doc["nodes"][0]["matrix"] = m.T.ravel().tolist()
    with pytest.warns(ArmaturaWarning, match=r"/nodes/0/matrix: matrix has shear"):
        read(write_gltf(tmp_path / "s.gltf", doc, payload))


def test_non_unit_rotation_is_normalized_with_a_warning(tmp_path: Path) -> None:
    doc, payload = small()
    doc["nodes"][2]["rotation"] = [0.0, 0.0, 0.0, 2.0]
    with pytest.warns(ArmaturaWarning, match=r"/nodes/2/rotation: quaternion of length 2"):
        asset = read(write_gltf(tmp_path / "r.gltf", doc, payload))
    np.testing.assert_array_equal(
        asset.skeleton.rest.rotation[asset.joint_of_node[2]], [0, 0, 0, 1]
    )


def test_animated_matrix_node_warns(tmp_path: Path) -> None:
    doc, payload = small()
    del doc["nodes"][2]["translation"]
    doc["nodes"][2]["matrix"] = np.eye(4).ravel().tolist()
    with pytest.warns(ArmaturaWarning, match=r"/nodes/2: an animated node has a matrix"):
        read(write_gltf(tmp_path / "m.gltf", doc, payload))


def test_channel_without_node_is_skipped(tmp_path: Path) -> None:
    doc, payload = small()
    del doc["animations"][0]["channels"][0]["target"]["node"]
    with pytest.warns(ArmaturaWarning, match=r"/animations/0/channels/0/target: channel without"):
        asset = read(write_gltf(tmp_path / "c.gltf", doc, payload))
    assert len(asset.clips[0].channels) == 2


def test_glb_trailing_bytes_warn(tmp_path: Path) -> None:
    doc, payload = small()
    (tmp_path / "t.glb").write_bytes(glb_bytes(doc, payload) + b"\0\0\0\0")
    with pytest.warns(ArmaturaWarning, match="4 bytes after the GLB's declared length"):
        read(tmp_path / "t.glb")


@settings(max_examples=60, deadline=None)
@given(
    component=st.sampled_from([5120, 5121, 5122, 5123, 5125, 5126]),
    kind=st.sampled_from(["SCALAR", "VEC2", "VEC3", "VEC4"]),
    count=st.integers(1, 20),
    pad=st.integers(0, 3),
    lead=st.integers(0, 3),
    seed=st.integers(0, 2**32 - 1),
)
def test_accessor_round_trip(
    component: int, kind: str, count: int, pad: int, lead: int, seed: int
) -> None:
    """Any component type and width, packed with a stride and offset, reads back exactly."""
    dtype = np.dtype(
        {5120: "<i1", 5121: "<u1", 5122: "<i2", 5123: "<u2", 5125: "<u4"}.get(component, "<f4")
    )
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[kind]
    rng = np.random.default_rng(seed)
    if dtype.kind == "f":
        values = rng.normal(size=(count, width)).astype(dtype)
    else:
        info = np.iinfo(dtype)
        values = rng.integers(info.min, info.max, size=(count, width), endpoint=True).astype(dtype)
    element = width * dtype.itemsize
    stride = -(-element // 4) * 4 + 4 * pad
    offset = lead * dtype.itemsize
    raw = np.zeros(offset + stride * count, dtype=np.uint8)
    for k in range(count):  # laid out by hand, element by element
        start = offset + k * stride
        raw[start : start + element] = np.frombuffer(values[k].tobytes(), dtype=np.uint8)
    b = Builder()
    view = b.view(raw.tobytes(), stride=stride)
    index = b.accessor(values, component, kind, view=view, offset=offset, count=count)
    acc, ref = _accessors(b)
    got = _read(acc, ref, index, kind)
    np.testing.assert_array_equal(got.reshape(count, width), values.astype(got.dtype))
