"""``armatura sample`` and ``armatura info`` on glTF files, run as a user runs them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from assets import TEST_DATA

ROOT = Path(__file__).resolve().parents[2]
DATA = TEST_DATA / "gltf"
FOX = DATA / "Fox" / "Fox.glb"
sys.path.insert(0, str(ROOT / "tests" / "io"))
from gltf_fixtures.reference import Raw, Scene  # noqa: E402

from armatura.cli.main import main  # noqa: E402
from cli_run import run_cli as run  # noqa: E402


def in_process(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """Run the CLI in this process: (exit code, stdout, stderr)."""
    code = 0
    try:
        main(list(args))
    except SystemExit as exc:
        code = int(exc.code or 0)
    out, err = capsys.readouterr()
    return code, out, err


def test_sample_fox_walk_with_vertices() -> None:
    result = run("sample", str(FOX), "--clip", "Walk", "--at", "0,0.5", "--vertices", "0,5,9")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    raw = Raw(FOX)
    assert report["asset"] == "Fox.glb"
    walk = raw.json["animations"][1]
    duration = max(raw.json["accessors"][s["input"]]["max"][0] for s in walk["samplers"])
    assert report["clip"]["index"] == 1 and report["clip"]["name"] == "Walk"
    assert report["clip"]["duration"] == pytest.approx(duration, abs=1e-6)
    assert [s["t"] for s in report["samples"]] == [0.0, 0.5]
    for sample in report["samples"]:
        scene = Scene(raw, 1, sample["t"])
        nodes = sample["nodes"]
        assert [n["index"] for n in nodes] == list(range(26))
        for n, node in zip(nodes, raw.json["nodes"], strict=True):
            assert n["name"] == node["name"]
            assert n["parent"] == scene.parent[n["index"]]
            world = np.array(n["world_matrix"]).reshape(4, 4).T  # column-major
            np.testing.assert_allclose(world, scene.world(n["index"]), atol=1e-9)
            assert len(n["translation"]) == 3 and len(n["rotation"]) == 4
        assert sample["morph_weights"] == []
        (skinned,) = sample["skinned_vertices"]
        assert skinned["node"] == 1 and skinned["primitive"] == 0
        assert skinned["indices"] == [0, 5, 9]
        expected = scene.vertices(1, 0)[[0, 5, 9]]
        np.testing.assert_allclose(skinned["position_world"], expected, atol=1e-9)


def test_info_fox_shows_nodes_meshes_skins_clips() -> None:
    result = run("info", str(FOX))
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert "b_Hip_01" in out and "1 fox mesh 0 skin 0" in out
    assert "format: GLB" in out and "nodes: 26" in out
    assert "mesh 0 'fox1': 1 primitive(s), vertices 1728" in out
    assert "skin 0 '': 24 joints, skeleton 2" in out
    for name in ("Survey", "Walk", "Run"):
        assert f"'{name}'" in out


def test_sample_without_animations_is_the_rest_pose(capsys: pytest.CaptureFixture[str]) -> None:
    path = DATA / "MorphPrimitivesTest" / "MorphPrimitivesTest.gltf"
    code, out, _ = in_process(capsys, "sample", str(path), "--at", "0,1", "--vertices", "all")
    assert code == 0
    report = json.loads(out)
    assert report["clip"] is None
    sample = report["samples"][1]
    assert sample["morph_weights"] == [{"node": 1, "weights": [0.5]}]
    assert [(v["node"], v["primitive"]) for v in sample["skinned_vertices"]] == [(1, 0), (1, 1)]
    for entry in sample["skinned_vertices"]:
        assert entry["indices"] == list(range(len(entry["position_world"])))
    code, _, err = in_process(capsys, "sample", str(path), "--at", "0", "--clip", "0")
    assert code == 1
    assert err == (
        "armatura: error: --clip: MorphPrimitivesTest.gltf has no animations "
        "(without --clip it samples the rest pose)\n"
    )


def test_sample_clip_by_index_and_unknown_clip(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = in_process(capsys, "sample", str(FOX), "--at", "0.25", "--clip", "2")
    assert code == 0 and json.loads(out)["clip"]["name"] == "Run"
    assert "skinned_vertices" not in json.loads(out)["samples"][0]
    code, _, err = in_process(capsys, "sample", str(FOX), "--at", "0", "--clip", "Jump")
    assert code == 1
    assert err == (
        "armatura: error: --clip: no clip 'Jump'; this file has 0 'Survey', 1 'Walk', 2 'Run'\n"
    )


def test_sample_vertices_out_of_range_and_malformed(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = in_process(capsys, "sample", str(FOX), "--at", "0", "--vertices", "2000")
    assert code == 1 and "vertex 2000 is out of range" in err
    code, _, err = in_process(capsys, "sample", str(FOX), "--at", "0", "--vertices", "1,x")
    assert code == 1 and "--vertices: expected 'all' or comma-separated" in err


def test_vertices_keep_the_indices_each_primitive_has(capsys: pytest.CaptureFixture[str]) -> None:
    path = DATA / "MorphStressTest" / "MorphStressTest.gltf"
    sizes = [len(p["position_world"]) for p in _all_vertices(capsys, path)]
    big = max(sizes) - 1
    code, out, _ = in_process(capsys, "sample", str(path), "--at", "0", "--vertices", f"0,{big}")
    assert code == 0
    entries = json.loads(out)["samples"][0]["skinned_vertices"]
    for entry, size in zip(entries, sizes, strict=True):
        assert entry["indices"] == ([0, big] if big < size else [0])


def _all_vertices(capsys: pytest.CaptureFixture[str], path: Path) -> list[dict]:
    code, out, _ = in_process(capsys, "sample", str(path), "--at", "0", "--vertices", "all")
    assert code == 0
    entries: list[dict] = json.loads(out)["samples"][0]["skinned_vertices"]
    return entries


def test_vertices_on_bvh_is_an_error(capsys: pytest.CaptureFixture[str]) -> None:
    bvh = TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
    code, _, err = in_process(capsys, "sample", str(bvh), "--at", "0", "--vertices", "1")
    assert code == 1 and "--vertices: BVH files have no meshes" in err


def test_broken_gltf_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.gltf"
    path.write_text('{"asset": {"version": "2.0"}, "nodes": [{"children": [0]}]}')
    result = run("sample", str(path), "--at", "0")
    assert result.returncode == 1
    assert result.stdout == ""
    assert result.stderr == (
        f"armatura: error: {path}:/nodes/0/children/0: node 0 lists itself as a child\n"
    )
