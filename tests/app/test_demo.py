"""``armatura demo`` as the README's first command runs it: the real default, once.

The files it writes are checked with tools of their own: the Khronos validator, Blender's glTF
importer (tests/tools/blender_scene.py), the GLB's JSON read with the standard library, the
preview's frames read back with imageio, and armatura's glTF reader for the node tracks (the
agents' clearance from the user's body, the camera's framing).
"""

from __future__ import annotations

import json
import os
import re
import resource
import struct
import time
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest

from armatura.app import demo_room, demo_talker
from armatura.app.demo_preview import BACKGROUND
from armatura.app.view import load_page
from armatura.io.gltf import read
from armatura.io.trace_files import read_trace
from armatura.scene.evaluate import pose_asset
from cli_run import run_cli

TOOLS = Path(__file__).resolve().parents[1] / "tools"
FPS = 30
AGENTS = 12


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """``armatura demo`` in a fresh folder, with its CPU time (its processes together), run
    with the shell's OpenBLAS threads (not the one thread tests/conftest.py gives the rest)."""
    cwd = tmp_path_factory.mktemp("demo")
    set_by_suite = os.environ.get("ARMATURA_TESTS_SET_OPENBLAS_NUM_THREADS") == "1"
    threads = os.environ.pop("OPENBLAS_NUM_THREADS", None) if set_by_suite else None
    try:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = run_cli("demo", cwd=cwd)
        wall = time.perf_counter() - start
    finally:
        if threads is not None:
            os.environ["OPENBLAS_NUM_THREADS"] = threads
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    assert done.returncode == 0, done.stderr
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    with open("/proc/loadavg") as f:
        load = f.read().split()[0]
    print(f"armatura demo: {wall:.1f} s wall, {cpu:.1f} s CPU, load {load}")
    return {"out": cwd / "armatura-demo", "stdout": done.stdout, "cpu": cpu, "wall": wall}


@pytest.fixture(scope="module")
def scene(demo: dict[str, Any]) -> dict[str, Any]:
    """The scene read back: the asset, its JSON, and every node posed at the preview's times."""
    path = demo["out"] / "scene.glb"
    data = path.read_bytes()
    magic, version, _ = struct.unpack_from("<III", data)
    length, kind = struct.unpack_from("<II", data, 12)
    assert (magic, version, kind) == (0x46546C67, 2, 0x4E4F534A)
    document = json.loads(data[20 : 20 + length])
    asset = read(path)
    times = np.arange(0.0, asset.clips[0].duration + 1e-4, 1.0 / FPS)  # float32 key times
    posed = pose_asset(asset, times, clip=asset.clips[0])
    names = asset.skeleton.names
    node = {names[asset.joint_of_node[i]]: i for i in range(asset.node_count)}
    return {"asset": asset, "json": document, "times": times, "posed": posed, "node": node}


def test_prints_what_it_wrote_and_what_to_do_next(demo: dict[str, Any]) -> None:
    out, lines = demo["out"], demo["stdout"].splitlines()
    rel = Path("armatura-demo")
    for name in ("scene.glb", "preview.mp4", "preview.gif", "trace.csv"):
        assert (out / name).is_file()
        assert any(line.startswith(f"wrote {rel / name}") for line in lines), name
    page = rel / "scene.html"
    assert f"wrote {page} (open it: armatura view {page})" in lines
    assert lines[-1].endswith(f"next: armatura view {page}")
    assert f"room: {AGENTS} agents and a talker around the user" in demo["stdout"]
    share = re.search(r"eye contact (\d+)% of the time in view", demo["stdout"])
    assert share is not None and 15 <= int(share.group(1)) <= 50


def test_under_a_minute_of_cpu(demo: dict[str, Any]) -> None:
    # "under a minute on the 2-core machine": its processes' CPU time (the wall time moves
    # with whatever else the machine runs; it is printed with the load)
    assert demo["cpu"] < 60.0


def test_scene_passes_the_validator(demo: dict[str, Any], gltf_validator: Any) -> None:
    path = demo["out"] / "scene.glb"
    report = gltf_validator.reports([path])[path]
    assert gltf_validator.problems(report) == []
    assert report["issues"]["numInfos"] == 0


def test_scene_holds_the_room(scene: dict[str, Any]) -> None:
    document, node = scene["json"], scene["node"]
    names = {n.get("name") for n in document["nodes"]}
    assert {"user", "user.Hips", "user.hair4", "talker", "talker.face", "camera"} <= names
    assert {f"agent{i}" for i in range(AGENTS)} <= names
    assert len(document["skins"]) >= 3 + 3 + AGENTS  # body, face, hair; twice; the agents
    (camera,) = [n for n in document["nodes"] if n.get("name") == "camera"]
    lens = document["cameras"][camera["camera"]]
    assert lens["type"] == "perspective" and 0.3 < lens["perspective"]["yfov"] < 1.5
    (animation,) = document["animations"]
    index = [n.get("name") for n in document["nodes"]].index("camera")
    moved = {c["target"]["path"] for c in animation["channels"] if c["target"]["node"] == index}
    assert moved == {"translation", "rotation"}
    # the talker's morph targets are animated: visemes while it speaks, blinks, a smile
    face = [n.get("name") for n in document["nodes"]].index("talker.face")
    targets = document["meshes"][document["nodes"][face]["mesh"]]["extras"]["targetNames"]
    weights = scene["posed"].morph_weights[node["talker.face"]]
    t = scene["times"]
    talking = (t > demo_talker.SPEECH_START + 0.3) & (t < demo_talker.SPEECH_START + 4.0)
    mouth = [targets.index(f"viseme_{v}") for v in ("aa", "E", "ih", "oh", "ou", "PP", "FF")]
    assert weights[talking][:, mouth].max() > 0.5
    assert weights[t < demo_talker.SPEECH_START - 0.3][:, mouth].max() < 0.05
    assert weights[:, targets.index("eyeBlinkRight")].max() > 0.9
    assert weights[talking, targets.index("mouthSmileRight")].min() > 0.1


def test_spring_bones_swing_the_ponytails(scene: dict[str, Any]) -> None:
    posed, node = scene["posed"], scene["node"]
    for who in ("user", "talker"):
        head = posed.model[:, node[f"{who}.Head"]]
        tip = posed.model[:, node[f"{who}.hair4"], :, 3]
        local = np.einsum("tij,tj->ti", np.linalg.inv(head), tip)[:, :3]
        # a ponytail rigid on the head would keep its tip at one place in the head's frame
        assert np.ptp(local, axis=0).max() > 0.02, who


def test_agents_part_around_the_avatar(scene: dict[str, Any]) -> None:
    posed, node = scene["posed"], scene["node"]
    world = posed.model[..., :3, 3]
    body = [i for n, i in node.items() if n.startswith("user.") and n.split(".")[1] not in
            ("body", "face", "hair")]  # fmt: skip
    user = world[:, body][..., [0, 2]]  # (T, joints, 2): the user's body on the ground
    agents = world[:, [node[f"agent{i}"] for i in range(AGENTS)]][..., [0, 2]]
    centre = np.linalg.norm(agents[:, :, None] - user[:, None], axis=-1).min(axis=-1)
    radius = 0.25  # the scene's agents (demo_room.toml: the scene file's default radius)
    assert (centre - radius).min() >= demo_room.CLEARANCE
    hips = world[:, node["user.Hips"]][:, [0, 2]]
    near = np.linalg.norm(agents - hips[:, None], axis=-1).min(axis=0)
    # agents passed inside the user's personal zone (Hall's 1.2 m, surface to surface), and
    # still kept the clearance
    assert (near < 1.2 + 0.25 + 0.3).sum() >= 3


def test_camera_frames_the_action(scene: dict[str, Any]) -> None:
    posed, node, document = scene["posed"], scene["node"], scene["json"]
    (camera,) = [n for n in document["nodes"] if n.get("name") == "camera"]
    fov = document["cameras"][camera["camera"]]["perspective"]["yfov"]
    view = np.linalg.inv(posed.model[:, node["camera"]])  # world to camera (-Z forward)

    def seen(name: str) -> np.ndarray:
        p = posed.model[:, node[name], :, 3]
        q = np.einsum("tij,tj->ti", view, p)[:, :3]
        bound = np.tan(fov / 2) * -q[:, 2]
        return (q[:, 2] < 0) & (np.abs(q[:, 0]) < bound) & (np.abs(q[:, 1]) < bound)

    assert seen("user.Head").mean() > 0.9
    last = scene["times"] > scene["times"][-1] - 1.5
    assert seen("talker.eyeLeft")[last].all() and seen("talker.eyeRight")[last].all()
    agents = np.sum([seen(f"agent{i}.Head") for i in range(AGENTS)], axis=0)
    # agents around the user while it stands and walks (the end is the talker's close-up)
    assert agents[: 2 * agents.size // 3].mean() >= 3 and agents.max() >= 5


def test_preview_is_shaded_and_moving(demo: dict[str, Any], scene: dict[str, Any]) -> None:
    frames = iio.imread(demo["out"] / "preview.mp4", index=None)
    assert frames.shape[0] == scene["times"].size and frames.shape[1:] == (480, 480, 3)
    background = np.array([int(BACKGROUND[k : k + 2], 16) for k in (1, 3, 5)])
    for frame in frames[::30]:
        drawn = np.abs(frame.astype(int) - background).max(axis=-1) > 24
        assert drawn.mean() > 0.1  # floor and people, not an empty picture
        assert len(np.unique(frame.reshape(-1, 3)[::7], axis=0)) > 500  # shaded, not flat
    step = np.abs(frames[30:].astype(int) - frames[:-30].astype(int)).mean(axis=(1, 2, 3))
    assert step.min() > 1.0  # every second something moves
    gif = iio.imread(demo["out"] / "preview.gif", index=None)
    assert gif.shape[0] >= frames.shape[0] // 2 - 1


def test_page_plays_the_scene_with_the_trackers(demo: dict[str, Any]) -> None:
    page = load_page(demo["out"] / "scene.html")
    assert page.asset == demo["out"] / "scene.glb"
    trace = read_trace(demo["out"] / "trace.csv")
    trackers = page.config["trackers"]
    assert trackers["names"] == ["head", "left", "right"]
    assert len(trackers["times"]) == trace.times.size


def test_blender_imports_every_character(
    demo: dict[str, Any], scene: dict[str, Any], blender: Any, tmp_path: Path
) -> None:
    frames = [0, 45, 120, 200]
    out = tmp_path / "blender.json"
    blender.run(TOOLS / "blender_scene.py", str(demo["out"] / "scene.glb"), str(out), str(FPS),
                *map(str, frames))  # fmt: skip
    got = json.loads(out.read_text())
    characters = {"user", "talker", *(f"agent{i}" for i in range(AGENTS))}
    armatures = got["armatures"]
    assert characters <= set(armatures)
    for name in characters:
        assert armatures[name]["action"] is not None and armatures[name]["fcurves"] > 0, name
    meshes = got["meshes"]
    for name, mesh in meshes.items():
        if name.startswith("room.floor"):
            continue
        assert mesh["armature"] in characters and mesh["vertex_groups"] > 0, name
    for who in ("user", "talker"):
        (face,) = [m for n, m in meshes.items() if n.startswith(f"{who}.face")]
        assert face["shape_keys"] == 67 and face["shape_key_action"] is not None
    # Blender plays what armatura reads: shape key values and bone heads at the same frames
    (face,) = [m for n, m in meshes.items() if n.startswith("talker.face")]
    asset, posed, node = scene["asset"], scene["posed"], scene["node"]
    targets = asset.meshes[asset.node_mesh[node["talker.face"]]].target_names
    ours = posed.morph_weights[node["talker.face"]]
    for f in frames:
        theirs = face["keys"][str(f)]
        for k in (targets.index("viseme_aa"), targets.index("eyeBlinkLeft")):
            assert theirs[targets[k]] == pytest.approx(ours[f, k], abs=1e-3)
    for joint in ("user.Head", "user.RightHand", "talker.Head", "agent3.LeftFoot"):
        who = joint.split(".")[0]
        for f in frames:
            x, y, z = posed.model[f, node[joint], :3, 3]
            blend = armatures[who]["heads"][str(f)][joint]
            np.testing.assert_allclose(blend, [x, -z, y], atol=2e-3)
    assert len(got["cameras"]) == 1
    (lens,) = got["cameras"].values()
    assert lens["action"] is not None
    x, y, z = posed.model[0, node["camera"], :3, 3]
    np.testing.assert_allclose(lens["location"]["0"], [x, -z, y], atol=1e-3)
