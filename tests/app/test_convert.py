"""BVH <-> glTF conversion, checked with the real tools: every BVH in tests/data/bvh goes
to GLB and glTF, through the Khronos validator (one Node run) and into Blender (one run), whose
joint world positions must match our own sampling after the unit scale."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.spatial import cKDTree

from armatura.anim import sample
from armatura.app.convert import Conversion, bvh_to_asset, convert
from armatura.app.units import CMU_TO_METERS, guess_units
from armatura.errors import ArmaturaWarning, ParseError, ValidationError
from armatura.io import bvh
from armatura.io.bvh.from_asset import asset_to_bvh, bvh_name, frame_time
from armatura.io.gltf.reader import read
from armatura.scene.body import body_mesh, capsule
from armatura.scene.evaluate import deformed_positions, pose_asset
from armatura.skeleton import Skeleton, local_to_model, model_positions
from armatura.skin import palette, skin_lbs
from assets import TEST_DATA

SHARED = TEST_DATA
BVH_FILES = sorted((SHARED / "bvh").glob("*.bvh"))
IDS = [p.stem for p in BVH_FILES]
GLTF = SHARED / "gltf"


def read_bvh(path: Path, scale: float = 1.0) -> bvh.Bvh:
    """A BVH file, without the warning Boxing_Toes.bvh's extra motion line gives."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", ".*Frames: declares", ArmaturaWarning)
        return bvh.read(path, scale=scale)


def _z_up(p: np.ndarray) -> np.ndarray:
    """glTF (Y up) to Blender (Z up): Blender (x, y, z) = glTF (x, -z, y)."""
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


@pytest.fixture(scope="module")
def converted(tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Conversion]:
    out = tmp_path_factory.mktemp("convert")
    return {
        (src.stem, ext): convert(src, out / f"{src.stem}{ext}")
        for src in BVH_FILES
        for ext in (".glb", ".gltf")
    }


@pytest.fixture(scope="module")
def reports(converted: dict[tuple[str, str], Conversion], gltf_validator: Any) -> dict[Any, Any]:
    found = gltf_validator.reports([c.target for c in converted.values()])
    return {key: found[c.target] for key, c in converted.items()}


@pytest.mark.parametrize("ext", [".glb", ".gltf"])
@pytest.mark.parametrize("stem", IDS)
def test_bvh_to_gltf_passes_the_validator(
    stem: str, ext: str, reports: dict[Any, Any], gltf_validator: Any
) -> None:
    problems = gltf_validator.problems(reports[stem, ext])
    assert not problems, "\n".join(problems)


def _keys(data: bvh.Bvh) -> list[int]:
    """The frames (keys) compared with Blender."""
    n = data.frame_count
    return sorted({0, 1, n // 5, n // 2, (4 * n) // 5, n - 1})


def _blender_frames(data: bvh.Bvh, fps: int) -> list[float]:
    """Where Blender's glTF importer puts those keys: float32 time times the scene fps."""
    times = np.asarray(_keys(data)) * data.frame_time
    return [float(t) * fps for t in times.astype(np.float32)]


@pytest.fixture(scope="module")
def blender_import(
    converted: dict[tuple[str, str], Conversion],
    blender: Any,
    tmp_path_factory: pytest.TempPathFactory,
) -> dict[str, Any]:
    requests = []
    for src in BVH_FILES:
        data = read_bvh(src)
        fps = round(1.0 / data.frame_time)
        path = str(converted[src.stem, ".glb"].target)
        frames = _blender_frames(data, fps)
        requests.append({"path": path, "fps": fps, "frames": frames, "vertices": True})
    result: dict[str, Any] = blender.import_gltf(requests, tmp_path_factory.mktemp("blender"))
    return result


@pytest.mark.parametrize("src", BVH_FILES, ids=IDS)
def test_blender_opens_the_glb_with_the_motion_intact(
    src: Path, converted: dict[tuple[str, str], Conversion], blender_import: dict[str, Any]
) -> None:
    conversion = converted[src.stem, ".glb"]
    data = read_bvh(src, scale=conversion.units.scale)
    got = blender_import[str(conversion.target)]
    (bones,) = got["bones"].values()
    assert sorted(bones) == sorted(data.skeleton.names)  # End Sites are bones too
    (action,) = got["actions"]
    fps = round(1.0 / data.frame_time)
    assert action["frame_range"][0] == 0.0
    assert action["frame_range"][1] / fps == pytest.approx(data.clip.duration, abs=1e-4)
    times = np.asarray(_keys(data)) * data.frame_time
    ours = _z_up(model_positions(data.skeleton, sample(data.clip, data.skeleton, times)))
    heads = [got["heads"][repr(f)] for f in _blender_frames(data, fps)]
    theirs = np.array([[h[n] for n in data.skeleton.names] for h in heads])
    assert np.abs(theirs - ours).max() < 5e-6  # meters: float32 and Blender's float math
    # the body: Blender's skinned mesh is ours (compared as point sets: Blender reorders)
    asset = read(conversion.target)
    posed = pose_asset(asset, times, clip=asset.clips[0])
    skinned = _z_up(deformed_positions(asset, posed, asset.node_count - 1))
    for k, f in enumerate(_blender_frames(data, fps)):
        (mesh,) = got["vertices"][repr(f)].values()
        distance, _ = cKDTree(np.asarray(mesh)).query(skinned[k])
        assert len(mesh) == len(skinned[k]) and distance.max() < 1e-5


def test_units_rule() -> None:
    def chain(height: float) -> Skeleton:
        return Skeleton.from_offsets(("a", "b"), [-1, 0], [[0, 0, 0], [0, height, 0]])

    assert guess_units(chain(1.7)).scale == 1.0
    assert guess_units(chain(25.0)).scale == CMU_TO_METERS == pytest.approx(CMU_TO_METERS)
    assert guess_units(chain(66.0)).scale == 0.0254
    assert guess_units(chain(170.0)).scale == 0.01
    unknown = guess_units(chain(5.0))
    assert unknown.scale == 1.0 and "--scale" in unknown.reason
    assert str(guess_units(chain(25.0))).startswith("scale 0.0564444 (CMU units")


def test_scale_option_overrides_the_rule(tmp_path: Path) -> None:
    result = convert(BVH_FILES[1], tmp_path / "x.glb", scale=0.5)
    assert result.units.scale == 0.5 and result.units.reason == "--scale"
    asset = read(tmp_path / "x.glb")
    original = bvh.read(BVH_FILES[1])
    assert np.allclose(
        asset.skeleton.rest.translation[:-1], original.skeleton.rest.translation * 0.5
    )


def test_bvh_to_asset_nodes_skin_and_clip() -> None:
    data = bvh.read(BVH_FILES[2], scale=CMU_TO_METERS)
    asset = bvh_to_asset(data, scale=1.0)
    count = len(data.skeleton)
    assert asset.node_count == count + 1 and asset.skeleton.names[-1] == "body"
    assert asset.node_mesh[-1] == 0 and asset.node_skin[-1] == 0
    skin = asset.skins[0]
    assert skin.joints.tolist() == list(range(count)) and skin.skeleton == 0
    rest = local_to_model(data.skeleton)
    assert np.allclose(rest @ skin.inverse_bind, np.eye(4), atol=1e-12)
    assert all(c.track.interpolation == "linear" for c in asset.clips[0].channels)


def test_capsule_winds_outward() -> None:
    positions, normals, indices = capsule(2.0, 0.5, segments=8, rings=3)
    assert positions.shape == (50, 3) and indices.size == 96 * 3
    a, b, c = (positions[indices.reshape(-1, 3)[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)
    centre = (a + b + c) / 3.0
    axis = np.clip(centre[:, 2], 0.0, 2.0)
    outward = centre - np.stack([0 * axis, 0 * axis, axis], axis=1)
    assert np.all(np.einsum("ij,ij->i", face, outward) > 0)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)


def test_body_weights_bind_pose_and_zero_length_bones() -> None:
    data = bvh.read(BVH_FILES[1], scale=CMU_TO_METERS)
    body = body_mesh(data.skeleton)
    lengths = data.skeleton.bone_lengths()
    bones = int(np.count_nonzero((data.skeleton.parents >= 0) & (lengths > 0)))
    assert body.vertex_count == 50 * bones  # zero-length bones get no capsule
    assert body.joints is not None and body.weights is not None
    assert body.joints.shape[1] == 4 and np.allclose(body.weights.sum(axis=1), 1.0)
    rest = local_to_model(data.skeleton)
    identity = palette(rest, np.linalg.inv(rest))
    assert np.allclose(
        skin_lbs(body.positions, body.joints, body.weights, identity), body.positions
    )


def test_body_moves_rigidly_with_its_bone() -> None:
    data = bvh.read(BVH_FILES[2], scale=CMU_TO_METERS)
    skeleton = data.skeleton
    body = body_mesh(skeleton)
    assert body.joints is not None and body.weights is not None
    rest = local_to_model(skeleton)
    posed = local_to_model(skeleton, sample(data.clip, skeleton, np.array([3.0])))[0]
    moved = skin_lbs(body.positions, body.joints, body.weights, palette(posed, np.linalg.inv(rest)))
    rigid = body.weights[:, 0] > 0.999
    owner = body.joints[rigid, 0]
    local = np.einsum(
        "vij,vj->vi",
        np.linalg.inv(rest[owner])[:, :3, :3],
        body.positions[rigid] - rest[owner, :3, 3],
    )
    expected = np.einsum("vij,vj->vi", posed[owner, :3, :3], local) + posed[owner, :3, 3]
    assert rigid.sum() > 50 and np.abs(moved[rigid] - expected).max() < 1e-4  # 0.1 % weight left


def test_body_of_a_skeleton_without_bone_lengths_is_balls() -> None:
    skeleton = Skeleton.from_offsets(("a", "b"), [-1, 0], np.zeros((2, 3)))
    body = body_mesh(skeleton, min_radius=0.1)
    assert body.vertex_count == 2 * 50 and np.allclose(np.linalg.norm(body.positions, axis=1), 0.1)


@pytest.mark.parametrize("src", BVH_FILES, ids=IDS)
def test_bvh_to_glb_to_bvh_keeps_joint_world_positions(src: Path, tmp_path: Path) -> None:
    there = convert(src, tmp_path / "a.glb")
    back = convert(tmp_path / "a.glb", tmp_path / "b.bvh")
    assert back.units.scale == 1.0
    original = read_bvh(src, scale=there.units.scale)
    again = bvh.read(tmp_path / "b.bvh")
    assert again.skeleton.names == original.skeleton.names
    assert again.end_site == original.end_site and again.frame_count == original.frame_count
    assert again.frame_time == pytest.approx(original.frame_time, rel=1e-6)
    times = np.arange(original.frame_count) * original.frame_time
    a = model_positions(original.skeleton, sample(original.clip, original.skeleton, times))
    b = model_positions(again.skeleton, sample(again.clip, again.skeleton, times))
    assert np.abs(a - b).max() < 1e-5


@pytest.mark.parametrize(
    ("name", "joints_from"),
    [
        ("Fox/Fox.glb", None),
        ("RiggedFigure/RiggedFigure.gltf", "skin"),
        ("SimpleSkin/SimpleSkin.gltf", None),
        ("BoxAnimated/BoxAnimated.glb", "nodes"),
        ("InterpolationTest/InterpolationTest.gltf", "nodes"),
    ],
)
def test_gltf_to_bvh_keeps_joint_world_positions(
    name: str, joints_from: str | None, tmp_path: Path
) -> None:
    asset = read(GLTF / name)
    for k, clip in enumerate(asset.clips):
        export = asset_to_bvh(asset, clip=k, joints_from=joints_from)
        path = tmp_path / f"{k}.bvh"
        bvh.write(
            path,
            export.skeleton,
            export.clip,
            channels=export.channels,
            frame_time=export.frame_time,
        )
        again = bvh.read(path)
        times = np.arange(again.frame_count) * again.frame_time
        world = pose_asset(asset, times, clip=clip).model[..., :3, 3]
        names = {bvh_name(n): i for i, n in enumerate(asset.skeleton.names)}
        ours = model_positions(again.skeleton, sample(again.clip, again.skeleton, times))
        for j, n in enumerate(again.skeleton.names):
            if not again.end_site[j]:
                node = int(asset.node_of_joint[names[n]])
                size = max(1.0, float(np.ptp(world, axis=(0, 1)).max()))
                assert np.abs(ours[:, j] - world[:, node]).max() < 2e-6 * size, (name, n)


def test_gltf_to_bvh_notes_what_it_drops(tmp_path: Path) -> None:
    rigged = convert(GLTF / "RiggedFigure/RiggedFigure.gltf", tmp_path / "r.bvh")
    assert any(n.startswith("scale keys not carried") for n in rigged.notes)
    morph = convert(GLTF / "MorphStressTest/MorphStressTest.gltf", tmp_path / "m.bvh")
    assert any("morph weights not carried" in n for n in morph.notes)
    assert any("clips not written" in n for n in morph.notes)
    fox = convert(GLTF / "Fox/Fox.glb", tmp_path / "f.bvh", clip="Walk", fps=60)
    assert fox.clips[0][0] == "Walk" and round(1.0 / bvh.read(tmp_path / "f.bvh").frame_time) == 60
    assert fox.joints == 24  # the skin's joints, not the mesh nodes


def test_gltf_to_gltf_keeps_one_clip(tmp_path: Path) -> None:
    result = convert(GLTF / "Fox/Fox.glb", tmp_path / "fox.gltf", clip="Run")
    assert [c.name for c in read(tmp_path / "fox.gltf").clips] == ["Run"]
    assert result.summary()[0] == "Fox.glb -> " + str(tmp_path / "fox.gltf") + " (GLB -> glTF)"


def test_frame_time_from_keys() -> None:
    walk = read_bvh(BVH_FILES[2])
    assert frame_time(walk.clip) == pytest.approx(walk.frame_time, rel=1e-6)
    asset = read(GLTF / "InterpolationTest/InterpolationTest.gltf")
    assert frame_time(asset.clips[0]) == pytest.approx(1 / 24, rel=1e-6)
    assert frame_time(None) is None


@pytest.mark.parametrize(
    ("source", "target", "options", "message"),
    [
        ("bvh/cmu_131_01_start_walk_stop.bvh", "x.obj", {}, "unsupported file type '.obj'"),
        ("bvh/cmu_131_01_start_walk_stop.bvh", "x.bvh", {}, "BVH -> BVH"),
        ("bvh/cmu_131_01_start_walk_stop.bvh", "x.glb", {"joints_from": "skin"}, "joints_from:"),
        ("bvh/cmu_131_01_start_walk_stop.bvh", "x.glb", {"clip": "run"}, "no clip 'run'"),
        ("bvh/cmu_131_01_start_walk_stop.bvh", "x.glb", {"scale": -1.0}, "scale:"),
        ("gltf/Fox/Fox.glb", "x.glb", {"scale": 2.0}, "scale:"),
        ("gltf/Fox/Fox.glb", "x.bvh", {"joints_from": "bones"}, "expected skin or nodes"),
        ("gltf/BoxAnimated/BoxAnimated.glb", "x.bvh", {"joints_from": "skin"}, "no skin"),
    ],
)
def test_bad_conversions_are_errors(
    source: str, target: str, options: dict[str, Any], message: str, tmp_path: Path
) -> None:
    with pytest.raises(ValidationError, match=message):
        convert(SHARED / source, tmp_path / target, **options)
    assert not (tmp_path / target).exists()


def test_missing_input_is_a_parse_error(tmp_path: Path) -> None:
    with pytest.raises(ParseError, match="no such file"):
        convert(tmp_path / "missing.bvh", tmp_path / "x.glb")
