"""The glTF writer against the real references: the Khronos validator, Blender, and our reader.

Every file written here goes through the validator once (one Node run for the module) and
must have zero errors and zero warnings; the written GLBs are imported into Blender once.
Round trips read -> write -> read must give the same sampled node poses, morph weights and
skinned vertices to 1e-6 of the asset's size.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.anim import Channel, Clip, Track, sample
from armatura.anim.curves.bezier import auto_handles
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.io.gltf.packing import normalized_weights
from armatura.io.gltf.reader import read
from armatura.io.gltf.writer import encode, write
from armatura.math import quat
from armatura.scene.evaluate import deformable_primitives, deformed_positions, pose_asset
from armatura.scene.model import Asset, Mesh, MorphTarget, Primitive, Skin
from armatura.skeleton import Pose, Skeleton, local_to_model
from assets import TEST_DATA

DATA = TEST_DATA / "gltf"
ASSETS = sorted(p for p in DATA.glob("*/*") if p.suffix in (".gltf", ".glb"))
SYNTHETIC = ("synthetic.glb", "synthetic.gltf", "synthetic_external.gltf", "nested.glb")
WRITTEN = [f"{p.stem}{ext}" for p in ASSETS for ext in (".glb", ".gltf")] + list(SYNTHETIC)


def synthetic(*, baked: bool = True, nested: bool = False, moved: bool = False) -> Asset:
    """A 9-joint chain with a skinned mesh (8 distinct influences per vertex, 2 morph targets
    with normals) and one clip using every track mode (``baked``: also those glTF lacks).
    ``nested`` puts the skinned mesh on a joint that has children, ``moved`` gives the mesh
    node a translation."""
    names = ("root", *(f"j{k}" for k in range(8)), "mesh")
    parents = np.array([-1, *range(8), -1 if not nested else 3])
    if nested:  # the mesh node under j2, with children j3..: reorder as a depth-first tree
        names = ("root", "j0", "j1", "j2", "mesh", "j3", "j4", "j5", "j6", "j7")
        parents = np.array([-1, 0, 1, 2, 3, 4, 5, 6, 7, 8])
    offsets = np.tile([0.0, 0.25, 0.0], (10, 1))
    offsets[0] = 0.0
    offsets[names.index("mesh")] *= moved
    skeleton = Skeleton(names, parents, Pose.from_arrays(offsets))
    rng = np.random.default_rng(7)
    count = 60
    positions = rng.normal(size=(count, 3)) * 0.2 + [0.0, 1.0, 0.0]
    joints = np.argsort(rng.random((count, 9)), axis=1)[:, :8].astype(np.int32)
    weights = rng.random((count, 8)) + 0.05
    weights /= weights.sum(axis=1, keepdims=True)
    targets = (
        MorphTarget(rng.normal(size=(count, 3)) * 0.05, rng.normal(size=(count, 3)) * 0.05),
        MorphTarget(rng.normal(size=(count, 3)) * 0.05),
    )
    primitive = Primitive(
        positions, rng.integers(0, count, 90).astype(np.int32), rng.normal(size=(count, 3)),
        joints, weights, targets,
    )  # fmt: skip
    mesh = Mesh("blob", (primitive,), np.array([0.25, 0.0]), ("smile", "blink"))
    joint_nodes = np.array([skeleton.index(n) for n in ("root", *(f"j{k}" for k in range(8)))])
    world = local_to_model(skeleton)
    skin = Skin("chain", joint_nodes, np.linalg.inv(world[joint_nodes]))
    times = np.array([0.0, 0.25, 0.5, 1.0, 1.5])
    angles = quat.from_axis_angle([0.0, 0.0, 1.0], [0.0, 0.3, -0.2, 0.5, 0.1])
    curve = np.stack(
        [rng.normal(size=(5, 3)), rng.normal(size=(5, 3)) * 0.1, rng.normal(size=(5, 3))], 1
    )
    channels = [
        Channel("j0", "rotation", Track(times, angles, "linear")),
        Channel("j1", "rotation", Track(times, angles, "step")),
        Channel("j2", "translation", Track(times, curve + offsets[3], "cubicspline")),
        Channel("j3", "scale", Track(times, 1.0 + rng.random((5, 3)) * 0.2, "linear")),
        Channel("mesh", "weights", Track(times, rng.random((5, 2)), "linear")),
    ]
    if baked:
        values = rng.normal(size=(5, 3))
        handles = auto_handles(times, values)
        eased = ("quad_in", None, "sine_out", None)
        channels += [
            Channel("root", "translation", Track(times, values, "bezier", handles=handles)),
            Channel("j4", "rotation", Track(times, angles, "rotation_spline")),
            Channel("j5", "translation", Track(times, values, "linear", easing=eased)),
        ]
    mesh_node = skeleton.index("mesh")
    node_mesh = tuple(0 if j == mesh_node else None for j in range(10))
    return Asset(
        "synthetic", skeleton, np.arange(10), (mesh,), (skin,), node_mesh, node_mesh,
        clips=(Clip("all", tuple(channels)),),
    )  # fmt: skip


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Every file this module checks, written once."""
    out = tmp_path_factory.mktemp("gltf_write")
    paths: dict[str, Path] = {}
    with pytest.warns(ArmaturaWarning):
        for source in ASSETS:
            asset = read(source)
            for ext in (".glb", ".gltf"):
                paths[source.stem + ext] = write(out / (source.stem + ext), asset)
        paths["synthetic.glb"] = write(out / "synthetic.glb", synthetic())
        paths["synthetic.gltf"] = write(out / "synthetic.gltf", synthetic())
        paths["synthetic_external.gltf"] = write(
            out / "synthetic_external.gltf", synthetic(), external_buffer=True
        )
        paths["nested.glb"] = write(out / "nested.glb", synthetic(baked=False, nested=True))
    return paths


@pytest.fixture(scope="module")
def reports(written: dict[str, Path], gltf_validator: Any) -> dict[str, dict[str, Any]]:
    found = gltf_validator.reports(list(written.values()))
    return {name: found[path] for name, path in written.items()}


@pytest.mark.parametrize("name", WRITTEN)
def test_validator_finds_no_errors_or_warnings(
    name: str, reports: dict[str, dict[str, Any]], gltf_validator: Any
) -> None:
    problems = gltf_validator.problems(reports[name])
    assert not problems, f"{name}:\n" + "\n".join(problems)


def _size(asset: Asset) -> float:
    points = [local_to_model(asset.skeleton)[:, :3, 3]]
    points += [p.positions for m in asset.meshes for p in m.primitives]
    return max(1.0, float(np.ptp(np.concatenate(points), axis=0).max()))


def assert_same(a: Asset, b: Asset, *, moved: tuple[int, ...] = ()) -> dict[str, float]:
    """Sampled node poses, morph weights and deformed vertices of ``a`` and ``b`` agree to
    1e-6 of ``a``'s size (``moved`` nodes: local poses only); returns the largest deviations."""
    n = a.node_count
    assert [c.name for c in a.clips] == [c.name for c in b.clips]
    worst = {"local": 0.0, "world": 0.0, "weights": 0.0, "vertices": 0.0}
    kept = [i for i in range(n) if i not in moved]
    for k, clip in enumerate(a.clips or (None,)):
        t = np.linspace(0.0, (clip.end if clip else 0.0) + 0.1, 41)
        pa = pose_asset(a, t, clip=clip)
        pb = pose_asset(b, t, clip=b.clips[k] if clip else None)
        for x, y in zip(
            (pa.local.translation, pa.local.rotation, pa.local.scale),
            (pb.local.translation, pb.local.rotation, pb.local.scale),
            strict=True,
        ):
            worst["local"] = max(worst["local"], float(np.abs(x - y[..., :n, :]).max()))
        dev = np.abs(pa.model[..., kept, :, :] - pb.model[..., kept, :, :]).max()
        worst["world"] = max(worst["world"], float(dev))
        for node, w in pa.morph_weights.items():
            carrier = node if b.node_mesh[node] is not None else n  # a mesh handed to a new node
            dev = np.abs(w - pb.morph_weights[carrier]).max()
            worst["weights"] = max(worst["weights"], float(dev))
        for node, p in deformable_primitives(a):
            carrier = node if b.node_mesh[node] is not None else n
            dev = np.abs(deformed_positions(a, pa, node, p) - deformed_positions(b, pb, carrier, p))
            worst["vertices"] = max(worst["vertices"], float(dev.max()))
    size = _size(a)
    assert max(worst.values()) <= 1e-6 * size, (worst, size)
    return worst


@pytest.mark.parametrize("source", ASSETS, ids=[p.name for p in ASSETS])
@pytest.mark.parametrize("ext", [".glb", ".gltf"])
def test_read_write_read_keeps_poses_weights_and_vertices(
    source: Path, ext: str, written: dict[str, Path]
) -> None:
    original = read(source)
    again = read(written[source.stem + ext])
    moved = tuple(i for i in range(original.node_count) if original.node_skin[i] is not None)
    assert_same(original, again, moved=moved)
    assert again.node_count == original.node_count
    assert [m.target_count for m in again.meshes] == [m.target_count for m in original.meshes]


def test_synthetic_round_trip_with_eight_influences(tmp_path: Path) -> None:
    asset = synthetic(baked=False)
    path = write(tmp_path / "s.glb", asset)
    again = read(path)
    assert_same(asset, again)
    document = _glb_json(path)
    attributes = document["meshes"][0]["primitives"][0]["attributes"]
    assert {"JOINTS_0", "JOINTS_1", "WEIGHTS_0", "WEIGHTS_1"} <= set(attributes)
    assert document["meshes"][0]["extras"]["targetNames"] == ["smile", "blink"]
    assert document["meshes"][0]["weights"] == [0.25, 0.0]


def test_nested_skinned_node_hands_its_mesh_to_a_new_root(tmp_path: Path) -> None:
    notes: list[str] = []
    path = write(tmp_path / "n.glb", synthetic(baked=False, nested=True), report=notes.append)
    assert any("mesh.skinned" in n for n in notes)
    document = _glb_json(path)
    new = len(document["nodes"]) - 1
    assert document["nodes"][new]["name"] == "mesh.skinned"
    assert new in document["scenes"][0]["nodes"]
    assert "mesh" not in document["nodes"][4] and document["nodes"][4]["children"] == [5]
    assert_same(synthetic(baked=False, nested=True), read(path), moved=(4,))


def test_baked_tracks_are_noted_and_pass_through_their_keys(tmp_path: Path) -> None:
    notes: list[str] = []
    asset = synthetic()
    again = read(write(tmp_path / "b.glb", asset, bake_rate=20.0, report=notes.append))
    baked = [n for n in notes if "baked" in n]
    assert len(baked) == 3 and all("baked to LINEAR at 20 keys/s" in n for n in baked)
    for name in ("root", "j4", "j5"):
        before = next(c for c in asset.clips[0].channels if c.target == name)
        after = next(c for c in again.clips[0].channels if c.target == name)
        assert after.track.interpolation == "linear" and after.track.key_count > 20
        keys = np.isin(after.track.times, before.track.times.astype(np.float32))
        assert np.count_nonzero(keys) == before.track.key_count
        assert np.allclose(after.track.values[keys], before.track.values, atol=1e-6)


def test_notes_are_warnings_without_report(tmp_path: Path) -> None:
    with pytest.warns(ArmaturaWarning) as record:
        write(tmp_path / "w.glb", synthetic())
    assert any("bezier track" in str(w.message) for w in record)


def test_skinned_node_with_a_transform_hands_its_mesh_to_a_new_root(tmp_path: Path) -> None:
    notes: list[str] = []
    asset = synthetic(baked=False, moved=True)
    again = read(write(tmp_path / "m.glb", asset, report=notes.append))
    assert notes == [
        "node 'mesh': its skinned mesh moved to a new root node 'mesh.skinned' (glTF ignores "
        "the transforms of and above a skinned mesh)"
    ]
    assert again.node_mesh[-1] == 0 and again.node_mesh[9] is None
    assert_same(asset, again)


def _glb_json(path: Path) -> dict[str, Any]:
    data = path.read_bytes()
    length, kind = struct.unpack_from("<II", data, 12)
    assert kind == 0x4E4F534A
    result: dict[str, Any] = json.loads(data[20 : 20 + length])
    return result


def test_glb_layout(written: dict[str, Path]) -> None:
    data = written["synthetic.glb"].read_bytes()
    magic, version, total = struct.unpack_from("<III", data)
    assert (magic, version, total) == (0x46546C67, 2, len(data))
    json_length, _ = struct.unpack_from("<II", data, 12)
    assert json_length % 4 == 0 and data[20 + json_length - 1 : 20 + json_length] in (b" ", b"}")
    bin_length, bin_kind = struct.unpack_from("<II", data, 20 + json_length)
    assert bin_kind == 0x004E4942 and bin_length % 4 == 0
    assert 28 + json_length + bin_length == len(data)
    document = _glb_json(written["synthetic.glb"])
    assert document["asset"]["generator"].startswith("armatura ")
    assert document["buffers"] == [{"byteLength": bin_length}]
    names = [n["name"] for n in document["nodes"]]
    assert len(set(names)) == len(names)
    assert all(v["byteOffset"] % 4 == 0 for v in document["bufferViews"])
    for sampler in (s for a in document["animations"] for s in a["samplers"]):
        assert "min" in document["accessors"][sampler["input"]]
    position = document["meshes"][0]["primitives"][0]["attributes"]["POSITION"]
    assert {"min", "max"} <= set(document["accessors"][position])


def test_gltf_buffers_embedded_or_external(written: dict[str, Path]) -> None:
    embedded = json.loads(written["synthetic.gltf"].read_text())
    assert embedded["buffers"][0]["uri"].startswith("data:application/octet-stream;base64,")
    external = json.loads(written["synthetic_external.gltf"].read_text())
    assert external["buffers"][0]["uri"] == "synthetic_external.bin"
    assert (written["synthetic_external.gltf"].parent / "synthetic_external.bin").exists()


def test_weights_sum_to_one_after_float32_rounding() -> None:
    rng = np.random.default_rng(3)
    joints = rng.integers(0, 40, (5000, 6)).astype(np.int32)
    weights = rng.random((5000, 6)) ** 4
    weights[:10] = 0.0  # vertices without weight
    out_joints, out, empty, off = normalized_weights(joints, weights)
    assert out.dtype == np.float32 and out.shape == (5000, 8)
    sums = out.astype(np.float64).sum(axis=1)
    assert np.all(np.abs(sums - 1.0) <= 2e-7 * np.count_nonzero(out, axis=1))
    assert empty == 10 and off > 0
    assert np.all(out_joints[out == 0.0] == 0)


def test_quaternions_are_unit_in_float32(written: dict[str, Path]) -> None:
    again = read(written["synthetic.glb"])
    for c in again.clips[0].channels:
        if c.path == "rotation":
            norms = np.linalg.norm(c.track.key_values.astype(np.float32), axis=-1)
            assert np.all(np.abs(norms - 1.0) < 1e-6)


def test_bad_suffix_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(ValidationError, match=r"\.glb or \.gltf"):
        write(tmp_path / "x.obj", synthetic(baked=False))
    with pytest.raises(ValidationError, match="external_buffer"):
        write(tmp_path / "x.glb", synthetic(baked=False), external_buffer=True)
    with pytest.raises(ValidationError, match="bake_rate"):
        encode(synthetic(baked=False), bake_rate=0.0)


def test_negative_key_times_are_an_error_and_leave_the_old_file(tmp_path: Path) -> None:
    target = tmp_path / "x.glb"
    target.write_bytes(b"old")
    asset = synthetic(baked=False)
    track = Track(np.array([-1.0, 0.0]), np.zeros((2, 3)))
    bad = dataclasses.replace(asset, clips=(Clip("bad", (Channel("j0", "translation", track),)),))
    with pytest.raises(ValidationError, match="key times must be >= 0"):
        write(target, bad)
    assert target.read_bytes() == b"old"


def test_weights_channel_must_match_the_target_count() -> None:
    asset = synthetic(baked=False)
    track = Track(np.array([0.0, 1.0]), np.zeros((2, 3)))
    bad = dataclasses.replace(asset, clips=(Clip("bad", (Channel("mesh", "weights", track),)),))
    with pytest.raises(ValidationError, match="expected 2 weights per key"):
        encode(bad)


def test_blender_imports_joints_clips_durations_and_shape_keys(
    written: dict[str, Path], blender: Any, tmp_path: Path
) -> None:
    names = [f"{p.stem}.glb" for p in ASSETS] + ["synthetic.glb"]
    imported = blender.import_gltf(
        [{"path": str(written[n]), "fps": 24, "frames": [0]} for n in names], tmp_path
    )
    for name in names:
        asset = read(written[name])
        got = imported[str(written[name])]
        bones = sum(len(b) for b in got["bones"].values())
        assert bones == sum(len(s.joints) for s in asset.skins), name
        for k, clip in enumerate(asset.clips):
            label = clip.name or f"Anim_{k}"
            ranges = [a["frame_range"] for a in got["actions"] if a["name"].startswith(label + "_")]
            assert ranges, (name, label, got["actions"])
            assert max(r[1] for r in ranges) / 24 == pytest.approx(clip.end, abs=1e-4), name
        morph = sorted(
            asset.meshes[m].target_count
            for m in asset.node_mesh
            if m is not None and asset.meshes[m].target_count
        )
        assert sorted(got["shape_keys"].values()) == morph, name


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(1, 6))
def test_write_read_is_identity_on_sampled_poses(
    seed: int, count: int, tmp_path_factory: Any
) -> None:
    """Random depth-first trees with random rest TRS and STEP / LINEAR / CUBICSPLINE tracks."""
    rng = np.random.default_rng(seed)
    parents, stack = [], []
    for j in range(count):
        while stack and rng.random() < 0.3:
            stack.pop()
        parents.append(stack[-1] if stack else -1)
        stack.append(j)
    rest = Pose(rng.normal(size=(count, 3)), quat.normalize(rng.normal(size=(count, 4))),
                rng.uniform(0.5, 2.0, (count, 3)))  # fmt: skip
    skeleton = Skeleton(tuple(f"n{j}" for j in range(count)), np.array(parents), rest)
    times = np.cumsum(rng.uniform(0.05, 0.5, 4))
    channels = []
    for j in range(count):
        mode = ("step", "linear", "cubicspline")[int(rng.integers(3))]
        path = ("translation", "rotation", "scale")[int(rng.integers(3))]
        width = 4 if path == "rotation" else 3
        values = rng.normal(size=(4, 3, width) if mode == "cubicspline" else (4, width))
        if path == "rotation" and mode == "cubicspline":
            values[:, 1] = quat.normalize(values[:, 1])
        elif path == "rotation":
            values = quat.normalize(values)
        channels.append(Channel(f"n{j}", path, Track(times, values, mode)))  # type: ignore[arg-type]
    asset = Asset("random", skeleton, np.arange(count), clips=(Clip("c", tuple(channels)),))
    path = write(tmp_path_factory.mktemp("prop") / "r.glb", asset)
    again = read(path)
    t = np.linspace(0.0, times[-1] + 0.1, 23)
    a = sample(asset.clips[0], asset.skeleton, t)
    b = sample(again.clips[0], again.skeleton, t)
    order = [again.skeleton.index(n) for n in asset.skeleton.names]
    # glTF stores float32 (about 7 significant digits): keys, tangents and renormalized
    # quaternions each round once, and cubic segments with steep tangents amplify that
    for x, y in ((a.translation, b.translation), (a.rotation, b.rotation), (a.scale, b.scale)):
        assert np.abs(x - y[..., order, :]).max() < 1e-5 * max(1.0, float(np.abs(x).max()))
