"""Evaluating glTF assets against independent references.

The reference (``gltf_fixtures/reference.py``) reads the raw JSON and buffers with ``struct``
and evaluates the glTF 2.0 formulas one key, one node and one vertex at a time; nothing in it
comes from armatura. InterpolationTest checks all 9 clips at, between and outside the keys;
SimpleSkin, RiggedFigure and Fox check skinned vertices; the morph assets check weights and
morphed vertices; BoxAnimated checks nested world matrices.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gltf_fixtures.builder import Builder, small, write_gltf
from gltf_fixtures.reference import Raw, Scene, interpolate

from armatura.errors import ArmaturaWarning, ValidationError
from armatura.io.gltf.reader import read
from armatura.scene.evaluate import (
    deformable_primitives,
    deformed_positions,
    pose_asset,
)
from assets import TEST_DATA

DATA = TEST_DATA / "gltf"
ASSETS = sorted(p for p in DATA.glob("*/*") if p.suffix in (".gltf", ".glb"))
INTERPOLATION = DATA / "InterpolationTest" / "InterpolationTest.gltf"


def _same_rotation(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    """q and -q are the same rotation."""
    sign = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -1.0, 1.0)
    np.testing.assert_allclose(a, sign * b, atol=atol)


# ---------------------------------------------------------------------------- interpolation


def _interpolation_times(times: list[float]) -> list[float]:
    keys = np.asarray(times)
    mids = (keys[:-1] + keys[1:]) / 2
    thirds = keys[:-1] + (keys[1:] - keys[:-1]) / 3
    return [-1.0, 0.0, *keys, *mids, *thirds, keys[-1] + 0.5, keys[-1] + 10]


def test_interpolation_test_has_nine_clips() -> None:
    raw = Raw(INTERPOLATION).json
    modes = [a["samplers"][a["channels"][0]["sampler"]]["interpolation"] for a in raw["animations"]]
    assert len(modes) == 9
    assert sorted(set(modes)) == ["CUBICSPLINE", "LINEAR", "STEP"]


@pytest.mark.parametrize("clip", range(9))
def test_interpolation_matches_the_spec(clip: int) -> None:
    raw = Raw(INTERPOLATION)
    anim = raw.json["animations"][clip]
    (channel,) = anim["channels"]
    sampler = anim["samplers"][channel["sampler"]]
    node, path = channel["target"]["node"], channel["target"]["path"]
    times = raw.scalars(sampler["input"])
    values = raw.accessor(sampler["output"])
    mode = sampler["interpolation"]
    at = _interpolation_times(times)
    expected = np.array(
        [interpolate(times, values, mode, t, rotation=path == "rotation") for t in at]
    )
    asset = read(INTERPOLATION)
    posed = pose_asset(asset, at, clip=asset.clips[clip])
    got = getattr(posed.local, path)[:, node]
    if path == "rotation":
        _same_rotation(got, expected, atol=1e-9)
    else:
        np.testing.assert_allclose(got, expected, atol=1e-9)
    # the clip's duration is its last key; before the first key (1/24 s for two clips) it holds
    assert asset.clips[clip].duration == pytest.approx(times[-1])
    np.testing.assert_allclose(got[0], got[1], atol=1e-12)


def test_interpolation_test_starts_at_one_24th() -> None:
    """The three scale clips start at 1/24 s (float32), the others at 0."""
    asset = read(INTERPOLATION)
    late = [c.name for c in asset.clips if c.start > 0]
    assert late == ["Step Scale", "Linear Scale", "CubicSpline Scale"]
    assert all(c.start == pytest.approx(1 / 24) for c in asset.clips if c.start > 0)


def test_cubicspline_rotation_is_normalized() -> None:
    asset = read(INTERPOLATION)
    (k,) = [i for i, c in enumerate(asset.clips) if c.name == "CubicSpline Rotation"]
    posed = pose_asset(asset, np.linspace(0, 2, 101), clip=asset.clips[k])
    np.testing.assert_allclose(np.linalg.norm(posed.local.rotation, axis=-1), 1.0, atol=1e-12)


# ---------------------------------------------------------------------------- hierarchy


def test_box_animated_world_matrices() -> None:
    path = DATA / "BoxAnimated" / "BoxAnimated.glb"
    raw = Raw(path)
    asset = read(path)
    at = [0.0, 0.4, 1.25, 2.5, 3.7, 5.0]
    posed = pose_asset(asset, at, clip=asset.clips[0])
    nested = [i for i in range(asset.node_count) if asset.node_parent(i) >= 0]
    assert nested  # the asset has a node under an animated parent
    for k, t in enumerate(at):
        scene = Scene(raw, 0, t)
        for i in range(asset.node_count):
            np.testing.assert_allclose(posed.model[k, i], scene.world(i), atol=1e-9)


def test_rest_pose_is_the_node_trs() -> None:
    path = DATA / "RiggedFigure" / "RiggedFigure.gltf"
    raw = Raw(path)
    posed = pose_asset(read(path), [0.0])
    scene = Scene(raw, None, 0.0)
    for i in range(len(raw.json["nodes"])):
        np.testing.assert_allclose(posed.model[0, i], scene.world(i), atol=1e-6)


def test_unanimated_nodes_keep_their_trs(tmp_path: Path) -> None:
    doc, payload = small()
    doc["nodes"][0]["translation"] = [3.0, 2.0, 1.0]
    asset = read(write_gltf(tmp_path / "u.gltf", doc, payload))
    posed = pose_asset(asset, [0.3, 1.7], clip=asset.clips[0])
    np.testing.assert_array_equal(posed.local.translation[:, 0], [[3, 2, 1]] * 2)
    np.testing.assert_array_equal(posed.local.translation[:, 2], [[0, 1, 0]] * 2)


# ---------------------------------------------------------------------------- skinning


@pytest.mark.parametrize(
    ("path", "clip", "at"),
    [
        (DATA / "SimpleSkin" / "SimpleSkin.gltf", 0, [0.0, 1.3, 2.5, 5.5, 7.0]),
        (DATA / "RiggedFigure" / "RiggedFigure.gltf", 0, [0.0, 0.3, 0.71, 1.25]),
        (DATA / "Fox" / "Fox.glb", 1, [0.0, 0.33]),
        (DATA / "Fox" / "Fox.glb", 2, [0.9]),
    ],
    ids=["SimpleSkin", "RiggedFigure", "Fox-Walk", "Fox-Run"],
)
def test_skinned_vertices_match_a_naive_reference(path: Path, clip: int, at: list[float]) -> None:
    raw = Raw(path)
    asset = read(path)
    posed = pose_asset(asset, at, clip=asset.clips[clip])
    targets = deformable_primitives(asset)
    assert targets and all(asset.node_skin[n] is not None for n, _ in targets)
    worst = 0.0
    for node, p in targets:
        got = deformed_positions(asset, posed, node, p)
        for k, t in enumerate(at):
            expected = Scene(raw, clip, t).vertices(node, p)
            worst = max(worst, float(np.max(np.abs(got[k] - expected))))
    scale = float(np.ptp(asset.meshes[0].primitives[0].positions))
    assert worst <= 1e-9 * max(scale, 1.0), worst


def test_skinned_node_transform_is_ignored(tmp_path: Path) -> None:
    doc, payload = small()
    a = read(write_gltf(tmp_path / "a.gltf", doc, payload))
    doc["nodes"][0]["translation"] = [5.0, 0.0, 0.0]
    doc["nodes"][0]["scale"] = [2.0, 2.0, 2.0]
    b = read(write_gltf(tmp_path / "b.gltf", doc, payload))
    at = [0.0, 0.5, 1.5]
    pa = deformed_positions(a, pose_asset(a, at, clip=a.clips[0]), 0)
    pb = deformed_positions(b, pose_asset(b, at, clip=b.clips[0]), 0)
    np.testing.assert_array_equal(pa, pb)


def test_skin_weights_are_normalized_with_a_warning(tmp_path: Path) -> None:
    doc, payload = small()
    b = Builder()
    b.doc, b.bin = doc, bytearray(payload)
    half = b.floats([[0.5, 0, 0, 0], [0.25, 0.25, 0, 0], [0, 0.5, 0, 0], [0.1, 0.3, 0, 0]], "VEC4")
    doc, payload = b.finish()
    reference = read(write_gltf(tmp_path / "a.gltf", doc, payload))
    doc["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"] = half
    halved = read(write_gltf(tmp_path / "b.gltf", doc, payload))
    at = [0.25, 1.5]
    expected = deformed_positions(reference, pose_asset(reference, at, clip=reference.clips[0]), 0)
    with pytest.warns(ArmaturaWarning, match="normalized"):
        got = deformed_positions(halved, pose_asset(halved, at, clip=halved.clips[0]), 0)
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_second_joint_set_is_used(tmp_path: Path) -> None:
    doc, payload = small()
    b = Builder()
    b.doc, b.bin = doc, bytearray(payload)
    j1 = b.accessor(np.array([[1, 0, 0, 0]] * 4, dtype=np.uint8), 5121, "VEC4")
    w1 = b.floats([[0.5, 0, 0, 0], [0, 0, 0, 0], [0.25, 0, 0, 0], [0, 0, 0, 0]], "VEC4")
    w0 = b.floats([[0.5, 0, 0, 0], [0.5, 0.5, 0, 0], [0, 0.75, 0, 0], [0.25, 0.75, 0, 0]], "VEC4")
    doc, payload = b.finish()
    attrs = doc["meshes"][0]["primitives"][0]["attributes"]
    attrs.update({"JOINTS_1": j1, "WEIGHTS_1": w1, "WEIGHTS_0": w0})
    path = write_gltf(tmp_path / "j.gltf", doc, payload)
    asset = read(path)
    at = [0.6, 1.2, 2.0]
    got = deformed_positions(asset, pose_asset(asset, at, clip=asset.clips[0]), 0)
    for k, t in enumerate(at):
        np.testing.assert_allclose(got[k], Scene(Raw(path), 0, t).vertices(0, 0), atol=1e-12)


# ---------------------------------------------------------------------------- morphing


@pytest.mark.parametrize(
    "path",
    [
        DATA / "AnimatedMorphCube" / "AnimatedMorphCube.gltf",
        DATA / "SimpleMorph" / "SimpleMorph.gltf",
        DATA / "MorphStressTest" / "MorphStressTest.gltf",
    ],
    ids=lambda p: p.stem,
)
def test_morph_weights_and_vertices(path: Path) -> None:
    raw = Raw(path)
    asset = read(path)
    for clip, c in enumerate(asset.clips):
        at = [-1.0, 0.0, c.duration / 3, c.duration / 2, c.duration, c.duration + 1]
        posed = pose_asset(asset, at, clip=c)
        for k, t in enumerate(at):
            scene = Scene(raw, clip, t)
            for node, weights in posed.morph_weights.items():
                np.testing.assert_allclose(weights[k], scene.morph_weights(node), atol=1e-9)
        for node, p in deformable_primitives(asset)[:1]:
            count = asset.meshes[0].primitives[p].vertex_count
            some = np.arange(0, count, max(count // 12, 1))
            got = deformed_positions(asset, posed, node, p, vertices=some)
            for k, t in enumerate(at[:4]):
                expected = Scene(raw, clip, t).vertices(node, p)[some]
                np.testing.assert_allclose(got[k], expected, atol=1e-9)


def test_morph_primitives_default_weights() -> None:
    path = DATA / "MorphPrimitivesTest" / "MorphPrimitivesTest.gltf"
    raw = Raw(path)
    asset = read(path)
    posed = pose_asset(asset, [0.0, 2.0])
    assert list(posed.morph_weights) == [1]
    np.testing.assert_array_equal(posed.morph_weights[1], [[0.5], [0.5]])
    targets = deformable_primitives(asset)
    assert targets == ((1, 0), (1, 1))
    scene = Scene(raw, None, 0.0)
    for node, p in targets:
        got = deformed_positions(asset, posed, node, p)
        np.testing.assert_allclose(got[1], scene.vertices(node, p), atol=1e-9)


def test_node_weights_override_mesh_weights(tmp_path: Path) -> None:
    doc, payload = small()
    del doc["animations"][0]["channels"][2]
    doc["nodes"][0]["weights"] = [1.0, -1.0]
    asset = read(write_gltf(tmp_path / "w.gltf", doc, payload))
    posed = pose_asset(asset, [0.0], clip=asset.clips[0])
    np.testing.assert_array_equal(posed.morph_weights[0], [[1.0, -1.0]])
    del doc["nodes"][0]["weights"]
    asset = read(write_gltf(tmp_path / "m.gltf", doc, payload))
    np.testing.assert_array_equal(pose_asset(asset, [0.0]).morph_weights[0], [[0.25, 0.5]])


# ---------------------------------------------------------------------------- every asset


@pytest.mark.parametrize("path", ASSETS, ids=[p.name for p in ASSETS])
def test_every_asset_samples(path: Path) -> None:
    asset = read(path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ArmaturaWarning)
        for clip in asset.clips or (None,):
            end = clip.duration if clip is not None else 1.0
            posed = pose_asset(asset, np.linspace(-0.5, end + 0.5, 7), clip=clip)
            assert np.all(np.isfinite(posed.model))
            np.testing.assert_allclose(np.linalg.norm(posed.local.rotation, axis=-1), 1.0)
            for node, p in deformable_primitives(asset):
                assert np.all(np.isfinite(deformed_positions(asset, posed, node, p)))


def test_fox_clips() -> None:
    asset = read(DATA / "Fox" / "Fox.glb")
    for clip in asset.clips:
        posed = pose_asset(asset, [0.0, clip.duration], clip=clip)
        joints = asset.skins[0].joints
        assert posed.model[:, joints].shape == (2, 24, 4, 4)


def test_bad_arguments() -> None:
    asset = read(DATA / "Fox" / "Fox.glb")
    posed = pose_asset(asset, [0.0])
    with pytest.raises(ValidationError, match="node 0 has no mesh"):
        deformed_positions(asset, posed, 0)
    with pytest.raises(ValidationError, match=r"expected indices in 0\.\.1727"):
        deformed_positions(asset, posed, 1, vertices=[1728])
    with pytest.raises(ValidationError, match="primitive"):
        deformed_positions(asset, posed, 1, 1)
    with pytest.raises(ValidationError, match="finite"):
        pose_asset(asset, [np.nan])


# ---------------------------------------------------------------------------- Blender


def test_joint_positions_match_blender(blender: Any, tmp_path: Path) -> None:
    """Joint world positions at key times against Blender's glTF importer (pose-bone heads of
    the clip Blender makes active, the file's first).

    Only at keys: between keys Blender interpolates quaternion components linearly, not by
    glTF's slerp. Blender's Z-up ``(x, y, z)`` is glTF's ``(x, -z, y)``; it names an unnamed
    node ``Node_<index>``. Blender works in float32.
    """
    cases = {
        DATA / "Fox" / "Fox.glb": [0.0, 6.0, 12.0, 40.0],
        DATA / "SimpleSkin" / "SimpleSkin.gltf": [0.0, 24.0, 60.0],
        DATA / "RiggedFigure" / "RiggedFigure.gltf": [0.0, 30.0],  # its only two keys
    }
    requests = [{"path": str(p), "fps": 24, "frames": f} for p, f in cases.items()]
    result = blender.import_gltf(requests, tmp_path)
    for path, frames in cases.items():
        asset = read(path)
        names = {asset.node_names[i] or f"Node_{i}": i for i in range(asset.node_count)}
        posed = pose_asset(asset, np.asarray(frames) / 24, clip=asset.clips[0])
        extent = float(np.ptp(posed.model[..., :3, 3]))
        matched = 0
        for k, frame in enumerate(frames):
            for name, (x, y, z) in result[str(path)]["heads"][repr(float(frame))].items():
                ours = posed.model[k, names[name], :3, 3]
                np.testing.assert_allclose(ours, [x, z, -y], atol=2e-6 * extent, err_msg=name)
                matched += 1
        assert matched >= len(frames) * asset.skins[0].joints.size
