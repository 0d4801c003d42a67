"""Tests for armatura.agents.asset: a crowd written as glTF.

References: the input trajectories (agent nodes' world positions after a write-read round trip),
the Khronos glTF validator, and Blender's glTF importer.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from armatura.agents.asset import CAPSULE_RADIUS, crowd_asset
from armatura.agents.bodies import CrowdBodies, crowd_bodies
from armatura.errors import ValidationError
from armatura.io import gltf
from armatura.scene.evaluate import pose_asset

FPS = 30.0
J = 21  # joints of the default humanoid


def small_crowd(agents: int = 5, frames: int = 31) -> tuple[CrowdBodies, np.ndarray, np.ndarray]:
    """Agents on curved paths, one standing still: bodies, positions, radii."""
    t = np.arange(frames) / FPS
    angle = np.linspace(0.0, 2.0, agents)[None, :] + 0.8 * t[:, None]
    v = 1.1 * np.stack([np.sin(angle), np.cos(angle)], -1)
    v[:, -1] = 0.0
    p = np.cumsum(v, axis=0) / FPS + 2.0 * np.arange(agents)[None, :, None]
    radii = np.linspace(0.2, 0.35, agents)
    return crowd_bodies(t, p, v), p, radii


def node_index(asset: Any, name: str) -> int:
    joint = asset.skeleton.names.index(name)
    return int(asset.node_of_joint[joint])


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, CrowdBodies, np.ndarray]:
    bodies, _, radii = small_crowd()
    notes: list[str] = []
    path = gltf.write(
        tmp_path_factory.mktemp("crowd") / "crowd.glb",
        crowd_asset(bodies, radii=radii, articulated=3),
        report=notes.append,
    )
    assert notes == []
    return path, bodies, radii


def test_node_count_and_names() -> None:
    bodies, _, radii = small_crowd()
    asset = crowd_asset(bodies, radii=radii, articulated=3)
    # 3 articulated agents: agent node + 21 joints + body node; 2 capsules: one node each
    assert asset.node_count == 3 * (1 + J + 1) + 2
    assert len(set(asset.skeleton.names)) == asset.node_count
    assert "agent0.Hips" in asset.skeleton.names and "agent4" in asset.skeleton.names
    assert "agent3.Hips" not in asset.skeleton.names
    assert len(asset.meshes) == 2 and len(asset.skins) == 3
    assert [c.name for c in asset.clips] == ["crowd"]
    capsules = [asset.node_mesh[node_index(asset, f"agent{i}")] for i in (3, 4)]
    assert capsules == [1, 1]  # one shared mesh


def test_round_trip_root_positions(written: tuple[Path, CrowdBodies, np.ndarray]) -> None:
    path, bodies, _ = written
    asset = gltf.read(path)
    frames = np.array([0, 7, 19, 30])
    posed = pose_asset(asset, bodies.times[frames], clip=asset.clips[0])
    for i in range(bodies.agent_count):
        world = posed.model[:, node_index(asset, f"agent{i}"), :3, 3]
        expected = bodies.positions[frames, i]
        assert np.allclose(world[:, [0, 2]], expected, atol=1e-5)  # float32 in the file
        assert np.allclose(world[:, 1], 0.0)
    for i in range(3):  # the hips where the bodies put them, heading included
        hips = posed.model[:, node_index(asset, f"agent{i}.Hips"), :3, 3]
        assert np.allclose(hips, bodies.root_translation[frames, i], atol=1e-5)


def test_capsules_are_agent_sized(written: tuple[Path, CrowdBodies, np.ndarray]) -> None:
    path, bodies, radii = written
    asset = gltf.read(path)
    node = node_index(asset, "agent4")
    posed = pose_asset(asset, bodies.times[[10]], clip=asset.clips[0])
    prim = asset.meshes[asset.node_mesh[node]].primitives[0]  # type: ignore[index]
    m = posed.model[0, node]
    vertices = prim.positions @ m[:3, :3].T + m[:3, 3]
    centre = bodies.positions[10, 4]
    horizontal = np.linalg.norm(vertices[:, [0, 2]] - centre, axis=1)
    assert horizontal.max() == pytest.approx(radii[4], rel=1e-5)
    assert vertices[:, 1].min() == pytest.approx(0.0, abs=1e-6)
    assert prim.positions[:, [0, 2]].max() == pytest.approx(CAPSULE_RADIUS, rel=1e-6)


def test_validator_clean(
    written: tuple[Path, CrowdBodies, np.ndarray], gltf_validator: Any
) -> None:
    path, _, _ = written
    report = gltf_validator.reports([path])[path]
    assert gltf_validator.problems(report) == []


def test_blender_imports(
    written: tuple[Path, CrowdBodies, np.ndarray], blender: Any, tmp_path: Path
) -> None:
    path, bodies, _ = written
    result = blender.import_gltf([{"path": str(path), "fps": 30, "frames": [0, 10]}], tmp_path)
    got = result[str(path)]
    bones = [b for names in got["bones"].values() for b in names]
    for i in range(3):
        assert f"agent{i}.Hips" in bones and f"agent{i}.LeftFoot" in bones
    assert got["actions"]
    # Blender's Z-up frame: glTF (x, y, z) is Blender (x, -z, y)
    for frame in (0, 10):
        heads = got["heads"][repr(float(frame))]
        for i in range(3):
            x, y, z = bodies.root_translation[frame, i]
            assert np.allclose(heads[f"agent{i}.Hips"], [x, -z, y], atol=1e-3)


def test_all_capsules_and_all_articulated() -> None:
    bodies, _, radii = small_crowd(agents=3, frames=5)
    capsules = crowd_asset(bodies, radii=radii, articulated=0)
    assert capsules.node_count == 3 and len(capsules.meshes) == 1 and not capsules.skins
    full = crowd_asset(bodies, radii=radii, articulated=None)
    assert full.node_count == 3 * (J + 2) and len(full.meshes) == 1


def test_rejects_bad_input() -> None:
    bodies, _, radii = small_crowd(agents=2, frames=3)
    with pytest.raises(ValidationError, match="radii"):
        crowd_asset(bodies, radii=radii[:1])
    with pytest.raises(ValidationError, match="radii"):
        crowd_asset(bodies, radii=-radii)
    with pytest.raises(ValidationError, match="articulated"):
        crowd_asset(bodies, radii=radii, articulated=-1)
    with pytest.raises(ValidationError, match="bodies"):
        crowd_asset("crowd", radii=radii)  # type: ignore[arg-type]
